"""Transparency, measured: impedances identified from a recording under the multisine hand.

Lawrence (IEEE TRA 9(5), 1993) calls a teleoperator transparent when the impedance the hand
feels, Z_t = F_h / v_m, equals the environment's, Z_e = F_e / v_s. Hashtrudi-Zaad and Salcudean
(IJRR 20(6), 2001) write the whole loop as a hybrid two-port,

    [F_h; -v_s] = H [v_m; F_e],    H = [[h11, h12], [h21, h22]],    ideal H = [[0, 1], [-1, 0]],

F_h the hand's torque on the master, F_e the slave's on its environment, v = q' (joint space).

**The method.** The hand is ``[human] kind = "multisine"`` (teleop_live/spec/plant.py
``multisine_tones``): tones f_i, each an integer multiple of 1/period. After a settling time
(the transient of the arms' initial state), a window of a whole number of periods holds a
whole number of cycles of every tone, so the DFT of each signal at f_i (:func:`tone_dft`) is
the tone's phasor, without leakage, and a ratio of two phasors is the frequency response
there: Z_t(j w_i) = F_h(w_i) / v_m(w_i). The run is noise-free and periodic once settled, so
one window needs no averaging (Welch's H1 = S_fv / S_vv would give the same ratio).

**The half step.** The loop integrates by semi-implicit Euler: the force recorded at t_k acts
over [t_k, t_k + dt), while the velocity recorded at t_k is the one at the step's start. A
mass under F then reads m (e^{j w dt} - 1) / dt + b in place of m j w + b, a phase lead of
w dt / 2 (3 % of |Z| at 10 Hz and 1 kHz). :func:`tone_dft` with ``midstep=True`` (the default
for velocities) takes the step's mean velocity (v_k + v_{k+1}) / 2, which is at the force's
instant: the mass then reads (2 m / dt) tan(w dt / 2), within (w dt)^2 / 12 of m w. That needs
every step recorded (``[scenario] record_every = 1``).

**The two-port** needs two runs with independent (v_m, F_e): a free one (no environment,
F_e = 0) and a clamped one (the slave against a wall stiff enough that v_s ~ 0). Per tone the
two columns [v_m; F_e] and [F_h; -v_s] give H = Y U^-1 (:func:`hybrid_matrix`); with F_e = 0
in the first and v_s = 0 in the second that is h11 = F_h / v_m, h21 = -v_s / v_m (free),
h12 = (F_h - h11 v_m) / F_e, h22 = -h21 v_m / F_e (clamped), and the solve keeps whatever
residual v_s the finite wall lets through.

**The environment's own impedance**: the wall of ``[environment]`` (a spring k and damper b
along its normal n, one-sided) is F = b v_n + k x_n; in joint space, linearised about a pose
in contact, Z_e(j w) = (J^T n)(n^T J) (b + k / (j w)) (:func:`wall_impedance`; the term of J's
change with q times the wall's static force is left out: zero where the tip moves along n).

Pure numpy on the recording's arrays (teleop_live/spec/row.py: t, fh, fe, dqm, dqs), apart from
:func:`bode_figure` (matplotlib, headless).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from teleop_live.spec.plant import multisine_tones
from teleop_live.spec.scenario import EnvironmentSection, HumanSection


def tones_of(human: HumanSection) -> tuple[np.ndarray, float]:
    """The multisine's frequencies f_i, Hz, (N,), and its period, s."""
    if human.kind != "multisine":
        raise ValueError(f"[human] kind is {human.kind!r}: identification needs a multisine")
    return multisine_tones(human)[0], human.period


def window(t: np.ndarray, period: float, settle: float, periods: int | None = None) -> slice:
    """The samples of a whole number of periods (all that fit, or ``periods``) after
    ``settle``, s; t (L,) uniform. ValueError if not one period fits, or a period is not a
    whole number of samples (the DFT would leak)."""
    dt = float(t[1] - t[0])
    per = round(period / dt)
    if abs(per * dt - period) > 1e-9 * period:
        raise ValueError(f"a period of {period} s is not a whole number of {dt} s samples")
    start = int(np.searchsorted(t, settle - 0.5 * dt))
    fit = (t.size - 1 - start) // per  # one sample kept after the window (midstep)
    count = fit if periods is None else min(periods, fit)
    if count < 1:
        raise ValueError(f"no whole period of {period} s after {settle} s in {t[-1]:.3f} s")
    return slice(start, start + count * per)


def tone_dft(
    t: np.ndarray, x: np.ndarray, freqs: np.ndarray, sl: slice, midstep: bool = False
) -> np.ndarray:
    """Phasors X(f_i) = (2 / L) sum_k x_k exp(-j 2 pi f_i t_k) over the window ``sl``
    ((L,) or (L, n) x -> (N,) or (N, n) complex). ``midstep``: x_k is taken as the mean of
    samples k and k + 1 (a velocity, put at its step's force; module docstring)."""
    x = np.asarray(x, dtype=float)
    xs = x[sl]
    if midstep:
        xs = 0.5 * (xs + x[sl.start + 1 : sl.stop + 1])
    ts = t[sl] - t[sl.start]  # a phase origin at the window's start, the same for every signal
    basis = np.exp(-2j * np.pi * np.outer(freqs, ts))  # (N, L)
    return (2.0 / ts.size) * (basis @ xs)


