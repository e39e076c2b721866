"""Compiled kernels of the weighted-task QP law (the fast path of :class:`~redundancy.control.qp.QPLaw`).

When the task is weighted (not an equality) and the only constraints are bounds
on each joint's velocity (velocity dampers at the position limits and the
velocity limits), the QP of :mod:`redundancy.control.qp` is a box-constrained
least-squares problem, solved here by a small primal active-set method.
``tests/test_controller_system.py`` holds it against a QP library on random problems.

The law's data sit in the plan's ``law`` vector, laid out by
:data:`redundancy.control.buffers.BOX_QP_LAW` (:func:`pack_law` writes it).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..kinematics import kernels as K
from ..kinematics.layout import at, carve
from . import kernels as CK
from .buffers import BOX_QP_GAINS, BOX_QP_LAW, PLAN_FLOATS, POSTURE_QP_LAW

_jit = nb.njit(cache=True, nogil=True, fastmath=False)

# the law vector of a box-QP plan: laid out by control.buffers.BOX_QP_LAW
LAW_FIELDS = BOX_QP_LAW.names
L_DAMPING = BOX_QP_LAW["damping"].index()
L_GRADIENT_GAIN = BOX_QP_LAW["gradient_gain"].index()
L_INFLUENCE = BOX_QP_LAW["influence"].index()
L_STOP = BOX_QP_LAW["stop"].index()
L_DAMPER_GAIN = BOX_QP_LAW["damper_gain"].index()
L_TASK_WEIGHT = BOX_QP_LAW["task_weight"].index()
L_FREE_SPEED = BOX_QP_LAW["free_speed"].index()
_LOWER = BOX_QP_LAW["lower"].key
_UPPER = BOX_QP_LAW["upper"].key
_VLIM = BOX_QP_LAW["vlim"].key
_H1 = PLAN_FLOATS["h1"].key
_ACC_ON = PLAN_FLOATS["acc_on"].key
_ACC_DV = PLAN_FLOATS["acc_dv"].key
_ACC_PREV = PLAN_FLOATS["acc_prev"].key
# a law with the posture term of qp_velocity: BOX_QP_LAW, then posture_gain and q_goal (n,)
_POSTURE_GAIN = POSTURE_QP_LAW["posture_gain"].key
_Q_GOAL = POSTURE_QP_LAW["q_goal"].key
_POSTURE_SIZE = POSTURE_QP_LAW.total.coeffs


def pack_law(
    kind: int,
    scalars: tuple[float, ...],
    lower: np.ndarray,
    upper: np.ndarray,
    vlim: np.ndarray,
) -> np.ndarray:
    """The law vector (``BOX_QP_LAW``): kind, the gains of ``BOX_QP_GAINS`` (damping,
    gradient_gain, influence, stop, damper_gain, task_weight, free_speed), lower (n),
    upper (n), velocity limits (n)."""
    names = BOX_QP_GAINS
    n = np.asarray(lower).shape[0]
    return BOX_QP_LAW.pack(
        n, 0, kind=float(kind), lower=lower, upper=upper, vlim=vlim,
        **dict(zip(names, scalars, strict=True)),
    )  # fmt: skip


def with_posture(law: np.ndarray, gain: float, q_goal: np.ndarray) -> np.ndarray:
    """The box-QP ``law`` extended by the posture term 1/2 k_p |q_dot - (q_g - q)|^2 of
    :func:`qp_velocity` (``POSTURE_QP_LAW``): k_p = ``gain`` [1/s], q_g = ``q_goal`` (n,)."""
    n = np.asarray(q_goal).shape[0]
    return POSTURE_QP_LAW.pack(n, 0, **BOX_QP_LAW.views(law, n, 0), posture_gain=float(gain),
                               q_goal=q_goal)  # fmt: skip


@_jit
def servo_error(Te, Tg, e):  # type: ignore[no-untyped-def]
    """e = [t; rpy] of E = Te^-1 Tg, in the end-effector frame (ZYX roll-pitch-yaw).

    The pose error of Haviland & Corke's servo (and of the reaching benchmark).
    """
    R = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            R[a, b] = Te[0, a] * Tg[0, b] + Te[1, a] * Tg[1, b] + Te[2, a] * Tg[2, b]
    for a in range(3):
        e[a] = (Te[0, a] * (Tg[0, 3] - Te[0, 3]) + Te[1, a] * (Tg[1, 3] - Te[1, 3])
                + Te[2, a] * (Tg[2, 3] - Te[2, 3]))  # fmt: skip
    # R = Rz(yaw) Ry(pitch) Rx(roll)
    e[3] = math.atan2(R[2, 1], R[2, 2])
    e[4] = math.atan2(-R[2, 0], math.sqrt(R[2, 1] ** 2 + R[2, 2] ** 2))
    e[5] = math.atan2(R[1, 0], R[0, 0])


@_jit
def spd_factor(A, L):  # type: ignore[no-untyped-def]
    """Cholesky factor of a symmetric positive definite A in the layout of
    :func:`~redundancy.kinematics.kernels.cholesky` (1 / l_aa on the diagonal), with no
    relative pivot test; False if a pivot is not positive."""
    m = A.shape[0]
    for a in range(m):
        for b in range(a + 1):
            s = A[a, b]
            for k in range(b):
                s -= L[a, k] * L[b, k]
            if a == b:
                if not s > 0.0:
                    return False
                L[a, a] = 1.0 / math.sqrt(s)
            else:
                L[a, b] = s * L[b, b]
    return True


@_jit
def solve_free(H, f, state, x):  # type: ignore[no-untyped-def]
    """x_F = -H_FF^-1 (f_F + H_FB x_B) on the free variables F (state 0), the others at x.

    Returns False when H_FF is not positive definite (x_F then from the diagonal only).
    """
    n = f.shape[0]
    free = np.empty(n, dtype=np.int64)
    nf = 0
    for i in range(n):
        if state[i] == 0:
            free[nf] = i
            nf += 1
    if nf == 0:
        return True
    A = np.empty((nf, nf))
    L = np.zeros((nf, nf))
    b = np.empty((nf, 1))
    for a in range(nf):
        ia = free[a]
        s = -f[ia]
        for j in range(n):
            if state[j] != 0:
                s -= H[ia, j] * x[j]
        b[a, 0] = s
        for c in range(nf):
            A[a, c] = H[ia, free[c]]
    # H is positive definite (damping > 0) but may be ill-conditioned (a task weight of
    # 5e6 against a damping of 0.01): past the kinematics' relative pivot test, factor
    # it with positive pivots only
    ok = K.cholesky(A, L) or spd_factor(A, L)
    if ok:
        K.cho_solve_columns(L, b)
    else:  # H not positive definite (not reached with damping > 0): stay finite
        for a in range(nf):
            b[a, 0] /= max(A[a, a], 1e-300)
    for a in range(nf):
        x[free[a]] = b[a, 0]
    return ok


@_jit
def box_qp_feasible(H, f, lo, hi, x):  # type: ignore[no-untyped-def]
    """The box QP of :func:`box_qp` by the primal active-set method with feasible iterates
    (Nocedal & Wright 2006, Algorithm 16.3): from x clipped into the box, step towards the
    minimiser on the current face as far as the bounds allow, fix the blocking bound, and
    free the bound whose multiplier is most negative once a face's minimiser is reached.
    The objective falls at every step, so no working set comes back and the method ends
    (at most 2^n faces; a few n in practice). Returns the iterations used.
    """
    n = f.shape[0]
    state = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if x[i] <= lo[i]:
            x[i] = lo[i]
            state[i] = -1
        elif x[i] >= hi[i]:
            x[i] = hi[i]
            state[i] = 1
    xn = np.empty(n)
    g = np.empty(n)
    cap = 50 * n + 50
    for it in range(cap):
        for i in range(n):
            xn[i] = x[i]
        solve_free(H, f, state, xn)
        alpha = 1.0
        block = -1
        for i in range(n):
            if state[i] != 0:
                continue
            p = xn[i] - x[i]
            if p < 0.0 and xn[i] < lo[i]:
                a = (lo[i] - x[i]) / p
                if a < alpha:
                    alpha, block = a, i
            elif p > 0.0 and xn[i] > hi[i]:
                a = (hi[i] - x[i]) / p
                if a < alpha:
                    alpha, block = a, i
        for i in range(n):
            if state[i] == 0:
                x[i] += alpha * (xn[i] - x[i])
        if block >= 0:
            if xn[block] < lo[block]:
                x[block] = lo[block]
                state[block] = -1
            else:
                x[block] = hi[block]
                state[block] = 1
            continue
        # x minimises on this face: free the bound with the most negative multiplier
        scale = 0.0
        for i in range(n):
            s = f[i]
            for j in range(n):
                s += H[i, j] * x[j]
            g[i] = s
            scale = max(scale, abs(f[i]), abs(s - f[i]))
        tol = 1e-13 * max(scale, 1.0)
        release = -1
        best = tol
        for i in range(n):
            if state[i] < 0 and -g[i] > best:
                best = -g[i]
                release = i
            elif state[i] > 0 and g[i] > best:
                best = g[i]
                release = i
        if release < 0:
            return it + 1
        state[release] = 0
    for i in range(n):
        x[i] = min(max(x[i], lo[i]), hi[i])
    return cap


@_jit
def box_qp(H, f, lo, hi, x):  # type: ignore[no-untyped-def]
    """min 1/2 x'Hx + f'x subject to lo <= x <= hi (H positive definite), by active sets.

    Adds the worst-violated bound or frees one with a wrong-signed multiplier, one at a
    time, solving on the free variables; on the QP law's ill-conditioned H this can cycle,
    and when it has not ended after 4 n + 10 iterations :func:`box_qp_feasible` solves the
    problem from its last point instead (so a result is always the minimiser).
    Returns the number of iterations used. n is small (the joints of an arm).
    """
    n = f.shape[0]
    state = np.zeros(n, dtype=np.int64)  # 0 free, -1 at lo, +1 at hi
    for it in range(4 * n + 10):
        # solve for the free variables with the others at their bounds
        nf = 0
        for i in range(n):
            if state[i] == 0:
                nf += 1
            else:
                x[i] = lo[i] if state[i] < 0 else hi[i]
        if nf > 0:
            solve_free(H, f, state, x)
            worst = -1
            excess = 0.0
            for i in range(n):
                if state[i] != 0:
                    continue
                over = max(lo[i] - x[i], x[i] - hi[i])
                if over > excess:
                    excess = over
                    worst = i
            if worst >= 0:
                state[worst] = -1 if x[worst] < lo[worst] else 1
                continue
        # release a bound whose multiplier has the wrong sign
        release = -1
        best = 0.0
        for i in range(n):
            if state[i] == 0:
                continue
            g = f[i]
            for j in range(n):
                g += H[i, j] * x[j]
            if state[i] < 0 and g < -best:
                best = -g
                release = i
            elif state[i] > 0 and g > best:
                best = g
                release = i
        if release < 0:
            return it + 1
        state[release] = 0
    return 4 * n + 10 + box_qp_feasible(H, f, lo, hi, x)


@_jit
def joint_bounds(q, law, lo, hi):  # type: ignore[no-untyped-def]
    """Velocity bounds lo <= q_dot <= hi: the velocity limits (``free_speed`` for a joint
    without one), and within ``influence``
    of a position limit the damper xi_d (d - stop) / (influence - stop) (Faverjon &
    Tournassoud 1987), d the distance to that limit [rad or m]."""
    n = q.shape[0]
    rho_i = law[L_INFLUENCE]
    rho_s = law[L_STOP]
    xid = law[L_DAMPER_GAIN]
    lower_all = carve(law, _LOWER, n, 0)
    upper_all = carve(law, _UPPER, n, 0)
    vlim = carve(law, _VLIM, n, 0)
    for i in range(n):
        lower = lower_all[i]
        upper = upper_all[i]
        v = vlim[i]
        vmax = v if math.isfinite(v) else law[L_FREE_SPEED]
        lo[i] = -vmax
        hi[i] = vmax
        d_lo = q[i] - lower
        d_hi = upper - q[i]
        if d_lo < rho_i:
            lo[i] = max(lo[i], -xid * (d_lo - rho_s) / (rho_i - rho_s))
        if d_hi < rho_i:
            hi[i] = min(hi[i], xid * (d_hi - rho_s) / (rho_i - rho_s))
        if lo[i] > hi[i]:
            mid = 0.5 * (lo[i] + hi[i])
            lo[i] = mid
            hi[i] = mid


@_jit
def acceleration_box(lo, hi, prev, dv):  # type: ignore[no-untyped-def]
    """Intersect the rate box lo <= q_dot <= hi with |q_dot - q_dot_prev| <= dv (dv = a_max
    dt). Where the two do not meet (a joint moving faster than a damper or a velocity limit
    now allows, more than it can brake in one step), the acceleration bound wins: it is
    physical, the joint cannot stop sooner. q_dot_i is then pinned to the end of
    [prev_i - dv_i, prev_i + dv_i] nearest the rate box (braking as hard as allowed)."""
    n = lo.shape[0]
    for i in range(n):
        a = prev[i] - dv[i]
        b = prev[i] + dv[i]
        if hi[i] < a:
            lo[i] = a
            hi[i] = a
        elif lo[i] > b:
            lo[i] = b
            hi[i] = b
        else:
            lo[i] = max(lo[i], a)
            hi[i] = min(hi[i], b)


@_jit
def qp_velocity(q, nu, J, rows, xi, X, law, err, qd):  # type: ignore[no-untyped-def]
    """:func:`qp_velocity_bounded` without an acceleration bound."""
    e = np.empty(0)
    qp_velocity_bounded(q, nu, J, rows, xi, X, law, err, False, e, e, qd)


@_jit
def qp_velocity_bounded(q, nu, J, rows, xi, X, law, err, acc_on, prev, dv, qd):  # type: ignore[no-untyped-def]
    """The weighted-task QP with bounds: the step of :class:`~redundancy.control.qp.QPLaw`.

    min 1/2 beta |J_t q_dot - nu_t|^2 + 1/2 lambda |q_dot|^2 - k_w xi_g' q_dot
    subject to :func:`joint_bounds`. With task_weight beta0 > 0 the task is weighted
    beta = beta0 / max(err, 1e-6) (err the pose error, as Haviland & Corke weight their
    slack) and xi_g = xi, the whole criterion gradient: far from the goal the criterion
    may pull the hand off its straight path, close to it the task dominates. With
    beta0 = 0, beta = 1 and xi_g = (I - J+ J) xi (X = (J_t^+)^T), so that with no active
    bound the step is J# nu + (k_w / lambda) xi_g.

    A law vector extended by :func:`with_posture` adds 1/2 k_p |q_dot - (q_g - q)|^2:
    the joints are also drawn towards a goal posture q_g at the rate k_p [1/s].

    With ``acc_on``, the box is intersected with |q_dot - prev| <= dv (prev, dv (n,);
    :func:`acceleration_box`).
    """
    n = q.shape[0]
    m = rows.shape[0]
    beta0 = law[L_TASK_WEIGHT]
    full = beta0 > 0.0
    beta = 1.0
    if full:
        beta = beta0 / max(err, 1e-6)
    xin = np.empty(n)
    for i in range(n):
        xin[i] = xi[i]
    if not full:
        for a in range(m):
            s = 0.0
            for i in range(n):
                s += J[rows[a], i] * xi[i]
            for i in range(n):
                xin[i] -= X[a, i] * s
    lam = law[L_DAMPING]
    kw = law[L_GRADIENT_GAIN]
    H = np.empty((n, n))
    f = np.empty(n)
    lo = np.empty(n)
    hi = np.empty(n)
    for i in range(n):
        for j in range(n):
            s = 0.0
            for a in range(m):
                r = rows[a]
                s += J[r, i] * J[r, j]
            H[i, j] = beta * s + (lam if i == j else 0.0)
        s = 0.0
        for a in range(m):
            r = rows[a]
            s += J[r, i] * nu[r]
        f[i] = -(beta * s + kw * xin[i])
    if law.shape[0] >= at(_POSTURE_SIZE, n, 0):
        kp = carve(law, _POSTURE_GAIN, n, 0)
        q_goal = carve(law, _Q_GOAL, n, 0)
        for i in range(n):
            H[i, i] += kp
            f[i] -= kp * (q_goal[i] - q[i])
    joint_bounds(q, law, lo, hi)
    if acc_on:
        acceleration_box(lo, hi, prev, dv)
    box_qp(H, f, lo, hi, qd)


@_jit
def pose_error_sum(frames, T_ref, rows, e6):  # type: ignore[no-untyped-def]
    """err of :func:`qp_velocity`: sum |e| of the servo error [t; rpy] for a 6-D task,
    else sum over the task rows of |[p - p*; phi]| (base frame)."""
    n = frames.shape[0] - 1
    m = rows.shape[0]
    s = 0.0
    if m == 6:
        e = np.empty(6)
        servo_error(frames[n], T_ref, e)
        for a in range(6):
            s += abs(e[a])
    else:
        CK.task_error(frames, T_ref, e6)
        for a in range(m):
            s += abs(e6[rows[a]])
    return s


@_jit
def box_qp_step(q, T_ref, v_ref, fb, ib, sc, law, qdot):  # type: ignore[no-untyped-def]
    """One step of the box-QP plan: the step's kinematic state
    (:func:`~redundancy.control.kernels.kinematic_state`: J, J+ and xi at q), then
    :func:`qp_velocity_bounded` with nu = v_ref - H1 e (6.4) and the float buffer's
    acceleration bound (q_dot_prev then becomes this q_dot)."""
    n, m, _, _, _, rows = K.chain_views(fb, ib)
    CK.check_step_arrays(q, T_ref, v_ref, qdot, n)
    CK.kinematic_state(q, T_ref, fb, ib, sc)  # J, X, xi, e6 at q: no q_dot of another law
    frames, J, _, _, X, _, xi, e6, _, _, _, info = CK.unpack_scratch(sc, n, m)
    h1 = carve(fb, _H1, n, m)
    nu = np.empty(6)
    for r in range(6):
        nu[r] = v_ref[r]
    for a in range(m):
        r = rows[a]
        if h1[r] != 0.0:
            nu[r] -= h1[r] * e6[r]
    err = 0.0
    if law[L_TASK_WEIGHT] > 0.0:
        err = pose_error_sum(frames, T_ref, rows, e6)
    acc_prev = carve(fb, _ACC_PREV, n, m)
    acc_on = carve(fb, _ACC_ON, n, m) != 0.0
    qp_velocity_bounded(q, nu, J, rows, xi, X, law, err, acc_on, acc_prev,
                        carve(fb, _ACC_DV, n, m), qdot)  # fmt: skip
    if acc_on:
        for i in range(n):
            acc_prev[i] = qdot[i]
    # info: the null-space speed of this q_dot, and the gradient gain in place of k1
    null2 = 0.0
    for i in range(n):
        s = qdot[i]
        for a in range(m):
            jq = 0.0
            for j in range(n):
                jq += J[rows[a], j] * qdot[j]
            s -= X[a, i] * jq
        null2 += s * s
    info[CK.INFO_NULL] = math.sqrt(null2)
    info[CK.INFO_K1] = law[L_GRADIENT_GAIN]
