"""The compiled trial loop of the reaching benchmark."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..control import kernels as CK

ARRIVED = 0
FAILED = 1
MISSED = 2


@nb.njit(cache=True, nogil=True)
def servo_error(Te, Tg, e):  # type: ignore[no-untyped-def]
    """e = [t; rpy] of E = Te^-1 Tg, in the end-effector frame (ZYX roll-pitch-yaw)."""
    R = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            R[a, b] = Te[0, a] * Tg[0, b] + Te[1, a] * Tg[1, b] + Te[2, a] * Tg[2, b]
    for a in range(3):
        e[a] = (Te[0, a] * (Tg[0, 3] - Te[0, 3]) + Te[1, a] * (Tg[1, 3] - Te[1, 3])
                + Te[2, a] * (Tg[2, 3] - Te[2, 3]))  # fmt: skip
    # R = Rz(yaw) Ry(pitch) Rx(roll)
    e[3] = math.atan2(R[2, 1], R[2, 2])
    e[4] = math.atan2(-R[2, 0], math.sqrt(R[2, 1] ** 2 + R[2, 2] ** 2))
    e[5] = math.atan2(R[1, 0], R[0, 0])


@nb.njit(cache=True, nogil=True)
def run_trial(q0, Tg, fb, ib, sc, lower, upper, dt, max_steps, gain, threshold, w_out):  # type: ignore[no-untyped-def]
    """One reaching trial; returns (outcome, steps taken, arrival step or -1).

    Explicit Euler with step dt, q clamped to the limits after every step;
    failed when a joint reaches or passes its limit or the step is not finite;
    arrived when sum |e| < threshold. w_out[k] is w at the k-th configuration.
    """
    n = q0.shape[0]
    q = q0.copy()
    qd = np.empty(n)
    e = np.empty(6)
    nu = np.zeros(6)
    info = sc[sc.shape[0] - CK.INFO_SIZE :]
    frames = sc[: 16 * (n + 1)].reshape((n + 1, 4, 4))
    for k in range(max_steps + 1):
        CK.step_packed(q, Tg, nu, fb, ib, sc, qd)  # kinematics at q (nu = 0: w only)
        Te = frames[n]
        servo_error(Te, Tg, e)
        w_out[k] = info[CK.INFO_W]
        s = 0.0
        for a in range(6):
            s += abs(e[a])
        if s < threshold:
            return ARRIVED, k, k
        if k == max_steps:
            return MISSED, k, -1
        # nu in the base frame: [R t; R rpy] with gain
        for a in range(3):
            nu[a] = gain * (Te[a, 0] * e[0] + Te[a, 1] * e[1] + Te[a, 2] * e[2])
            nu[3 + a] = gain * (Te[a, 0] * e[3] + Te[a, 1] * e[4] + Te[a, 2] * e[5])
        CK.step_packed(q, Tg, nu, fb, ib, sc, qd)
        for a in range(3):
            nu[a] = 0.0
            nu[3 + a] = 0.0
        failed = False
        for i in range(n):
            if not math.isfinite(qd[i]):
                return FAILED, k, -1
            q[i] += dt * qd[i]
            if q[i] <= lower[i] or q[i] >= upper[i]:
                failed = True
            q[i] = min(max(q[i], lower[i]), upper[i])
        if failed:
            w_out[k + 1] = math.nan
            return FAILED, k + 1, -1
    return MISSED, max_steps, -1
