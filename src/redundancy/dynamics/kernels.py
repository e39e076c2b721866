"""Compiled rigid-body dynamics kernels (numba) over the chain and body arrays.

Everything is written in the world (base) frame with spatial vectors about the
world origin (Featherstone 2008, ch. 2): a motion vector is (omega, v), v the
velocity of the body point at the origin; a force vector is (n, f), n the
moment about the origin. Joint i's motion subspace is

    S_i = (z_i, o_i x z_i)   (revolute),      S_i = (0, z_i)   (prismatic),

z_i the world axis and o_i the world origin of joint i. Body i's spatial
inertia is held as its mass m, first moment h = m c (c the world centre of
mass) and rotational inertia I_o about the origin; applied to a motion it gives

    I (omega, v) = (I_o omega + h x v,  m v - h x omega).

Composite rigid body algorithm (Walker & Orin 1982; Featherstone 2008 §6.2):
with I^c_i = sum_{k >= i} I_k the composite inertia of bodies i..n-1 and
F_i = I^c_i S_i, the joint-space inertia matrix is M_ij = S_j . F_i (j <= i).
Gravity torque: the backward (force) pass of the recursive Newton-Euler
algorithm at rest, g_i = -S_i . (h^c_i x a_g, m^c_i a_g), a_g the gravity
acceleration; g(q) is the torque that holds the arm still (tau = M qdd + g at
rest, Pinocchio's ``computeGeneralizedGravity``).

Array conventions: ``mass`` (n,), ``com`` (n, 3) and ``inertia`` (n, 3, 3) in
the joint frames; ``frames`` (n + 1, 4, 4) from :func:`redundancy.kinematics.kernels.forward`;
``S`` (n, 6) world motion subspaces; ``Fc`` (n, 6) the F_i; ``comp`` (n,
``INERTIA_WIDTH``) composite inertias per joint, each row a :data:`SPATIAL_INERTIA`
record (m, h (3), I_o (3, 3)): the kernels read it by that layout's fields, never by
a spelled number.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..kinematics import kernels as KK
from ..kinematics.layout import Layout

PRISMATIC = 1

#: one spatial inertia about the world origin, a row of ``comp``: mass m [kg], first
#: moment h = m c [kg m] (c the world centre of mass) and rotational inertia I_o
#: [kg m^2] (3, 3) row-major (symmetric: both triangles are written; the kernels read
#: the upper one)
SPATIAL_INERTIA = Layout.of("spatial inertia", np.float64, {"m": (), "h": (3,), "I_o": (3, 3)})
#: entries of a SPATIAL_INERTIA record (the width of ``comp``)
INERTIA_WIDTH = SPATIAL_INERTIA.size(0, 0)
# the record's fields as compile-time constants of the kernels: entry k of field F is
# F + k (I_o[r, c] at _IO + 3 r + c)
_M = SPATIAL_INERTIA["m"].index()
_H = SPATIAL_INERTIA["h"].offset(0, 0)
_IO = SPATIAL_INERTIA["I_o"].offset(0, 0)

_jit = nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})


@_jit
def motion_subspaces(frames, axes, types, S):  # type: ignore[no-untyped-def]
    """World motion subspaces S (n, 6) of the joints, from the joint frames."""
    n = axes.shape[0]
    for i in range(n):
        F = frames[i]
        zx = F[0, 0] * axes[i, 0] + F[0, 1] * axes[i, 1] + F[0, 2] * axes[i, 2]
        zy = F[1, 0] * axes[i, 0] + F[1, 1] * axes[i, 1] + F[1, 2] * axes[i, 2]
        zz = F[2, 0] * axes[i, 0] + F[2, 1] * axes[i, 1] + F[2, 2] * axes[i, 2]
        if types[i] == PRISMATIC:
            S[i, 0] = 0.0
            S[i, 1] = 0.0
            S[i, 2] = 0.0
            S[i, 3] = zx
            S[i, 4] = zy
            S[i, 5] = zz
        else:
            ox = F[0, 3]
            oy = F[1, 3]
            oz = F[2, 3]
            S[i, 0] = zx
            S[i, 1] = zy
            S[i, 2] = zz
            S[i, 3] = oy * zz - oz * zy
            S[i, 4] = oz * zx - ox * zz
            S[i, 5] = ox * zy - oy * zx


@nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"}, inline="always")
def inertia_times_motion(  # type: ignore[no-untyped-def]
    m, hx, hy, hz, i00, i01, i02, i11, i12, i22, wx, wy, wz, vx, vy, vz
):
    """I (omega, v) = (I_o omega + h x v, m v - h x omega) for a spatial inertia (m, h,
    I_o upper triangle) and a motion (omega, v): a 6-tuple."""
    return (
        i00 * wx + i01 * wy + i02 * wz + (hy * vz - hz * vy),
        i01 * wx + i11 * wy + i12 * wz + (hz * vx - hx * vz),
        i02 * wx + i12 * wy + i22 * wz + (hx * vy - hy * vx),
        m * vx - (hy * wz - hz * wy),
        m * vy - (hz * wx - hx * wz),
        m * vz - (hx * wy - hy * wx),
    )


@_jit
def apply_inertia(C, s, out):  # type: ignore[no-untyped-def]
    """out = I s for a spatial inertia C (a :data:`SPATIAL_INERTIA` record) and a motion s (6,)."""
    f0, f1, f2, f3, f4, f5 = inertia_times_motion(
        C[_M], C[_H], C[_H + 1], C[_H + 2],
        C[_IO], C[_IO + 1], C[_IO + 2], C[_IO + 4], C[_IO + 5], C[_IO + 8],
        s[0], s[1], s[2], s[3], s[4], s[5],
    )  # fmt: skip
    out[0] = f0
    out[1] = f1
    out[2] = f2
    out[3] = f3
    out[4] = f4
    out[5] = f5


@nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"}, inline="always")
def body_in_world(  # type: ignore[no-untyped-def]
    r00, r01, r02, r10, r11, r12, r20, r21, r22, ox, oy, oz, m, lx, ly, lz,
    b00, b01, b02, b11, b12, b22,
):  # fmt: skip
    """A body of mass m, centre of mass l and inertia Ib about it (upper triangle b..) in a
    frame at world rotation R (rows r..) and origin o: its first moment h = m c and its
    inertia about the world origin I_o = R Ib R^T + m (|c|^2 E - c c^T), c = R l + o.
    Returns (hx, hy, hz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz)."""
    cx = r00 * lx + r01 * ly + r02 * lz + ox
    cy = r10 * lx + r11 * ly + r12 * lz + oy
    cz = r20 * lx + r21 * ly + r22 * lz + oz
    # P = R Ib (rows), then (R Ib R^T)_rs = P_r . R_s
    p00 = r00 * b00 + r01 * b01 + r02 * b02
    p01 = r00 * b01 + r01 * b11 + r02 * b12
    p02 = r00 * b02 + r01 * b12 + r02 * b22
    p10 = r10 * b00 + r11 * b01 + r12 * b02
    p11 = r10 * b01 + r11 * b11 + r12 * b12
    p12 = r10 * b02 + r11 * b12 + r12 * b22
    p20 = r20 * b00 + r21 * b01 + r22 * b02
    p21 = r20 * b01 + r21 * b11 + r22 * b12
    p22 = r20 * b02 + r21 * b12 + r22 * b22
    mx = m * cx
    my = m * cy
    mz = m * cz
    return (
        mx, my, mz,
        p00 * r00 + p01 * r01 + p02 * r02 + my * cy + mz * cz,
        p00 * r10 + p01 * r11 + p02 * r12 - mx * cy,
        p00 * r20 + p01 * r21 + p02 * r22 - mx * cz,
        p10 * r10 + p11 * r11 + p12 * r12 + mx * cx + mz * cz,
        p10 * r20 + p11 * r21 + p12 * r22 - my * cz,
        p20 * r20 + p21 * r21 + p22 * r22 + mx * cx + my * cy,
    )  # fmt: skip


@_jit
def composite_inertias(frames, mass, com, inertia, comp):
    """Composite inertias comp[i] = sum_{k >= i} of the bodies' (m, h, I_o) in the world.

    Written out with scalar accumulators: the rotated inertia R I R^T and the
    parallel-axis term m (|c|^2 E - c c^T) of each body, six unique entries.
    """
    n = mass.shape[0]
    m_acc = 0.0
    hx = 0.0
    hy = 0.0
    hz = 0.0
    i00 = 0.0
    i01 = 0.0
    i02 = 0.0
    i11 = 0.0
    i12 = 0.0
    i22 = 0.0
    for i in range(n - 1, -1, -1):
        F = frames[i]
        m = mass[i]
        r00 = F[0, 0]
        r01 = F[0, 1]
        r02 = F[0, 2]
        r10 = F[1, 0]
        r11 = F[1, 1]
        r12 = F[1, 2]
        r20 = F[2, 0]
        r21 = F[2, 1]
        r22 = F[2, 2]
        Ib = inertia[i]
        mx, my, mz, t00, t01, t02, t11, t12, t22 = body_in_world(
            r00, r01, r02, r10, r11, r12, r20, r21, r22, F[0, 3], F[1, 3], F[2, 3],
            m, com[i, 0], com[i, 1], com[i, 2],
            Ib[0, 0], Ib[0, 1], Ib[0, 2], Ib[1, 1], Ib[1, 2], Ib[2, 2],
        )  # fmt: skip
        i00 += t00
        i01 += t01
        i02 += t02
        i11 += t11
        i12 += t12
        i22 += t22
        m_acc += m
        hx += mx
        hy += my
        hz += mz
        C = comp[i]
        C[_M] = m_acc
        C[_H] = hx
        C[_H + 1] = hy
        C[_H + 2] = hz
        C[_IO] = i00
        C[_IO + 1] = i01
        C[_IO + 2] = i02
        C[_IO + 3] = i01
        C[_IO + 4] = i11
        C[_IO + 5] = i12
        C[_IO + 6] = i02
        C[_IO + 7] = i12
        C[_IO + 8] = i22


@_jit
def crba(S, comp, Fc, M):  # type: ignore[no-untyped-def]
    """Joint-space inertia matrix M (n, n) = [S_j . I^c_max(i,j) S_i], and Fc[i] = I^c_i S_i."""
    n = S.shape[0]
    for i in range(n):
        apply_inertia(comp[i], S[i], Fc[i])
        for j in range(i + 1):
            acc = 0.0
            for r in range(6):
                acc += S[j, r] * Fc[i, r]
            M[i, j] = acc
            M[j, i] = acc


@_jit
def gravity_torque(S, comp, gravity, g):  # type: ignore[no-untyped-def]
    """g_i = -S_i . (h^c_i x a_g, m^c_i a_g): the torque that holds the chain at rest."""
    n = S.shape[0]
    gx = gravity[0]
    gy = gravity[1]
    gz = gravity[2]
    for i in range(n):
        C = comp[i]
        m = C[_M]
        hx = C[_H]
        hy = C[_H + 1]
        hz = C[_H + 2]
        nx = hy * gz - hz * gy
        ny = hz * gx - hx * gz
        nz = hx * gy - hy * gx
        g[i] = -(
            S[i, 0] * nx + S[i, 1] * ny + S[i, 2] * nz
            + m * (S[i, 3] * gx + S[i, 4] * gy + S[i, 5] * gz)
        )  # fmt: skip


@_jit
def bodies_in_world(q, parents, axes, types, mass, com, inertia, frames, S, comp):
    """Joint frames, world motion subspaces S and composite inertias ``comp`` at q."""
    KK.forward(q, parents, axes, types, frames)
    motion_subspaces(frames, axes, types, S)
    composite_inertias(frames, mass, com, inertia, comp)


@_jit
def mass_matrix_gravity(
    q, parents, axes, types, mass, com, inertia, gravity, frames, S, comp, Fc, M, g
):  # type: ignore[no-untyped-def]
    """M(q) into ``M`` (n, n) and g(q) into ``g`` (n,), with the work arrays given."""
    bodies_in_world(q, parents, axes, types, mass, com, inertia, frames, S, comp)
    crba(S, comp, Fc, M)
    gravity_torque(S, comp, gravity, g)


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_gravity(Q, parents, axes, types, mass, com, inertia, gravity, g_out, nthreads):  # type: ignore[no-untyped-def]
    """g(q) (N, n) for every row of Q."""
    N, n = Q.shape
    chunk = (N + nthreads - 1) // nthreads
    for t in nb.prange(nthreads):
        frames, _, S, comp, _, _, _, _, _, _, _, _, _, _, _, _ = work_arrays(n, 1)
        for k in range(t * chunk, min(N, (t + 1) * chunk)):
            bodies_in_world(Q[k], parents, axes, types, mass, com, inertia, frames, S, comp)
            gravity_torque(S, comp, gravity, g_out[k])


# ---------------------------------------------------------------------------
# dynamic manipulability


#: M(q) is singular at joint i when the Cholesky pivot d_i, the inertia joint i feels
#: with the joints after it locked and those before it free to follow, is at most this
#: fraction of M_ii, the inertia about its axis of the bodies it moves: at that ratio
#: d_i is rounding (about n eps M_ii), so joint i moves no mass that the joints before
#: it could not move instead. M_ii <= 0 (the bodies beyond joint i have no mass or
#: inertia about its axis) is the common case. Ill-conditioning between joints (a
#: 200 kg arm with a 0.1 kg flange, cond(M) ~ 1e9) is not singularity: each pivot is
#: then near its own M_ii.
MASS_PIVOT_REL_TOL = 1e-12


@_jit
def mass_cholesky(M, L):  # type: ignore[no-untyped-def]
    """Lower Cholesky factor of M(q) into L, with 1 / l_aa on the diagonal (as
    :func:`redundancy.kinematics.kernels.cholesky`). Returns -1, or the first joint i at
    which M is singular (see ``MASS_PIVOT_REL_TOL``; L is then partly written)."""
    n = M.shape[0]
    for a in range(n):
        for b in range(a + 1):
            s = M[a, b]
            for k in range(b):
                s -= L[a, k] * L[b, k]
            if a == b:
                if not (M[a, a] > 0.0 and s > MASS_PIVOT_REL_TOL * M[a, a]):
                    return a
                L[a, a] = 1.0 / math.sqrt(s)
            else:
                L[a, b] = s * L[b, b]
    return -1


@_jit
def spd_inverse(M, L, Minv):  # type: ignore[no-untyped-def]
    """M^-1 of M(q) into ``Minv``; False when M is singular (:func:`mass_cholesky`)."""
    n = M.shape[0]
    if mass_cholesky(M, L) >= 0:
        return False
    for a in range(n):
        for b in range(n):
            Minv[a, b] = 1.0 if a == b else 0.0
    KK.cho_solve_columns(L, Minv)
    return True


@_jit
def dynamic_jacobian(J, Minv, scale, B, A):  # type: ignore[no-untyped-def]
    """B = J M^-1 (6, n) and A = B diag(scale): the tool acceleration per unit torque."""
    n = J.shape[1]
    for r in range(6):
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += J[r, k] * Minv[k, i]
            B[r, i] = acc
            A[r, i] = acc * scale[i]


@_jit
def contract_mass_derivative(S, comp, Fc, W, grad):  # type: ignore[no-untyped-def]
    """grad_k -= sum_ij W_ij dM_ij/dq_k, from the structure of the CRBA.

    Joint k moves every spatial quantity attached beyond it with its twist S_k
    (d/dq_k X = S_k x X for a motion, S_k x* f for a force), and the scalar
    S_j . I S_i is invariant when all three move. Hence, with W symmetric:
    dM_ij/dq_k = 0 for k <= min(i, j); (S_j x S_k) . F_i for j < k <= i; and
    (S_i x S_k) . (I^c_k S_j) + (S_j x S_k) . (I^c_k S_i) for k > max(i, j).
    """
    n = S.shape[0]
    C = np.empty((n, 6))  # S_j x S_k for j < k
    V = np.empty((n, 6))  # I^c_k S_j for j < k
    for k in range(1, n):
        wk0 = S[k, 0]
        wk1 = S[k, 1]
        wk2 = S[k, 2]
        vk0 = S[k, 3]
        vk1 = S[k, 4]
        vk2 = S[k, 5]
        for j in range(k):
            w0 = S[j, 0]
            w1 = S[j, 1]
            w2 = S[j, 2]
            v0 = S[j, 3]
            v1 = S[j, 4]
            v2 = S[j, 5]
            # (w, v) x (wk, vk) = (w x wk, w x vk + v x wk)
            C[j, 0] = w1 * wk2 - w2 * wk1
            C[j, 1] = w2 * wk0 - w0 * wk2
            C[j, 2] = w0 * wk1 - w1 * wk0
            C[j, 3] = (w1 * vk2 - w2 * vk1) + (v1 * wk2 - v2 * wk1)
            C[j, 4] = (w2 * vk0 - w0 * vk2) + (v2 * wk0 - v0 * wk2)
            C[j, 5] = (w0 * vk1 - w1 * vk0) + (v0 * wk1 - v1 * wk0)
            apply_inertia(comp[k], S[j], V[j])
        acc = 0.0
        # j < k <= i, both (i, j) and (j, i)
        for i in range(k, n):
            for j in range(k):
                d = 0.0
                for r in range(6):
                    d += C[j, r] * Fc[i, r]
                acc += (W[i, j] + W[j, i]) * d
        # i, j < k
        for i in range(k):
            for j in range(k):
                d = 0.0
                for r in range(6):
                    d += C[i, r] * V[j, r]
                acc += (W[i, j] + W[j, i]) * d
        grad[k] -= acc


@_jit
def work_arrays(n, m):
    """The work arrays of the w_d kernels for n joints and m task rows, as one tuple:
    frames (n+1, 4, 4), J (6, n), S (n, 6), comp (n, INERTIA_WIDTH), Fc (n, 6), M, L, Minv (n, n),
    B, A (6, n), G, Lg (m, m), X (m, n), Y, Z (6, n), W (n, n)."""
    return (
        np.empty((n + 1, 4, 4)), np.empty((6, n)), np.empty((n, 6)), np.empty((n, INERTIA_WIDTH)),
        np.empty((n, 6)), np.empty((n, n)), np.zeros((n, n)), np.empty((n, n)),
        np.empty((6, n)), np.empty((6, n)), np.empty((m, m)), np.zeros((m, m)),
        np.empty((m, n)), np.empty((6, n)), np.empty((6, n)), np.empty((n, n)),
    )  # fmt: skip


@_jit
def acceleration_map(q, parents, axes, types, mass, com, inertia, scale, work):
    """J, M(q), M^-1, B = J M^-1 and A = B diag(scale) into ``work``; False when M(q) is
    singular (:func:`mass_cholesky`: a joint that moves no mass), and then nothing else is valid."""
    frames, J, S, comp, Fc, M, L, Minv, B, A, _, _, _, _, _, _ = work
    bodies_in_world(q, parents, axes, types, mass, com, inertia, frames, S, comp)
    KK.jacobian(frames, axes, types, J)
    crba(S, comp, Fc, M)
    if not spd_inverse(M, L, Minv):
        return False
    dynamic_jacobian(J, Minv, scale, B, A)
    return True


@_jit
def dynamic_w_gradient(q, parents, axes, types, rows, mass, com, inertia, scale, work, grad):
    """Dynamic manipulability w_d = sqrt(det(A A^T)) and dw_d/dq into ``grad``.

    A = J_t M^-1 diag(scale) over the task rows (scale = 1: Yoshikawa 1985's
    sqrt(det(J (M^T M)^-1 J^T)); scale = torque limits: the limit-normalized
    measure). With Y = w_d (A A^T)^-1 A (the SVD limit near a singularity),
    Z = Y diag(scale) M^-1 and W = B^T Z (B = J M^-1):

        dw_d/dq_k = sum Z . dJ/dq_k - sum W . dM/dq_k,

    the first term contracted with the kinematic Hessian's structure, the
    second with the CRBA's. ``work`` from :func:`work_arrays`. Returns (w_d, ok):
    ok is False when M(q) is singular; then nothing else is valid.
    """
    n = q.shape[0]
    if not acceleration_map(q, parents, axes, types, mass, com, inertia, scale, work):
        return math.nan, False
    _, J, S, comp, Fc, _, _, Minv, B, A, G, Lg, X, Y, Z, W = work
    w, _ = KK.weighted_inverse(A, rows, G, Lg, X, Y)
    for r in range(6):
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += Y[r, k] * scale[k] * Minv[k, i]
            Z[r, i] = acc
    for a in range(n):
        for b in range(n):
            acc = 0.0
            for r in range(6):
                acc += B[r, a] * Z[r, b]
            W[a, b] = acc
    KK.contract_hessian(J, types, Z, grad)
    contract_mass_derivative(S, comp, Fc, W, grad)
    return w, True


@_jit
def dynamic_manipulability_only(q, parents, axes, types, rows, mass, com, inertia, scale, work):
    """w_d alone (NaN when M(q) is singular)."""
    if not acceleration_map(q, parents, axes, types, mass, com, inertia, scale, work):
        return math.nan
    _, _, _, _, _, _, _, _, _, A, G, Lg, _, _, _, _ = work
    return KK.manipulability_only(A, rows, G, Lg)


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_dynamic_manipulability(
    Q, parents, axes, types, rows, mass, com, inertia, scale, w_out, nthreads
):  # type: ignore[no-untyped-def]
    """w_d (N,) for every row of Q (NaN where M(q) is singular)."""
    N, n = Q.shape
    chunk = (N + nthreads - 1) // nthreads
    for t in nb.prange(nthreads):
        work = work_arrays(n, rows.shape[0])
        for k in range(t * chunk, min(N, (t + 1) * chunk)):
            w_out[k] = dynamic_manipulability_only(
                Q[k], parents, axes, types, rows, mass, com, inertia, scale, work
            )


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_dynamic_w_gradient(
    Q, parents, axes, types, rows, mass, com, inertia, scale, w_out, grad_out, nthreads
):  # type: ignore[no-untyped-def]
    """w_d (N,) and dw_d/dq (N, n) for every row of Q."""
    N, n = Q.shape
    chunk = (N + nthreads - 1) // nthreads
    for t in nb.prange(nthreads):
        work = work_arrays(n, rows.shape[0])
        for k in range(t * chunk, min(N, (t + 1) * chunk)):
            w, ok = dynamic_w_gradient(
                Q[k], parents, axes, types, rows, mass, com, inertia, scale, work, grad_out[k]
            )
            w_out[k] = w
            if not ok:
                for i in range(n):
                    grad_out[k, i] = math.nan
