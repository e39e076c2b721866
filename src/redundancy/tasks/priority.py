"""Strict priorities between levels of tasks: each level keeps the optimum of those above.

A hierarchy is a list of levels, each a list of tasks whose costs are added together
(weighted as in :func:`~redundancy.tasks.solve_ik`); level 1 comes first. Level k
minimises its own cost over what levels 1..k-1 leave free: among the q_dot that keep
every higher level at its optimum. What the last level leaves free goes to the smallest
|q_dot|. :func:`solve_hierarchy` solves it in two ways:

``method="qp"`` (lexicographic QPs; limits apply to every level). Level k's optimal set
is ``{x : A_k x = A_k x_k*}`` within the earlier ones' (for a least-squares cost
1/2 |A x - b|^2, A x is the same at every optimum even when the level is singular or
cannot be met), so after each level the solver keeps x = x_k* + Z_k u, Z_k an
orthonormal basis of what is left, and level k+1 is a QP in u under the limits
``G (x_k* + Z_k u) <= h``. Each level's QP is posed in the singular directions of its own
reduced rows (a diagonal Hessian), so a singular level costs nothing in accuracy: the
directions it does not see (singular value below ``rank_tolerance`` times its largest)
are passed down untouched. A criterion (a task giving only ``qp_terms``, such as
:class:`~redundancy.tasks.ManipulabilityTask`) enters by its curvature and its linear
term; give it a damping in the same level.

``method="nullspace"`` (Siciliano & Slotine 1991; every level an equality, no limits)::

    x_0 = 0,  N_0 = I
    x_k = x_{k-1} + (A_k N_{k-1})^+ (b_k - A_k x_{k-1})
    N_k = N_{k-1} - (A_k N_{k-1})^+ (A_k N_{k-1})

with ``b_k = -(alpha / dt) e_k``, both sides weighted by sqrt(W). With ``damping``
lambda > 0 the pseudo-inverse is the damped one, s / (s^2 + lambda^2) on each singular
value s, and the QP method's level costs get the same ``1/2 lambda^2 |z|^2``, so the two
methods agree (to 1e-9 in the tests) on problems without limits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NumericalError
from .base import Limit, Task
from .solve import build_qp
from .state import KinematicState

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["METHODS", "solve_hierarchy"]

METHODS = ("qp", "nullspace")
_FREE = 1e29  # build_qp's bounds at or beyond this are free (it uses 1e30)
_REG = 1e-12  # the curvature given to directions a level leaves free (QP method)


def _is_criterion(task: Task) -> bool:
    """Whether the task gives its cost by ``qp_terms`` instead of a residual (a task with
    a ``feedforward(state)`` method is the residual ``J x + (alpha / dt) e - f``)."""
    return type(task).qp_terms is not Task.qp_terms and not callable(
        getattr(task, "feedforward", None)
    )


def _residual_rows(state: KinematicState, task: Task, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A (k, n) and b (k,) of the task's cost 1/2 |A x - b|^2 = 1/2 |J x + (a/dt) e|_W^2."""
    name = type(task).__name__
    e = np.asarray(task.error(state), dtype=float).reshape(-1)
    J = np.asarray(task.jacobian(state), dtype=float)
    if J.shape != (e.shape[0], state.n):
        raise InputError(f"{name}: the Jacobian has shape {J.shape}, expected "
                         f"({e.shape[0]}, {state.n}) for an error of {e.shape[0]} rows")  # fmt: skip
    w = np.asarray(task.weight, dtype=float)
    if w.ndim == 1 and w.shape[0] != e.shape[0]:
        raise InputError(f"{name}: {w.shape[0]} weights for {e.shape[0]} error rows")
    if w.ndim > 1 or np.any(w < 0):
        raise InputError(f"{name}: a weight is a scalar or one number >= 0 per row")
    s = np.sqrt(np.broadcast_to(w, e.shape))
    A = s[:, None] * J
    b = -(task.gain / dt) * (s * e)
    ff = getattr(task, "feedforward", None)
    if callable(ff):
        f = np.asarray(ff(state), dtype=float).reshape(-1)
        if f.shape != e.shape:
            raise InputError(
                f"{name}: a feedforward of {f.shape[0]} rows for {e.shape[0]} error rows"
            )
        b = b + s * f
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        raise NumericalError(f"{name}: its error or Jacobian is not finite")
    return A, b


