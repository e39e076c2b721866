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

#: :func:`stack_w_gradient_woodbury` declines where a pivot of a branch's own Gram matrix
#: D_s falls below this fraction of D_s's largest diagonal entry: Woodbury's identity
#: loses about cond(D_s) eps of the gradient, so an ill-conditioned branch (an arm near
#: its own singularity) goes to the m x m factor, which only G's conditioning limits
WOODBURY_REL_TOL = 1e-6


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
    task J_t (m, n) is row ``comp[a]`` of frame ``slot[a]``. :func:`stack_w_log_gradient`
    with ``log`` false.
    """
    return stack_w_log_gradient(J, fj, parent, types, slot, comp, grad, False)


@_jit
def stack_w_log_gradient(J, fj, parent, types, slot, comp, grad, log):  # type: ignore[no-untyped-def]
    """w of the stacked task and, into ``grad`` (n,), d log w/dq (``log`` true; w > 0
    then, or the gradient is not finite) or dw/dq; returns w.

    Where the frames' paths share a trunk and then part (two hands on a torso),
    :func:`stack_w_gradient_woodbury`; otherwise, or where a branch's own Gram matrix is
    near singular, :func:`stack_w_gradient_cholesky` (one m x m factor); where G itself
    is near singular, :func:`stack_w_gradient_dense`'s SVD limit. All give the same w
    and gradient up to rounding.
    """
    w = stack_w_gradient_woodbury(J, fj, parent, types, slot, comp, grad, log)
    if w < 0.0:
        w = stack_w_gradient_cholesky(J, fj, parent, types, slot, comp, grad, log)
    if w < 0.0:
        w = stack_w_gradient_dense(J, fj, parent, types, slot, comp, grad)
        if log:
            for i in range(grad.shape[0]):
                grad[i] /= w
    return w


@_jit
def stack_w_gradient_cholesky(J, fj, parent, types, slot, comp, grad, log):  # type: ignore[no-untyped-def]
    """w = sqrt(det(J_t J_t^T)) of the stacked task and, into ``grad`` (n,), d log w/dq
    (``log`` true) or dw/dq = w d log w/dq; O(n m) after one m x m Cholesky factor.

    ``J`` (k, 6, n) are the frames' Jacobians (joints ``fj`` (k,), ``LOCAL_WORLD_ALIGNED``);
    row a of the stacked task J_t (m, n) is row ``comp[a]`` of frame ``slot[a]``, so any
    subset of a frame's six rows (a position-only or masked task) is a stack. Returns w,
    or -1.0 (``grad`` then unspecified) where a pivot of G = J_t J_t^T falls below
    ``CHOLESKY_REL_TOL`` of its largest diagonal entry: there :func:`stack_w_gradient`
    uses :func:`stack_w_gradient_dense`'s SVD limit.

    The math (Yoshikawa's w, eq. 2.5). log w = 1/2 log det G, so with G = L L^T,
    w = prod_a l_aa and

        d log w / dq_i = 1/2 tr(G^-1 dG/dq_i) = tr(G^-1 J_t dJ_t^T/dq_i)
                       = sum_k a_k . dJ_t,k/dq_i,   a_k = G^-1 J_t,k (m,),

    J_t,k being column k. Split a_k per frame f into the 6-vector a^f_k = [a^v_k; a^w_k]
    (the entries of f's rows, put at their components; 0 at a component the stack
    leaves out). Write om_j = z_j (joint j's world axis) for a revolute joint and 0 for
    a prismatic one (whose Jv_j = z_j). For joints i and k on frame f's path (its
    ancestors; J^f is 0 off it), the kinematic Hessian is

        k at or after i:  dJ^f_k/dq_i = [om_i x Jv^f_k ; om_i x om_k]
        k before i:       dJ^f_k/dq_i = [om_k x Jv^f_i ; 0],

    so with a . (u x b) = u . (b x a),

        d log w / dq_i = sum_f ( om_i . S^f_i + Jv^f_i . P^f_i ),
        S^f_i = sum_{k >= i} (Jv^f_k x a^v_k + om_k x a^w_k),   P^f_i = sum_{k < i} a^v_k x om_k,

    a suffix and a prefix sum along each frame's path (a trunk joint, on several paths,
    gets every such frame's terms). Only a_k for k on f's path is needed, and since the
    paths of a tree from the base share a prefix and then part for good, J_t,k is 0 on
    frame u's rows unless k lies in the common prefix of f's and u's paths. So, with the
    path Jacobians gathered (k, 6, d): G[a, b] is a dot over the common prefix of the
    two rows' frames, G^-1 = L^-T L^-1 is formed once (m^3 / 3), and a^f_k for k on f's
    path is sum_b G^-1[a, b] J_t[b, k] over the rows b whose frame's path holds k. For
    TIAGo dual's two hands (12 rows, 15 joints, one prismatic torso joint shared) it is
    about 1,100 multiply-adds for G^-1 and 700 for the a's, against the dense path's
    m^2 n solve.
    """
    k = J.shape[0]
    n = J.shape[2]
    m = slot.shape[0]
    if m == 0:
        return -1.0
    # per frame: its path base first [0, n), its length [n], then the common prefix
    # length with each frame [n + 1, n + 1 + k)
    D = n
    C = n + 1
    I = np.empty((k, n + 1 + k), dtype=np.int64)  # noqa: E741
    dm = 0
    for s in range(k):
        d = 0
        i = fj[s]
        while i >= 0:
            d += 1
            i = parent[i]
        I[s, D] = d
        dm = max(dm, d)
        i = fj[s]
        for t in range(d - 1, -1, -1):
            I[s, t] = i
            i = parent[i]
    for s in range(k):
        for u in range(s, k):
            lim = min(I[s, D], I[u, D])
            c = 0
            while c < lim and I[s, c] == I[u, c]:
                c += 1
            I[s, C + u] = c
            I[u, C + s] = c
    # scratch: the path Jacobians Jp (k, 6, dm) (a prismatic joint's om zeroed); G (m, m),
    # its lower triangle, then M = L^-1 transposed above its diagonal; L (m, m), the
    # factor, then G^-1's lower triangle; a frame's a's by component (6, dm); om . S (dm)
    Jp = np.empty((k, 6, max(dm, 1)))
    G = np.empty((m, m))
    L = np.empty((m, m))
    Y = np.empty((6, max(dm, 1)))
    h = np.empty(max(dm, 1))
    for s in range(k):
        d = I[s, D]
        for r in range(6):
            for t in range(d):
                Jp[s, r, t] = J[s, r, I[s, t]]
        for t in range(d):
            if types[I[s, t]] == PRISMATIC:
                Jp[s, 3, t] = 0.0
                Jp[s, 4, t] = 0.0
                Jp[s, 5, t] = 0.0
    # G's lower triangle, each entry a dot over the rows' frames' common prefix
    gmax = 0.0
    for a in range(m):
        sa = slot[a]
        ja = Jp[sa, comp[a]]
        for b in range(a + 1):
            sb = slot[b]
            jb = Jp[sb, comp[b]]
            acc = 0.0
            for t in range(I[sa, C + sb]):
                acc += ja[t] * jb[t]
            G[a, b] = acc
        gmax = max(gmax, G[a, a])
    if not gmax > 0.0:
        return -1.0
    tol = KK.CHOLESKY_REL_TOL * gmax
    # L (lower), 1 / l_aa on the diagonal
    for a in range(m):
        for b in range(a + 1):
            acc = G[a, b]
            for t in range(b):
                acc -= L[a, t] * L[b, t]
            if a == b:
                if acc <= tol:
                    return -1.0
                L[a, a] = 1.0 / math.sqrt(acc)
            else:
                L[a, b] = acc * L[b, b]
    w = 1.0
    for a in range(m):
        w /= L[a, a]
    # M = L^-1 (lower) into G's strict upper part transposed: M[a, b] at G[b, a], b < a,
    # its diagonal (1 / l_aa) read from L; then G^-1 = M^T M, written over G (lower)
    for b in range(m):
        for a in range(b + 1, m):
            acc = 0.0
            for t in range(b, a):
                mt = L[t, t] if t == b else G[b, t]
                acc += L[a, t] * mt
            G[b, a] = -acc * L[a, a]
    for a in range(m):
        for b in range(a + 1):
            # sum_{t >= a} M[t, a] M[t, b], M[t, x] = G[x, t] (t > x) or L[t, t] (t == x)
            acc = L[a, a] * (L[a, a] if a == b else G[b, a])
            for t in range(a + 1, m):
                acc += G[a, t] * G[b, t]
            L[a, b] = acc  # G^-1's lower triangle over L's (L is no longer needed)
    for i in range(n):
        grad[i] = 0.0
    for s in range(k):
        d = I[s, D]
        for r in range(6):
            for t in range(d):
                Y[r, t] = 0.0
        # a^s_t = sum_b G^-1[a, b] J_t[b, path_s[t]], J_t[b, .] 0 past the common prefix
        for a in range(m):
            if slot[a] != s:
                continue
            ya = Y[comp[a]]
            for b in range(m):
                gab = L[a, b] if b <= a else L[b, a]
                jb = Jp[slot[b], comp[b]]
                for t in range(I[s, C + slot[b]]):
                    ya[t] += gab * jb[t]
        _path_gradient(J[s], I[s, :d], types, Y, h, grad)
    if not log:
        for i in range(n):
            grad[i] *= w
    return w


@_jit
def stack_w_gradient_woodbury(J, fj, parent, types, slot, comp, grad, log):  # type: ignore[no-untyped-def]
    """:func:`stack_w_gradient_cholesky`'s w and gradient for frames on branches of one
    trunk, by Woodbury's identity; returns w, or -1.0 (``grad`` then unspecified) where
    it does not apply. O(n m) work for a fixed number of rows per frame.

    The frames' paths (base first) share their first p joints (the trunk, p >= 0) and
    are disjoint after it (each frame's branch, n_s joints). Ordering the stack's rows
    by frame, J_t = [V, A] with V (m, p) the trunk's columns and A = blockdiag(A_s),
    A_s (m_s, n_s) frame s's rows on its branch, so G = D + V V^T with D =
    blockdiag(D_s), D_s = A_s A_s^T (m_s x m_s, one Cholesky factor each). With
    U = D^-1 V and S = I_p + V^T U:

        det G = det S prod_s det D_s,    G^-1 = D^-1 - U S^-1 U^T,

    and the a's of :func:`stack_w_gradient_cholesky` on frame s's rows, the only ones
    its gradient reads, are G^-1 V = U S^-1 on the trunk and D_s^-1 A_s - U_s S^-1
    (V_s^T D_s^-1 A_s) along the branch; the gradient is then the same suffix and prefix
    sums along each path. For TIAGo dual's two hands (6 rows and 7 joints each on a
    one-joint torso) that is two 6 x 6 factors and a 1 x 1 S, a third of the work of
    the m x m factor.

    It does not apply (returns -1.0) where two frames share a joint past the trunk, a
    frame has no row or more rows than branch joints, or a pivot of D_s falls below
    ``WOODBURY_REL_TOL`` of D_s's largest diagonal entry or ``CHOLESKY_REL_TOL`` of G's
    (near a singularity of one branch the m x m factor is used, near one of G the
    SVD limit). One frame has no trunk: its path is its branch and G = D_0.
    """
    k = J.shape[0]
    n = J.shape[2]
    m = slot.shape[0]
    if m == 0:
        return -1.0
    # per frame: its path base first at [n - d, n), d at [n], its rows' count at
    # [n + 1] and the rows at [n + 2, n + 8)
    DEP = n
    CNT = n + 1
    ROWS = n + 2
    I = np.empty((k, n + 8), dtype=np.int64)  # noqa: E741
    for s in range(k):
        i = fj[s]
        t = n
        while i >= 0:
            t -= 1
            I[s, t] = i
            i = parent[i]
        I[s, DEP] = n - t
        I[s, CNT] = 0
    # the trunk: the longest prefix common to all paths (none for one frame, whose
    # path is then its branch and G = D_0)
    p = I[0, DEP] if k > 1 else 0
    for s in range(1, k):
        lim = min(p, I[s, DEP])
        o0 = n - I[0, DEP]
        o1 = n - I[s, DEP]
        c = 0
        while c < lim and I[s, o1 + c] == I[0, o0 + c]:
            c += 1
        p = c
    for a in range(m):
        s = slot[a]
        c = I[s, CNT]
        if c == 6:
            return -1.0
        I[s, ROWS + c] = a
        I[s, CNT] = c + 1
    for s in range(k):
        # a row per frame at least, at most one per branch joint
        if I[s, CNT] == 0 or I[s, CNT] > I[s, DEP] - p:
            return -1.0
        # past the trunk, paths of a tree that part never meet again: the first joints differ
        for u in range(s + 1, k):
            if I[s, n - I[s, DEP] + p] == I[u, n - I[u, DEP] + p]:
                return -1.0
    pp = max(p, 1)
    # per frame, its rows: along its path [0, d) (then U_s on the trunk and D_s^-1 A_s
    # on the branch, then the a's), V_s [n, n + p), D_s's factor [n + pp, n + pp + 6)
    VC = n
    LC = n + pp
    # block k: a frame's a's by component (6, n) and om_t . S_t (n), or V_s^T D_s^-1 A_s
    # (p, n) (so max(7, p) rows); block k + 1: S - I
    # [0, p), S's factor [p, 2p) and S^-1 [2p, 3p) (p rows); one allocation
    X = np.empty((k + 2, max(7, pp), max(n + pp + 6, 3 * pp)))
    Y = X[k, :6]
    h = X[k, 6]
    H = X[k]  # V_s^T D_s^-1 A_s (p rows) before the frame's a's are formed
    P = X[k + 1]
    for x in range(p):
        for y in range(p):
            P[x, y] = 0.0
    gmax = 0.0  # the largest diagonal entry of G
    for s in range(k):
        ms = I[s, CNT]
        d = I[s, DEP]
        o = n - d
        for x in range(ms):
            r = comp[I[s, ROWS + x]]
            acc = 0.0
            for t in range(d):
                v = J[s, r, I[s, o + t]]
                X[s, x, t] = v
                acc += v * v
            for z in range(p):
                X[s, x, VC + z] = X[s, x, z]
            gmax = max(gmax, acc)
    if not gmax > 0.0:
        return -1.0
    tol = KK.CHOLESKY_REL_TOL * gmax
    w = 1.0
    for s in range(k):
        ms = I[s, CNT]
        d = I[s, DEP]
        Xs = X[s]
        if ms == 6:  # a pose: the factor and the solve in registers
            ws = _pose_factor_solve(Xs, p, d, tol)
            if ws < 0.0:
                return -1.0
            w *= ws
        else:
            dmax = 0.0
            for x in range(ms):
                acc = 0.0
                for t in range(p, d):
                    acc += Xs[x, t] * Xs[x, t]
                dmax = max(dmax, acc)
            if not _cholesky_block(Xs, ms, p, d, LC, max(tol, WOODBURY_REL_TOL * dmax)):
                return -1.0
            for x in range(ms):
                w /= Xs[x, LC + x]
            _cho_solve_block(Xs, ms, LC, 0, d)  # [U_s, D_s^-1 A_s]
        for x in range(p):
            for y in range(p):
                acc = 0.0
                for t in range(ms):
                    acc += Xs[t, VC + x] * Xs[t, y]
                P[x, y] += acc
    if p > 0:
        if not _cholesky_block(P, p, 0, -1, p, 0.0):
            return -1.0
        for x in range(p):
            w /= P[x, p + x]
            for y in range(p):
                P[x, 2 * p + y] = 1.0 if x == y else 0.0
        _cho_solve_block(P, p, p, 2 * p, 3 * p)  # S^-1
    for i in range(n):
        grad[i] = 0.0
    for s in range(k):
        ms = I[s, CNT]
        d = I[s, DEP]
        o = n - d
        Xs = X[s]
        if p > 0:
            # the trunk's a's W_s = U_s S^-1 (ms, p)
            for x in range(ms):
                for z in range(p):
                    acc = 0.0
                    for u in range(p):
                        acc += Xs[x, u] * P[u, 2 * p + z]
                    h[z] = acc
                for z in range(p):
                    Xs[x, z] = h[z]
            # the branch's: D_s^-1 A_s - W_s (V_s^T D_s^-1 A_s), V_s^T D_s^-1 A_s (p, n_s)
            # in block k's rows first (its columns [p, d)), then the update
            for z in range(p):
                for y in range(p, d):
                    H[z, y] = 0.0
                for x in range(ms):
                    v = Xs[x, VC + z]
                    for y in range(p, d):
                        H[z, y] += v * Xs[x, y]
            for x in range(ms):
                for z in range(p):
                    wxz = Xs[x, z]
                    for y in range(p, d):
                        Xs[x, y] -= wxz * H[z, y]
        pose = ms == 6  # the rows are the six components in order: the a's are Xs
        for x in range(ms):
            pose = pose and comp[I[s, ROWS + x]] == x
        if pose:
            _path_gradient(J[s], I[s, o:n], types, Xs, h, grad)
            continue
        for r in range(6):
            for t in range(d):
                Y[r, t] = 0.0
        for x in range(ms):
            r = comp[I[s, ROWS + x]]
            for t in range(d):
                Y[r, t] += Xs[x, t]
        _path_gradient(J[s], I[s, o:n], types, Y, h, grad)
    if not log:
        for i in range(n):
            grad[i] *= w
    return w


@_jit
def _pose_factor_solve(Xs, p, d, tol):  # type: ignore[no-untyped-def]
    """Six rows Xs (6, >= d): D = Xs[:, p:d] Xs[:, p:d]^T = L diag(e) L^T (L unit lower),
    then Xs[:, :d] = D^-1 Xs[:, :d] in place; returns sqrt(det D) = sqrt(prod e_x), or
    -1.0 where a pivot e_x is <= ``tol`` or below ``WOODBURY_REL_TOL`` of D's largest
    diagonal entry (the pivots of the Cholesky factor, squared: the same test).

    The 21 entries of D and of L are scalars (registers), no pivot waits on a square
    root, and each column of the solve is independent of the others: the work of
    :func:`_cholesky_block` and :func:`_cho_solve_block` for a pose's six rows,
    without their loops and stores."""
    g00 = 0.0
    g10 = 0.0
    g11 = 0.0
    g20 = 0.0
    g21 = 0.0
    g22 = 0.0
    g30 = 0.0
    g31 = 0.0
    g32 = 0.0
    g33 = 0.0
    g40 = 0.0
    g41 = 0.0
    g42 = 0.0
    g43 = 0.0
    g44 = 0.0
    g50 = 0.0
    g51 = 0.0
    g52 = 0.0
    g53 = 0.0
    g54 = 0.0
    g55 = 0.0
    for t in range(p, d):
        x0 = Xs[0, t]
        x1 = Xs[1, t]
        x2 = Xs[2, t]
        x3 = Xs[3, t]
        x4 = Xs[4, t]
        x5 = Xs[5, t]
        g00 += x0 * x0
        g10 += x1 * x0
        g11 += x1 * x1
        g20 += x2 * x0
        g21 += x2 * x1
        g22 += x2 * x2
        g30 += x3 * x0
        g31 += x3 * x1
        g32 += x3 * x2
        g33 += x3 * x3
        g40 += x4 * x0
        g41 += x4 * x1
        g42 += x4 * x2
        g43 += x4 * x3
        g44 += x4 * x4
        g50 += x5 * x0
        g51 += x5 * x1
        g52 += x5 * x2
        g53 += x5 * x3
        g54 += x5 * x4
        g55 += x5 * x5
    tol = max(tol, WOODBURY_REL_TOL * max(g00, g11, g22, g33, g44, g55))
    # c_xj = g_xj - sum_{u<j} l_xu c_ju = l_xj e_j, e_j = c_jj
    c00 = g00
    c10 = g10
    c20 = g20
    c30 = g30
    c40 = g40
    c50 = g50
    if c00 <= tol:
        return -1.0
    i0 = 1.0 / c00
    l10 = c10 * i0
    l20 = c20 * i0
    l30 = c30 * i0
    l40 = c40 * i0
    l50 = c50 * i0
    c11 = g11 - l10 * c10
    c21 = g21 - l20 * c10
    c31 = g31 - l30 * c10
    c41 = g41 - l40 * c10
    c51 = g51 - l50 * c10
    if c11 <= tol:
        return -1.0
    i1 = 1.0 / c11
    l21 = c21 * i1
    l31 = c31 * i1
    l41 = c41 * i1
    l51 = c51 * i1
    c22 = g22 - l20 * c20 - l21 * c21
    c32 = g32 - l30 * c20 - l31 * c21
    c42 = g42 - l40 * c20 - l41 * c21
    c52 = g52 - l50 * c20 - l51 * c21
    if c22 <= tol:
        return -1.0
    i2 = 1.0 / c22
    l32 = c32 * i2
    l42 = c42 * i2
    l52 = c52 * i2
    c33 = g33 - l30 * c30 - l31 * c31 - l32 * c32
    c43 = g43 - l40 * c30 - l41 * c31 - l42 * c32
    c53 = g53 - l50 * c30 - l51 * c31 - l52 * c32
    if c33 <= tol:
        return -1.0
    i3 = 1.0 / c33
    l43 = c43 * i3
    l53 = c53 * i3
    c44 = g44 - l40 * c40 - l41 * c41 - l42 * c42 - l43 * c43
    c54 = g54 - l50 * c40 - l51 * c41 - l52 * c42 - l53 * c43
    if c44 <= tol:
        return -1.0
    i4 = 1.0 / c44
    l54 = c54 * i4
    c55 = g55 - l50 * c50 - l51 * c51 - l52 * c52 - l53 * c53 - l54 * c54
    if c55 <= tol:
        return -1.0
    i5 = 1.0 / c55
    for t in range(d):
        y0 = Xs[0, t]
        y1 = Xs[1, t] - l10 * y0
        y2 = Xs[2, t] - l20 * y0 - l21 * y1
        y3 = Xs[3, t] - l30 * y0 - l31 * y1 - l32 * y2
        y4 = Xs[4, t] - l40 * y0 - l41 * y1 - l42 * y2 - l43 * y3
        y5 = Xs[5, t] - l50 * y0 - l51 * y1 - l52 * y2 - l53 * y3 - l54 * y4
        z5 = y5 * i5
        z4 = y4 * i4 - l54 * z5
        z3 = y3 * i3 - l43 * z4 - l53 * z5
        z2 = y2 * i2 - l32 * z3 - l42 * z4 - l52 * z5
        z1 = y1 * i1 - l21 * z2 - l31 * z3 - l41 * z4 - l51 * z5
        z0 = y0 * i0 - l10 * z1 - l20 * z2 - l30 * z3 - l40 * z4 - l50 * z5
        Xs[0, t] = z0
        Xs[1, t] = z1
        Xs[2, t] = z2
        Xs[3, t] = z3
        Xs[4, t] = z4
        Xs[5, t] = z5
    return math.sqrt(c00 * c11 * c22 * c33 * c44 * c55)


@_jit
def _path_gradient(Js, path, types, Y, h, grad):  # type: ignore[no-untyped-def]
    """grad[path[t]] += om_t . S_t + Jv_t . P_t along one frame's path (d,), base first:
    S_t = sum_{u >= t} (Jv_u x a^v_u + om_u x a^w_u), P_t = sum_{u < t} a^v_u x om_u, with
    Jv, om the frame's Jacobian ``Js`` (6, n) (om = 0 for a prismatic joint) and a the
    frame's a's by component ``Y`` (6, >= d); ``h`` (>= d) is scratch."""
    d = path.shape[0]
    sx = 0.0
    sy = 0.0
    sz = 0.0
    for t in range(d - 1, -1, -1):
        j = path[t]
        vx = Js[0, j]
        vy = Js[1, j]
        vz = Js[2, j]
        sx += vy * Y[2, t] - vz * Y[1, t]
        sy += vz * Y[0, t] - vx * Y[2, t]
        sz += vx * Y[1, t] - vy * Y[0, t]
        if types[j] == PRISMATIC:
            h[t] = 0.0
        else:
            ox = Js[3, j]
            oy = Js[4, j]
            oz = Js[5, j]
            sx += oy * Y[5, t] - oz * Y[4, t]
            sy += oz * Y[3, t] - ox * Y[5, t]
            sz += ox * Y[4, t] - oy * Y[3, t]
            h[t] = ox * sx + oy * sy + oz * sz
    px = 0.0
    py = 0.0
    pz = 0.0
    for t in range(d):
        j = path[t]
        grad[j] += h[t] + Js[0, j] * px + Js[1, j] * py + Js[2, j] * pz
        if types[j] != PRISMATIC:
            ox = Js[3, j]
            oy = Js[4, j]
            oz = Js[5, j]
            px += Y[1, t] * oz - Y[2, t] * oy
            py += Y[2, t] * ox - Y[0, t] * oz
            pz += Y[0, t] * oy - Y[1, t] * ox


@_jit
def _cho_solve_block(X, ms, lc, c0, c1):  # type: ignore[no-untyped-def]
    """Solve (L L^T) B = B in place: L (ms, ms) in X[:ms, lc : lc + ms] with 1 / l_aa on
    its diagonal (as :func:`.kernels.cholesky` writes it), B = X[:ms, c0:c1]; the same
    operations, in the same order, as :func:`.kernels.cho_solve_columns`."""
    for a in range(ms):
        for b in range(a):
            lab = X[a, lc + b]
            for c in range(c0, c1):
                X[a, c] -= lab * X[b, c]
        d = X[a, lc + a]
        for c in range(c0, c1):
            X[a, c] *= d
    for a in range(ms - 1, -1, -1):
        for b in range(a + 1, ms):
            lba = X[b, lc + a]
            for c in range(c0, c1):
                X[a, c] -= lba * X[b, c]
        d = X[a, lc + a]
        for c in range(c0, c1):
            X[a, c] *= d


@_jit
def _cholesky_block(X, ms, c0, c1, lc, tol):  # type: ignore[no-untyped-def]
    """Cholesky factor of the Gram matrix of the rows X[:ms, c0:c1] (plus I where ``c1``
    < ``c0``: then the matrix is X[:ms, -c1 - 1 + [0, ms)] + I, a p x p S) into
    X[:ms, lc : lc + ms], 1 / l_aa on the diagonal. False where a pivot is <= tol or
    below ``CHOLESKY_REL_TOL`` of the largest diagonal entry (as :func:`.kernels.cholesky`)."""
    dmax = 0.0
    for x in range(ms):
        acc = 0.0
        if c1 >= c0:
            for t in range(c0, c1):
                acc += X[x, t] * X[x, t]
        else:
            acc = 1.0 + X[x, -c1 - 1 + x]
        dmax = max(dmax, acc)
    tol = max(tol, KK.CHOLESKY_REL_TOL * dmax)
    for x in range(ms):
        for y in range(x + 1):
            acc = 0.0
            if c1 >= c0:
                for t in range(c0, c1):
                    acc += X[x, t] * X[y, t]
            else:
                acc = X[x, -c1 - 1 + y] + (1.0 if x == y else 0.0)
            for t in range(y):
                acc -= X[x, lc + t] * X[y, lc + t]
            if x == y:
                if acc <= tol:
                    return False
                X[x, lc + x] = 1.0 / math.sqrt(acc)
            else:
                X[x, lc + y] = acc * X[y, lc + y]
    return True


@_jit
def stack_w_gradient_branched(J, fj, parent, types, slot, comp, grad):  # type: ignore[no-untyped-def]
    """:func:`stack_w_gradient_dense`'s w and dw/dq for frames on branches of one trunk;
    returns w, or -1.0 (``grad`` then unspecified) where it does not apply.

    The step's kernel before :func:`stack_w_gradient_woodbury` (the same structure, each
    frame's gradient by :func:`.kernels.contract_hessian` on gathered copies); kept for
    the tests and ``python -m benchmarks.stack_gradient``, no longer dispatched to.

    The frames' paths (base first) share their first p joints (the trunk, p >= 0) and
    are disjoint after it (each frame's branch, n_s joints). Then J_t = [V, A] with V
    (m, p) the trunk's columns and A = blockdiag(A_s), A_s (m_s, n_s) frame s's rows on
    its branch, so G = J_t J_t^T = D + V V^T with D = blockdiag(D_s), D_s = A_s A_s^T.
    With U = D^-1 V and S = I_p + V^T U (Woodbury): det G = det S prod det D_s, and
    Y = w G^-1 J_t is w U S^-1 on the trunk and w (D_s^-1 A_s - U_s S^-1 V^T_s D_s^-1
    A_s) on frame s's rows along its branch, the only entries the frames' kinematic
    Hessians (:func:`.kernels.contract_hessian`) read. For two hands (6 rows each, 7
    joints each) on a torso lift it is about a third of the dense path's work.

    It does not apply (returns -1.0) where two frames share a joint past the trunk, a
    frame has more rows than branch joints, or a pivot of D_s or S falls below
    ``CHOLESKY_REL_TOL`` of its largest diagonal entry or of G's (near a singularity the
    dense path's SVD limit is used).
    """
    k = J.shape[0]
    n = J.shape[2]
    m = slot.shape[0]
    # per frame: its path base first [0, n), the joints' types along it [n, 2n), its
    # rows of the stack [2n, 2n + 6), the path's length and the rows' count
    I = np.empty((k, 2 * n + 8), dtype=np.int64)  # noqa: E741
    ROWS = 2 * n
    PLEN = 2 * n + 6
    CNT = 2 * n + 7
    for s in range(k):
        d = 0
        i = fj[s]
        while i >= 0:
            d += 1
            i = parent[i]
        I[s, PLEN] = d
        I[s, CNT] = 0
        i = fj[s]
        for t in range(d - 1, -1, -1):
            I[s, t] = i
            I[s, n + t] = types[i]
            i = parent[i]
    # the trunk: the longest prefix common to all paths
    p = I[0, PLEN]
    for s in range(1, k):
        c = 0
        while c < p and c < I[s, PLEN] and I[s, c] == I[0, c]:
            c += 1
        p = c
    # past the trunk, paths of a tree that part never meet again: the first joints differ
    for s in range(k):
        for u in range(s + 1, k):
            if I[s, PLEN] > p and I[u, PLEN] > p and I[s, p] == I[u, p]:
                return -1.0
    for a in range(m):
        s = slot[a]
        if I[s, CNT] == 6:
            return -1.0
        I[s, ROWS + I[s, CNT]] = a
        I[s, CNT] += 1
    # per frame, its rows: A_s then Z_s = D_s^-1 A_s [0, ns), U_s [ns, ns + p),
    # V_s [ns + p, ns + 2p), the factor of D_s [ns + 2p, ns + 2p + ms)
    X = np.empty((k, 6, 2 * n + 6))
    gmax = 0.0  # the largest diagonal entry of G (a row's entries off its path are 0)
    for s in range(k):
        ms = I[s, CNT]
        ns = I[s, PLEN] - p
        if ms > ns:
            return -1.0
        Xs = X[s]
        for x in range(ms):
            r = comp[I[s, ROWS + x]]
            acc = 0.0
            for y in range(ns):
                v = J[s, r, I[s, p + y]]
                Xs[x, y] = v
                acc += v * v
            for z in range(p):
                v = J[s, r, I[s, z]]
                Xs[x, ns + z] = v
                Xs[x, ns + p + z] = v
                acc += v * v
            gmax = max(gmax, acc)
    if not gmax > 0.0:
        return -1.0
    tol = KK.CHOLESKY_REL_TOL * gmax
    pp = max(p, 1)
    # P[:, 0:p] sums V_s^T U_s (S - I), [p, 2p) holds the factor of S, [2p, 2p + 6)
    # W_s^T = S^-1 U_s^T
    P = np.zeros((pp, 2 * pp + 6))
    w = 1.0
    for s in range(k):
        ms = I[s, CNT]
        ns = I[s, PLEN] - p
        Xs = X[s]
        lc = ns + 2 * p
        if not _cholesky_block(Xs, ms, 0, ns, lc, tol):
            return -1.0
        for x in range(ms):
            w /= Xs[x, lc + x]
        _cho_solve_block(Xs, ms, lc, 0, ns + p)  # Z_s and U_s
        for x in range(p):
            for y in range(p):
                acc = 0.0
                for t in range(ms):
                    acc += Xs[t, ns + p + x] * Xs[t, ns + y]
                P[x, y] += acc
    if p > 0:
        if not _cholesky_block(P, p, 0, -1, p, 0.0):
            return -1.0
        for x in range(p):
            w /= P[x, p + x]
            for y in range(p):
                P[x, 2 * p + y] = 1.0 if x == y else 0.0
        _cho_solve_block(P, p, p, 2 * p, 3 * p)  # S^-1
    for i in range(n):
        grad[i] = 0.0
    for s in range(k):
        ms = I[s, CNT]
        d = I[s, PLEN]
        ns = d - p
        Xs = X[s]
        Jp = np.empty((6, d))  # the frame's Jacobian along its path, base first
        Yp = np.zeros((6, d))  # its Y
        gp = np.empty(d)  # (V_s^T Z_s)[:, y] below, then the path's gradient
        tp = np.empty(d, dtype=np.int64)
        # W_s^T = S^-1 U_s^T (p, ms): the trunk's Y is w W_s
        for z in range(p):
            for x in range(ms):
                P[z, 2 * p + x] = Xs[x, ns + z]
        if p > 0:
            _cho_solve_block(P, p, p, 2 * p, 2 * p + ms)
        for t in range(d):
            j = I[s, t]
            tp[t] = I[s, n + t]
            for r in range(6):
                Jp[r, t] = J[s, r, j]
        for x in range(ms):
            r = comp[I[s, ROWS + x]]
            for z in range(p):
                Yp[r, z] = w * P[z, 2 * p + x]
        # the branch's Y: w (Z_s - W_s (V_s^T Z_s))
        for y in range(ns):
            for z in range(p):
                acc = 0.0
                for t in range(ms):
                    acc += Xs[t, ns + p + z] * Xs[t, y]
                gp[z] = acc
            for z in range(p):
                for x in range(ms):
                    Xs[x, y] -= P[z, 2 * p + x] * gp[z]
        for x in range(ms):
            r = comp[I[s, ROWS + x]]
            for y in range(ns):
                Yp[r, p + y] = w * Xs[x, y]
        KK.contract_hessian(Jp, tp, Yp, gp)
        for t in range(d):
            grad[I[s, t]] += gp[t]
    return w


@_jit
def stack_w_gradient_dense(J, fj, parent, types, slot, comp, grad):  # type: ignore[no-untyped-def]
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


@nb.njit(cache=True, parallel=True, fastmath=False)
def batch_frames_kinematics(Q, parent, origins, axes, types, fjoint, foffset, sel, fposes, J):  # type: ignore[no-untyped-def]
    """:func:`frames_kinematics` for every row of Q (N, n), on all cores: poses (N, k, 4, 4)
    and Jacobians (N, k, 6, n) of frames ``sel``."""
    N, n = Q.shape
    for k in nb.prange(N):
        poses = np.empty((n, 4, 4))
        frames_kinematics(Q[k], parent, origins, axes, types, fjoint, foffset, sel, poses,
                          fposes[k], J[k])  # fmt: skip
