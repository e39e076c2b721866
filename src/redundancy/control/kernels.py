"""The fused control step (numba): from q and the task command to q_dot in one call.

One call does forward kinematics, the Jacobian, w and its gradient (5.2),
the (optionally damped) pseudo-inverse, the task-error feedback (6.4), the
built-in criteria's gradient, the paper's k1 rate limit and the null-space
term of (4.8). Nothing in it allocates except the SVD fallback near a
singularity.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np
from numba import types as nbt
from numba.extending import overload

from ..errors import ShapeError
from ..kinematics.kernels import (
    cho_solve_columns,
    cholesky,
    contract_hessian,
    forward,
    jacobian,
    svd_rows,
    w_scratch,
    weighted_inverse,
)
from ..kinematics.layout import carve, carve_readonly
from .buffers import INFO, PLAN_FLOATS, PLAN_INTS, STEP_SCRATCH, STEP_STATE

_jit = nb.njit(cache=True, nogil=True, fastmath=False)

# indices into the float64 ``info`` vector the step fills (see control.buffers.INFO)
INFO_W = INFO["w"].index()  # manipulability w of the task Jacobian
INFO_P = INFO["p"].index()  # value of the built-in criteria
INFO_K1 = INFO["k1"].index()  # k1 actually used (after the rate limit)
INFO_NULL = INFO["null"].index()  # ||q_dot_0||, the null-space joint speed
INFO_SIGMA_MIN = INFO["sigma_min"].index()  # smallest singular value (damping on, else -1)
INFO_DAMPING = INFO["damping"].index()  # lambda^2 used (0 when undamped)
INFO_SIZE = INFO.size(0, 0)


@_jit
def rotation_error(R, Rd, out):  # type: ignore[no-untyped-def]
    """Rotation vector phi of E = R Rd^T (so omega = -k phi turns R towards Rd)."""
    e = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            e[a, b] = R[a, 0] * Rd[b, 0] + R[a, 1] * Rd[b, 1] + R[a, 2] * Rd[b, 2]
    tr = e[0, 0] + e[1, 1] + e[2, 2]
    c = max(-1.0, min(1.0, 0.5 * (tr - 1.0)))
    vx = 0.5 * (e[2, 1] - e[1, 2])
    vy = 0.5 * (e[0, 2] - e[2, 0])
    vz = 0.5 * (e[1, 0] - e[0, 1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    theta = math.atan2(s, c)
    if s > 1e-6:
        f = theta / s
        out[0] = f * vx
        out[1] = f * vy
        out[2] = f * vz
    elif c > 0.0:
        out[0] = vx
        out[1] = vy
        out[2] = vz
    else:
        # near pi: axis from the symmetric part, sign from the skew part
        ax = math.sqrt(max(0.0, 0.5 * (e[0, 0] + 1.0)))
        ay = math.sqrt(max(0.0, 0.5 * (e[1, 1] + 1.0)))
        az = math.sqrt(max(0.0, 0.5 * (e[2, 2] + 1.0)))
        if ax >= ay and ax >= az:
            ay = math.copysign(ay, e[0, 1] + e[1, 0])
            az = math.copysign(az, e[0, 2] + e[2, 0])
        elif ay >= az:
            ax = math.copysign(ax, e[0, 1] + e[1, 0])
            az = math.copysign(az, e[1, 2] + e[2, 1])
        else:
            ax = math.copysign(ax, e[0, 2] + e[2, 0])
            ay = math.copysign(ay, e[1, 2] + e[2, 1])
        out[0] = theta * ax
        out[1] = theta * ay
        out[2] = theta * az


@_jit
def task_error(frames, T_ref, e6):  # type: ignore[no-untyped-def]
    """e6 = [p - p_ref; phi(R R_ref^T)] of the tool frame against T_ref."""
    n = frames.shape[0] - 1
    for a in range(3):
        e6[a] = frames[n, a, 3] - T_ref[a, 3]
    rotation_error(frames[n, :3, :3], T_ref[:3, :3], e6[3:])


@nb.njit(cache=True, nogil=True, inline="never", fastmath=False)
def damped_inverse(J, rows, G, L, X, B, U, S, damp_eps, damp_lmax2, info):  # type: ignore[no-untyped-def]
    """X = (J_t J_t^T + lambda^2 I)^-1 J_t with lambda^2 from the smallest singular value."""
    m = rows.shape[0]
    n = J.shape[1]
    for a in range(m):
        for i in range(n):
            B[a, i] = J[rows[a], i]
    svd_rows(B, U, S)
    smin = S[0]
    for k in range(m):
        smin = min(smin, S[k])
    info[INFO_SIGMA_MIN] = smin
    if smin < damp_eps:
        lam2 = damp_lmax2 * (1.0 - (smin / damp_eps) ** 2)
        info[INFO_DAMPING] = lam2
        for a in range(m):
            for b in range(m):
                s = 0.0
                for i in range(n):
                    s += J[rows[a], i] * J[rows[b], i]
                G[a, b] = s + (lam2 if a == b else 0.0)
        cholesky(G, L)
        for a in range(m):
            for i in range(n):
                X[a, i] = J[rows[a], i]
        cho_solve_columns(L, X)


# -- what the step can check in nanoseconds ----------------------------------
# The fast path skips the validation of values, never of sizes: a q, pose or
# velocity of the wrong size would make the kernels read and write outside their
# buffers. Dtype and rank are decided when numba types the call (no run-time
# cost); the lengths are four integer comparisons.


_NOT_FLOAT64 = (
    "step: q (n,), pose (4, 4), velocity (6,) and q_dot (n,) must be float64 arrays "
    "(Controller.velocity takes any numbers)"
)


def require_float64(a: object, ndim: int) -> None:
    """ShapeError unless ``a`` is a float64 array of rank ``ndim`` (1 or 2)."""
    if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == ndim):
        raise ShapeError(_NOT_FLOAT64)


@overload(require_float64)
def _require_float64_compiled(a, ndim):  # type: ignore[no-untyped-def]
    # decided when numba types the call: nothing is left of it in a float64 step
    ok = isinstance(a, nbt.Array) and a.dtype == nbt.float64
    rank = getattr(ndim, "literal_value", None)
    if ok and (rank is None or a.ndim == rank):
        return lambda a, ndim: None

    def refuse(a, ndim):  # type: ignore[no-untyped-def]
        raise ShapeError(_NOT_FLOAT64)

    return refuse


@_jit
def check_step_arrays(q, T_ref, v_ref, qdot, n):  # type: ignore[no-untyped-def]
    """ShapeError unless q and qdot are (n,), T_ref (4, 4) and v_ref (6,) float64 arrays."""
    require_float64(q, 1)
    require_float64(T_ref, 2)
    require_float64(v_ref, 1)
    require_float64(qdot, 1)
    if q.shape[0] != n:
        raise ShapeError("q values", q.shape[0], n)
    if v_ref.shape[0] != 6:
        raise ShapeError("velocity values", v_ref.shape[0], 6)
    if T_ref.shape[0] != 4:
        raise ShapeError("pose rows", T_ref.shape[0], 4)
    if T_ref.shape[1] != 4:
        raise ShapeError("pose columns", T_ref.shape[1], 4)
    if qdot.shape[0] != n:
        raise ShapeError("q_dot values", qdot.shape[0], n)


# -- the packed entry point -------------------------------------------------
# A Python call into numba costs about 0.1 us per array argument, so the fused
# step takes its fixed data in two flat buffers laid out by ``PLAN_FLOATS`` and
# ``PLAN_INTS`` and its scratch in ``STEP_SCRATCH`` (control.buffers).

# the fields the compiled side carves (names, not offsets)
_N = PLAN_INTS["n"].key
_M = PLAN_INTS["m"].key
_TYPES = PLAN_INTS["types"].key
_ROWS = PLAN_INTS["rows"].key
_PARENTS = PLAN_FLOATS["parents"].key
_AXES = PLAN_FLOATS["axes"].key
_FRAMES = STEP_SCRATCH["frames"].key
_J = STEP_SCRATCH["J"].key
_G = STEP_SCRATCH["G"].key
_L = STEP_SCRATCH["L"].key
_X = STEP_SCRATCH["X"].key
_Y = STEP_SCRATCH["Y"].key
_H1 = PLAN_FLOATS["h1"].key
_H2 = PLAN_FLOATS["h2"].key
_Q_R = PLAN_FLOATS["q_r"].key
_MID = PLAN_FLOATS["mid"].key
_INV_RANGE2 = PLAN_FLOATS["inv_range2"].key
_XI_EXTRA = PLAN_FLOATS["xi_extra"].key
_K1 = PLAN_FLOATS["k1"].key
_C_W = PLAN_FLOATS["c_w"].key
_C_L = PLAN_FLOATS["c_l"].key
_RATE_CAP = PLAN_FLOATS["rate_cap"].key
_DAMP_EPS = PLAN_FLOATS["damp_eps"].key
_DAMP_LMAX2 = PLAN_FLOATS["damp_lmax2"].key
_C_B = PLAN_FLOATS["c_b"].key
_ACC_ON = PLAN_FLOATS["acc_on"].key
_ACC_DV = PLAN_FLOATS["acc_dv"].key
_ACC_PREV = PLAN_FLOATS["acc_prev"].key
_XI = STEP_SCRATCH["xi"].key
_E6 = STEP_SCRATCH["e6"].key
_B = STEP_SCRATCH["B"].key
_U = STEP_SCRATCH["U"].key
_S = STEP_SCRATCH["S"].key
_INFO = STEP_SCRATCH["info"].key
_ST_FLOATS = STEP_STATE["floats"].key
_ST_SCRATCH = STEP_STATE["scratch"].key
_ST_QDOT = STEP_STATE["qdot"].key


def plan_sizes(n: int, m: int) -> tuple[int, int, int]:
    """Lengths of the float, int and scratch buffers for n joints and m task rows."""
    return PLAN_FLOATS.size(n, m), PLAN_INTS.size(n, m), STEP_SCRATCH.size(n, m)


def unpack_scratch(sc: np.ndarray, n: int, m: int) -> tuple[np.ndarray, ...]:
    """The ``STEP_SCRATCH`` views: frames, J, G, L, X, Y, xi, e6, B, U, S, info.

    NumPy views (holding ``sc``) from Python; borrowed views inside a kernel, where the
    same body is compiled (as :func:`~redundancy.kinematics.kernels.chain_views`)."""
    frames, J, G, L, X, Y = w_scratch(sc, n, m)
    return (
        frames, J, G, L, X, Y,
        carve(sc, _XI, n, m),
        carve(sc, _E6, n, m),
        carve(sc, _B, n, m),
        carve(sc, _U, n, m),
        carve(sc, _S, n, m),
        carve(sc, _INFO, n, m),
    )  # fmt: skip


@overload(unpack_scratch)
def _unpack_scratch_compiled(sc: np.ndarray, n: int, m: int) -> Any:
    return unpack_scratch


@_jit
def kinematic_state(q, T_ref, fb, ib, sc):  # type: ignore[no-untyped-def]
    """One step's kinematic state into the scratch ``sc``, computed once for every term
    that reads it: the frames, J, w (``info``), X = (J_t^+)^T (damped near a singularity
    when damping is on), the task error e6 where feedback is on, and, when k1 > 0, the
    built-in criteria's gradient xi and value p (``info``). No q_dot: the fused step
    (:func:`step_packed`) and the box-QP step each build theirs from this state.

    Unchecked: the caller has checked the sizes (:func:`check_step_arrays`).
    """
    # every view carved here, not through a helper returning a tuple of views: a returned
    # tuple's reference counting cost 0.22 us a step, direct views cost nothing
    n = carve(ib, _N, 0, 0)
    m = carve(ib, _M, 0, 0)
    parents = carve_readonly(fb, _PARENTS, n, m)
    axes = carve_readonly(fb, _AXES, n, m)
    types = carve(ib, _TYPES, n, m)
    rows = carve(ib, _ROWS, n, m)
    h1 = carve(fb, _H1, n, m)
    h2 = carve(fb, _H2, n, m)
    q_r = carve(fb, _Q_R, n, m)
    mid = carve(fb, _MID, n, m)
    inv_range2 = carve(fb, _INV_RANGE2, n, m)
    xi_extra = carve(fb, _XI_EXTRA, n, m)
    k1 = carve(fb, _K1, n, m)
    c_w = carve(fb, _C_W, n, m)
    c_l = carve(fb, _C_L, n, m)
    damp_eps = carve(fb, _DAMP_EPS, n, m)
    damp_lmax2 = carve(fb, _DAMP_LMAX2, n, m)
    c_b = carve(fb, _C_B, n, m)
    frames = carve(sc, _FRAMES, n, m)
    J = carve(sc, _J, n, m)
    G = carve(sc, _G, n, m)
    L = carve(sc, _L, n, m)
    X = carve(sc, _X, n, m)
    Y = carve(sc, _Y, n, m)
    xi = carve(sc, _XI, n, m)
    e6 = carve(sc, _E6, n, m)
    B = carve(sc, _B, n, m)
    U = carve(sc, _U, n, m)
    S = carve(sc, _S, n, m)
    info = carve(sc, _INFO, n, m)
    forward(q, parents, axes, types, frames)
    jacobian(frames, axes, types, J)
    # w, Y = w G^-1 J_t (for the gradient), X = G^-1 J_t (= J_t^+ transposed)
    w, _ok = weighted_inverse(J, rows, G, L, X, Y)
    info[INFO_W] = w
    info[INFO_SIGMA_MIN] = -1.0
    info[INFO_DAMPING] = 0.0
    # task command v = v_ref - H1 e (6.4)
    need_err = False
    for a in range(m):
        if h1[rows[a]] != 0.0:
            need_err = True
    if need_err:
        task_error(frames, T_ref, e6)
    # damped least squares near a singularity: X = (G + lambda^2 I)^-1 J_t
    if damp_eps > 0.0:
        damped_inverse(J, rows, G, L, X, B, U, S, damp_eps, damp_lmax2, info)
    # criterion gradient xi
    p = 0.0
    use_null = k1 > 0.0
    if use_null:
        if c_w != 0.0:
            contract_hessian(J, types, Y, xi)
            for i in range(n):
                xi[i] *= c_w
            p += c_w * w
        else:
            for i in range(n):
                xi[i] = 0.0
        for i in range(n):
            d = q[i] - q_r[i]
            xi[i] += -h2[i] * d + xi_extra[i]
            p -= 0.5 * h2[i] * d * d
            if c_l != 0.0:
                dl = q[i] - mid[i]
                xi[i] -= c_l * dl * inv_range2[i] / n
                p -= 0.5 * c_l * dl * dl * inv_range2[i] / n
            if c_b != 0.0 and inv_range2[i] > 0.0:
                d = q[i] - mid[i]
                h = 0.25 / inv_range2[i]  # (r / 2)^2
                gap = max(h - d * d, 1e-12 * h)  # (q - lo)(hi - q)
                xi[i] -= c_b * h * 2.0 * d / (gap * gap)
                p -= c_b * h / gap
    info[INFO_P] = p


@_jit
def step_packed(q, T_ref, v_ref, fb, ib, sc, qdot):  # type: ignore[no-untyped-def]
    """One step of (4.8) with feedback (6.4): q_dot = J# v + k1 (I - J# J) xi.

    The data sit in the buffers of :func:`pack_plan`: ``fb`` holds the chain's
    float arrays, the gains and the scalars, ``ib`` the sizes, joint types and
    task rows, ``sc`` the scratch and ``info``. One function, not a wrapper
    around a kernel with every array as an argument: passing some thirty
    arrays between compiled functions cost about 0.25 us a step.

    Args (as carved from the buffers):
        q: (n,) joint values.
        parents, axes, types, rows: the chain (see :class:`Chain`).
        T_ref: (4, 4) desired tool pose at this instant (6.4); used only where h1 > 0.
        v_ref: (6,) desired tool velocity [m/s, rad/s]; the task uses v_ref[rows].
        h1: (6,) feedback gains of (6.4) per component [1/s].
        k1: gain of the null-space term [> 0], 0 for the pseudo-inverse law (5.3).
        c_w: weight of the manipulability criterion (5.2).
        h2, q_r: (n,) weights and taught posture of p = -1/2 (q - q_r)^T H2 (q - q_r) (6.1).
        c_l: weight of the joint-limit criterion p = -1/2 sum ((q - mid) / range)^2 / n.
        c_b: weight of the joint-limit barrier p = -sum (r^2/4) / ((q - lo)(hi - q)).
        mid, inv_range2: (n,) limit mid-points and 1 / range^2 (0 for unlimited joints).
        xi_extra: (n,) gradient of further criteria computed outside.
        rate_cap: k3 q_dot_H of the paper's k1 limit, or <= 0 for none.
        damp_eps, damp_lmax2: damped least squares; lambda^2 = lmax2 (1 - (sigma_min /
            eps)^2) when sigma_min < eps, else 0. eps <= 0 turns damping off.
        frames, J, G, L, X, Y, xi, e6, B, U, S: scratch, shapes (n+1,4,4), (6,n),
            (m,m), (m,m), (m,n), (6,n), (n,), (6,), (m,n), (m,m), (m,).
        info: (INFO_SIZE,) receives w, p, k1 used, ||q_dot_0||, sigma_min, lambda^2.
        qdot: (n,) output joint velocity.
    """
    n = carve(ib, _N, 0, 0)
    m = carve(ib, _M, 0, 0)
    check_step_arrays(q, T_ref, v_ref, qdot, n)
    kinematic_state(q, T_ref, fb, ib, sc)
    rows = carve(ib, _ROWS, n, m)
    h1 = carve(fb, _H1, n, m)
    k1 = carve(fb, _K1, n, m)
    rate_cap = carve(fb, _RATE_CAP, n, m)
    J = carve(sc, _J, n, m)
    G = carve(sc, _G, n, m)
    X = carve(sc, _X, n, m)
    xi = carve(sc, _XI, n, m)
    e6 = carve(sc, _E6, n, m)
    info = carve(sc, _INFO, n, m)
    use_null = k1 > 0.0
    # s = v - k1 J_t xi ; q_dot = X^T s + k1 xi  (J# = X^T)
    # null-space term alone: q_dot_0 = k1 (xi - X^T J_t xi)
    null2 = 0.0
    k1_used = k1
    if use_null:
        # Jt xi
        for a in range(m):
            s = 0.0
            for i in range(n):
                s += J[rows[a], i] * xi[i]
            e6_tmp = s
            G[a, 0] = e6_tmp  # reuse G's first column as scratch for J_t xi
        for i in range(n):
            s = xi[i]
            for a in range(m):
                s -= X[a, i] * G[a, 0]
            qdot[i] = s  # (I - J# J) xi
            null2 += s * s
        nn = math.sqrt(null2)
        if rate_cap > 0.0 and k1 * nn > rate_cap:
            k1_used = rate_cap / nn
        for i in range(n):
            qdot[i] *= k1_used
        info[INFO_NULL] = k1_used * nn
    else:
        for i in range(n):
            qdot[i] = 0.0
        info[INFO_NULL] = 0.0
    info[INFO_K1] = k1_used if use_null else 0.0
    for a in range(m):
        r = rows[a]
        v = v_ref[r]
        if h1[r] != 0.0:
            v -= h1[r] * e6[r]
        for i in range(n):
            qdot[i] += X[a, i] * v


@_jit
def scale_change(qdot, prev, dv):  # type: ignore[no-untyped-def]
    """q_dot <- q_dot_prev + s (q_dot - q_dot_prev), s in (0, 1] the largest with every
    |change_i| <= dv_i: the change scaled uniformly so the worst joint meets its bound
    (its direction kept). A non-finite q_dot is left as it is."""
    n = qdot.shape[0]
    s = 1.0
    for i in range(n):
        d = abs(qdot[i] - prev[i])
        if d > dv[i]:
            s = min(s, dv[i] / d)
    if s < 1.0:
        for i in range(n):
            qdot[i] = prev[i] + s * (qdot[i] - prev[i])


@_jit
def limit_change(fb, ib, qdot):  # type: ignore[no-untyped-def]
    """The acceleration bound of a closed-form step (``acc_*`` of ``PLAN_FLOATS``): when
    on, :func:`scale_change` against q_dot_prev, which then becomes this q_dot."""
    n = carve(ib, _N, 0, 0)
    m = carve(ib, _M, 0, 0)
    if carve(fb, _ACC_ON, n, m) != 0.0:
        prev = carve(fb, _ACC_PREV, n, m)
        scale_change(qdot, prev, carve(fb, _ACC_DV, n, m))
        for i in range(n):
            prev[i] = qdot[i]


@_jit
def step_state(q, T_ref, v_ref, st, ib):  # type: ignore[no-untyped-def]
    """:func:`step_packed` with the floats, scratch and q_dot in one ``STEP_STATE`` buffer
    ``st``: the entry point of a Python call (five arrays to unbox, not seven). The
    acceleration bound applies (:func:`limit_change`)."""
    n = carve(ib, _N, 0, 0)
    m = carve(ib, _M, 0, 0)
    fb = carve(st, _ST_FLOATS, n, m)
    qdot = carve(st, _ST_QDOT, n, m)
    step_packed(q, T_ref, v_ref, fb, ib, carve(st, _ST_SCRATCH, n, m), qdot)
    limit_change(fb, ib, qdot)


def pack_plan(
    parents: np.ndarray,
    axes: np.ndarray,
    types: np.ndarray,
    rows: np.ndarray,
    h1: np.ndarray,
    h2: np.ndarray,
    q_r: np.ndarray,
    mid: np.ndarray,
    inv_range2: np.ndarray,
    k1: float,
    c_w: float,
    c_l: float,
    rate_cap: float,
    damp_eps: float,
    damp_lmax2: float,
    c_b: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(float buffer, int buffer, scratch) for :func:`step_packed`.

    The float buffer's ``xi_extra`` field is where criteria computed in Python
    add their gradient (:func:`xi_extra_slice`).
    """
    n = axes.shape[0]
    m = rows.shape[0]
    fb = PLAN_FLOATS.pack(
        n, m, parents=parents, axes=axes, h1=h1, h2=h2, q_r=q_r, mid=mid,
        inv_range2=inv_range2, k1=k1, c_w=c_w, c_l=c_l, rate_cap=rate_cap,
        damp_eps=damp_eps, damp_lmax2=damp_lmax2, c_b=c_b,
    )  # fmt: skip
    ib = PLAN_INTS.pack(n, m, n=n, m=m, types=types, rows=rows)
    return fb, ib, np.zeros(STEP_SCRATCH.size(n, m))