class _Level:
    """One level's cost 1/2 |A x - b|^2 + 1/2 x^T Hc x + cc^T x, built once."""

    def __init__(self, state: KinematicState, tasks: Sequence[Task], dt: float) -> None:
        n = state.n
        As, bs = [np.zeros((0, n))], [np.zeros(0)]
        self.Hc = np.zeros((n, n))
        self.cc = np.zeros(n)
        self.criterion = False
        for t in tasks:
            if _is_criterion(t):
                self.criterion = True
                Ht, ct = t.qp_terms(state, dt)
                ct = np.asarray(ct, dtype=float).reshape(-1)
                if ct.shape != (n,) or (Ht is not None and np.shape(Ht) != (n, n)):
                    raise InputError(f"{type(t).__name__}.qp_terms gives H (n, n) or None "
                                     f"and c (n,) with n = {n}")  # fmt: skip
                if Ht is not None:
                    self.Hc += np.asarray(Ht, dtype=float)
                self.cc += ct
            else:
                A, b = _residual_rows(state, t, dt)
                As.append(A)
                bs.append(b)
        if not (np.all(np.isfinite(self.Hc)) and np.all(np.isfinite(self.cc))):
            raise NumericalError("a criterion task's cost is not finite")
        self.A = np.concatenate(As)
        self.b = np.concatenate(bs)
        # the criteria's curvature as rows L with L^T L = Hc (Hc symmetric >= 0)
        if self.criterion and np.any(self.Hc):
            Hs = 0.5 * (self.Hc + self.Hc.T)
            lam, V = np.linalg.eigh(Hs)
            if lam[0] < -1e-9 * max(1.0, float(np.abs(lam).max())):
                raise InputError("a criterion task's H is not positive semi-definite")
            keep = lam > 1e-14 * max(1.0, float(lam.max()))
            self.L = np.sqrt(lam[keep])[:, None] * V[:, keep].T
        else:
            self.L = np.zeros((0, n))


def _rank(s: np.ndarray, tol: float) -> int:
    if s.size == 0 or not s[0] > 0:
        return 0
    return int(np.count_nonzero(s > tol * s[0]))


def _check(
    robot: Robot,
    q: npt.ArrayLike | KinematicState,
    levels: Sequence[Task | Sequence[Task]],
    limits: Sequence[Limit],
    dt: float,
    method: str,
    damping: float,
    rank_tolerance: float,
    qdot_prev: npt.ArrayLike | None,
) -> tuple[KinematicState, list[list[Task]]]:
    if method not in METHODS:
        raise InputError(f"unknown hierarchy method {method!r}; valid: {', '.join(METHODS)}")
    if not isinstance(dt, int | float) or not math.isfinite(dt) or not dt > 0:
        raise InputError(f"dt must be a finite number > 0 [s], got {dt!r}")
    if not isinstance(damping, int | float) or not math.isfinite(damping) or damping < 0:
        raise InputError(f"damping must be a finite number >= 0, got {damping!r}")
    if (not isinstance(rank_tolerance, int | float) or not math.isfinite(rank_tolerance)
            or not 0 < rank_tolerance < 1):  # fmt: skip
        raise InputError(f"rank_tolerance must be a number in (0, 1), got {rank_tolerance!r}")
    if isinstance(levels, Task) or not isinstance(levels, Sequence) or not levels:
        raise InputError("levels must be a non-empty list of levels, each a task or a list of "
                         "tasks (level 1 first)")  # fmt: skip
    out: list[list[Task]] = []
    for k, lev in enumerate(levels, start=1):
        tasks = [lev] if isinstance(lev, Task) else lev
        if not isinstance(tasks, Sequence) or not tasks:
            raise InputError(f"level {k} must be a task or a non-empty list of tasks, "
                             f"got {lev!r}")  # fmt: skip
        for t in tasks:
            if not isinstance(t, Task):
                raise InputError(f"level {k}: tasks must be Task instances, got "
                                 f"{type(t).__name__}")  # fmt: skip
            if method == "nullspace" and _is_criterion(t):
                raise InputError(f"level {k}: {type(t).__name__} is a criterion (it has no "
                                 "error and Jacobian); the null-space method takes tasks "
                                 "with both: use method='qp'")  # fmt: skip
        out.append(list(tasks))
    for lim in limits:
        if not isinstance(lim, Limit):
            raise InputError(f"limits must be Limit instances, got {type(lim).__name__}")
    if method == "nullspace" and limits:
        raise InputError("the null-space method solves equalities only: it takes no limits "
                         "(use method='qp' for limits)")  # fmt: skip
    if isinstance(q, KinematicState):
        if q.robot is not robot:
            raise InputError("the state was computed for another robot")
        if qdot_prev is not None:
            raise InputError("give qdot_prev to the KinematicState, not with a state")
        missing = [f for ts in out for t in ts for f in t.frames if f not in q.frames]
        missing += [f for lim in limits for f in lim.frames if f not in q.frames]
        if missing:
            raise InputError(
                f"the state does not hold frame(s) {', '.join(dict.fromkeys(missing))}"
            )
        return q, out
    frames = [f for ts in out for t in ts for f in t.frames] + [
        f for lim in limits for f in lim.frames
    ]
    return KinematicState(robot, q, frames, qdot_prev=qdot_prev), out


