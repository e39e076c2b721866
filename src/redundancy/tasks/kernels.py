"""Compiled kernels (numba) of the tasks' QP terms.

``frame_terms`` adds a frame task's part of the step's cost to H (n, n) and c (n,):
with e = [p - p*; log(R R*^T)] (world axes), J' = [J_v; J_l^{-1}(e_r) J_w] on the
``rows`` of the mask, weights ``w`` (k,) and ``scale`` = alpha / dt,

    H += J'^T diag(w) J',    c += scale J'^T diag(w) e.

It is the same as :meth:`redundancy.tasks.Task.qp_terms` on
:meth:`~redundancy.tasks.FrameTask.error` and ``jacobian`` (tested to 1e-12).

``ik_step`` is the whole compiled step of :class:`~redundancy.tasks.IKSolver`: the tree
pass, every term, the bounds and the box QP, over the buffers of :mod:`.layout`.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numba as nb
import numpy as np
from numba.extending import overload

from ..control.kernels import require_float64
from ..control.qp_kernels import box_qp_feasible
from ..errors import ShapeError
from ..kinematics import tree_kernels as TK
from ..kinematics.layout import at, carve
from .layout import (
    DAMPER_RECORD,
    DIAGONAL_RECORD,
    FRAME_RECORD,
    IK_FLOATS,
    IK_INTS,
    JOINT_RECORD,
    KIND_ACCELERATION,
    KIND_DAMPER,
    KIND_DIAGONAL,
    KIND_FRAME,
    KIND_JOINT,
    KIND_MANIPULABILITY,
    KIND_VELOCITY,
    MANIPULABILITY_RECORD,
    RATE_RECORD,
    STACK,
    TERM,
    VELOCITY_RECORD,
)

_jit = nb.njit(cache=True, nogil=True, fastmath={"contract", "arcp", "reassoc"})


@_jit
def _log_entries(r00, r01, r02, r10, r11, r12, r20, r21, r22):  # type: ignore[no-untyped-def]
    """log(R) (3 floats) [rad] of R's entries r_ij, as :func:`rotation_log` (no array)."""
    c = 0.5 * (r00 + r11 + r22 - 1.0)
    c = min(1.0, max(-1.0, c))
    th = math.acos(c)
    vx = r21 - r12
    vy = r02 - r20
    vz = r10 - r01
    if th < 1e-9:
        return 0.5 * vx, 0.5 * vy, 0.5 * vz
    if math.pi - th < 1e-6:
        # the axis from R's symmetric part: the column k of the largest diagonal entry
        if r00 >= r11 and r00 >= r22:
            a0, a1, a2 = 0.5 * (r00 + 1.0), 0.5 * r10, 0.5 * r20
        elif r11 >= r22:
            a0, a1, a2 = 0.5 * r01, 0.5 * (r11 + 1.0), 0.5 * r21
        else:
            a0, a1, a2 = 0.5 * r02, 0.5 * r12, 0.5 * (r22 + 1.0)
        nrm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if a0 * vx + a1 * vy + a2 * vz < 0:
            nrm = -nrm
        return th * a0 / nrm, th * a1 / nrm, th * a2 / nrm
    s = th / (2.0 * math.sin(th))
    return s * vx, s * vy, s * vz


@_jit
def rotation_log(R, out):  # type: ignore[no-untyped-def]
    """out (3,) = log(R) [rad], ``|out| <= pi`` (near pi, the axis from R's symmetric part)."""
    out[0], out[1], out[2] = _log_entries(R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1],
                                          R[1, 2], R[2, 0], R[2, 1], R[2, 2])  # fmt: skip


@_jit
def _inverse_left_from(x, y, z, t2, th, cth, sth):  # type: ignore[no-untyped-def]
    """The 9 entries (row by row) of J_l^{-1}(p) for p = (x, y, z), given t2 = |p|^2,
    th = |p|, cth = cos th and sth = sin th: [p]x^2 = p p^T - |p|^2 I, so
    J_l^{-1} = (1 - b |p|^2) I - [p]x / 2 + b p p^T,
    b = 1 / th^2 - (1 + cos th) / (2 th sin th) (1/12 below th = 1e-6)."""
    b = 1.0 / 12.0 if th < 1e-6 else 1.0 / t2 - (1.0 + cth) / (2.0 * th * sth)
    d = 1.0 - b * t2
    bx, by, bz = b * x, b * y, b * z
    return (d + bx * x, bx * y + 0.5 * z, bx * z - 0.5 * y,
            by * x - 0.5 * z, d + by * y, by * z + 0.5 * x,
            bz * x + 0.5 * y, bz * y - 0.5 * x, d + bz * z)  # fmt: skip


@_jit
def _inverse_left_entries(x, y, z):  # type: ignore[no-untyped-def]
    """The 9 entries (row by row) of J_l^{-1}(p) for p = (x, y, z), as
    :func:`inverse_left_jacobian` (no array)."""
    t2 = x * x + y * y + z * z
    th = math.sqrt(t2)
    return _inverse_left_from(x, y, z, t2, th, math.cos(th), math.sin(th))


@_jit
def inverse_left_jacobian(p, out):  # type: ignore[no-untyped-def]
    """out (3, 3) = J_l^{-1}(p) = I - [p]x / 2 + b [p]x^2 of SO(3)."""
    L = _inverse_left_entries(p[0], p[1], p[2])
    for i in range(3):
        for j in range(3):
            out[i, j] = L[3 * i + j]


