"""Compiled kernels (numba) over the compact chain arrays.

Conventions shared by every kernel:

* ``frames`` (n + 1, 4, 4): world pose of each joint frame after its motion;
  ``frames[n]`` is the tool frame.
* ``J`` (6, n): geometric Jacobian at the tool point in the base (world) frame,
  rows ``[vx, vy, vz, wx, wy, wz]``. Column i is ``[z_i x (p - o_i); z_i]`` for a
  revolute joint and ``[z_i; 0]`` for a prismatic one.
* ``H`` (n, 6, n): kinematic Hessian, ``H[l] = dJ/dq_l``.

Single-configuration kernels write into arrays the caller owns and allocate
nothing, except the SVD fallback of :func:`w_gradient` near a singularity.
Batch kernels split the batch into one chunk per thread.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np
from numba.extending import overload

from .layout import CHAIN_FLOATS, CHAIN_INTS, W_SCRATCH, carve, carve_readonly

PRISMATIC = 1

# Cholesky pivots below this fraction of the largest diagonal element of
# G = J J^T send w and its gradient to the SVD path (cond(J) above about 1e4).
CHOLESKY_REL_TOL = 1e-8
# On the SVD path, singular values below this fraction of sigma_max are dropped
# from the pseudo-inverse X = (J^+)^T.
PINV_REL_TOL = 1e-12
# On the SVD path, the right singular vector v_k of a singular value above this
# fraction of sigma_max is taken as computed (its error is about 1e-16 sigma_max /
# sigma_k, so 1e-2 at the threshold); below it v_k is numerical noise and is
# replaced by a unit null direction. The gradient dw/dq = sum_k (prod_{j != k}
# sigma_j) u_k^T dJ/dq v_k is therefore continuous down to sigma_min / sigma_max
# = 1e-14, where it tends to the one-sided limit of the analytic gradient.
DIRECTION_REL_TOL = 1e-14

_jit = nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})


@_jit
def forward(q, parents, axes, types, frames):  # type: ignore[no-untyped-def]
    """World frames of every joint and of the tool, into ``frames``.

    The running pose is kept in scalars and each frame is stored once: reading the
    previous frame back from ``frames`` made the compiler reload it after every store
    (it cannot tell that ``frames`` and ``parents`` do not overlap), 0.165 -> 0.126 us
    on the Panda.
    """
    n = q.shape[0]
    # running pose of the last frame: rotation r.., position t.
    r00 = 1.0
    r01 = 0.0
    r02 = 0.0
    r10 = 0.0
    r11 = 1.0
    r12 = 0.0
    r20 = 0.0
    r21 = 0.0
    r22 = 1.0
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    for i in range(n + 1):
        P = parents[i]
        p00 = P[0, 0]
        p01 = P[0, 1]
        p02 = P[0, 2]
        p03 = P[0, 3]
        p10 = P[1, 0]
        p11 = P[1, 1]
        p12 = P[1, 2]
        p13 = P[1, 3]
        p20 = P[2, 0]
        p21 = P[2, 1]
        p22 = P[2, 2]
        p23 = P[2, 3]
        a00 = r00 * p00 + r01 * p10 + r02 * p20
        a01 = r00 * p01 + r01 * p11 + r02 * p21
        a02 = r00 * p02 + r01 * p12 + r02 * p22
        a10 = r10 * p00 + r11 * p10 + r12 * p20
        a11 = r10 * p01 + r11 * p11 + r12 * p21
        a12 = r10 * p02 + r11 * p12 + r12 * p22
        a20 = r20 * p00 + r21 * p10 + r22 * p20
        a21 = r20 * p01 + r21 * p11 + r22 * p21
        a22 = r20 * p02 + r21 * p12 + r22 * p22
        t0, t1, t2 = (
            r00 * p03 + r01 * p13 + r02 * p23 + t0,
            r10 * p03 + r11 * p13 + r12 * p23 + t1,
            r20 * p03 + r21 * p13 + r22 * p23 + t2,
        )
        if i < n:
            kx = axes[i, 0]
            ky = axes[i, 1]
            kz = axes[i, 2]
            if types[i] == PRISMATIC:
                d = q[i]
                t0 += d * (a00 * kx + a01 * ky + a02 * kz)
                t1 += d * (a10 * kx + a11 * ky + a12 * kz)
                t2 += d * (a20 * kx + a21 * ky + a22 * kz)
            elif kx == 0.0 and ky == 0.0 and kz * kz == 1.0:
                # about the frame's own z axis (every joint of a URDF arm like the Panda):
                # two columns turn, the third stays
                cq = math.cos(q[i])
                sq = kz * math.sin(q[i])
                a00, a01 = a00 * cq + a01 * sq, a01 * cq - a00 * sq
                a10, a11 = a10 * cq + a11 * sq, a11 * cq - a10 * sq
                a20, a21 = a20 * cq + a21 * sq, a21 * cq - a20 * sq
            else:
                s = math.sin(q[i])
                c1 = 1.0 - math.cos(q[i])
                # Rodrigues: M = I + s K + (1 - c) K^2
                m00 = 1.0 - c1 * (ky * ky + kz * kz)
                m11 = 1.0 - c1 * (kx * kx + kz * kz)
                m22 = 1.0 - c1 * (kx * kx + ky * ky)
                m01 = c1 * kx * ky - s * kz
                m10 = c1 * kx * ky + s * kz
                m02 = c1 * kx * kz + s * ky
                m20 = c1 * kx * kz - s * ky
                m12 = c1 * ky * kz - s * kx
                m21 = c1 * ky * kz + s * kx
                a00, a01, a02 = (
                    a00 * m00 + a01 * m10 + a02 * m20,
                    a00 * m01 + a01 * m11 + a02 * m21,
                    a00 * m02 + a01 * m12 + a02 * m22,
                )
                a10, a11, a12 = (
                    a10 * m00 + a11 * m10 + a12 * m20,
                    a10 * m01 + a11 * m11 + a12 * m21,
                    a10 * m02 + a11 * m12 + a12 * m22,
                )
                a20, a21, a22 = (
                    a20 * m00 + a21 * m10 + a22 * m20,
                    a20 * m01 + a21 * m11 + a22 * m21,
                    a20 * m02 + a21 * m12 + a22 * m22,
                )
        r00 = a00
        r01 = a01
        r02 = a02
        r10 = a10
        r11 = a11
        r12 = a12
        r20 = a20
        r21 = a21
        r22 = a22
        F = frames[i]
        F[0, 0] = r00
        F[0, 1] = r01
        F[0, 2] = r02
        F[0, 3] = t0
        F[1, 0] = r10
        F[1, 1] = r11
        F[1, 2] = r12
        F[1, 3] = t1
        F[2, 0] = r20
        F[2, 1] = r21
        F[2, 2] = r22
        F[2, 3] = t2
        F[3, 0] = 0.0
        F[3, 1] = 0.0
        F[3, 2] = 0.0
        F[3, 3] = 1.0


@_jit
def jacobian(frames, axes, types, J):  # type: ignore[no-untyped-def]
    """Geometric Jacobian (6, n) at the tool point, base frame, into ``J``."""
    n = axes.shape[0]
    px = frames[n, 0, 3]
    py = frames[n, 1, 3]
    pz = frames[n, 2, 3]
    for i in range(n):
        F = frames[i]
        zx = F[0, 0] * axes[i, 0] + F[0, 1] * axes[i, 1] + F[0, 2] * axes[i, 2]
        zy = F[1, 0] * axes[i, 0] + F[1, 1] * axes[i, 1] + F[1, 2] * axes[i, 2]
        zz = F[2, 0] * axes[i, 0] + F[2, 1] * axes[i, 1] + F[2, 2] * axes[i, 2]
        if types[i] == PRISMATIC:
            J[0, i] = zx
            J[1, i] = zy
            J[2, i] = zz
            J[3, i] = 0.0
            J[4, i] = 0.0
            J[5, i] = 0.0
        else:
            dx = px - F[0, 3]
            dy = py - F[1, 3]
            dz = pz - F[2, 3]
            J[0, i] = zy * dz - zz * dy
            J[1, i] = zz * dx - zx * dz
            J[2, i] = zx * dy - zy * dx
            J[3, i] = zx
            J[4, i] = zy
            J[5, i] = zz


@_jit
def _axis(J, types, i, z):  # type: ignore[no-untyped-def]
    """World axis z_i of joint i, read back from the Jacobian's column."""
    off = 0 if types[i] == PRISMATIC else 3
    z[0] = J[off, i]
    z[1] = J[off + 1, i]
    z[2] = J[off + 2, i]