def solve_hierarchy(
    robot: Robot,
    q: npt.ArrayLike | KinematicState,
    levels: Sequence[Task | Sequence[Task]],
    limits: Sequence[Limit] = (),
    dt: float = 0.01,
    method: str = "qp",
    *,
    solver: str = "daqp",
    damping: float = 0.0,
    rank_tolerance: float = 1e-9,
    qdot_prev: npt.ArrayLike | None = None,
) -> np.ndarray:
    """The joint rates q_dot (n,) [rad/s or m/s] of one step with strict priorities.

    Args:
        robot: a serial chain or a tree.
        q: (n,) joint values, or a :class:`KinematicState` holding every named frame.
        levels: level 1 first; each a task or a list of tasks (their costs added, as in
            :func:`~redundancy.tasks.solve_ik`).
        limits: inequalities that hold at every level (``method="qp"`` only).
        dt: the step [s] (the tasks' gains are fractions of their error per step).
        method: ``"qp"`` (lexicographic QPs through qpsolvers' ``solver``) or
            ``"nullspace"`` (recursive null-space projection, equalities only).
        damping: lambda >= 0 of the damped least squares at every level (0: exact
            pseudo-inverses).
        rank_tolerance: a level's singular value below this times its largest is zero:
            the level leaves that direction to the levels below.
        qdot_prev: the previous step's q_dot (n,) for rate limits (default rest).

    Raises:
        InputError: bad levels, limits, numbers or method; a criterion task with the
            null-space method, or limits with it.
        NumericalError: the limits are infeasible (at level 1), a QP fails, or a term or
            the solution is not finite.
    """
    state, lvls = _check(robot, q, levels, limits, dt, method, damping, rank_tolerance,
                         qdot_prev)  # fmt: skip
    dt = float(dt)
    built = [_Level(state, ts, dt) for ts in lvls]
    if method == "nullspace":
        x = _nullspace(state.n, built, float(damping), float(rank_tolerance))
    else:
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise InputError(f"QP solver {solver!r} is not installed; available: "
                             f"{', '.join(qpsolvers.available_solvers)}")  # fmt: skip
        x = _lexicographic(state, built, limits, dt, solver, float(damping),
                           float(rank_tolerance))  # fmt: skip
    if x.shape != (robot.n,) or not np.all(np.isfinite(x)):
        raise NumericalError(f"robot {robot.name!r}: the hierarchy's solution is not finite")
    return x


def _nullspace(n: int, levels: list[_Level], damping: float, tol: float) -> np.ndarray:
    x = np.zeros(n)
    N = np.eye(n)
    lam2 = damping * damping
    for lev in levels:
        if lev.A.shape[0] == 0:
            continue
        AN = lev.A @ N
        U, s, Vt = np.linalg.svd(AN, full_matrices=False)
        r = _rank(s, tol)
        if r == 0:
            continue
        U, s, Vt = U[:, :r], s[:r], Vt[:r]
        x = x + Vt.T @ ((s / (s * s + lam2)) * (U.T @ (lev.b - lev.A @ x)))
        N = N - Vt.T @ Vt
    return x