@_jit
def _row_dot(A, i, B, j):  # type: ignore[no-untyped-def]
    """sum_k A[i, k] B[j, k] over k < 3, summed from 0."""
    s = 0.0
    for k in range(3):
        s += A[i, k] * B[j, k]
    return s


@_jit
def frame_rows(T, target, J, rows, w, scale, H, c, Jr, cols, lower):  # type: ignore[no-untyped-def]
    """:func:`frame_terms` with its work arrays given and no allocation: Jr (>= k, n)
    receives J' (the mask's k rows), cols (n,) int64 the columns of J' that are not zero.
    With ``lower`` True, only H's lower triangle (j <= i) is added to (the caller mirrors
    it); else all of H. Columns of J' that are zero (the joints that do not move the
    frame) add nothing and are skipped."""
    n = J.shape[1]
    e0 = T[0, 3] - target[0, 3]
    e1 = T[1, 3] - target[1, 3]
    e2 = T[2, 3] - target[2, 3]
    # M = R R*^T (each entry summed as a loop from 0, as numpy's generic path rounds it
    # closest: near th = pi, acos magnifies an ulp of the trace 1e7 times)
    m00, m01, m02 = _row_dot(T, 0, target, 0), _row_dot(T, 0, target, 1), _row_dot(T, 0, target, 2)
    m10, m11, m12 = _row_dot(T, 1, target, 0), _row_dot(T, 1, target, 1), _row_dot(T, 1, target, 2)
    m20, m21, m22 = _row_dot(T, 2, target, 0), _row_dot(T, 2, target, 1), _row_dot(T, 2, target, 2)
    k = rows.shape[0]
    need_rot = False
    for r in range(k):
        if rows[r] >= 3:
            need_rot = True
    L = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    # log(M) as _log_entries, and J_l^-1 of it from the same angle: away from 0 and pi,
    # th = acos(ct) = |log M|, cos th = ct and sin th = sqrt((1 - ct)(1 + ct)) (one acos and
    # one sqrt for both, no sin or cos)
    ct = min(1.0, max(-1.0, 0.5 * (m00 + m11 + m22 - 1.0)))
    th = math.acos(ct)
    if th < 1e-9 or math.pi - th < 1e-6:
        e3, e4, e5 = _log_entries(m00, m01, m02, m10, m11, m12, m20, m21, m22)
        if need_rot:
            L = _inverse_left_entries(e3, e4, e5)
    else:
        sth = math.sqrt((1.0 - ct) * (1.0 + ct))
        sc = th / (2.0 * sth)
        e3, e4, e5 = sc * (m21 - m12), sc * (m02 - m20), sc * (m10 - m01)
        if need_rot:
            L = _inverse_left_from(e3, e4, e5, th * th, th, ct, sth)
    for r in range(k):
        row = rows[r]
        Jrr = Jr[r]
        if row < 3:
            Jrow = J[row]
            for j in range(n):
                Jrr[j] = Jrow[j]
        else:
            a = 3 * (row - 3)
            l0, l1, l2 = L[a], L[a + 1], L[a + 2]
            for j in range(n):
                Jrr[j] = l0 * J[3, j] + l1 * J[4, j] + l2 * J[5, j]
    nz = 0
    for j in range(n):
        used = False
        for r in range(k):
            if Jr[r, j] != 0.0:
                used = True
        if used:
            cols[nz] = j
            nz += 1
    for r in range(k):
        row = rows[r]
        er = e0 if row == 0 else e1 if row == 1 else e2 if row == 2 else \
            e3 if row == 3 else e4 if row == 4 else e5  # fmt: skip
        er *= scale * w[r]
        Jrr = Jr[r]
        for a in range(nz):
            i = cols[a]
            c[i] += er * Jrr[i]
    if k == 6:  # the full pose: the six rows' products unrolled, w_r J'_ri once per i
        J0, J1, J2, J3, J4, J5 = Jr[0], Jr[1], Jr[2], Jr[3], Jr[4], Jr[5]
        for a in range(nz):
            i = cols[a]
            a0, a1, a2 = w[0] * J0[i], w[1] * J1[i], w[2] * J2[i]
            a3, a4, a5 = w[3] * J3[i], w[4] * J4[i], w[5] * J5[i]
            top = a + 1 if lower else nz
            for b in range(top):
                j = cols[b]
                # summed in the order of the loop below: ((w_0 J'_0i) J'_0j + ...) + ...
                H[i, j] += a0 * J0[j] + a1 * J1[j] + a2 * J2[j] + a3 * J3[j] + a4 * J4[j] \
                    + a5 * J5[j]  # fmt: skip
        return
    for a in range(nz):
        i = cols[a]
        top = a + 1 if lower else nz
        for b in range(top):
            j = cols[b]
            s = 0.0
            for r in range(k):
                s += w[r] * Jr[r, i] * Jr[r, j]
            H[i, j] += s


@_jit
def frame_terms(T, target, J, rows, w, scale, H, c):  # type: ignore[no-untyped-def]
    """Add a frame task's terms to H (n, n) and c (n,) (see the module's docstring)."""
    n = J.shape[1]
    frame_rows(T, target, J, rows, w, scale, H, c, np.empty((rows.shape[0], n)),
               np.empty(n, dtype=np.int64), False)  # fmt: skip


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


# -- the compiled step of IKSolver ----------------------------------------------
# Its buffers are laid out by .layout (names, not offsets, here).

