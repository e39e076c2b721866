"""The compiled trial loop of the reaching benchmark."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..control import kernels as CK
from ..kinematics import kernels as K

ARRIVED = 0
FAILED = 1
MISSED = 2


@nb.njit(cache=True, nogil=True)
def servo_error(Te, Tg, e):  # type: ignore[no-untyped-def]
    """e = [t; rpy] of E = Te^-1 Tg, in the end-effector frame (ZYX roll-pitch-yaw)."""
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


@nb.njit(cache=True, nogil=True)
def box_qp(H, f, lo, hi, x):  # type: ignore[no-untyped-def]
    """min 1/2 x'Hx + f'x subject to lo <= x <= hi (H positive definite), by active sets.

    Returns the number of iterations used. n is small (the joints of an arm).
    """
    n = f.shape[0]
    state = np.zeros(n, dtype=np.int64)  # 0 free, -1 at lo, +1 at hi
    for it in range(4 * n + 10):
        # solve for the free variables with the others at their bounds
        free = np.empty(n, dtype=np.int64)
        nf = 0
        for i in range(n):
            if state[i] == 0:
                free[nf] = i
                nf += 1
            else:
                x[i] = lo[i] if state[i] < 0 else hi[i]
        if nf > 0:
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
            if K.cholesky(A, L):  # H is positive definite (lambda > 0)
                K.cho_solve_columns(L, b)
            else:  # not reached with the benchmark's gains; a diagonal step keeps it finite
                for a in range(nf):
                    b[a, 0] /= max(A[a, a], 1e-300)
            worst = -1
            excess = 0.0
            for a in range(nf):
                i = free[a]
                x[i] = b[a, 0]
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
    for i in range(n):
        x[i] = min(max(x[i], lo[i]), hi[i])
    return 4 * n + 10


@nb.njit(cache=True, nogil=True)
def qp_velocity(q, nu, J, xi, X, lower, upper, vlim, params, err, qd):  # type: ignore[no-untyped-def]
    """The project's reaching law: a box-constrained least-squares step.

    min 1/2 |J q_dot - nu|^2 + lambda/2 |q_dot|^2 - k_w xi_N' q_dot  subject to
    velocity dampers on every joint near a limit (Faverjon & Tournassoud 1987):
    within ``rho_i`` of a limit the velocity towards it is bounded by
    xi_d (d - rho_s) / (rho_i - rho_s). params = [lambda, k_w, rho_i, rho_s, xi_d].
    xi_N = (I - J+ J) dw/dq is the manipulability gradient in the null space (X = (J+)^T),
    so that without active bounds the step is J# nu + (k_w / lambda) xi_N.

    With params[5] = beta0 > 0 the task term is weighted beta0 / err (err the servo
    error) and the whole gradient is used, as Haviland & Corke weight their slack:
    far from the goal w may pull the hand off its straight path, close to it the
    task dominates.
    """
    n = q.shape[0]
    beta = 1.0
    full = params.shape[0] > 5 and params[5] > 0.0
    if full:
        beta = params[5] / max(err, 1e-6)
    xin = np.empty(n)
    for i in range(n):
        xin[i] = xi[i]
    if not full:
        for a in range(X.shape[0]):
            s = 0.0
            for i in range(n):
                s += J[a, i] * xi[i]
            for i in range(n):
                xin[i] -= X[a, i] * s
    lam = params[0]
    kw = params[1]
    rho_i = params[2]
    rho_s = params[3]
    xid = params[4]
    H = np.empty((n, n))
    f = np.empty(n)
    lo = np.empty(n)
    hi = np.empty(n)
    for i in range(n):
        for j in range(n):
            s = 0.0
            for r in range(6):
                s += J[r, i] * J[r, j]
            H[i, j] = beta * s + (lam if i == j else 0.0)
        s = 0.0
        for r in range(6):
            s += J[r, i] * nu[r]
        f[i] = -(beta * s + kw * xin[i])
        vmax = vlim[i] if math.isfinite(vlim[i]) else 1e3
        lo[i] = -vmax
        hi[i] = vmax
        d_lo = q[i] - lower[i]
        d_hi = upper[i] - q[i]
        if d_lo < rho_i:
            lo[i] = max(lo[i], -xid * (d_lo - rho_s) / (rho_i - rho_s))
        if d_hi < rho_i:
            hi[i] = min(hi[i], xid * (d_hi - rho_s) / (rho_i - rho_s))
        if lo[i] > hi[i]:
            mid = 0.5 * (lo[i] + hi[i])
            lo[i] = mid
            hi[i] = mid
    box_qp(H, f, lo, hi, qd)


@nb.njit(cache=True, nogil=True)
def run_trial(  # type: ignore[no-untyped-def]
    q0, Tg, fb, ib, sc, lower, upper, vlim, params, dt, max_steps, gain, threshold, w_out
):
    """One reaching trial; returns (outcome, steps taken).

    Explicit Euler with step dt, q clamped to the limits after every step;
    failed when a joint reaches or passes its limit or the step is not finite;
    arrived when sum |e| < threshold. w_out[k] is w at the k-th configuration.
    The law is the fused plan's (fb, ib, sc) when ``params`` is empty, else
    :func:`qp_velocity` with those parameters (the plan then gives J and dw/dq).
    """
    n, m, _, _, _, _ = K.chain_views(fb, ib)
    q = q0.copy()
    qd = np.empty(n)
    tmp = np.empty(n)
    e = np.empty(6)
    nu = np.zeros(6)
    qp = params.shape[0] > 0
    frames, J, _, _, X, _, xi, _, _, _, _, info = CK.unpack_scratch(sc, n, m)
    for k in range(max_steps + 1):
        CK.step_packed(q, Tg, nu, fb, ib, sc, tmp)  # kinematics, w and dw/dq at q (nu = 0)
        Te = frames[n]
        servo_error(Te, Tg, e)
        w_out[k] = info[CK.INFO_W]
        s = 0.0
        for a in range(6):
            s += abs(e[a])
        if s < threshold:
            return ARRIVED, k
        if k == max_steps:
            return MISSED, k
        # nu in the base frame: gain [R t; R rpy]
        for a in range(3):
            nu[a] = gain * (Te[a, 0] * e[0] + Te[a, 1] * e[1] + Te[a, 2] * e[2])
            nu[3 + a] = gain * (Te[a, 0] * e[3] + Te[a, 1] * e[4] + Te[a, 2] * e[5])
        if qp:
            qp_velocity(q, nu, J, xi, X, lower, upper, vlim, params, s, qd)
        else:
            CK.step_packed(q, Tg, nu, fb, ib, sc, qd)
        for a in range(6):
            nu[a] = 0.0
        failed = False
        for i in range(n):
            if not math.isfinite(qd[i]):
                return FAILED, k
            q[i] += dt * qd[i]
            if q[i] <= lower[i] or q[i] >= upper[i]:
                failed = True
            q[i] = min(max(q[i], lower[i]), upper[i])
        if failed:
            w_out[k + 1] = math.nan
            return FAILED, k + 1
    return MISSED, max_steps
