"""Compiled kernels (numba) over the parent array of a kinematic tree and its frames.

Conventions:

* ``parent`` (n,): joint i's parent joint, -1 for the base; every parent comes before
  its child, so one pass in index order visits parents first.
* ``origins`` (n, 4, 4): joint i's fixed transform from its parent's frame (after the
  parent's motion), the robot's base folded into the joints whose parent is the base.
* ``poses`` (n, 4, 4): world pose of each joint frame after its motion.
* ``fjoint`` (F,), ``foffset`` (F, 4, 4): the joint that carries each named frame (-1:
  the base, its offset then holds the base transform) and the frame's pose in it.
* ``J`` (k, 6, n): frame Jacobians in Pinocchio's ``LOCAL_WORLD_ALIGNED`` convention:
  rows ``[vx, vy, vz, wx, wy, wz]``, the linear velocity of the frame's origin and the
  angular velocity, both in world axes. Column i is ``[z_i x (p - o_i); z_i]`` for a
  revolute ancestor joint i, ``[z_i; 0]`` for a prismatic one, and 0 for a joint that
  does not move the frame.

A serial chain is the tree whose parent array is (-1, 0, ..., n - 2); its serial
kernels (:mod:`.kernels`) stay the ones the control laws use.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import kernels as KK
from .layout import Layout

PRISMATIC = 1

#: a body's, then its subtree's, spatial inertia about the world origin, a row of
#: :func:`tree_mass_matrix_gravity`'s composites: mass m [kg], first moment h = m c
#: [kg m] and the upper triangle of the rotational inertia I_o [kg m^2] (xx, xy, xz, yy,
#: yz, zz); the kernel reads it by these fields, never by a spelled number
TREE_INERTIA = Layout.of("tree spatial inertia", np.float64, {"m": (), "h": (3,), "I_o": (6,)})
#: entries of a TREE_INERTIA record
TREE_INERTIA_WIDTH = TREE_INERTIA.size(0, 0)
# the record's fields as compile-time constants: entry k of field F is F + k
_TI_M = TREE_INERTIA["m"].index()
_TI_H = TREE_INERTIA["h"].offset(0, 0)
_TI_I = TREE_INERTIA["I_o"].offset(0, 0)

_jit = nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})


@_jit
def tree_forward(q, parent, origins, axes, types, poses):  # type: ignore[no-untyped-def]
    """World poses (n, 4, 4) of every joint frame after its motion, into ``poses``."""
    n = q.shape[0]
    for i in range(n):
        P = origins[i]
        p = parent[i]
        if p < 0:
            a00 = P[0, 0]
            a01 = P[0, 1]
            a02 = P[0, 2]
            a10 = P[1, 0]
            a11 = P[1, 1]
            a12 = P[1, 2]
            a20 = P[2, 0]
            a21 = P[2, 1]
            a22 = P[2, 2]
            t0 = P[0, 3]
            t1 = P[1, 3]
            t2 = P[2, 3]
        else:
            R = poses[p]
            a00 = R[0, 0] * P[0, 0] + R[0, 1] * P[1, 0] + R[0, 2] * P[2, 0]
            a01 = R[0, 0] * P[0, 1] + R[0, 1] * P[1, 1] + R[0, 2] * P[2, 1]
            a02 = R[0, 0] * P[0, 2] + R[0, 1] * P[1, 2] + R[0, 2] * P[2, 2]
            a10 = R[1, 0] * P[0, 0] + R[1, 1] * P[1, 0] + R[1, 2] * P[2, 0]
            a11 = R[1, 0] * P[0, 1] + R[1, 1] * P[1, 1] + R[1, 2] * P[2, 1]
            a12 = R[1, 0] * P[0, 2] + R[1, 1] * P[1, 2] + R[1, 2] * P[2, 2]
            a20 = R[2, 0] * P[0, 0] + R[2, 1] * P[1, 0] + R[2, 2] * P[2, 0]
            a21 = R[2, 0] * P[0, 1] + R[2, 1] * P[1, 1] + R[2, 2] * P[2, 1]
            a22 = R[2, 0] * P[0, 2] + R[2, 1] * P[1, 2] + R[2, 2] * P[2, 2]
            t0 = R[0, 0] * P[0, 3] + R[0, 1] * P[1, 3] + R[0, 2] * P[2, 3] + R[0, 3]
            t1 = R[1, 0] * P[0, 3] + R[1, 1] * P[1, 3] + R[1, 2] * P[2, 3] + R[1, 3]
            t2 = R[2, 0] * P[0, 3] + R[2, 1] * P[1, 3] + R[2, 2] * P[2, 3] + R[2, 3]
        kx = axes[i, 0]
        ky = axes[i, 1]
        kz = axes[i, 2]
        if types[i] == PRISMATIC:
            d = q[i]
            t0 += d * (a00 * kx + a01 * ky + a02 * kz)
            t1 += d * (a10 * kx + a11 * ky + a12 * kz)
            t2 += d * (a20 * kx + a21 * ky + a22 * kz)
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
        F = poses[i]
        F[0, 0] = a00
        F[0, 1] = a01
        F[0, 2] = a02
        F[0, 3] = t0
        F[1, 0] = a10
        F[1, 1] = a11
        F[1, 2] = a12
        F[1, 3] = t1
        F[2, 0] = a20
        F[2, 1] = a21
        F[2, 2] = a22
        F[2, 3] = t2
        F[3, 0] = 0.0
        F[3, 1] = 0.0
        F[3, 2] = 0.0
        F[3, 3] = 1.0


@_jit
def frame_poses(poses, fjoint, foffset, sel, out):  # type: ignore[no-untyped-def]
    """World poses (k, 4, 4) of the frames ``sel`` (indices into ``fjoint``), into ``out``."""
    for s in range(sel.shape[0]):
        f = sel[s]
        off = foffset[f]
        j = fjoint[f]
        X = out[s]
        if j < 0:
            for r in range(4):
                for c in range(4):
                    X[r, c] = off[r, c]
            continue
        R = poses[j]
        for r in range(3):
            for c in range(4):
                X[r, c] = R[r, 0] * off[0, c] + R[r, 1] * off[1, c] + R[r, 2] * off[2, c]
            X[r, 3] += R[r, 3]
        X[3, 0] = 0.0
        X[3, 1] = 0.0
        X[3, 2] = 0.0
        X[3, 3] = 1.0


@_jit
def frame_jacobians(poses, parent, axes, types, fjoint, fposes, J):  # type: ignore[no-untyped-def]
    """Jacobians (k, 6, n) of the frames whose joints are ``fjoint`` (k,) and world poses
    ``fposes`` (k, 4, 4), ``LOCAL_WORLD_ALIGNED``, into ``J``."""
    n = axes.shape[0]
    for s in range(fjoint.shape[0]):
        Js = J[s]
        for r in range(6):
            for i in range(n):
                Js[r, i] = 0.0
        px = fposes[s, 0, 3]
        py = fposes[s, 1, 3]
        pz = fposes[s, 2, 3]
        i = fjoint[s]
        while i >= 0:
            F = poses[i]
            zx = F[0, 0] * axes[i, 0] + F[0, 1] * axes[i, 1] + F[0, 2] * axes[i, 2]
            zy = F[1, 0] * axes[i, 0] + F[1, 1] * axes[i, 1] + F[1, 2] * axes[i, 2]
            zz = F[2, 0] * axes[i, 0] + F[2, 1] * axes[i, 1] + F[2, 2] * axes[i, 2]
            if types[i] == PRISMATIC:
                Js[0, i] = zx
                Js[1, i] = zy
                Js[2, i] = zz
            else:
                dx = px - F[0, 3]
                dy = py - F[1, 3]
                dz = pz - F[2, 3]
                Js[0, i] = zy * dz - zz * dy
                Js[1, i] = zz * dx - zx * dz
                Js[2, i] = zx * dy - zy * dx
                Js[3, i] = zx
                Js[4, i] = zy
                Js[5, i] = zz
            i = parent[i]


@_jit
def frames_kinematics(q, parent, origins, axes, types, fjoint, foffset, sel, poses, fposes, J):  # type: ignore[no-untyped-def]
    """One pass: joint poses, the poses (k, 4, 4) and Jacobians (k, 6, n) of frames ``sel``."""
    tree_forward(q, parent, origins, axes, types, poses)
    frame_poses(poses, fjoint, foffset, sel, fposes)
    k = sel.shape[0]
    fj = np.empty(k, dtype=np.int64)
    for s in range(k):
        fj[s] = fjoint[sel[s]]
    frame_jacobians(poses, parent, axes, types, fj, fposes, J)


@_jit
def stack_w_gradient(J, fj, parent, types, slot, comp, grad):  # type: ignore[no-untyped-def]
    """w = sqrt(det(J_t J_t^T)) of the stacked task and dw/dq into ``grad``; returns w.

    ``J`` (k, 6, n) are the frames' Jacobians (joints ``fj`` (k,)); row a of the stacked
    task J_t (m, n) is row ``comp[a]`` of frame ``slot[a]``. The gradient contracts
    Y = w (J_t J_t^T)^-1 J_t with each frame's kinematic Hessian along the frame's path
    (:func:`.kernels.contract_hessian`), O(n) per frame. Near a singularity the SVD
    limit of :func:`.kernels.weighted_inverse` is used.
    """
    k = J.shape[0]
    n = J.shape[2]
    m = slot.shape[0]
    Jt = np.empty((m, n))
    for a in range(m):
        for i in range(n):
            Jt[a, i] = J[slot[a], comp[a], i]
    G = np.empty((m, m))
    L = np.zeros((m, m))
    X = np.empty((m, n))
    Yt = np.zeros((m, n))
    for a in range(m):
        for b in range(a + 1):
            acc = 0.0
            for i in range(n):
                acc += Jt[a, i] * Jt[b, i]
            G[a, b] = acc
            G[b, a] = acc
    if KK.cholesky(G, L):
        w = KK.cholesky_det_sqrt(L)
        for a in range(m):
            for i in range(n):
                X[a, i] = Jt[a, i]
        KK.cho_solve_columns(L, X)
        for a in range(m):
            for i in range(n):
                Yt[a, i] = w * X[a, i]
    else:
        rows = np.arange(m)
        w = KK.weighted_inverse_svd(Jt, rows, X, Yt)
    for i in range(n):
        grad[i] = 0.0
    path = np.empty(n, dtype=np.int64)
    Jp = np.empty((6, n))
    Yp = np.empty((6, n))
    tp = np.empty(n, dtype=np.int64)
    gp = np.empty(n)
    for s in range(k):
        # the frame's path, base first
        d = 0
        i = fj[s]
        while i >= 0:
            path[d] = i
            d += 1
            i = parent[i]
        for t in range(d):
            j = path[d - 1 - t]
            tp[t] = types[j]
            for r in range(6):
                Jp[r, t] = J[s, r, j]
                Yp[r, t] = 0.0
        for a in range(m):
            if slot[a] == s:
                r = comp[a]
                for t in range(d):
                    Yp[r, t] += Yt[a, path[d - 1 - t]]
        KK.contract_hessian(Jp[:, :d], tp[:d], Yp[:, :d], gp[:d])
        for t in range(d):
            grad[path[d - 1 - t]] += gp[t]
    return w


@_jit
def tree_mass_matrix_gravity(poses, parent, types, axes, mass, com, inertia, gravity, M, g):  # type: ignore[no-untyped-def]
    """Joint-space inertia M(q) (n, n) (composite rigid body algorithm) and gravity torque
    g(q) (n,) (the force pass of the recursive Newton-Euler algorithm at rest) on a tree.

    Spatial quantities in the world frame about the world origin, as in
    :mod:`redundancy.dynamics.kernels`: body i (``mass``, ``com`` and ``inertia`` about
    the centre of mass, in joint i's frame) becomes (m, h = m c, I_o); the composite of
    i's subtree is the sum over it; F_i = I^c_i S_i and M_ij = S_j . F_i for each
    ancestor j of i; g_i = -S_i . (h^c_i x a_g, m^c_i a_g).
    """
    n = axes.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0  # joints on different branches stay 0
    C = np.zeros((n, TREE_INERTIA_WIDTH))  # a TREE_INERTIA record per joint
    S = np.empty((n, 6))
    for i in range(n):
        F = poses[i]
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
        mi = mass[i]
        cx = F[0, 0] * com[i, 0] + F[0, 1] * com[i, 1] + F[0, 2] * com[i, 2] + F[0, 3]
        cy = F[1, 0] * com[i, 0] + F[1, 1] * com[i, 1] + F[1, 2] * com[i, 2] + F[1, 3]
        cz = F[2, 0] * com[i, 0] + F[2, 1] * com[i, 1] + F[2, 2] * com[i, 2] + F[2, 3]
        # R I R^T
        RI = np.empty((3, 3))
        for r in range(3):
            for c in range(3):
                RI[r, c] = (
                    F[r, 0] * inertia[i, 0, c]
                    + F[r, 1] * inertia[i, 1, c]
                    + (F[r, 2] * inertia[i, 2, c])
                )
        W = np.empty((3, 3))
        for r in range(3):
            for c in range(3):
                W[r, c] = RI[r, 0] * F[c, 0] + RI[r, 1] * F[c, 1] + RI[r, 2] * F[c, 2]
        cc = cx * cx + cy * cy + cz * cz
        C[i, _TI_M] = mi
        C[i, _TI_H] = mi * cx
        C[i, _TI_H + 1] = mi * cy
        C[i, _TI_H + 2] = mi * cz
        C[i, _TI_I] = W[0, 0] + mi * (cc - cx * cx)
        C[i, _TI_I + 1] = W[0, 1] - mi * cx * cy
        C[i, _TI_I + 2] = W[0, 2] - mi * cx * cz
        C[i, _TI_I + 3] = W[1, 1] + mi * (cc - cy * cy)
        C[i, _TI_I + 4] = W[1, 2] - mi * cy * cz
        C[i, _TI_I + 5] = W[2, 2] + mi * (cc - cz * cz)
    for i in range(n - 1, -1, -1):
        p = parent[i]
        if p >= 0:
            for c in range(TREE_INERTIA_WIDTH):
                C[p, c] += C[i, c]
    gx = gravity[0]
    gy = gravity[1]
    gz = gravity[2]
    for i in range(n):
        m_ = C[i, _TI_M]
        hx = C[i, _TI_H]
        hy = C[i, _TI_H + 1]
        hz = C[i, _TI_H + 2]
        wx = S[i, 0]
        wy = S[i, 1]
        wz = S[i, 2]
        vx = S[i, 3]
        vy = S[i, 4]
        vz = S[i, 5]
        # F = I (w, v) = (I_o w + h x v, m v - h x w)
        i00 = C[i, _TI_I]
        i01 = C[i, _TI_I + 1]
        i02 = C[i, _TI_I + 2]
        i11 = C[i, _TI_I + 3]
        i12 = C[i, _TI_I + 4]
        i22 = C[i, _TI_I + 5]
        f0 = i00 * wx + i01 * wy + i02 * wz + (hy * vz - hz * vy)
        f1 = i01 * wx + i11 * wy + i12 * wz + (hz * vx - hx * vz)
        f2 = i02 * wx + i12 * wy + i22 * wz + (hx * vy - hy * vx)
        f3 = m_ * vx - (hy * wz - hz * wy)
        f4 = m_ * vy - (hz * wx - hx * wz)
        f5 = m_ * vz - (hx * wy - hy * wx)
        j = i
        while j >= 0:
            v = (
                S[j, 0] * f0 + S[j, 1] * f1 + S[j, 2] * f2
                + S[j, 3] * f3 + S[j, 4] * f4 + S[j, 5] * f5
            )  # fmt: skip
            M[i, j] = v
            M[j, i] = v
            j = parent[j]
        # gravity wrench on the subtree: (h x a_g, m a_g); g_i holds it
        n0 = hy * gz - hz * gy
        n1 = hz * gx - hx * gz
        n2 = hx * gy - hy * gx
        g[i] = -(wx * n0 + wy * n1 + wz * n2 + vx * m_ * gx + vy * m_ * gy + vz * m_ * gz)


@nb.njit(cache=True, parallel=True)
def batch_frames_kinematics(Q, parent, origins, axes, types, fjoint, foffset, sel, fposes, J):  # type: ignore[no-untyped-def]
    """:func:`frames_kinematics` for every row of Q (N, n), on all cores: poses (N, k, 4, 4)
    and Jacobians (N, k, 6, n) of frames ``sel``."""
    N, n = Q.shape
    for k in nb.prange(N):
        poses = np.empty((n, 4, 4))
        frames_kinematics(Q[k], parent, origins, axes, types, fjoint, foffset, sel, poses,
                          fposes[k], J[k])  # fmt: skip