_N = IK_INTS["n"].key
_M = IK_INTS["m"].key
_TERMS = IK_INTS["terms"].key
_PARENT = IK_INTS["parent"].key
_TYPES = IK_INTS["types"].key
_FJOINT = IK_INTS["fjoint"].key
_SEL = IK_INTS["sel"].key
_FRAME_TASKS = IK_INTS["frame_tasks"].key
_OFFSETS_AT = IK_INTS["offsets_at"].key
_TARGETS_AT = IK_INTS["targets_at"].key
_COLUMNS = IK_INTS["columns"].key
_QP_SETS = IK_INTS["qp_sets"].key
_QP_WARM = IK_INTS["qp_warm"].key
_INTS_END = IK_INTS.total.coeffs
_TERM_SIZE = TERM.total.coeffs
_T_KIND = TERM["kind"].key
_T_RECORD = TERM["record"].key
_T_FRAME = TERM["frame"].key
_T_RELATIVE = TERM["relative"].key
_T_ROWS = TERM["rows"].key
_T_ROW = TERM["row"].key
_T_DATA = TERM["data"].key
_ST_FRAMES = STACK["frames"].key
_ST_ROWS = STACK["rows"].key
_ST_SLOTS = STACK["slots"].key
_ST_FJOINT = STACK["fjoint"].key
_ST_SLOT = STACK["slot"].key
_ST_COMP = STACK["comp"].key
_ST_SIZE = STACK.total.coeffs
_MN_WEIGHT = MANIPULABILITY_RECORD["weight"].key
_MN_LOG = MANIPULABILITY_RECORD["log"].key
_MN_SIZE = MANIPULABILITY_RECORD.total.coeffs
_DAMPING = IK_FLOATS["damping"].key
_DT = IK_FLOATS["dt"].key
_ORIGINS = IK_FLOATS["origins"].key
_AXES = IK_FLOATS["axes"].key
_FOFFSET = IK_FLOATS["foffset"].key
_JOINT_POSES = IK_FLOATS["joint_poses"].key
_POSES = IK_FLOATS["poses"].key
_JACOBIANS = IK_FLOATS["jacobians"].key
_H = IK_FLOATS["H"].key
_C = IK_FLOATS["c"].key
_LB = IK_FLOATS["lb"].key
_UB = IK_FLOATS["ub"].key
_ROWS = IK_FLOATS["rows"].key
_QP_FACTOR = IK_FLOATS["qp_factor"].key
_QP_RHS = IK_FLOATS["qp_rhs"].key
_QP_PIVOTS = IK_FLOATS["qp_pivots"].key
_Q_DOT = IK_FLOATS["q_dot"].key
_FR_SCALE = FRAME_RECORD["scale"].key
_FR_TARGET = FRAME_RECORD["target"].key
_FR_WEIGHT = FRAME_RECORD["weight"].key
_FR_SIZE = FRAME_RECORD.total.coeffs
_DG_SCALE = DIAGONAL_RECORD["scale"].key
_DG_WEIGHT = DIAGONAL_RECORD["weight"].key
_DG_TARGET = DIAGONAL_RECORD["target"].key
_DG_SIZE = DIAGONAL_RECORD.total.coeffs
_JT_SCALE = JOINT_RECORD["scale"].key
_JT_WEIGHT = JOINT_RECORD["weight"].key
_JT_TARGET = JOINT_RECORD["target"].key
_JT_SIZE = JOINT_RECORD.total.coeffs
_DP_INFLUENCE = DAMPER_RECORD["influence"].key
_DP_STOP = DAMPER_RECORD["stop"].key
_DP_GAIN = DAMPER_RECORD["gain"].key
_DP_LOWER = DAMPER_RECORD["lower"].key
_DP_UPPER = DAMPER_RECORD["upper"].key
_DP_SIZE = DAMPER_RECORD.total.coeffs
_VL_LO = VELOCITY_RECORD["lo"].key
_VL_HI = VELOCITY_RECORD["hi"].key
_VL_SIZE = VELOCITY_RECORD.total.coeffs
_RT_STEP = RATE_RECORD["step"].key
_RT_SIZE = RATE_RECORD.total.coeffs

_BIG = 1e30  # a free bound (daqp's infinity, as in .solve)

#: ik_step's return values
OK = 0
BAD_INPUT = 1  #: q or q_dot_prev not finite
CROSSED = 2  #: a joint's bounds cross
NOT_FINITE = 3  #: a term or the solution is not finite


def _part(buf: np.ndarray, o: int, size: int) -> Any:
    """buf[o : o + size]: inside a kernel a borrowed view (:func:`~redundancy.kinematics.layout.carve`
    of a field placed at run time, the overload below): no reference count taken or
    dropped, where a slice of ``buf`` takes and drops one (two atomic operations); it must
    not outlive the kernel's call. Called from Python it is a NumPy view, which holds
    ``buf`` (a compiled function must not hand a borrowed view to Python)."""
    return carve(buf, ((o, 0, 0, 0, 0, 0), ((size, 0, 0, 0, 0, 0),)), 0, 0)


# numba wants the typing function's signature, annotations included, to be the body's
@overload(_part)
def _part_compiled(buf: np.ndarray, o: int, size: int) -> Any:
    return _part


