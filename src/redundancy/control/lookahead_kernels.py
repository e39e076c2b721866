"""Compiled pieces of the look-ahead law's planner (:mod:`redundancy.control.lookahead`).

:func:`posture_ik` finds a joint posture for a goal pose inside the joint limits;
:func:`path_w` scores a posture by the manipulability along the joint path to it.
Both take the fused step's buffers (floats, ints, scratch) of a plan whose
criterion is w alone with k1 = 1, so that its xi is dw/dq.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..kinematics import kernels as K
from ..kinematics.layout import carve
from . import kernels as CK
from .buffers import STEP_SCRATCH
from .qp_kernels import box_qp
from .reach_kernels import servo_command

_jit = nb.njit(cache=True, nogil=True, fastmath=False)
_INFO = STEP_SCRATCH["info"].key  # what each step reports (control.buffers.INFO)


@_jit
def posture_ik(q_start, Tg, fb, ib, sc, lower, upper, margin, gradient_gain, iterations, q_out):  # type: ignore[no-untyped-def]
    """Joint values for the goal pose Tg, from q_start, inside [lower + margin, upper - margin].

    Each iteration solves the box QP
    min 1/2 b |J dq - nu|^2 + 0.005 |dq|^2 - k dw/dq' dq, b = 1 / max(sum|e|, 1e-4),
    with nu the servo's unit-gain command and dq within +-0.3 and the margins, and adds
    dq to q: Gauss-Newton steps on the pose, and once the pose is reached, steps
    along its self-motion towards higher w (k = ``gradient_gain``). Returns
    (sum |e| at the last q, w there); q_out (n,) receives the last q.
    """
    n, m, _, _, _, rows = K.chain_views(fb, ib)
    q = q_start.copy()
    tmp = np.empty(n)
    nu = np.zeros(6)
    dq = np.empty(n)
    H = np.empty((n, n))
    f = np.empty(n)
    lo = np.empty(n)
    hi = np.empty(n)
    frames, J, _, _, _, _, xi, _, _, _, _, info = CK.unpack_scratch(sc, n, m)
    for _k in range(iterations):
        for a in range(6):
            nu[a] = 0.0
        CK.step_packed(q, Tg, nu, fb, ib, sc, tmp)  # J, w and dw/dq at q
        s = servo_command(frames, Tg, rows, 1.0, nu)
        beta = 1.0 / max(s, 1e-4)
        for i in range(n):
            for j in range(n):
                t = 0.0
                for a in range(m):
                    t += J[rows[a], i] * J[rows[a], j]
                H[i, j] = beta * t
            H[i, i] += 0.01
            t = 0.0
            for a in range(m):
                t += J[rows[a], i] * nu[rows[a]]
            f[i] = -(beta * t + gradient_gain * xi[i])
            lo[i] = max(-0.3, lower[i] + margin - q[i])
            hi[i] = min(0.3, upper[i] - margin - q[i])
            if lo[i] > hi[i]:
                lo[i] = 0.5 * (lo[i] + hi[i])
                hi[i] = lo[i]
        box_qp(H, f, lo, hi, dq)
        for i in range(n):
            q[i] += dq[i]
    for i in range(n):
        q_out[i] = q[i]
    for a in range(6):
        nu[a] = 0.0
    CK.step_packed(q, Tg, nu, fb, ib, sc, tmp)
    s = servo_command(frames, Tg, rows, 1.0, nu)
    return s, info[CK.INFO_W]


@_jit
def path_w(q0, qg, Tg, fb, ib, sc, points, rate):  # type: ignore[no-untyped-def]
    """Mean w over ``points`` configurations q0 + a_k (qg - q0), a_k = (1 - exp(-rate t_k)) /
    (1 - exp(-rate)) for t_k evenly in [0, 1] (rate 0: evenly spaced): the path of a
    posture servo that slows down as it arrives."""
    n, m, _, _, _, _ = K.chain_views(fb, ib)
    tmp = np.empty(n)
    nu = np.zeros(6)
    q = np.empty(n)
    info = carve(sc, _INFO, n, m)
    total = 0.0
    for k in range(points):
        t = k / (points - 1) if points > 1 else 1.0
        a = t if rate == 0.0 else (1.0 - math.exp(-rate * t)) / (1.0 - math.exp(-rate))
        for i in range(n):
            q[i] = q0[i] + a * (qg[i] - q0[i])
        CK.step_packed(q, Tg, nu, fb, ib, sc, tmp)
        total += info[CK.INFO_W]
    return total / points