@_jit
def hessian(J, types, H):  # type: ignore[no-untyped-def]
    """Kinematic Hessian (n, 6, n), ``H[l, :, i] = dJ[:, i]/dq_l``, into ``H``.

    For l <= i: ``[z_l x Jv_i; z_l x Jw_i]`` if joint l is revolute, else 0.
    For l > i: ``[z_i x Jv_l; 0]`` if joint i is revolute, else 0.
    """
    n = J.shape[1]
    zl = np.empty(3)
    zi = np.empty(3)
    for l in range(n):  # noqa: E741
        _axis(J, types, l, zl)
        for i in range(n):
            if l <= i:
                if types[l] == PRISMATIC:
                    for r in range(6):
                        H[l, r, i] = 0.0
                    continue
                for b in range(0, 6, 3):
                    ax = J[b, i]
                    ay = J[b + 1, i]
                    az = J[b + 2, i]
                    H[l, b, i] = zl[1] * az - zl[2] * ay
                    H[l, b + 1, i] = zl[2] * ax - zl[0] * az
                    H[l, b + 2, i] = zl[0] * ay - zl[1] * ax
            else:
                for r in range(3, 6):
                    H[l, r, i] = 0.0
                if types[i] == PRISMATIC:
                    for r in range(3):
                        H[l, r, i] = 0.0
                    continue
                _axis(J, types, i, zi)
                ax = J[0, l]
                ay = J[1, l]
                az = J[2, l]
                H[l, 0, i] = zi[1] * az - zi[2] * ay
                H[l, 1, i] = zi[2] * ax - zi[0] * az
                H[l, 2, i] = zi[0] * ay - zi[1] * ax


