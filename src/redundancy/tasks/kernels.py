"""Compiled kernels (numba) of the tasks' QP terms.

``frame_terms`` adds a frame task's part of the step's cost to H (n, n) and c (n,):
with e = [p - p*; log(R R*^T)] (world axes), J' = [J_v; J_l^{-1}(e_r) J_w] on the
``rows`` of the mask, weights ``w`` (k,) and ``scale`` = alpha / dt,

    H += J'^T diag(w) J',    c += scale J'^T diag(w) e.

It is the same as :meth:`redundancy.tasks.Task.qp_terms` on
:meth:`~redundancy.tasks.FrameTask.error` and ``jacobian`` (tested to 1e-12).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_jit = nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})


@_jit
def rotation_log(R, out):  # type: ignore[no-untyped-def]
    """out (3,) = log(R) [rad], ``|out| <= pi`` (near pi, the axis from R's symmetric part)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    th = math.acos(c)
    vx = R[2, 1] - R[1, 2]
    vy = R[0, 2] - R[2, 0]
    vz = R[1, 0] - R[0, 1]
    if th < 1e-9:
        out[0], out[1], out[2] = 0.5 * vx, 0.5 * vy, 0.5 * vz
    elif math.pi - th < 1e-6:
        k = 0
        for i in range(1, 3):
            if R[i, i] > R[k, k]:
                k = i
        a0 = 0.5 * (R[0, k] + (1.0 if k == 0 else 0.0))
        a1 = 0.5 * (R[1, k] + (1.0 if k == 1 else 0.0))
        a2 = 0.5 * (R[2, k] + (1.0 if k == 2 else 0.0))
        nrm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if a0 * vx + a1 * vy + a2 * vz < 0:
            nrm = -nrm
        out[0], out[1], out[2] = th * a0 / nrm, th * a1 / nrm, th * a2 / nrm
    else:
        s = th / (2.0 * math.sin(th))
        out[0], out[1], out[2] = s * vx, s * vy, s * vz


@_jit
def inverse_left_jacobian(p, out):  # type: ignore[no-untyped-def]
    """out (3, 3) = J_l^{-1}(p) = I - [p]x / 2 + b [p]x^2 of SO(3)."""
    th = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
    if th < 1e-6:
        b = 1.0 / 12.0
    else:
        b = 1.0 / (th * th) - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    K = np.zeros((3, 3))
    K[0, 1], K[0, 2], K[1, 0] = -p[2], p[1], p[2]
    K[1, 2], K[2, 0], K[2, 1] = -p[0], -p[1], p[0]
    for i in range(3):
        for j in range(3):
            kk = 0.0
            for m in range(3):
                kk += K[i, m] * K[m, j]
            out[i, j] = (1.0 if i == j else 0.0) - 0.5 * K[i, j] + b * kk


@_jit
def frame_terms(T, target, J, rows, w, scale, H, c):  # type: ignore[no-untyped-def]
    """Add a frame task's terms to H (n, n) and c (n,) (see the module's docstring)."""
    n = J.shape[1]
    e = np.empty(6)
    for i in range(3):
        e[i] = T[i, 3] - target[i, 3]
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            s = 0.0
            for m in range(3):
                s += T[i, m] * target[j, m]
            M[i, j] = s
    rotation_log(M, e[3:])
    k = rows.shape[0]
    Jr = np.empty((k, n))
    need_rot = False
    for r in range(k):
        if rows[r] >= 3:
            need_rot = True
    L = np.eye(3)
    if need_rot:
        inverse_left_jacobian(e[3:], L)
    for r in range(k):
        row = rows[r]
        if row < 3:
            for j in range(n):
                Jr[r, j] = J[row, j]
        else:
            a = row - 3
            for j in range(n):
                Jr[r, j] = L[a, 0] * J[3, j] + L[a, 1] * J[4, j] + L[a, 2] * J[5, j]
    for r in range(k):
        wr = w[r]
        er = scale * wr * e[rows[r]]
        for i in range(n):
            a = wr * Jr[r, i]
            c[i] += er * Jr[r, i]
            if a != 0.0:
                for j in range(n):
                    H[i, j] += a * Jr[r, j]


@_jit
def diagonal_terms(w, scale, q, target, H, c):  # type: ignore[no-untyped-def]
    """H_ii += w_i and c_i += scale w_i (q_i - target_i): a posture (scale 0: damping)."""
    for i in range(w.shape[0]):
        H[i, i] += w[i]
        if scale != 0.0:
            c[i] += scale * w[i] * (q[i] - target[i])


@_jit
def damper_bounds(q, lower, upper, influence, stop, gain, lo, hi):  # type: ignore[no-untyped-def]
    """lo, hi (n,) of the joint velocity dampers (-inf, inf outside their influence)."""
    scale = gain / (influence - stop)
    for i in range(q.shape[0]):
        dl = q[i] - lower[i]
        du = upper[i] - q[i]
        lo[i] = -scale * (dl - stop) if dl < influence else -np.inf
        hi[i] = scale * (du - stop) if du < influence else np.inf