@_jit
def relative_frame_terms(T, J, TB, JB, target, rows, w, scale, H, c):  # type: ignore[no-untyped-def]
    """:func:`frame_terms` for a target ``target`` (4, 4) in frame B (pose TB, Jacobian JB):
    the world target TB target, and the Jacobian of :meth:`FrameTask.jacobian` (B's motion)."""
    n = J.shape[1]
    G = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += TB[i, k] * target[k, j]
            G[i, j] = s
    r = np.empty(3)
    for i in range(3):
        r[i] = TB[i, 0] * target[0, 3] + TB[i, 1] * target[1, 3] + TB[i, 2] * target[2, 3]
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            M[i, j] = T[i, 0] * G[j, 0] + T[i, 1] * G[j, 1] + T[i, 2] * G[j, 2]
    Jm = np.empty((6, n))
    for j in range(n):
        wx, wy, wz = JB[3, j], JB[4, j], JB[5, j]
        # d(p - p_B - R_B p_rel) = v - v_B + [r]x w_B
        Jm[0, j] = J[0, j] - JB[0, j] + (-r[2] * wy + r[1] * wz)
        Jm[1, j] = J[1, j] - JB[1, j] + (r[2] * wx - r[0] * wz)
        Jm[2, j] = J[2, j] - JB[2, j] + (-r[1] * wx + r[0] * wy)
        for i in range(3):
            Jm[3 + i, j] = J[3 + i, j] - (M[i, 0] * wx + M[i, 1] * wy + M[i, 2] * wz)
    frame_terms(T, G, Jm, rows, w, scale, H, c)


@_jit
def _solve_free(H, f, state, x, A, b, free):  # type: ignore[no-untyped-def]
    """x_F = -H_FF^-1 (f_F + H_FB x_B) on the free variables F (state 0), the others at
    x, by a Cholesky factor of H_FF in A (scratch); False where a pivot is not positive."""
    n = f.shape[0]
    nf = 0
    for i in range(n):
        if state[i] == 0:
            free[nf] = i
            nf += 1
    for a in range(nf):
        ia = free[a]
        s = -f[ia]
        for j in range(n):
            if state[j] != 0:
                s -= H[ia, j] * x[j]
        b[a] = s
        for c in range(a + 1):
            A[a, c] = H[ia, free[c]]
    if not _cholesky(A, nf):
        return False
    _cholesky_solve(A, b, nf)
    for a in range(nf):
        x[free[a]] = b[a]
    return True


@_jit
def _cholesky(A, nf):  # type: ignore[no-untyped-def]
    """A[:nf, :nf]'s lower triangle := its Cholesky factor L, in place, with 1 / l_jj on
    the diagonal (products, not divisions, in the solves); False where a pivot is not
    positive."""
    for j in range(nf):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        rd = 1.0 / math.sqrt(s)
        A[j, j] = rd
        for i in range(j + 1, nf):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s * rd
    return True


@_jit
def _cholesky_solve(A, b, nf):  # type: ignore[no-untyped-def]
    """b[:nf] := (L L^T)^-1 b[:nf] for the factor L of :func:`_cholesky` in A."""
    for i in range(nf):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * b[k]
        b[i] = s * A[i, i]
    for i in range(nf - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, nf):
            s -= A[k, i] * b[k]
        b[i] = s * A[i, i]


@_jit
def _first_sets_solve(H, f, A, b, r, x):  # type: ignore[no-untyped-def]
    """The factor of :func:`box_qp_pdas`'s first solve (every variable free): A := L of
    H (H's lower triangle, as :func:`_cholesky`) and b := -f, what :func:`_solve_free`
    factors with no gather of the free variables; :func:`_cholesky_solve` of them is
    then x = -H^-1 f, bit for bit as :func:`_solve_free`'s. r and x are not touched.
    False where a pivot is not positive."""
    n = f.shape[0]
    for i in range(n):
        for j in range(i + 1):
            A[i, j] = H[i, j]
        b[i] = -f[i]
    return _cholesky(A, n)


@_jit
def box_qp_pdas(H, f, lo, hi, x):  # type: ignore[no-untyped-def]
    """min 1/2 x'Hx + f'x subject to lo <= x <= hi (H positive definite), exactly.

    The primal-dual active-set method (Hintermueller, Ito & Kunisch 2003, a semismooth
    Newton method): with the multipliers mu = Hx + f on the bounds held, the next sets
    are L = {mu + (lo - x) > 0}, U = {mu + (hi - x) < 0}, and the free variables are
    solved for on the Cholesky factor of H_FF. Every bound can change at once, so it
    ends in a few solves; it ends only when the sets repeat, where x and mu satisfy the
    KKT conditions. Where H is not an M-matrix it may cycle: on a set that comes back
    after two solves (or 2 n + 10 solves, or a pivot that fails) the primal active-set
    method with feasible iterates (:func:`redundancy.control.qp_kernels.box_qp_feasible`,
    Nocedal & Wright's Algorithm 16.3, whose objective falls at every step) ends the
    solve from the last point, clipped into the box. Returns the number of solves
    (negative: the fallback's count, which ended it).

    The first solve (every variable free) factors H with no gather of the free
    variables (:func:`_first_sets_solve`) and solves as :func:`_solve_free` does, so
    the x returned is always the one :func:`_solve_free` gives on the final sets, to
    the last bit (tested in tests/test_tasks_box_qp.py).
    """
    n = f.shape[0]
    # two allocations for the six work arrays (each allocation costs as much as a
    # small solve's arithmetic)
    work = np.empty(n * n + 2 * n)
    return box_qp_pdas_work(H, f, lo, hi, x, np.empty((4, n), dtype=np.int64),
                            work[: n * n].reshape(n, n), work[n * n : n * n + n],
                            work[n * n + n :], np.zeros(n, dtype=np.int64))  # fmt: skip