def pack_state(fb: np.ndarray, n: int, m: int) -> np.ndarray:
    """A ``STEP_STATE`` buffer holding the float buffer ``fb`` of :func:`pack_plan`."""
    st = np.zeros(STEP_STATE.size(n, m))
    st[STEP_STATE["floats"].slice(n, m)] = fb
    return st


def state_views(st: np.ndarray, n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(floats, scratch, qdot): Python-side views into a ``STEP_STATE`` buffer."""
    return (
        STEP_STATE.view(st, "floats", n, m),
        STEP_STATE.view(st, "scratch", n, m),
        STEP_STATE.view(st, "qdot", n, m),
    )


def scratch_view(sc: np.ndarray, name: str, n: int, m: int) -> np.ndarray:
    """A Python-side view of the ``STEP_SCRATCH`` field ``name`` of ``sc`` (J, X, xi, ...);
    InputError, listing the fields, for an unknown name."""
    out: np.ndarray = STEP_SCRATCH.view(sc, name, n, m)
    return out


def acceleration_views(fb: np.ndarray, n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(acc_on (1,), acc_dv (n,), acc_prev (n,)): Python-side views of a float buffer's
    acceleration bound (``PLAN_FLOATS``)."""
    return (
        PLAN_FLOATS.view(fb, "acc_on", n, m),
        PLAN_FLOATS.view(fb, "acc_dv", n, m),
        PLAN_FLOATS.view(fb, "acc_prev", n, m),
    )


def xi_extra_slice(n: int) -> slice:
    """Where ``xi_extra`` sits in the float buffer."""
    return PLAN_FLOATS["xi_extra"].slice(n, 0)


def info_slice(n: int, m: int) -> slice:
    """Where ``info`` sits in the scratch buffer."""
    return STEP_SCRATCH["info"].slice(n, m)


def frames_slice(n: int) -> slice:
    """Where the frames (n + 1, 4, 4) sit in the scratch buffer."""
    return STEP_SCRATCH["frames"].slice(n, 0)


def e6_slice(n: int, m: int) -> slice:
    """Where the task error (6,) sits in the scratch buffer."""
    return STEP_SCRATCH["e6"].slice(n, m)