def _inequalities(
    state: KinematicState, limits: Sequence[Limit], dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Every limit as rows G x <= h (bounds included), checked by build_qp."""
    n = state.n
    qp = build_qp(state, [], limits, dt)
    eye = np.eye(n)
    up, dn = qp.ub < _FREE, qp.lb > -_FREE
    Gs = [eye[up], -eye[dn]]
    hs = [qp.ub[up], -qp.lb[dn]]
    if qp.G is not None and qp.h is not None:
        Gs.append(qp.G)
        hs.append(qp.h)
    return np.concatenate(Gs), np.concatenate(hs)


def _solve_reduced(
    P: np.ndarray, c: np.ndarray, G: np.ndarray, h: np.ndarray, solver: str, what: str,
    robot_name: str,
) -> np.ndarray:  # fmt: skip
    """min 1/2 y^T diag(P) y + c^T y s.t. G y <= h (closed form without rows)."""
    if G.shape[0] == 0:
        return -c / P
    import qpsolvers

    # daqp's default primal tolerance (1e-6) shows on a level that is nearly a linear
    # program (a criterion's free directions): ask it for the limits to 1e-10
    if solver == "daqp":
        y = qpsolvers.solve_qp(np.diag(P), c, G, h, solver=solver, primal_tol=1e-10)
    else:
        y = qpsolvers.solve_qp(np.diag(P), c, G, h, solver=solver)
    if y is None:
        raise NumericalError(f"robot {robot_name!r}: the QP of {what} failed (solver {solver}): "
                             f"its {G.shape[0]} limit rows conflict")  # fmt: skip
    return np.asarray(y, dtype=float)


def _lexicographic(
    state: KinematicState, levels: list[_Level], limits: Sequence[Limit], dt: float,
    solver: str, damping: float, tol: float,
) -> np.ndarray:  # fmt: skip
    n = state.n
    name = state.robot.name
    G, h = _inequalities(state, limits, dt)
    x = np.zeros(n)
    Z = np.eye(n)
    lam2 = damping * damping
    free_reg = lam2 if lam2 > 0 else _REG

    def rows_in(Zy: np.ndarray, first: bool) -> tuple[np.ndarray, np.ndarray]:
        """The limits on y, x = x + Zy y; rows constant along Zy dropped. After level 1,
        x already meets them (to the solver's tolerance): the slack is never below 0."""
        Gy = G @ Zy
        hy = h - G @ x
        if not first:
            hy = np.maximum(hy, 0.0)
        live = np.linalg.norm(Gy, axis=1) > 1e-12 * max(1.0, float(np.abs(G).max(initial=0)))
        if first and np.any(hy[~live] < -1e-9):
            raise NumericalError(f"robot {name!r}: the limits are infeasible at q_dot = 0 "
                                 "along directions nothing can move")  # fmt: skip
        return Gy[live], hy[live]

    for k, lev in enumerate(levels, start=1):
        p = Z.shape[1]
        if p == 0:
            break
        B = np.concatenate([lev.A @ Z, lev.L @ Z])
        g = Z.T @ (lev.A.T @ (lev.A @ x - lev.b) + lev.Hc @ x + lev.cc)
        _, s, Vt = (
            np.linalg.svd(B, full_matrices=True) if B.shape[0] else (None, np.zeros(0), np.eye(p))
        )
        r = _rank(s, tol)
        V = Vt.T  # (p, p): y = V^T z
        cy = V.T @ g
        P = np.full(p, free_reg)
        P[:r] = s[:r] ** 2 + lam2
        # the free directions see no curvature: only a criterion's linear term acts there
        cfree = V[:, r:].T @ (Z.T @ lev.cc)
        cy[r:] = cfree
        Gy, hy = rows_in(Z @ V, k == 1)
        if lam2 == 0 and Gy.shape[0] == 0 and np.any(cfree):
            raise InputError(f"level {k} has a linear cost (a criterion) in directions with no "
                             "curvature and no limit: its step is unbounded; add a "
                             "DampingTask to the level, or give damping")  # fmt: skip
        y = _solve_reduced(P, cy, Gy, hy, solver, f"level {k}", name)
        x = x + Z @ (V @ y)
        # what is left: the free directions, less the criterion's linear direction there
        Vf = V[:, r:]
        nc = float(np.linalg.norm(cfree))
        if nc > tol * max(1.0, float(np.linalg.norm(cy))) and Vf.shape[1]:
            d = cfree / nc
            Q, _ = np.linalg.qr(np.concatenate([d[:, None], np.eye(d.shape[0])], axis=1))
            Vf = Vf @ Q[:, 1 : d.shape[0]]
        Z = Z @ Vf
    if Z.shape[1]:
        # what every level leaves free: the smallest |q_dot|
        Gy, hy = rows_in(Z, len(levels) == 0)
        u = _solve_reduced(np.ones(Z.shape[1]), Z.T @ x, Gy, hy, solver, "the last freedom", name)
        x = x + Z @ u
    return x