@_jit
def box_qp_pdas_work(H, f, lo, hi, x, sets, A, b, r, warm):  # type: ignore[no-untyped-def]
    """:func:`box_qp_pdas` in the caller's work arrays (no allocation): sets (4, n)
    int64, A (n, n), b (n,) and r (n,) float64, their contents on entry unused. Only
    H's lower triangle and diagonal are read by the factorizations; the multipliers
    read whole rows of H (so H must be symmetric in full).

    ``warm`` (n,) int64 holds the sets to start from (-1 at lo, 1 at hi, 0 free: all 0
    is :func:`box_qp_pdas`'s start) and receives the sets the solve ended on (all 0
    where the fallback ended it), so that a servo's next step, whose sets seldom change,
    starts from them. The start only changes the path: where the active-set method ends
    by itself, x is solved on the final sets, so it is the same, to the last bit,
    whatever the start that reaches those sets (as for the first sets; tested)."""
    n = f.shape[0]
    state = sets[0]
    new = sets[1]
    free = sets[2]
    prev = sets[3]  # the sets two solves ago (a 2-cycle's mark)
    cold = True
    for i in range(n):
        s = warm[i]
        # a start at an infinite bound (daqp's 1e30) would only cost a solve: free
        if (s < 0 and lo[i] > -_BIG) or (s > 0 and hi[i] < _BIG):
            state[i] = -1 if s < 0 else 1
            cold = False
        else:
            state[i] = 0
        prev[i] = 2
    cap = 2 * n + 10
    first = False
    for it in range(cap):
        for i in range(n):
            if state[i] < 0:
                x[i] = lo[i]
            elif state[i] > 0:
                x[i] = hi[i]
        if it == 0 and cold:
            # every variable free: H factored with no gather, then solved as
            # _solve_free solves (its bits: no second solve where the sets stay free)
            first = _first_sets_solve(H, f, A, b, r, x)
            if not first and not _solve_free(H, f, state, x, A, b, free):
                break
            if first:
                _cholesky_solve(A, b, n)
                for i in range(n):
                    x[i] = b[i]
        elif not _solve_free(H, f, state, x, A, b, free):
            break
        changed = False
        for i in range(n):
            mu = 0.0
            if state[i] != 0:
                mu = f[i]
                for j in range(n):
                    mu += H[i, j] * x[j]
            if mu + (lo[i] - x[i]) > 0.0:
                new[i] = -1
            elif mu + (hi[i] - x[i]) < 0.0:
                new[i] = 1
            else:
                new[i] = 0
            if new[i] != state[i]:
                changed = True
        if not changed:
            for i in range(n):
                warm[i] = state[i]
            return it + 1
        cycle = True
        for i in range(n):
            if new[i] != prev[i]:
                cycle = False
            prev[i] = state[i]
            state[i] = new[i]
        if cycle:
            break
    # from the last point, clipped into the box: the primal active-set method with
    # feasible iterates, whose objective falls at every step (so it ends, exactly)
    for i in range(n):
        warm[i] = 0
        if not math.isfinite(x[i]):
            x[i] = 0.0
    return -box_qp_feasible(H, f, lo, hi, x)


@_jit
def ik_step(q, qdot_prev, fb, ib, x):  # type: ignore[no-untyped-def]
    """One IK step: the kinematics of the step's frames, every term's H and c and bounds,
    and the box QP min 1/2 x'Hx + c'x, lb <= x <= ub (:func:`box_qp_pdas`),
    into x (n,). ``fb`` and ``ib`` are laid out by :mod:`.layout`.

    Returns OK, or BAD_INPUT / CROSSED / NOT_FINITE (the caller then words the error).
    Raises ShapeError for arrays of the wrong rank or length (nothing is read out of bounds).
    """
    require_float64(qdot_prev, 1)
    n = carve(ib, _N, 0, 0)
    if qdot_prev.shape[0] != n:
        raise ShapeError("q_dot_prev values", qdot_prev.shape[0], n)
    return _ik_step_body(q, qdot_prev, False, fb, ib, x)


#: ik_step_rest's return value for a q whose entries are not contiguous (nothing solved)
STRIDED = 5


@_jit
def ik_step_rest(q, fb, ib):  # type: ignore[no-untyped-def]
    """:func:`ik_step` from rest (q_dot_prev = 0, the acceleration limit's bounds
    +-a_max dt) into IK_FLOATS' ``q_dot`` (n,) of ``fb``: the same q_dot to the last bit
    as ``ik_step(q, zeros(n), fb, ib, x)``, with two array arguments less to pass from
    Python (:meth:`IKSolver.solve` without a q_dot_prev, which returns a copy of it).

    The contract with its caller, which calls the compiled entry point of a C-contiguous
    float64 vector's type with no type dispatch: q must be a float64 array of rank 1
    (the caller checks; numba's unboxing does not); its stride is checked here, and a
    q whose entries are not contiguous gets STRIDED (nothing read past q[0], nothing
    solved: the caller passes a contiguous copy). Else returns and raises as
    :func:`ik_step`."""
    n = carve(ib, _N, 0, 0)  # the head's scalars sit before any sized field
    m = carve(ib, _M, 0, 0)
    if q.shape[0] > 1 and q.strides[0] != 8:
        return STRIDED
    return _ik_step_body(q, q, True, fb, ib, carve(fb, _Q_DOT, n, m))