@_jit
def cholesky(G, L):  # type: ignore[no-untyped-def]
    """Lower Cholesky factor of the m x m matrix G into L, with 1 / l_aa on the diagonal.

    Storing reciprocals turns every later division into a multiplication.
    Returns False (and leaves L partly written) when a pivot falls below
    ``CHOLESKY_REL_TOL`` times the largest diagonal element of G.
    """
    m = G.shape[0]
    dmax = 0.0
    for a in range(m):
        dmax = max(dmax, G[a, a])
    tol = CHOLESKY_REL_TOL * dmax
    if dmax <= 0.0:
        return False
    for a in range(m):
        for b in range(a + 1):
            s = G[a, b]
            for k in range(b):
                s -= L[a, k] * L[b, k]
            if a == b:
                if s <= tol:
                    return False
                L[a, a] = 1.0 / math.sqrt(s)
            else:
                L[a, b] = s * L[b, b]
    return True


@_jit
def cholesky_det_sqrt(L):  # type: ignore[no-untyped-def]
    """sqrt(det G) = prod l_aa from a factor written by :func:`cholesky`."""
    p = 1.0
    for a in range(L.shape[0]):
        p *= L[a, a]
    return 1.0 / p


@_jit
def cho_solve_columns(L, B):  # type: ignore[no-untyped-def]
    """Solve (L L^T) X = B in place for every column of B (m x k); L from :func:`cholesky`."""
    m = L.shape[0]
    k = B.shape[1]
    # row-oriented: the inner loops run along B's contiguous rows, columns independent
    for a in range(m):
        for b in range(a):
            lab = L[a, b]
            for c in range(k):
                B[a, c] -= lab * B[b, c]
        d = L[a, a]
        for c in range(k):
            B[a, c] *= d
    for a in range(m - 1, -1, -1):
        for b in range(a + 1, m):
            lba = L[b, a]
            for c in range(k):
                B[a, c] -= lba * B[b, c]
        d = L[a, a]
        for c in range(k):
            B[a, c] *= d


@_jit
def gram(J, rows, G):  # type: ignore[no-untyped-def]
    """G = J_t J_t^T (m x m) for the task rows J_t = J[rows]."""
    m = rows.shape[0]
    n = J.shape[1]
    for a in range(m):
        for b in range(a + 1):
            s = 0.0
            for i in range(n):
                s += J[rows[a], i] * J[rows[b], i]
            G[a, b] = s
            G[b, a] = s


