"""The numpy reference of teleop_live/controllers/mmt.py.

Model-mediated teleoperation (Mitra and Niemeyer 2008): the slave's recursive least-squares
wall estimate and the master's local rendering, in numpy (matrix form of the RLS): the
independent version the compiled code is held equal to. The derivation is documented there.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from oracle.law_base import ControlInput, Controller
from teleop_live.controllers.mmt import PRIOR_F, PRIOR_K, VALID_AFTER, MmtGains


class MmtController(Controller):
    """MMT; ``per_joint`` (Kp.., Kd.., B.., threshold, lambda, k_max, render_tau, ff) as in
    force. Its own state: P, theta, n_hat, c_hat, k_hat, s_0, the steps of contact."""

    name: ClassVar[str] = "mmt"
    Gains: ClassVar[type] = MmtGains
    needs: ClassVar[frozenset[str]] = frozenset({"G", "X"})
    ports: ClassVar[bool] = True
    per_joint: np.ndarray

    def reset(self) -> None:
        super().reset()
        self.P = np.zeros((2, 2))
        self.theta = np.zeros(2)
        self.n_hat = np.zeros(3)
        self.c_hat = 0.0
        self.k_hat = 0.0
        self.s0 = 0.0
        self.steps = 0

    def _estimate(self, f: np.ndarray, x: np.ndarray, threshold: float, lam: float) -> None:
        mag = float(np.linalg.norm(f))
        if mag <= threshold:
            return
        self.n_hat = -f / mag
        s = float(self.n_hat @ x)
        if self.steps == 0:
            self.P = np.diag([PRIOR_F**2, PRIOR_K**2])
            self.theta = np.array([mag, 0.0])
            self.s0 = s
        self.steps += 1
        phi = np.array([1.0, -(s - self.s0)])
        P = self.P
        Pphi = P @ phi
        g = Pphi / (lam + phi @ Pphi)
        self.theta = self.theta + g * (mag - phi @ self.theta)
        P = (P - np.outer(g, phi @ P)) / lam
        P[0, 1] = P[1, 0] = 0.5 * (P[0, 1] + P[1, 0])
        cap = np.sqrt(np.minimum(1.0, np.array([PRIOR_F**2, PRIOR_K**2]) / np.diag(P)))
        self.P = P * cap[:, None] * cap[None, :]
        if self.theta[1] > 0.0:
            self.k_hat = float(self.theta[1])
            self.c_hat = self.s0 + float(self.theta[0] / self.theta[1])

    def torque(self, inp: ControlInput) -> np.ndarray:
        n = inp.q.shape[1]
        g = self.per_joint
        Kp, Kd, B = g[:n], g[n : 2 * n], g[2 * n : 3 * n]
        threshold, lam, k_max, render_tau, ff = g[3 * n : 3 * n + 5]
        assert inp.G is not None and inp.f_ee is not None and inp.x is not None
        assert inp.J is not None and inp.recv is not None and inp.send is not None
        tau = np.zeros_like(inp.q)
        # the master: the model as delivered, rendered at its end effector
        model = inp.recv[0]
        f_r = np.zeros(3)
        if model[5] > 0.5:
            n_hat, c_hat, k_r = model[:3], model[3], min(model[4], k_max)
            depth = c_hat - n_hat @ inp.x[0]
            if depth > 0.0:
                v = n_hat @ (inp.J[0] @ inp.dq[0])
                f_r = max(k_r * depth - k_r * render_tau * v, 0.0) * n_hat
        tau[0] = inp.J[0].T @ f_r - B * inp.dq[0] + inp.G[0]
        inp.send[0] = np.concatenate([f_r, np.zeros(3)])
        # the slave: estimate, track, feed the rendered force forward
        self._estimate(inp.f_ee[1], inp.x[1], threshold, lam)
        pd = Kp * (inp.q_d[1] - inp.q[1]) + Kd * (inp.dq_d[1] - inp.dq[1])
        tau[1] = pd + inp.G[1] - ff * (inp.J[1].T @ inp.recv[1][:3])
        valid = self.steps >= VALID_AFTER and self.k_hat > 0.0
        model_out = [*self.n_hat, self.c_hat, self.k_hat, 1.0] if valid else [0.0] * 6
        inp.send[1] = np.array(model_out)
        return tau