def project(x: np.ndarray, direction: np.ndarray | None) -> np.ndarray:
    """x (L, n) along a unit ``direction`` (n,), (L,); None: x as it is."""
    if direction is None:
        return x
    d = np.asarray(direction, dtype=float)
    return x @ (d / np.linalg.norm(d))


def phasors(
    rec: dict[str, np.ndarray],
    freqs: np.ndarray,
    period: float,
    settle: float,
    direction: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """F_h, F_e, v_m, v_s of a recording at the tones, per joint ((N, n)) or along
    ``direction`` ((N,)); the velocities at mid step (module docstring)."""
    t = rec["t"]
    sl = window(t, period, settle)
    out = {}
    for name, key, mid in (("fh", "fh", False), ("fe", "fe", False), ("vm", "dqm", True),
                           ("vs", "dqs", True)):  # fmt: skip
        out[name] = tone_dft(t, project(rec[key], direction), freqs, sl, midstep=mid)
    return out


def transmitted_impedance(
    rec: dict[str, np.ndarray],
    freqs: np.ndarray,
    period: float,
    settle: float,
    direction: np.ndarray | None = None,
) -> np.ndarray:
    """Z_t(j w_i) = F_h / v_m at the tones, per joint (N, n) or along ``direction`` (N,)."""
    p = phasors(rec, freqs, period, settle, direction)
    return p["fh"] / p["vm"]


def environment_impedance(
    rec: dict[str, np.ndarray],
    freqs: np.ndarray,
    period: float,
    settle: float,
    direction: np.ndarray | None = None,
) -> np.ndarray:
    """Z_e(j w_i) = F_e / v_s as the run measured it, like :func:`transmitted_impedance`."""
    p = phasors(rec, freqs, period, settle, direction)
    return p["fe"] / p["vs"]


def hybrid_matrix(free: dict[str, np.ndarray], clamped: dict[str, np.ndarray]) -> np.ndarray:
    """H per tone, (N, 2, 2), from the :func:`phasors` (scalars: one joint or a direction) of
    a free run and a clamped one: [F_h; -v_s] = H [v_m; F_e] for both, H = Y U^-1."""
    U = np.stack(
        [np.stack([free["vm"], clamped["vm"]], -1), np.stack([free["fe"], clamped["fe"]], -1)],
        -2,
    )  # (N, 2, 2): rows v_m, F_e; columns the runs
    Y = np.stack(
        [np.stack([free["fh"], clamped["fh"]], -1), np.stack([-free["vs"], -clamped["vs"]], -1)],
        -2,
    )
    return Y @ np.linalg.inv(U)


def wall_impedance(env: EnvironmentSection, J: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """Z_e(j w) of the wall in joint space about a pose in contact with translational
    Jacobian J (3, n): (J^T n)(n^T J) (b + k / (j w)), (N, n, n) (module docstring)."""
    n_hat = np.asarray(env.normal, dtype=float)
    n_hat = n_hat / np.linalg.norm(n_hat)
    g = np.asarray(J, dtype=float).T @ n_hat  # (n,)
    w = 2.0 * np.pi * np.asarray(freqs, dtype=float)
    z = env.damping + env.stiffness / (1j * w)  # (N,)
    return z[:, None, None] * np.outer(g, g)[None]


def relative_error(Z: np.ndarray, Z_ref: np.ndarray) -> np.ndarray:
    """|Z - Z_ref| / |Z_ref|, per tone: the complex error (magnitude and phase at once)."""
    return np.abs(Z - Z_ref) / np.abs(Z_ref)


def bode_figure(
    freqs: np.ndarray,
    measured: dict[str, np.ndarray],
    path: str | Path,
    references: dict[str, np.ndarray] | None = None,
    title: str = "",
    unit: str = "N m s/rad",
) -> Path:
    """|Z| (log-log) and its phase, deg, against frequency: each ``measured`` curve (N,)
    complex as points, each of ``references`` as a dashed line; saved as a PNG at ``path``
    (matplotlib, Agg: no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
    for curves, style in ((measured, "o-"), (references or {}, "--")):
        for label, z in curves.items():
            ax_m.loglog(freqs, np.abs(z), style, label=label, markersize=3)
            ax_p.semilogx(freqs, np.degrees(np.angle(z)), style, label=label, markersize=3)
    ax_m.set_ylabel(f"|Z|, {unit}")
    ax_p.set_ylabel("phase, deg")
    ax_p.set_xlabel("frequency, Hz")
    ax_p.set_ylim(-190, 190)
    ax_p.set_yticks([-180, -90, 0, 90, 180])
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    ax_m.legend(fontsize=8)
    if title:
        ax_m.set_title(title, fontsize=10)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