@_jit
def svd_rows(B, U, S):  # type: ignore[no-untyped-def]
    """One-sided Jacobi SVD of the m x n matrix B (m <= n), in place.

    On return ``B_in = U @ B_out``, the rows of ``B_out`` are orthogonal and
    ``S[k] = |B_out[k]|``, so ``B_in = U diag(S) V^T`` with ``v_k = B_out[k] / S[k]``.
    Written out (no LAPACK) so that it runs inside cached parallel kernels.
    Singular values are not sorted.
    """
    m = B.shape[0]
    n = B.shape[1]
    for a in range(m):
        for b in range(m):
            U[a, b] = 1.0 if a == b else 0.0
    for _sweep in range(60):
        rotated = False
        for p in range(m - 1):
            for r in range(p + 1, m):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(n):
                    alpha += B[p, i] * B[p, i]
                    beta += B[r, i] * B[r, i]
                    gamma += B[p, i] * B[r, i]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(n):
                    bp = B[p, i]
                    br = B[r, i]
                    B[p, i] = c * bp - s * br
                    B[r, i] = s * bp + c * br
                for a in range(m):
                    up = U[a, p]
                    ur = U[a, r]
                    U[a, p] = c * up - s * ur
                    U[a, r] = s * up + c * ur
        if not rotated:
            break
    for k in range(m):
        acc = 0.0
        for i in range(n):
            acc += B[k, i] * B[k, i]
        S[k] = math.sqrt(acc)


@_jit
def weighted_inverse_svd(J, rows, X, Y):  # type: ignore[no-untyped-def]
    """The SVD limit of :func:`weighted_inverse` near a singularity; returns w.

    Kept out of the fast path: it allocates, and its presence there would slow
    the common case.
    """
    m = rows.shape[0]
    n = J.shape[1]
    B = np.empty((m, n))
    U = np.empty((m, m))
    S = np.empty(m)
    for a in range(m):
        for i in range(n):
            B[a, i] = J[rows[a], i]
    svd_rows(B, U, S)
    smax = 0.0
    w = 1.0
    for k in range(m):
        smax = max(smax, S[k])
        w *= S[k]
    cut = PINV_REL_TOL * smax
    known = DIRECTION_REL_TOL * smax
    V = np.zeros((m, n))
    zero_k = -1
    for k in range(m):
        if S[k] > known:
            for i in range(n):
                V[k, i] = B[k, i] / S[k]
        else:
            zero_k = k
    if zero_k >= 0:
        # a unit vector orthogonal to the other right singular vectors: the residual
        # of the coordinate axis farthest from their span (some axis is at least
        # 1/sqrt(n) away, since they span fewer than n dimensions; one may be 0 away)
        best = 0.0
        for j in range(n):
            res = np.zeros(n)
            res[j] = 1.0
            for k in range(m):
                if k != zero_k and S[k] > known:
                    d = V[k, j]
                    for i in range(n):
                        res[i] -= d * V[k, i]
            nr = math.sqrt(np.sum(res * res))
            if nr > best + 1e-12:
                best = nr
                for i in range(n):
                    V[zero_k, i] = res[i] / nr
    for a in range(m):
        for i in range(n):
            X[a, i] = 0.0
    for k in range(m):
        ck = 1.0
        for j in range(m):
            if j != k:
                ck *= S[j]
        inv = 1.0 / S[k] if S[k] > cut else 0.0
        for a in range(m):
            for i in range(n):
                Y[rows[a], i] += ck * U[a, k] * V[k, i]
                X[a, i] += inv * U[a, k] * V[k, i]
    return w