@_jit
def _ik_step_body(q, qdot_prev, rest, fb, ib, x):  # type: ignore[no-untyped-def]
    """:func:`ik_step`, with ``rest`` True: q_dot_prev is zeros (``qdot_prev`` unread)."""
    require_float64(q, 1)
    require_float64(x, 1)
    n = carve(ib, _N, 0, 0)  # the head's scalars sit before any sized field
    m = carve(ib, _M, 0, 0)
    if q.shape[0] != n:
        raise ShapeError("q values", q.shape[0], n)
    if x.shape[0] != n:
        raise ShapeError("q_dot values", x.shape[0], n)
    for i in range(n):
        if not (math.isfinite(q[i]) and (rest or math.isfinite(qdot_prev[i]))):
            return BAD_INPUT
    nterms = carve(ib, _TERMS, n, m)
    parent = carve(ib, _PARENT, n, m)
    types = carve(ib, _TYPES, n, m)
    fjoint = carve(ib, _FJOINT, n, m)
    sel = carve(ib, _SEL, n, m)
    origins = carve(fb, _ORIGINS, n, m)
    axes = carve(fb, _AXES, n, m)
    foffset = carve(fb, _FOFFSET, n, m)
    joint_poses = carve(fb, _JOINT_POSES, n, m)
    poses = carve(fb, _POSES, n, m)
    jac = carve(fb, _JACOBIANS, n, m)
    H = carve(fb, _H, n, m)
    c = carve(fb, _C, n, m)
    lb = carve(fb, _LB, n, m)
    ub = carve(fb, _UB, n, m)
    damping = carve(fb, _DAMPING, n, m)
    Jr = carve(fb, _ROWS, n, m)
    cols = carve(ib, _COLUMNS, n, m)
    if m > 0:
        # TK.frames_kinematics, with the frames pre-selected (sel = 0 .. m - 1, so
        # fjoint is already the frames' joints: no gather, no allocation)
        TK.tree_forward(q, parent, origins, axes, types, joint_poses)
        TK.frame_poses(joint_poses, fjoint, foffset, sel, poses)
        TK.frame_jacobians(joint_poses, parent, axes, types, fjoint, poses, jac)
    # H's lower triangle is summed (a term may add to all of H), then mirrored
    for i in range(n):
        for j in range(i):
            H[i, j] = 0.0
        H[i, i] = damping
        c[i] = 0.0
        lb[i] = -_BIG
        ub[i] = _BIG
    base = at(_INTS_END, n, m)
    tsize = at(_TERM_SIZE, n, m)
    for k in range(nterms):
        row = _part(ib, base + k * tsize, tsize)
        kind = carve(row, _T_KIND, n, m)
        o = carve(row, _T_RECORD, n, m)
        if kind == KIND_FRAME:
            rec = _part(fb, o, at(_FR_SIZE, n, m))
            f = carve(row, _T_FRAME, n, m)
            b = carve(row, _T_RELATIVE, n, m)
            nr = carve(row, _T_ROWS, n, m)
            rows = carve(row, _T_ROW, n, m)[:nr]
            w = carve(rec, _FR_WEIGHT, n, m)[:nr]
            target = carve(rec, _FR_TARGET, n, m)
            scale = carve(rec, _FR_SCALE, n, m)
            if b < 0:
                frame_rows(poses[f], target, jac[f], rows, w, scale, H, c, Jr, cols, True)
            else:
                relative_frame_terms(poses[f], jac[f], poses[b], jac[b], target, rows, w,
                                     scale, H, c)  # fmt: skip
        elif kind == KIND_DIAGONAL:
            rec = _part(fb, o, at(_DG_SIZE, n, m))
            diagonal_terms(carve(rec, _DG_WEIGHT, n, m), carve(rec, _DG_SCALE, n, m), q,
                           carve(rec, _DG_TARGET, n, m), H, c)  # fmt: skip
        elif kind == KIND_JOINT:
            rec = _part(fb, o, at(_JT_SIZE, n, m))
            j = carve(row, _T_FRAME, n, m)
            wj = carve(rec, _JT_WEIGHT, n, m)
            H[j, j] += wj
            c[j] += carve(rec, _JT_SCALE, n, m) * wj * (q[j] - carve(rec, _JT_TARGET, n, m))
        elif kind == KIND_MANIPULABILITY:
            rec = fb[o : o + at(_MN_SIZE, n, m)]
            d = carve(row, _T_DATA, n, m)
            kf = carve(ib[d:], _ST_FRAMES, 0, 0)  # the stack's scalars come first
            kr = carve(ib[d:], _ST_ROWS, 0, 0)
            stack = ib[d : d + at(_ST_SIZE, kf, kr)]
            slots = carve(stack, _ST_SLOTS, kf, kr)
            same = kf == jac.shape[0]  # the stack is the step's frames, in their order
            for a in range(kf):
                same = same and slots[a] == a
            if same:
                Js = jac
            else:
                Js = np.empty((kf, 6, n))
                for a in range(kf):
                    Js[a] = jac[slots[a]]
            grad = np.empty(n)
            log = carve(rec, _MN_LOG, n, m) != 0.0
            # d log w/dq straight from the kernel (no division by w here)
            w = TK.stack_w_log_gradient(Js, carve(stack, _ST_FJOINT, kf, kr), parent, types,
                                        carve(stack, _ST_SLOT, kf, kr),
                                        carve(stack, _ST_COMP, kf, kr), grad, log)  # fmt: skip
            if log and not w > 0.0:
                return NOT_FINITE
            gain = carve(rec, _MN_WEIGHT, n, m)
            for i in range(n):
                c[i] -= gain * grad[i]
        elif kind == KIND_DAMPER:
            rec = _part(fb, o, at(_DP_SIZE, n, m))
            lower = carve(rec, _DP_LOWER, n, m)
            upper = carve(rec, _DP_UPPER, n, m)
            influence = carve(rec, _DP_INFLUENCE, n, m)
            stop = carve(rec, _DP_STOP, n, m)
            s = carve(rec, _DP_GAIN, n, m) / (influence - stop)
            for i in range(n):
                dl = q[i] - lower[i]
                du = upper[i] - q[i]
                if dl < influence:
                    lb[i] = max(lb[i], -s * (dl - stop))
                if du < influence:
                    ub[i] = min(ub[i], s * (du - stop))
        elif kind == KIND_VELOCITY:
            rec = _part(fb, o, at(_VL_SIZE, n, m))
            lo = carve(rec, _VL_LO, n, m)
            hi = carve(rec, _VL_HI, n, m)
            for i in range(n):
                lb[i] = max(lb[i], lo[i])
                ub[i] = min(ub[i], hi[i])
        elif kind == KIND_ACCELERATION:
            rec = _part(fb, o, at(_RT_SIZE, n, m))
            d = carve(rec, _RT_STEP, n, m)
            for i in range(n):
                p = 0.0 if rest else qdot_prev[i]
                lb[i] = max(lb[i], p - d[i])
                ub[i] = min(ub[i], p + d[i])
    for i in range(n):
        if lb[i] > ub[i]:
            return CROSSED
        if not (math.isfinite(c[i]) and lb[i] == lb[i] and ub[i] == ub[i]):
            return NOT_FINITE
        for j in range(i + 1):
            if not math.isfinite(H[i, j]):
                return NOT_FINITE
            H[j, i] = H[i, j]
    box_qp_pdas_work(H, c, lb, ub, x, carve(ib, _QP_SETS, n, m), carve(fb, _QP_FACTOR, n, m),
                     carve(fb, _QP_RHS, n, m), carve(fb, _QP_PIVOTS, n, m),
                     carve(ib, _QP_WARM, n, m))  # fmt: skip
    for i in range(n):
        if not math.isfinite(x[i]):
            return NOT_FINITE
    return OK


