"""A compiled integration loop for the fused laws along a straight line.

Used by :func:`~redundancy.simulation.simulate` when the controller's compiled plan
(:class:`~redundancy.control.plan.CompiledPlan`) is a fused one (gradient projection
(4.8) or the pseudo-inverse (5.3)), the trajectory is a :class:`Line` or a
:class:`Hold`, and there are no obstacles: the common case of the paper's runs. It
records exactly what the Python loop records. It calls the fused step itself rather
than :func:`~redundancy.control.plan.plan_step`, so that the paper's runs do not
compile the QP law's kernels (a cold start of ``redundancy reproduce`` took 36 s with
them, 17 s without); other plans step from the Python loop, still compiled per step.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..control import kernels as CK
from ..kinematics.kernels import chain_views

# stop codes of both integration loops (messages: simulation.simulator.STOP_MESSAGES)
STOP_NONE = 0
STOP_NONFINITE = 1
STOP_SPEED = 2
STOP_TRACKING = 3


@nb.njit(cache=True, nogil=True, fastmath=False)
def _reference(pose, R0, start, vel, t):  # type: ignore[no-untyped-def]
    for a in range(3):
        for b in range(3):
            pose[a, b] = R0[a, b]
        pose[a, 3] = start[a] + vel[a] * t
    pose[3, 0] = 0.0
    pose[3, 1] = 0.0
    pose[3, 2] = 0.0
    pose[3, 3] = 1.0


@nb.njit(cache=True, nogil=True, fastmath=False)
def _rate(q, t, pose, v6, R0, start, vel, fb, ib, sc, out, max_speed):  # type: ignore[no-untyped-def]
    _reference(pose, R0, start, vel, t)
    CK.step_packed(q, pose, v6, fb, ib, sc, out)
    s = 0.0
    for i in range(q.shape[0]):
        if not math.isfinite(out[i]):
            return STOP_NONFINITE
        s += out[i] * out[i]
    if math.sqrt(s) > max_speed:
        return STOP_SPEED
    return STOP_NONE


@nb.njit(cache=True, nogil=True, fastmath=False)
def integrate_line(  # type: ignore[no-untyped-def]
    q0,
    R0,
    start,
    vel,
    dt,
    steps,
    rk4,
    fb,
    ib,
    sc,
    lower,
    upper,
    vlim,
    max_err,
    max_speed,
    Q,
    QD,
    R6,
    RR6,
    ERR,
    W,
    P,
    NULL,
    K1,
    LIM,
    VEL,
):
    """Integrate; returns (rows recorded, stop code). Arrays have steps + 1 rows."""
    n, m, _, _, _, rows = chain_views(fb, ib)
    frames, _, _, _, _, _, _, _, _, _, _, info = CK.unpack_scratch(sc, n, m)
    pose = np.eye(4)
    v6 = np.zeros(6)
    for a in range(3):
        v6[a] = vel[a]
    q = q0.copy()
    k1v = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    e6 = np.empty(6)
    for k in range(steps + 1):
        t = k * dt
        code = _rate(q, t, pose, v6, R0, start, vel, fb, ib, sc, k1v, max_speed)
        if code != STOP_NONE:
            return k, code
        # record from the frames of this evaluation
        for a in range(3):
            e6[a] = frames[n, a, 3] - pose[a, 3]
        # the reference keeps the start orientation R0, so this error is also the
        # rotation from R0 that r records for rotational task rows
        CK.rotation_error(frames[n, :3, :3], pose[:3, :3], e6[3:])
        err = 0.0
        for a in range(m):
            r = rows[a]
            err += e6[r] * e6[r]
            if r < 3:
                R6[k, a] = frames[n, r, 3]
                RR6[k, a] = pose[r, 3]
            else:
                R6[k, a] = e6[r]
                RR6[k, a] = 0.0
        ERR[k] = math.sqrt(err)
        lim = False
        velh = False
        for i in range(n):
            Q[k, i] = q[i]
            QD[k, i] = k1v[i]
            if q[i] < lower[i] or q[i] > upper[i]:
                lim = True
            if abs(k1v[i]) > vlim[i]:
                velh = True
        LIM[k] = lim
        VEL[k] = velh
        W[k] = info[CK.INFO_W]
        P[k] = info[CK.INFO_P]
        NULL[k] = info[CK.INFO_NULL]
        K1[k] = info[CK.INFO_K1]
        if ERR[k] > max_err:
            return k + 1, STOP_TRACKING
        if k == steps:
            break
        if rk4:
            for i in range(n):
                tmp[i] = q[i] + 0.5 * dt * k1v[i]
            code = _rate(tmp, t + 0.5 * dt, pose, v6, R0, start, vel, fb, ib, sc, k2, max_speed)
            if code != STOP_NONE:
                return k + 1, code
            for i in range(n):
                tmp[i] = q[i] + 0.5 * dt * k2[i]
            code = _rate(tmp, t + 0.5 * dt, pose, v6, R0, start, vel, fb, ib, sc, k3, max_speed)
            if code != STOP_NONE:
                return k + 1, code
            for i in range(n):
                tmp[i] = q[i] + dt * k3[i]
            code = _rate(tmp, t + dt, pose, v6, R0, start, vel, fb, ib, sc, k4, max_speed)
            if code != STOP_NONE:
                return k + 1, code
            for i in range(n):
                q[i] = q[i] + (dt / 6.0) * (k1v[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        else:
            for i in range(n):
                q[i] = q[i] + dt * k1v[i]
    return steps + 1, STOP_NONE