@_jit
def weighted_inverse6(J, X, Y):  # type: ignore[no-untyped-def]
    """:func:`weighted_inverse` for the full 6-row task (rows 0..5 in order), written out
    in scalars: the Gram matrix in one pass over the columns of J, the 6 x 6 Cholesky
    factor in 21 locals (reciprocal diagonal), and both triangular solves column by
    column, so nothing but X and Y touches memory (0.30 -> 0.15 us on the Panda).
    Returns w, or -1 when the Cholesky factor is not safe (pivot below
    ``CHOLESKY_REL_TOL`` of the largest diagonal element; the caller then takes the
    SVD path)."""
    n = J.shape[1]
    g00 = g10 = g11 = g20 = g21 = g22 = 0.0
    g30 = g31 = g32 = g33 = 0.0
    g40 = g41 = g42 = g43 = g44 = 0.0
    g50 = g51 = g52 = g53 = g54 = g55 = 0.0
    for i in range(n):
        j0 = J[0, i]
        j1 = J[1, i]
        j2 = J[2, i]
        j3 = J[3, i]
        j4 = J[4, i]
        j5 = J[5, i]
        g00 += j0 * j0
        g10 += j1 * j0
        g11 += j1 * j1
        g20 += j2 * j0
        g21 += j2 * j1
        g22 += j2 * j2
        g30 += j3 * j0
        g31 += j3 * j1
        g32 += j3 * j2
        g33 += j3 * j3
        g40 += j4 * j0
        g41 += j4 * j1
        g42 += j4 * j2
        g43 += j4 * j3
        g44 += j4 * j4
        g50 += j5 * j0
        g51 += j5 * j1
        g52 += j5 * j2
        g53 += j5 * j3
        g54 += j5 * j4
        g55 += j5 * j5
    dmax = max(g00, g11, g22, g33, g44, g55)
    if dmax <= 0.0:
        return -1.0
    tol = CHOLESKY_REL_TOL * dmax
    # Cholesky, reciprocal diagonal d_a = 1 / l_aa
    s = g00
    if s <= tol:
        return -1.0
    d0 = 1.0 / math.sqrt(s)
    l10 = g10 * d0
    l20 = g20 * d0
    l30 = g30 * d0
    l40 = g40 * d0
    l50 = g50 * d0
    s = g11 - l10 * l10
    if s <= tol:
        return -1.0
    d1 = 1.0 / math.sqrt(s)
    l21 = (g21 - l20 * l10) * d1
    l31 = (g31 - l30 * l10) * d1
    l41 = (g41 - l40 * l10) * d1
    l51 = (g51 - l50 * l10) * d1
    s = g22 - l20 * l20 - l21 * l21
    if s <= tol:
        return -1.0
    d2 = 1.0 / math.sqrt(s)
    l32 = (g32 - l30 * l20 - l31 * l21) * d2
    l42 = (g42 - l40 * l20 - l41 * l21) * d2
    l52 = (g52 - l50 * l20 - l51 * l21) * d2
    s = g33 - l30 * l30 - l31 * l31 - l32 * l32
    if s <= tol:
        return -1.0
    d3 = 1.0 / math.sqrt(s)
    l43 = (g43 - l40 * l30 - l41 * l31 - l42 * l32) * d3
    l53 = (g53 - l50 * l30 - l51 * l31 - l52 * l32) * d3
    s = g44 - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43
    if s <= tol:
        return -1.0
    d4 = 1.0 / math.sqrt(s)
    l54 = (g54 - l50 * l40 - l51 * l41 - l52 * l42 - l53 * l43) * d4
    s = g55 - l50 * l50 - l51 * l51 - l52 * l52 - l53 * l53 - l54 * l54
    if s <= tol:
        return -1.0
    d5 = 1.0 / math.sqrt(s)
    w = 1.0 / (d0 * d1 * d2 * d3 * d4 * d5)
    for i in range(n):
        # forward: L y = J[:, i]
        y0 = J[0, i] * d0
        y1 = (J[1, i] - l10 * y0) * d1
        y2 = (J[2, i] - l20 * y0 - l21 * y1) * d2
        y3 = (J[3, i] - l30 * y0 - l31 * y1 - l32 * y2) * d3
        y4 = (J[4, i] - l40 * y0 - l41 * y1 - l42 * y2 - l43 * y3) * d4
        y5 = (J[5, i] - l50 * y0 - l51 * y1 - l52 * y2 - l53 * y3 - l54 * y4) * d5
        # backward: L^T x = y
        x5 = y5 * d5
        x4 = (y4 - l54 * x5) * d4
        x3 = (y3 - l43 * x4 - l53 * x5) * d3
        x2 = (y2 - l32 * x3 - l42 * x4 - l52 * x5) * d2
        x1 = (y1 - l21 * x2 - l31 * x3 - l41 * x4 - l51 * x5) * d1
        x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3 - l40 * x4 - l50 * x5) * d0
        X[0, i] = x0
        X[1, i] = x1
        X[2, i] = x2
        X[3, i] = x3
        X[4, i] = x4
        X[5, i] = x5
        Y[0, i] = w * x0
        Y[1, i] = w * x1
        Y[2, i] = w * x2
        Y[3, i] = w * x3
        Y[4, i] = w * x4
        Y[5, i] = w * x5
    return w


