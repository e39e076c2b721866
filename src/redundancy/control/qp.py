"""Constrained laws: the redundancy resolved by a quadratic program at every step.

The QP law (after Faverjon & Tournassoud 1987 and Kanoun, Lamiraux & Wieber 2011)::

    minimise   1/2 beta |J q_dot - nu|^2 + 1/2 lambda |q_dot|^2 - k_w xi_g^T q_dot
    subject to lo_i(q) <= q_dot_i <= hi_i(q)                    (joint dampers, velocity limits)
               |q_dot_i - q_dot_prev_i| <= a_max_i dt          (when the acceleration bound is on)
               -n_k^T J_k q_dot <= xi_o (d_k - d_s) / (d_i - d_s) (each link-obstacle pair, d_k < d_i)
               J q_dot = nu                                     (only with task="equality")

with nu = r_dot* - H1 (r - r*) the task command of (6.4), xi the criterion's
gradient (dw/dq (5.2) for ``qp-manipulability``) and the velocity dampers

    lo_i = max(-qdot_max_i, -xi_d (q_i - lower_i - rho_s) / (rho_i - rho_s))  within rho_i of lower_i,
    hi_i = min(+qdot_max_i, +xi_d (upper_i - q_i - rho_s) / (rho_i - rho_s))  within rho_i of upper_i,

so a joint slows down as it nears a limit and stops ``rho_s`` short of it
(qdot_max_i is the joint's velocity limit, ``free_speed`` where it has none).

The task weight: with ``task_weight`` beta0 > 0, beta = beta0 / sum|e| (e the pose
error against the reference pose, [t; rpy] in the tool frame for a 6-D task), and
xi_g = xi: far from the goal the criterion may bend the path, near it the task
dominates (Haviland & Corke weight their task slack the same way). With beta0 = 0,
beta = 1 and xi_g = (I - J+ J) xi, the null-space part: without an active bound the
step is then J# nu + (k_w / lambda) (I - J+ J) xi, a damped (4.8).

The weighted task is the same problem as an equality task with a slack
delta = nu - J q_dot weighted beta. When the task is weighted and there are no
obstacles, the QP has bounds only, and a compiled active-set solver
(:mod:`redundancy.control.qp_kernels`) steps it: the law then has a
:attr:`~QPLaw.plan`. Otherwise the QP goes to a QP library through qpsolvers
(daqp by default).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from numba.core.errors import TypingError

from ..errors import InputError, NumericalError
from ..geometry.shapes import Obstacle
from ..robot import Robot
from . import qp_kernels as QK
from .base import ControlInfo, Controller, check_step_inputs
from .buffers import BOX_QP_GAINS
from .criteria import Criterion, Manipulability, point_jacobian
from .kinematic_step import KinematicStep
from .plan import BOX_QP, CompiledPlan, plan_step

if TYPE_CHECKING:
    from ..geometry.clearance import Clearance as ClearancePair

__all__ = [
    "TASK_MODES",
    "QPLaw",
    "QPParameters",
    "QPProblem",
    "clearance_damper_rows",
    "obstacle_rows",
    "solve_box_qp",
]

TASK_MODES = ("weighted", "equality")


@dataclass(frozen=True)
class QPParameters:
    """The gains of :class:`QPLaw` (defaults: ``qp-manipulability``'s).

    The defaults were chosen for the reaching benchmark on 600 trials of seed 1
    (most arrivals with no failure, then the highest mean w), checked on 2,000
    trials of seed 2 and then run once on seed 0.

    Attributes:
        damping: lambda, the weight of 1/2 |q_dot|^2 [> 0].
        gradient_gain: k_w, the weight of the criterion's gradient [>= 0].
        influence: rho_i, distance from a joint limit where its damper starts [rad or m].
        stop: rho_s, distance from the limit where the joint stops [rad or m], < influence.
        damper_gain: xi_d, the damper's speed scale [rad/s or m/s] (> 0).
        task_weight: beta0 of beta = beta0 / sum|e|; 0 for beta = 1 with the gradient
            projected on the null space.
        task: ``"weighted"`` (a least-squares task, i.e. a slack weighted beta) or
            ``"equality"`` (J q_dot = nu exactly; infeasible with active bounds raises).
        obstacle_influence: d_i, clearance where an obstacle constraint starts [m].
        obstacle_stop: d_s, the clearance kept from every obstacle [m].
        obstacle_gain: xi_o, the approach speed scale [m/s].
        free_speed: the velocity bound of a joint that has no velocity limit [rad/s or m/s].
    """

    damping: float = 0.01
    gradient_gain: float = 5.0
    influence: float = 0.7
    stop: float = 0.01
    damper_gain: float = 2.0
    task_weight: float = 5.0
    task: str = "weighted"
    obstacle_influence: float = 0.2
    obstacle_stop: float = 0.02
    obstacle_gain: float = 0.5
    free_speed: float = 2.0

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "task":
                continue
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise InputError(
                    f"QP parameter {f.name} must be a finite number >= 0, got {value!r}"
                )
        if self.task not in TASK_MODES:
            raise InputError(f"QP task mode {self.task!r} is not one of {', '.join(TASK_MODES)}")
        if not self.damping > 0:
            raise InputError(
                f"QP damping must be > 0 (it keeps the QP strictly convex), got {self.damping}"
            )
        if not self.free_speed > 0:
            raise InputError(f"QP free_speed must be > 0, got {self.free_speed}")
        if not (self.stop < self.influence and self.damper_gain > 0):
            raise InputError(
                f"QP dampers need stop < influence and damper_gain > 0, got stop {self.stop}, "
                f"influence {self.influence}, damper_gain {self.damper_gain}"
            )
        if not self.obstacle_stop < self.obstacle_influence:
            raise InputError(
                f"QP obstacle_stop {self.obstacle_stop} must be < obstacle_influence "
                f"{self.obstacle_influence}"
            )

    def scalars(self) -> tuple[float, ...]:
        """The law vector's scalars, in the order of :data:`~redundancy.control.buffers.BOX_QP_GAINS`."""
        return tuple(float(getattr(self, name)) for name in BOX_QP_GAINS)


@dataclass(frozen=True, eq=False)
class QPProblem:
    """min 1/2 x^T P x + c^T x subject to G x <= h, A x = b, lb <= x <= ub (None: absent).

    Shapes: P (n, n), c (n,), G (k, n), h (k,), A (m, n), b (m,), lb, ub (n,).
    """

    P: np.ndarray
    c: np.ndarray
    G: np.ndarray | None
    h: np.ndarray | None
    A: np.ndarray | None
    b: np.ndarray | None
    lb: np.ndarray
    ub: np.ndarray

    def solve(self, solver: str = "daqp") -> np.ndarray | None:
        """The minimiser by qpsolvers' ``solver``, or None when it finds none."""
        import qpsolvers

        x = qpsolvers.solve_qp(self.P, self.c, self.G, self.h, self.A, self.b, self.lb, self.ub,
                               solver=solver)  # fmt: skip
        return None if x is None else np.asarray(x, dtype=float)

    def objective(self, x: npt.ArrayLike) -> float:
        """1/2 x^T P x + c^T x."""
        v = np.asarray(x, dtype=float)
        return float(0.5 * v @ self.P @ v + self.c @ v)


def solve_box_qp(
    H: npt.ArrayLike, f: npt.ArrayLike, lower: npt.ArrayLike, upper: npt.ArrayLike
) -> np.ndarray:
    """x (n,) minimising 1/2 x^T H x + f^T x subject to lower <= x <= upper.

    The compiled active-set solver of the QP law's fast path (H positive definite).
    """
    Hm = np.ascontiguousarray(H, dtype=float)
    fv, lo, hi = (np.ascontiguousarray(a, dtype=float).reshape(-1) for a in (f, lower, upper))
    n = fv.shape[0]
    if Hm.shape != (n, n) or lo.shape != (n,) or hi.shape != (n,):
        raise InputError(f"box QP needs H (n, n), f, lower, upper (n,); got {Hm.shape}, n = {n}")
    x = np.zeros(n)
    QK.box_qp(Hm, fv, lo, hi, x)
    return x


def obstacle_rows(
    robot: Robot,
    frames: np.ndarray,
    J: np.ndarray,
    obstacles: Sequence[Obstacle],
    params: QPParameters,
    mode: str = "capsules",
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The QP law's obstacle rows G q_dot <= h: for each link-obstacle pair with clearance
    d < d_i, ``-n^T J_p q_dot <= xi_o (d - d_s) / (d_i - d_s)`` (n (3,) the unit normal
    from the obstacle, J_p (3, n) the witness point's position Jacobian; d_i, d_s, xi_o
    [m, m, m/s] are ``params``' obstacle_influence, obstacle_stop, obstacle_gain).

    Args:
        frames: (n + 1, 4, 4) the joint frames at q; J: (6, n) the tool's full Jacobian.
        mode: the links' shapes, ``"capsules"`` or ``"exact"``.

    Returns:
        G (k, n) and h (k,), or (None, None) where no pair is within d_i.
    """
    from ..geometry.clearance import clearances

    found = clearances(robot, frames, obstacles, mode)
    return clearance_damper_rows(
        found, params, lambda cl: point_jacobian(robot, frames, J, cl.frame, cl.point_link)
    )


def clearance_damper_rows(
    found: Iterable[ClearancePair],
    params: QPParameters,
    point_jacobian_of: Callable[[ClearancePair], np.ndarray],
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The rows of :func:`obstacle_rows` for the link-obstacle pairs ``found``, each
    pair's witness-point Jacobian (3, n) given by ``point_jacobian_of(pair)``: for each
    pair with d < d_i, ``-n^T J_p q_dot <= xi_o (d - d_s) / (d_i - d_s)``.

    Returns:
        G (k, n) and h (k,), or (None, None) where no pair is within d_i.
    """
    pr = params
    rows, rhs = [], []
    for cl in found:
        if cl.distance >= pr.obstacle_influence:
            continue
        Jp = point_jacobian_of(cl)
        rows.append(-(cl.normal @ Jp))
        rhs.append(pr.obstacle_gain * (cl.distance - pr.obstacle_stop)
                   / (pr.obstacle_influence - pr.obstacle_stop))  # fmt: skip
    if not rows:
        return None, None
    return np.array(rows), np.array(rhs)


class QPLaw(Controller):
    """The constrained law of the module docstring.

    Args:
        robot: the robot (its task, joint limits and velocity limits).
        criterion: p whose gradient xi the law follows (default the manipulability w).
        params: the gains (:class:`QPParameters`).
        feedback: H1 of (6.4) per task component (one value or m), or None.
        obstacles: obstacles kept at ``obstacle_stop`` from the robot's link geometry.
        clearance_mode: the links' shapes for the obstacle rows: ``"capsules"`` (the
            default, alias ``"fast"``: the enclosing capsules, compiled) or ``"exact"``
            (URDF primitives and mesh hulls through coal; the rows' Jacobians at coal's
            witness points).
        solver: the qpsolvers back-end for the general problem (default ``"daqp"``).
        compiled: use the compiled box QP when the problem has bounds only (the default);
            False always goes through the QP library (for tests and comparisons).
    """

    name = "qp"

    def __init__(
        self,
        robot: Robot,
        criterion: Criterion | None = None,
        params: QPParameters | None = None,
        *,
        feedback: float | npt.ArrayLike | None = None,
        obstacles: Sequence[Obstacle] = (),
        solver: str = "daqp",
        compiled: bool = True,
        clearance_mode: str = "capsules",
    ) -> None:
        from ..geometry.clearance import check_mode

        self.robot = robot
        self.clearance_mode = check_mode(clearance_mode)
        if self.clearance_mode == "exact":
            from ..geometry.exact import require

            require()
        self.params = params if params is not None else QPParameters()
        self.criterion = criterion if criterion is not None else Manipulability()
        self.obstacles = tuple(obstacles)
        if self.obstacles and not robot.geometry:
            raise InputError(f"robot {robot.name!r} has no link geometry for obstacle constraints")
        self.solver = solver
        # one step's kinematics (J, J+, w, xi) shared by the terms; the plan steps its buffers
        self._kin = KinematicStep(robot, self.criterion, feedback)
        c = robot.chain
        law = QK.pack_law(
            BOX_QP, self.params.scalars(), np.asarray(robot.lower, float),
            np.asarray(robot.upper, float), np.asarray(robot.velocity_limits, float),
        )  # fmt: skip
        self._law = law
        self._use_plan = (
            compiled and self._kin.fused and not self.obstacles and self.params.task == "weighted"
        )
        self._bind()
        if self._compiled is None:  # the QP goes to the library: its solver must be there
            import qpsolvers

            if solver not in qpsolvers.available_solvers:
                raise InputError(
                    f"QP solver {solver!r} is not installed; installed: "
                    f"{', '.join(qpsolvers.available_solvers)}"
                )
        self._rows = np.asarray(robot.task.rows, dtype=np.int64)
        self._qdot = np.empty(c.n)
        self._lo = np.empty(c.n)
        self._hi = np.empty(c.n)
        self._e6 = np.zeros(6)
        self._null = 0.0
        self._geo = None

    _VIEWS = ("_compiled",)  # the box-QP plan steps the kinematic state's buffers

    def _bind(self) -> None:
        k = self._kin
        self._compiled: CompiledPlan | None = None
        if self._use_plan:
            self._compiled = CompiledPlan(k.floats, k.ints, k.scratch, self._law, k.n, k.m)

    def _acceleration_buffer(self) -> np.ndarray | None:
        # the compiled plan reads the bound from the kinematic state's floats; the library
        # path keeps its own
        return self._kin.floats if self._use_plan else None

    @property
    def plan(self) -> CompiledPlan | None:
        """The compiled box-QP plan, or None when the QP needs the library."""
        return self._compiled

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        p = self._compiled
        if p is not None:
            try:
                plan_step(q, pose, velocity, p.floats, p.ints, p.scratch, p.law, self._qdot)
            except TypingError:  # numba could not type the arguments (a list, a 2-D q)
                check_step_inputs(self.robot.n, q, pose, velocity)
                raise
            return self._qdot
        check_step_inputs(self.robot.n, q, pose, velocity)
        return self._solve(q, pose, velocity)

    def problem(self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray) -> QPProblem:
        """The QP of one step at q (unchecked inputs, as :meth:`step`)."""
        kin = self._kin
        kin.compute(q, pose)
        n = self.robot.n
        rows = self._rows
        frames, J, X, xi, e6 = kin.frames, kin.J, kin.X, kin.xi, kin.e6
        h1 = kin.h1
        nu = np.array(velocity, dtype=float)
        nu[rows] -= h1[rows] * e6[rows]
        Jt = J[rows]
        pr = self.params
        beta0 = pr.task_weight
        if beta0 > 0:
            err = float(QK.pose_error_sum(frames, pose, rows, self._e6))
            beta = beta0 / max(err, 1e-6)
            xg = xi.copy()
        else:
            beta = 1.0
            xg = xi - X.T @ (Jt @ xi)
        QK.joint_bounds(q, self._law, self._lo, self._hi)
        self._acceleration_box(self._lo, self._hi)
        equality = pr.task == "equality"
        P = pr.damping * np.eye(n) + (0.0 if equality else beta) * (Jt.T @ Jt)
        c = -(pr.gradient_gain * xg) - (0.0 if equality else beta) * (Jt.T @ nu[rows])
        G, h = self._obstacle_rows(frames, J)
        return QPProblem(P=P, c=c, G=G, h=h, A=Jt.copy() if equality else None,
                         b=nu[rows].copy() if equality else None, lb=self._lo.copy(),
                         ub=self._hi.copy())  # fmt: skip

    def _obstacle_rows(
        self, frames: np.ndarray, J: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        if not self.obstacles:
            return None, None
        return obstacle_rows(self.robot, frames, J, self.obstacles, self.params,
                             self.clearance_mode)  # fmt: skip

    def _solve(self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        x = self.problem(q, pose, velocity).solve(self.solver)
        if x is None or not np.all(np.isfinite(x)):
            raise NumericalError(
                f"{self.name}: the QP has no solution at q = {np.asarray(q).tolist()} "
                f"(solver {self.solver}; an equality task may conflict with the joint dampers)"
            )
        self._qdot[:] = x
        self._step_done(self._qdot)
        kin = self._kin
        J, X = kin.J, kin.X
        Jt = J[self._rows]
        self._null = float(np.linalg.norm(x - X.T @ (Jt @ x)))
        return self._qdot

    @property
    def info(self) -> ControlInfo:
        if self._compiled is not None:
            return self._kin.step_info
        return self._kin.info(k1=self.params.gradient_gain, null_speed=self._null)

    @property
    def tool_frame(self) -> np.ndarray:
        """(4, 4) tool pose computed by the last step."""
        return self._kin.frames[-1]
