"""The numpy reference of a law's port (teleop_live/engine/kernel/step.py ``_sense``): the force
each side's sensor reads, in joint space and at the end effector.

The end-effector force is the f of least norm with J^T f = F, by numpy's Householder QR (the
kernel uses Gram-Schmidt; a reflector keeps a row of J that is exactly zero, a planar arm's,
exactly zero in f); bias, noise (the shared counter-based normals of
teleop_live/maths/noise.py), a first-order filter and a sample-and-hold at the sensor's rate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from teleop_live.maths.noise import normal


def least_norm(J: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The f of least norm with J^T f = tau, J (3, n) of full rank: J = Q R and f = Q R^-T tau
    for n <= 3, the least-squares f of J^T = Q R, f = R^-1 Q^T tau, for n > 3."""
    n = J.shape[1]
    if n <= 3:
        Q, R = np.linalg.qr(J)
        return Q @ np.linalg.solve(R.T, tau)
    Q, R = np.linalg.qr(J.T)
    return np.linalg.solve(R, Q.T @ tau)


def sense(sim: Any, k: int, F: np.ndarray, J: np.ndarray, own: int | None) -> None:
    """Update ``sim``'s sensor state (its "sense_filter" and "sensed" blocks) for step k from
    the true port forces F (2, n) and the Jacobians J (2, 3, n)."""
    sensor = sim.scenario.sensor
    dt, n = sim.dt, sim.n
    alpha = 1.0 if sensor.cutoff <= 0.0 else dt / (dt + 1.0 / (2.0 * math.pi * sensor.cutoff))
    every = 1 if sensor.rate <= 0.0 else max(1, round(1.0 / (sensor.rate * dt)))
    seed = sim.scenario.sim.seed % (1 << 32)
    filt, out = sim._f["sense_filter"], sim._f["sensed"]
    for s in [0, 1] if own is None else [own]:
        f_ee = least_norm(J[s], F[s]) if "X" in sim.controller.needs else np.zeros(3)
        raw = np.concatenate([F[s], f_ee])
        if sensor.noise > 0.0:
            raw = raw + sensor.noise * np.array(
                [normal.py_func(seed, k, s * (n + 3) + c) for c in range(n + 3)]
            )
        raw = raw + sensor.bias
        filt[s] = raw if alpha >= 1.0 else filt[s] + alpha * (raw - filt[s])
        if every <= 1 or k % every == 0:
            out[s] = filt[s]