@_jit
def weighted_inverse(J, rows, G, L, X, Y):  # type: ignore[no-untyped-def]
    """w = sqrt(det(J_t J_t^T)) and Y = w (J_t J_t^T)^-1 J_t scattered into 6 rows.

    ``X`` (m, n) receives (J_t J_t^T)^-1 J_t, i.e. (J_t^+)^T. When the Cholesky
    factorization of G is not safe (near a singularity) the SVD limit is used:
    Y = U diag(prod_{j != k} sigma_j) V^T, which stays finite, and X is the
    transposed pseudo-inverse with singular values below ``PINV_REL_TOL``
    sigma_max dropped. Y uses every v_k whose sigma_k is above
    ``DIRECTION_REL_TOL`` sigma_max (1e-14), so the gradient is continuous
    into a singularity and tends to its one-sided limit there. At an exact
    singularity (sigma_k below that) w is not differentiable and v_k is not
    determined by J; it is then taken as the null-space direction closest to
    a coordinate axis, which gives a finite value (an element of the
    generalized gradient), never NaN. Returns ``(w, ok)``, ``ok`` telling
    whether the Cholesky path was taken.
    """
    m = rows.shape[0]
    n = J.shape[1]
    if (
        m == 6
        and rows[0] == 0
        and rows[1] == 1
        and rows[2] == 2
        and rows[3] == 3
        and rows[4] == 4
        and rows[5] == 5
    ):
        w6 = weighted_inverse6(J, X, Y)
        if w6 > 0.0:
            return w6, True
        for r in range(6):
            for i in range(n):
                Y[r, i] = 0.0
        return weighted_inverse_svd(J, rows, X, Y), False
    # J_t into X first: the Gram matrix and the solve then run on contiguous rows
    for a in range(m):
        r = rows[a]
        for i in range(n):
            X[a, i] = J[r, i]
    for a in range(m):
        for b in range(a + 1):
            s = 0.0
            for i in range(n):
                s += X[a, i] * X[b, i]
            G[a, b] = s
            G[b, a] = s
    if cholesky(G, L):
        w = cholesky_det_sqrt(L)
        cho_solve_columns(L, X)
        if m < 6:
            for r in range(6):
                for i in range(n):
                    Y[r, i] = 0.0
        for a in range(m):
            r = rows[a]
            for i in range(n):
                Y[r, i] = w * X[a, i]
        return w, True
    for r in range(6):
        for i in range(n):
            Y[r, i] = 0.0
    return weighted_inverse_svd(J, rows, X, Y), False


@_jit
def contract_hessian(J, types, Y, grad):  # type: ignore[no-untyped-def]
    """grad_l = sum_{r,i} Y[r, i] dJ[r, i]/dq_l without forming the Hessian.

    Uses the structure of the kinematic Hessian: O(n) work instead of O(6 n^2).
    """
    n = J.shape[1]
    sx = 0.0
    sy = 0.0
    sz = 0.0
    for i in range(n - 1, -1, -1):
        # c_i = Jv_i x Yv_i + Jw_i x Yw_i
        sx += (J[1, i] * Y[2, i] - J[2, i] * Y[1, i]) + (J[4, i] * Y[5, i] - J[5, i] * Y[4, i])
        sy += (J[2, i] * Y[0, i] - J[0, i] * Y[2, i]) + (J[5, i] * Y[3, i] - J[3, i] * Y[5, i])
        sz += (J[0, i] * Y[1, i] - J[1, i] * Y[0, i]) + (J[3, i] * Y[4, i] - J[4, i] * Y[3, i])
        if types[i] == PRISMATIC:
            grad[i] = 0.0
        else:
            grad[i] = J[3, i] * sx + J[4, i] * sy + J[5, i] * sz
    ex = 0.0
    ey = 0.0
    ez = 0.0
    for l in range(n):  # noqa: E741
        grad[l] += J[0, l] * ex + J[1, l] * ey + J[2, l] * ez
        if types[l] != PRISMATIC:
            # e += Yv_l x z_l, with z_l = Jw_l for a revolute joint
            ex += Y[1, l] * J[5, l] - Y[2, l] * J[4, l]
            ey += Y[2, l] * J[3, l] - Y[0, l] * J[5, l]
            ez += Y[0, l] * J[4, l] - Y[1, l] * J[3, l]


@nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"}, inline="always")
def w_gradient(q, parents, axes, types, rows, frames, J, G, L, X, Y, grad):  # type: ignore[no-untyped-def]
    """Manipulability w (2.5) and its gradient dw/dq (5.2) into ``grad``; returns w.

    dw/dq_l = w trace(G^-1 J_t (dJ_t/dq_l)^T), G = J_t J_t^T. Inlined where it is
    called: a compiled call passing a dozen arrays costs more than contract_hessian.
    """
    forward(q, parents, axes, types, frames)
    jacobian(frames, axes, types, J)
    w, _ = weighted_inverse(J, rows, G, L, X, Y)
    contract_hessian(J, types, Y, grad)
    return w


