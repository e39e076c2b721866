"""Compiled pieces of :func:`redundancy.control.reach.reach`: the servo, the limit rule, the loop.

The compiled loop (:func:`reach_plan`) and reach's Python loop (for laws
without a compiled plan) share :func:`servo_command` and :func:`advance`, so
the servo and the rule for "failed" are written once. ``qp-lookahead`` looks
ahead by running :func:`reach_plan` on the model before the reach.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..kinematics import kernels as K
from . import kernels as CK
from .plan import plan_step
from .qp_kernels import servo_error

_jit = nb.njit(cache=True, nogil=True, fastmath=False)

ARRIVED = 0
FAILED = 1
MISSED = 2
OUTCOMES = {ARRIVED: "arrived", FAILED: "failed", MISSED: "missed"}


@_jit
def servo_command(frames, Tg, rows, gain, nu):  # type: ignore[no-untyped-def]
    """The servo's command nu (6,) in the base frame; returns the error sum |e|.

    6-D task: e = [t; rpy] of Te^-1 Tg in the tool frame (Haviland & Corke 2020) and
    nu = gain [R t; R rpy]. Fewer task rows: e = the base-frame error [p - p*; phi]
    on the task rows and nu = -gain e there.
    """
    n = frames.shape[0] - 1
    m = rows.shape[0]
    for a in range(6):
        nu[a] = 0.0
    s = 0.0
    e = np.empty(6)
    if m == 6:
        Te = frames[n]
        servo_error(Te, Tg, e)
        for a in range(6):
            s += abs(e[a])
        for a in range(3):
            nu[a] = gain * (Te[a, 0] * e[0] + Te[a, 1] * e[1] + Te[a, 2] * e[2])
            nu[3 + a] = gain * (Te[a, 0] * e[3] + Te[a, 1] * e[4] + Te[a, 2] * e[5])
    else:
        CK.task_error(frames, Tg, e)
        for a in range(m):
            r = rows[a]
            s += abs(e[r])
            nu[r] = -gain * e[r]
    return s


# what one Euler step of the servo did (advance's return value)
STEP_OK = 0
STEP_AT_LIMIT = 1  # a checked joint reached or passed its limit (q clamped)
STEP_NONFINITE = 2  # q_dot is not finite (q unchanged)


@_jit
def advance(q, qd, dt, lower, upper, checked):  # type: ignore[no-untyped-def]
    """q += dt q_dot, then clamped to the limits; returns STEP_OK, STEP_AT_LIMIT or
    STEP_NONFINITE. ``checked`` (n,) marks the joints whose limits count."""
    n = q.shape[0]
    for i in range(n):
        if not math.isfinite(qd[i]):
            return STEP_NONFINITE
    at_limit = False
    for i in range(n):
        q[i] += dt * qd[i]
        if checked[i] and (q[i] <= lower[i] or q[i] >= upper[i]):
            at_limit = True
        q[i] = min(max(q[i], lower[i]), upper[i])
    return STEP_AT_LIMIT if at_limit else STEP_OK


@_jit
def clamp(q, lower, upper, checked):  # type: ignore[no-untyped-def]
    """q (n,) clamped in place to [lower, upper]; returns whether a ``checked`` joint
    reached or passed its limit (the rule of :func:`advance`, after any update)."""
    at_limit = False
    for i in range(q.shape[0]):
        if checked[i] and (q[i] <= lower[i] or q[i] >= upper[i]):
            at_limit = True
        q[i] = min(max(q[i], lower[i]), upper[i])
    return at_limit


@_jit
def reach_plan(  # type: ignore[no-untyped-def]
    q,
    Tg,
    fb,
    ib,
    sc,
    law,
    lower,
    upper,
    checked,
    stop_at_limit,
    dt,
    max_steps,
    gain,
    threshold,
    w_out,
    q_out,
):
    """The servo loop on a compiled plan; returns (outcome, steps taken). q is advanced in
    place; w_out[k] and q_out[k] receive w and q at the k-th configuration."""
    n, m, _, _, _, rows = K.chain_views(fb, ib)
    qd = np.empty(n)
    tmp = np.empty(n)
    nu = np.zeros(6)
    frames, _, _, _, _, _, _, _, _, _, _, info = CK.unpack_scratch(sc, n, m)
    for k in range(max_steps + 1):
        for a in range(6):
            nu[a] = 0.0
        CK.step_packed(q, Tg, nu, fb, ib, sc, tmp)  # kinematics and w at q
        w_out[k] = info[CK.INFO_W]
        for i in range(n):
            q_out[k, i] = q[i]
        s = servo_command(frames, Tg, rows, gain, nu)
        if s < threshold:
            return ARRIVED, k
        if k == max_steps:
            return MISSED, k
        plan_step(q, Tg, nu, fb, ib, sc, law, qd)
        code = advance(q, qd, dt, lower, upper, checked)
        if code == STEP_NONFINITE:
            return FAILED, k
        if code == STEP_AT_LIMIT and stop_at_limit:
            w_out[k + 1] = math.nan
            for i in range(n):
                q_out[k + 1, i] = q[i]
            return FAILED, k + 1
    return MISSED, max_steps