@_jit
def pose_defect(T):  # type: ignore[no-untyped-def]
    """max |R^T R - I| of a (4, 4) pose's rotation R, or inf when T is not finite or R
    is a reflection (det R <= 0): the whole check of a frame target in one call."""
    for i in range(4):
        for j in range(4):
            if not math.isfinite(T[i, j]):
                return math.inf
    worst = 0.0
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += T[k, i] * T[k, j]
            d = abs(s - (1.0 if i == j else 0.0))
            if d > worst:
                worst = d
    det = (T[0, 0] * (T[1, 1] * T[2, 2] - T[1, 2] * T[2, 1])
           - T[0, 1] * (T[1, 0] * T[2, 2] - T[1, 2] * T[2, 0])
           + T[0, 2] * (T[1, 0] * T[2, 1] - T[1, 1] * T[2, 0]))  # fmt: skip
    return worst if det > 0.0 else math.inf


#: ik_step_targets' return value for a target that is not a pose (besides ik_step's)
BAD_TARGET = 4


def _fma_intrinsic() -> Any:
    from llvmlite import ir  # type: ignore[import-untyped]
    from numba.core import cgutils
    from numba.core import types as nbt
    from numba.extending import intrinsic

    def fma(typingctx, a, b, c):
        sig = nbt.float64(nbt.float64, nbt.float64, nbt.float64)

        def codegen(context, builder, signature, args):
            d = ir.DoubleType()
            fn = cgutils.get_or_insert_function(  # type: ignore[no-untyped-call]
                builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64"
            )
            return builder.call(fn, args)

        return sig, codegen

    return intrinsic(fma)


def _fma_py(a: float, b: float, c: float) -> float:
    """a b + c rounded once, exactly (numba's pure-Python mode)."""
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c
    return float(Fraction(a) * Fraction(b) + Fraction(c))


#: ``fma(a, b, c)``: a b + c rounded once (LLVM's ``llvm.fma.f64``: the CPU's instruction,
#: else libm's; exact fractions in numba's pure-Python mode)
fma: Any = _fma_py if nb.config.DISABLE_JIT else _fma_intrinsic()  # type: ignore[attr-defined]