@_jit
def manipulability_svd(J, rows):  # type: ignore[no-untyped-def]
    """w from the singular values (the path near a singularity; allocates)."""
    m = rows.shape[0]
    n = J.shape[1]
    B = np.empty((m, n))
    U = np.empty((m, m))
    S = np.empty(m)
    for a in range(m):
        for i in range(n):
            B[a, i] = J[rows[a], i]
    svd_rows(B, U, S)
    w = 1.0
    for k in range(m):
        w *= S[k]
    return w


@_jit
def manipulability_only(J, rows, G, L):  # type: ignore[no-untyped-def]
    """w = sqrt(det(J_t J_t^T)), with the SVD used near a singularity."""
    gram(J, rows, G)
    if cholesky(G, L):
        return cholesky_det_sqrt(L)
    return manipulability_svd(J, rows)


# ---------------------------------------------------------------------------
# batch kernels: one chunk of configurations per thread


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_forward(Q, parents, axes, types, frames_out):  # type: ignore[no-untyped-def]
    N = Q.shape[0]
    for k in nb.prange(N):
        forward(Q[k], parents, axes, types, frames_out[k])


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_jacobian(Q, parents, axes, types, J_out, nthreads):  # type: ignore[no-untyped-def]
    N, n = Q.shape
    chunk = (N + nthreads - 1) // nthreads
    for t in nb.prange(nthreads):
        frames = np.empty((n + 1, 4, 4))
        for k in range(t * chunk, min(N, (t + 1) * chunk)):
            forward(Q[k], parents, axes, types, frames)
            jacobian(frames, axes, types, J_out[k])


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_hessian(Q, parents, axes, types, H_out, nthreads):  # type: ignore[no-untyped-def]
    N, n = Q.shape
    chunk = (N + nthreads - 1) // nthreads
    for t in nb.prange(nthreads):
        frames = np.empty((n + 1, 4, 4))
        J = np.empty((6, n))
        for k in range(t * chunk, min(N, (t + 1) * chunk)):
            forward(Q[k], parents, axes, types, frames)
            jacobian(frames, axes, types, J)
            hessian(J, types, H_out[k])


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_w_gradient(Q, parents, axes, types, rows, w_out, grad_out, nthreads):  # type: ignore[no-untyped-def]
    N, n = Q.shape
    m = rows.shape[0]
    chunk = (N + nthreads - 1) // nthreads
    for t in nb.prange(nthreads):
        frames = np.empty((n + 1, 4, 4))
        J = np.empty((6, n))
        G = np.empty((m, m))
        L = np.zeros((m, m))
        X = np.empty((m, n))
        Y = np.empty((6, n))
        for k in range(t * chunk, min(N, (t + 1) * chunk)):
            w_out[k] = w_gradient(
                Q[k], parents, axes, types, rows, frames, J, G, L, X, Y, grad_out[k]
            )


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_manipulability(Q, parents, axes, types, rows, w_out, nthreads):  # type: ignore[no-untyped-def]
    N, n = Q.shape
    m = rows.shape[0]
    chunk = (N + nthreads - 1) // nthreads
    for t in nb.prange(nthreads):
        frames = np.empty((n + 1, 4, 4))
        J = np.empty((6, n))
        G = np.empty((m, m))
        L = np.zeros((m, m))
        for k in range(t * chunk, min(N, (t + 1) * chunk)):
            forward(Q[k], parents, axes, types, frames)
            jacobian(frames, axes, types, J)
            w_out[k] = manipulability_only(J, rows, G, L)


def threads() -> int:
    """Number of threads the batch kernels split their work into."""
    return int(nb.get_num_threads())


def pack_chain(
    parents: np.ndarray, axes: np.ndarray, types: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(float buffer, int buffer, scratch) for :func:`w_gradient_flat`, laid out by
    ``CHAIN_FLOATS``, ``CHAIN_INTS`` and ``W_SCRATCH`` (:mod:`.layout`): fewer
    arguments per call, since each array argument costs about 0.1 us in a call from Python."""
    n = axes.shape[0]
    m = rows.shape[0]
    fb = CHAIN_FLOATS.pack(n, m, parents=parents, axes=axes)
    ib = CHAIN_INTS.pack(n, m, n=n, m=m, types=types, rows=rows)
    return fb, ib, np.zeros(W_SCRATCH.size(n, m))


# the fields the compiled side carves (names, not offsets: see .layout)
_N = CHAIN_INTS["n"].key
_M = CHAIN_INTS["m"].key
_TYPES = CHAIN_INTS["types"].key
_ROWS = CHAIN_INTS["rows"].key
_PARENTS = CHAIN_FLOATS["parents"].key
_AXES = CHAIN_FLOATS["axes"].key
_FRAMES = W_SCRATCH["frames"].key
_J = W_SCRATCH["J"].key
_G = W_SCRATCH["G"].key
_L = W_SCRATCH["L"].key
_X = W_SCRATCH["X"].key
_Y = W_SCRATCH["Y"].key


def chain_views(fb: np.ndarray, ib: np.ndarray) -> tuple[Any, ...]:
    """n, m and the chain's parents, axes, types, rows from buffers that begin with
    ``CHAIN_FLOATS`` and ``CHAIN_INTS`` (the control plan's do).

    Called from Python it gives NumPy views, which hold their buffer; inside a kernel the
    same body is compiled (the overload below) and gives borrowed views (:mod:`.views`)."""
    n = carve(ib, _N, 0, 0)
    m = carve(ib, _M, 0, 0)
    parents = carve_readonly(fb, _PARENTS, n, m)
    axes = carve_readonly(fb, _AXES, n, m)
    types = carve(ib, _TYPES, n, m)
    rows = carve(ib, _ROWS, n, m)
    return n, m, parents, axes, types, rows


def w_scratch(sc: np.ndarray, n: int, m: int) -> tuple[np.ndarray, ...]:
    """Views of the ``W_SCRATCH`` fields at the start of ``sc``: frames (n+1, 4, 4),
    J (6, n), G (m, m), L (m, m), X (m, n), Y (6, n). Other scratch layouts (the
    control step's) begin with this one. NumPy views from Python, borrowed in a kernel
    (as :func:`chain_views`)."""
    return (
        carve(sc, _FRAMES, n, m),
        carve(sc, _J, n, m),
        carve(sc, _G, n, m),
        carve(sc, _L, n, m),
        carve(sc, _X, n, m),
        carve(sc, _Y, n, m),
    )


# in compiled code, the functions' own bodies (their carve calls become borrowed views);
# numba wants the typing function's signature, annotations included, to be the body's
@overload(chain_views)
def _chain_views_compiled(fb: np.ndarray, ib: np.ndarray) -> Any:
    return chain_views


@overload(w_scratch)
def _w_scratch_compiled(sc: np.ndarray, n: int, m: int) -> Any:
    return w_scratch


@_jit
def w_gradient_flat(q, fb, ib, sc, grad):  # type: ignore[no-untyped-def]
    """:func:`w_gradient` with the chain and scratch in the buffers of :func:`pack_chain`."""
    n, m, parents, axes, types, rows = chain_views(fb, ib)
    frames, J, G, L, X, Y = w_scratch(sc, n, m)
    # callers that want w alone pass a scratch grad: the gradient costs ~0.2 us,
    # a second (w-only) path seconds of compilation
    return w_gradient(q, parents, axes, types, rows, frames, J, G, L, X, Y, grad)


@_jit
def serial_manipulability(Q, fb, ib, sc, w_out):  # type: ignore[no-untyped-def]
    """w for every row of Q on one thread: cheap to compile, for small batches."""
    grad = np.empty(Q.shape[1])
    for k in range(Q.shape[0]):
        w_out[k] = w_gradient_flat(Q[k], fb, ib, sc, grad)


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_singular_values(Q, parents, axes, types, rows, S_out, U_out, nthreads):  # type: ignore[no-untyped-def]
    """Sorted singular values (N, m) and left singular vectors (N, m, m) of the task Jacobians."""
    N, n = Q.shape
    m = rows.shape[0]
    chunk = (N + nthreads - 1) // nthreads
    for t in nb.prange(nthreads):
        frames = np.empty((n + 1, 4, 4))
        J = np.empty((6, n))
        B = np.empty((m, n))
        U = np.empty((m, m))
        S = np.empty(m)
        for k in range(t * chunk, min(N, (t + 1) * chunk)):
            forward(Q[k], parents, axes, types, frames)
            jacobian(frames, axes, types, J)
            for a in range(m):
                for i in range(n):
                    B[a, i] = J[rows[a], i]
            svd_rows(B, U, S)
            order = np.argsort(-S)
            for j in range(m):
                S_out[k, j] = S[order[j]]
                for a in range(m):
                    U_out[k, a, j] = U[a, order[j]]