# fastmath=False said, not left out: a kernel called from a fast-math one inherits its
# flags unless it sets its own, and these targets must be the arithmetic's own bits
@nb.njit(cache=True, nogil=True, fastmath=False)
def twist_targets(poses, twists, dt, out):  # type: ignore[no-untyped-def]
    """out[h] = [p_h + dt v_h, exp(dt omega_h) R_h] (4, 4) for each pose ``poses[h]``
    (k, 4, 4) and world twist ``twists[h]`` = [v; omega] (k, 6) [m/s; rad/s], dt [s]:
    the target with which a world-axes frame task (error [p - p*; log(R R*^T)]) of gain
    1 commands that twist over one step.

    exp(phi) = I + a [phi]x + b [phi]x^2 (Rodrigues' formula, a = sin t / t,
    b = (1 - cos t) / t^2, t = |phi|; their series below t = 1e-8); the square's entries
    are fused multiply-adds fma(W_i2, W_2j, fma(W_i1, W_1j, W_i0 W_0j)), the bits that a
    BLAS dgemm gave the 3 x 3 product on this project's machines (tested), now the same
    on any CPU and with no allocation.
    """
    W = np.empty((3, 3))
    E = np.empty((3, 3))
    for h in range(poses.shape[0]):
        wx, wy, wz = dt * twists[h, 3], dt * twists[h, 4], dt * twists[h, 5]
        th = math.sqrt(wx * wx + wy * wy + wz * wz)
        if th < 1e-8:
            a, b = 1.0 - th * th / 6.0, 0.5 - th * th / 24.0
        else:
            a, b = math.sin(th) / th, (1.0 - math.cos(th)) / (th * th)
        W[0, 0], W[0, 1], W[0, 2] = 0.0, -wz, wy
        W[1, 0], W[1, 1], W[1, 2] = wz, 0.0, -wx
        W[2, 0], W[2, 1], W[2, 2] = -wy, wx, 0.0
        for i in range(3):
            for j in range(3):
                sq = fma(W[i, 2], W[2, j], fma(W[i, 1], W[1, j], W[i, 0] * W[0, j]))
                E[i, j] = ((1.0 if i == j else 0.0) + a * W[i, j]) + b * sq
        for i in range(4):
            for j in range(4):
                out[h, i, j] = 0.0
        out[h, 3, 3] = 1.0
        for i in range(3):
            out[h, i, 3] = poses[h, i, 3] + dt * twists[h, i]
            for j in range(3):
                out[h, i, j] = (
                    E[i, 0] * poses[h, 0, j] + E[i, 1] * poses[h, 1, j] + E[i, 2] * poses[h, 2, j]
                )


@_jit
def ik_step_targets(q, qdot_prev, fb, ib, targets, offsets, x):  # type: ignore[no-untyped-def]
    """:func:`ik_step` after writing k frame tasks' new targets ``targets`` (k, 4, 4) into
    their records (the 16 floats of ``targets[h]``, row by row, at ``fb[offsets[h]:]``,
    offsets (k,) int64), each checked first as :meth:`FrameTask.set_target` checks a pose
    (:func:`pose_defect` <= 1e-6).

    Returns as :func:`ik_step`, or BAD_TARGET (nothing written, nothing solved) where a
    target is not a finite pose with a rotation. Raises ShapeError for arrays of the
    wrong shape or an offset outside ``fb``.
    """
    k = targets.shape[0]
    if targets.shape[1] != 4 or targets.shape[2] != 4:
        raise ShapeError("entries of a frame target", targets.shape[1] * targets.shape[2], 16)
    if offsets.shape[0] != k:
        raise ShapeError("frame targets", k, offsets.shape[0])
    for h in range(k):
        o = offsets[h]
        if o < 0 or o + 16 > fb.shape[0]:
            raise ShapeError("frame target offset", o, fb.shape[0] - 16)
        if not pose_defect(targets[h]) <= 1e-6:
            return BAD_TARGET
    for h in range(k):
        o = offsets[h]
        for i in range(4):
            for j in range(4):
                fb[o + 4 * i + j] = targets[h, i, j]
    return ik_step(q, qdot_prev, fb, ib, x)


@_jit
def ik_step_twists(q, qdot_prev, fb, ib, poses, twists, dt, offsets, targets, x):  # type: ignore[no-untyped-def]
    """:func:`ik_step_targets` of the targets :func:`twist_targets` makes from ``poses``
    (k, 4, 4) and world twists ``twists`` (k, 6) over dt [s], written into ``targets``
    (k, 4, 4) as well. Returns and raises as :func:`ik_step_targets`."""
    k = targets.shape[0]
    if poses.shape[0] != k or twists.shape[0] != k:
        raise ShapeError("poses and twists", poses.shape[0] + twists.shape[0], 2 * k)
    if poses.shape[1] != 4 or poses.shape[2] != 4 or twists.shape[1] != 6:
        raise ShapeError("pose and twist entries", poses.shape[1] * poses.shape[2] + twists.shape[1], 22)  # fmt: skip
    if targets.shape[1] != 4 or targets.shape[2] != 4:
        raise ShapeError("entries of a frame target", targets.shape[1] * targets.shape[2], 16)
    twist_targets(poses, twists, dt, targets)
    return ik_step_targets(q, qdot_prev, fb, ib, targets, offsets, x)


# -- the entry point of IKSolver.solve_twists -----------------------------------


@_jit
def ik_solve_twists(q, qdot_prev, fb, ib, poses, twists, x):  # type: ignore[no-untyped-def]
    """:func:`ik_step_twists` with dt, the k frame tasks' record offsets and their twist
    targets (k, 4, 4) (written here, read by the tasks) read from the buffers (IK_FLOATS'
    ``dt``, IK_INTS' ``frame_tasks``, ``offsets_at`` and ``targets_at``): three array
    arguments less to pass from Python."""
    k = carve(ib, _FRAME_TASKS, 0, 0)  # the head's scalars sit before any sized field
    oa = carve(ib, _OFFSETS_AT, 0, 0)
    ta = carve(ib, _TARGETS_AT, 0, 0)
    targets = fb[ta : ta + 16 * k].reshape((k, 4, 4))
    return ik_step_twists(q, qdot_prev, fb, ib, poses, twists, carve(fb, _DT, 0, 0),
                          ib[oa : oa + k], targets, x)  # fmt: skip
