"""Every registered law is a composition of tasks and limits (issue 21).

A :class:`Composition` is one law's step written with the :mod:`redundancy.tasks` package
alone, and the registry builds each law *from* its composition:
:meth:`Composition.law` makes the compiled fast path (a fused kernel or a compiled QP
plan) from the composition's own fields (criterion, k1, feedback, damping, rate limit,
gains), so that a law cannot drift from its definition; every controller that
:func:`~redundancy.control.make_controller` returns holds it as ``.composition``. At each
step a composition sets the tool's frame task from the reference and solves

- for the gradient-projection family ((5.3), (4.8), (6.3) with (6.4)), the null-space
  hierarchy::

      level 1: FrameTrackTask(tool, r*, r_dot*, gain = H1 dt)    r_dot*_M = r_dot* - H1 (r - r*)  (6.4)
      level 2: CriterionTask(p, k1)                               k1 (I - J^+ J) xi               (4.8)

  ((5.3) without level 2; (6.3) with the taught posture). With damped least squares
  (:class:`~redundancy.control.base.Damping`, lambda^2 from the smallest singular value of
  J) the law is q_dot = k1 xi + J# (r_dot*_M - J k1 xi), J# = J^T (J J^T + lambda^2 I)^-1,
  the minimiser of |J q_dot - r_dot*_M|^2 + lambda^2 |q_dot - k1 xi|^2: level 1 then also
  holds ``CriterionTask(p, k1, weight=lambda^2)`` (for (5.3), solve_hierarchy's own
  ``damping=lambda``). The paper's rate limit on k1
  (:class:`~redundancy.control.base.RateLimit`) sets the criterion task's k1 each step to
  min(k1, k3 q_dot_H / |(I - J# J) xi|);
- for ``qp-manipulability`` and the QP laws, one weighted QP of the tool's FrameTrackTask
  (weight beta0 / sum|e|, e the servo error), the criterion's linear cost (a
  ManipulabilityTask for w, a :class:`~redundancy.tasks.GradientTask` for any other, both
  weighted k_w), a DampingTask, the joint dampers (JointPositionLimit), the VelocityLimit
  and, with obstacles, the QP law's clearance rows (:class:`ClearanceRows`);
- for ``mmc`` (Haviland & Corke 2020), one weighted QP of the tool's FrameTrackTask on
  nu with the weight 1 / sum|e| (their slack delta = nu - J q_dot, whose cost
  1/2 |delta|^2 / e is this task's), a ManipulabilityTask (weight 1), a DampingTask
  (0.01) and their joint dampers (0.9 rad, 0.05 rad, gain 1 rad/s);
- for ``qp-lookahead``, a composition with a plan: :meth:`Composition.prepare` (or the
  ``prepare`` of the law made from it) plans with the composition's
  :class:`~redundancy.control.planner.GoalPlanner` (the look-ahead with the reactive QP,
  then the goal posture q_g; no law is built), and the step is the QP composition with
  the reactive gains, or with the posture gains plus a PostureTask(q_g, gain dt, weight
  k_p), the term 1/2 k_p |q_dot - (q_g - q)|^2;
- for ``tasks-manipulability``, its own tasks: a FrameTask on the servo's target, a
  ManipulabilityTask, the solver's damping, JointPositionLimit and VelocityLimit.

``tests/test_tasks_laws.py`` steps every registered law beside its composition (to 1e-9
on the null-space laws, 1e-8 on the QP). The laws run fused compiled kernels, 100x and
more faster than these Python compositions; a composition is the definition that a
reader can take apart and extend.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..kinematics import forward_kinematics
from ..kinematics import jacobian as tool_jacobian
from ..robot import Robot
from ..tasks.base import Limit
from .base import Controller, Damping, RateLimit, gains6, positive_number
from .criteria import Criterion, Manipulability
from .mmc import ZERO_ERROR, MMCParameters
from .planner import POSTURE, REACTIVE, GoalPlan, GoalPlanner, LookaheadParameters
from .qp import QPParameters, clearance_damper_rows
from .tasks_law import TasksParameters

if TYPE_CHECKING:
    from ..tasks import KinematicState, Task
    from .settings import ReachSettings

__all__ = [
    "ClearanceRows",
    "Composition",
    "LawMaker",
    "LookaheadPlan",
    "lookahead_composition",
    "mmc_composition",
    "null_space_composition",
    "qp_composition",
    "tasks_composition",
]

#: the two ways a composition is solved
METHODS = ("nullspace", "weighted")

#: the weighted compositions' gains: the QP laws', MMC's, qp-lookahead's, tasks-manipulability's
Gains = QPParameters | MMCParameters | LookaheadParameters | TasksParameters

LawMaker = Callable[["Composition"], Controller]
"""composition -> its compiled law: what :meth:`Composition.law` calls when the composition
carries one (:attr:`Composition.maker`), e.g. a user's own Controller class whose
``__init__`` takes the composition."""


class LookaheadPlan:
    """Where a ``qp-lookahead`` composition keeps its plan (one per composition).

    :meth:`Composition.prepare` sets :attr:`value`, and so does the ``prepare`` of the law
    made from the composition (the plan that law made); both plan with the same
    :class:`~redundancy.control.planner.GoalPlanner`.

    Attributes:
        value: the plan (an immutable :class:`~redundancy.control.planner.GoalPlan`), or
            None before any (the step is then reactive).

    ``LookaheadPlan(goal=T, kind=..., q_goal=...)`` (the keywords of the earlier form)
    holds ``GoalPlan(T, kind, q_goal)``.
    """

    def __init__(
        self,
        value: GoalPlan | None = None,
        *,
        goal: npt.ArrayLike | None = None,
        kind: str = REACTIVE,
        q_goal: npt.ArrayLike | None = None,
    ) -> None:
        if value is None and goal is not None:
            value = GoalPlan(np.asarray(goal, dtype=float), kind,
                             None if q_goal is None else np.asarray(q_goal, dtype=float))  # fmt: skip
        self.value = value

    @property
    def goal(self) -> np.ndarray | None:
        """The goal pose (4, 4) planned for (read-only), or None: no plan yet."""
        return None if self.value is None else self.value.goal

    @property
    def kind(self) -> str:
        """``"reactive"`` or ``"posture"`` (reactive before any plan)."""
        return REACTIVE if self.value is None else self.value.kind

    @property
    def q_goal(self) -> np.ndarray | None:
        """The goal posture q_g (n,) of a ``"posture"`` plan (read-only), else None."""
        return None if self.value is None else self.value.q_goal


class ClearanceRows(Limit):
    """The QP law's obstacle rows (:class:`~redundancy.control.qp.QPLaw`): for each
    link-obstacle pair with clearance d < d_i, ``-n^T J_p q_dot <= xi_o (d - d_s) / (d_i - d_s)``
    (n the unit normal from the obstacle, J_p (3, n) the witness point's Jacobian).

    The rows are read from the step's shared
    :class:`~redundancy.tasks.KinematicState` (its joint poses give the geometry frames
    and the witness points' Jacobians, :func:`~redundancy.tasks.collision.geometry_frames`
    and :func:`~redundancy.tasks.collision.point_jacobian`): no kinematics is computed
    again, and the state needs no frame of its own.

    Args:
        robot: a serial chain with link geometry.
        obstacles: the obstacles (world frame).
        params: d_i, d_s and xi_o are ``obstacle_influence``, ``obstacle_stop`` and
            ``obstacle_gain`` [m, m, m/s].
        mode: the links' shapes, ``"capsules"`` or ``"exact"``.
    """

    def __init__(
        self, robot: Robot, obstacles: Sequence[Any], params: QPParameters, mode: str
    ) -> None:
        from ..geometry.clearance import check_mode

        self.robot = robot
        self.obstacles = tuple(obstacles)
        self.params = params
        self.mode = check_mode(mode)

    def constraint(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """G (k, n), h (k,) of the pairs within d_i at the state (k = 0 where none is).

        Raises:
            InputError: the state was computed for another robot than the limit's.
        """
        from ..geometry.clearance import clearances
        from ..tasks.collision import geometry_frames, point_jacobian

        if state.robot is not self.robot:
            raise InputError(
                f"ClearanceRows is for robot {self.robot.name!r}, but the state was computed "
                f"for another robot ({state.robot.name!r}); compute the step's "
                "KinematicState with the limit's robot"
            )
        found = clearances(self.robot, geometry_frames(state), self.obstacles, self.mode)
        G, h = clearance_damper_rows(found, self.params,
                                     lambda cl: point_jacobian(state, cl.frame, cl.point_link))  # fmt: skip
        if G is None or h is None:
            return np.zeros((0, state.n)), np.zeros(0)
        return G, h


@dataclass(frozen=True, eq=False)
class Composition:
    """A law as tasks and limits (see the module's docstring), and the definition its
    compiled fast path (:meth:`law`) is made from.

    Attributes:
        robot: a serial chain (its tool frame is the frame task's).
        method: ``"nullspace"`` (strict priorities, :func:`~redundancy.tasks.solve_hierarchy`)
            or ``"weighted"`` (one QP, :func:`~redundancy.tasks.solve_ik`).
        criterion: p of the criterion term: level 2's (``"nullspace"``; None for (5.3)), or
            the one whose gradient the QP laws climb (``"weighted"`` with
            :class:`~redundancy.control.qp.QPParameters`; None there is w).
        k1: the null-space gain of (4.8).
        feedback: H1 of (6.4) [1/s] (None: no feedback; the frame task then holds the
            tool's own pose, so that only r_dot* counts, as in the law), kept as a float or,
            for one value per task component, a tuple of floats (a copy: changing the array
            given changes nothing here). The law takes one value or one per task
            component; the tasks take one value (the frame task's gain H1 dt).
        qp: the gains of the weighted QP (``method="weighted"``): the QP laws'
            (:class:`~redundancy.control.qp.QPParameters`), MMC's
            (:class:`~redundancy.control.mmc.MMCParameters`), qp-lookahead's
            (:class:`~redundancy.control.lookahead.LookaheadParameters`) or
            tasks-manipulability's (:class:`~redundancy.control.tasks_law.TasksParameters`).
        description: the composition in one line.
        damping: damped least squares near a singularity (``"nullspace"``), or None.
        rate_limit: the paper's limit on k1 (``"nullspace"``), or None.
        obstacles: the QP laws' obstacles (their :class:`ClearanceRows`).
        clearance_mode: the links' shapes for those rows (``"capsules"`` or ``"exact"``).
        plan: where qp-lookahead's plan is kept (:class:`LookaheadPlan`); None for the
            other laws. :meth:`prepare` fills it, and so does the ``prepare`` of the law
            made by :meth:`law` (the law holds this composition): after ``law.prepare``
            the law's ``.composition`` steps by the plan that the law made.
        planner: qp-lookahead's :class:`~redundancy.control.planner.GoalPlanner`, which
            both :meth:`prepare` and the law plan with; None for the other laws.
        maker: what makes the compiled law (:data:`LawMaker`: the composition -> a
            :class:`~redundancy.control.base.Controller`), for a law of one's own; None
            (the default) makes the project's law for the fields (see :meth:`law`).
    """

    robot: Robot
    method: str
    criterion: Criterion | None = None
    k1: float = 1.0
    feedback: float | npt.ArrayLike | None = None
    qp: Gains | None = None
    description: str = ""
    damping: Damping | None = None
    rate_limit: RateLimit | None = None
    obstacles: tuple[Any, ...] = ()
    clearance_mode: str = "capsules"
    plan: LookaheadPlan | None = field(default=None, compare=False)
    maker: LawMaker | None = field(default=None, compare=False)
    planner: GoalPlanner | None = field(default=None, compare=False)

    # a composition is a value held by identity (eq=False): == is ``is``, and hash() is the
    # object's, whatever its fields hold (a criterion with arrays, obstacles, a plan)

    def __post_init__(self) -> None:
        fb = self.feedback
        if fb is None or isinstance(fb, float):
            return
        try:
            a = np.array(fb, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"feedback gains H1 must be numbers, got {fb!r}") from None
        kept: float | tuple[float, ...] = (
            float(a) if a.ndim == 0 else tuple(float(x) for x in a.reshape(-1))
        )
        object.__setattr__(self, "feedback", kept)

    # -- the compiled fast path ---------------------------------------------
    def law(self) -> Controller:
        """The compiled law made from this composition: ``maker(self)`` where the
        composition carries a :attr:`maker`, else the project's law for its fields:
        GradientProjection or PseudoInverse (``"nullspace"``), QPLaw, MMC, LookaheadQP or
        TasksManipulability (``"weighted"``, by the type of :attr:`qp`). Its
        ``.composition`` is this one.

        Raises:
            InputError: the maker did not return a Controller.
        """
        if self.maker is None:
            from .registry import project_law  # the registry builds the project's laws

            ctrl = project_law(self)
        else:
            ctrl = self.maker(self)
            if not isinstance(ctrl, Controller):
                raise InputError(f"the composition's maker {self.maker!r} returned a "
                                 f"{type(ctrl).__name__}, not a Controller")  # fmt: skip
        ctrl.composition = self
        return ctrl

    def with_maker(self, maker: LawMaker | None) -> Composition:
        """This composition whose compiled law :meth:`law` makes with ``maker`` (None: the
        project's law for the fields); a composition with a plan gets a plan of its own."""
        plan = None if self.plan is None else LookaheadPlan()
        return replace(self, maker=maker, plan=plan)

    # -- the plan -------------------------------------------------------------
    @property
    def plans_ahead(self) -> bool:
        """True for a composition with a plan (``qp-lookahead``): call :meth:`prepare`."""
        return self.plan is not None

    def prepare(
        self,
        q0: npt.ArrayLike,
        goal: npt.ArrayLike,
        settings: ReachSettings,
        *,
        qdot_prev: npt.ArrayLike | None = None,
    ) -> None:
        """Plan a reach from q0 (n,) to the goal pose (4, 4) as the law's ``prepare`` does
        (a composition without a plan has nothing to prepare): the
        :class:`~redundancy.control.planner.GoalPlanner` looks ahead with the reactive QP
        over the whole reach (under the settings' acceleration limits, from ``qdot_prev``,
        default rest) and, if that would not arrive, plans a goal posture q_g; the plan is
        kept in :attr:`plan`."""
        if self.plan is None or not isinstance(self.qp, LookaheadParameters):
            return
        planner = self.planner if self.planner is not None else GoalPlanner(self.robot, self.qp)
        self.plan.value = planner.plan(q0, goal, settings, qdot_prev=qdot_prev)

    # -- the step -------------------------------------------------------------
    def _h1(self) -> float | None:
        return _scalar_feedback(self.feedback, f"the {self.method} composition")

    def tasks(
        self, q: npt.ArrayLike, pose: npt.ArrayLike, velocity: npt.ArrayLike, dt: float
    ) -> tuple[list[list[Task]], list[Limit]]:
        """The step's levels of tasks (one level for ``"weighted"``) and its limits."""
        robot = self.robot
        Q = robot.check_q(q, batch=False)
        T = np.asarray(pose, dtype=float)
        v = np.asarray(velocity, dtype=float)
        if isinstance(self.qp, TasksParameters):
            return self._tasks_law(Q, v)
        frames = forward_kinematics(robot, Q)
        h1 = self._h1()
        if h1 is None:  # the law reads no pose error: hold the tool's own pose
            target, gain = frames[-1], 1.0
        else:
            target, gain = T, h1 * dt
            if not 0 < gain <= 1:
                raise InputError(f"feedback H1 = {h1} needs dt <= 1 / H1, got dt = {dt}")
        if self.method == "nullspace":
            return self._null_space(Q, target, v, gain), []
        return self._weighted(Q, frames, T, target, v, gain, dt)

    def _null_space(
        self, q: np.ndarray, target: np.ndarray, v: np.ndarray, gain: float
    ) -> list[list[Task]]:
        from ..tasks import CriterionTask, FrameTrackTask

        robot = self.robot
        track = FrameTrackTask(robot.tips[0], target, v, mask=robot.task, gain=gain)
        if self.criterion is None:
            return [[track]]
        lam2 = self.damping_at(q)
        k1 = self.k1_at(q, lam2)
        if lam2 > 0:  # min |J q_dot - r_dot*_M|^2 + lambda^2 |q_dot - k1 xi|^2: one level
            return [[track, CriterionTask(self.criterion, k1, weight=lam2)]]
        return [[track], [CriterionTask(self.criterion, k1)]]

    def damping_at(self, q: npt.ArrayLike) -> float:
        """lambda^2 of the damped least squares at q: max_damping^2 (1 - (sigma_min /
        threshold)^2) where sigma_min of the tool's task Jacobian is below the threshold,
        else 0 (0 without :attr:`damping`)."""
        d = self.damping
        if d is None:
            return 0.0
        smin = float(np.linalg.svd(tool_jacobian(self.robot, q), compute_uv=False).min())
        return d.max_damping**2 * (1.0 - (smin / d.threshold) ** 2) if smin < d.threshold else 0.0

    def k1_at(self, q: npt.ArrayLike, lam2: float = 0.0) -> float:
        """The null-space gain used at q: k1, lowered by :attr:`rate_limit` to
        k3 q_dot_H / |(I - J# J) xi| where k1 |(I - J# J) xi| exceeds k3 q_dot_H (J# damped
        by ``lam2`` = lambda^2)."""
        if self.rate_limit is None or self.criterion is None:
            return self.k1
        Q = self.robot.check_q(q, batch=False)
        J = tool_jacobian(self.robot, Q)
        xi = np.asarray(self.criterion.gradient(self.robot, Q), dtype=float)
        null = xi - J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), J @ xi)
        nn = float(np.linalg.norm(null))
        cap = self.rate_limit.cap(self.robot)
        return cap / nn if self.k1 * nn > cap else self.k1

    def _weighted(
        self, q: np.ndarray, frames: np.ndarray, T: np.ndarray, target: np.ndarray,
        v: np.ndarray, gain: float, dt: float,
    ) -> tuple[list[list[Task]], list[Limit]]:  # fmt: skip
        from ..tasks import (
            DampingTask,
            FrameTrackTask,
            GradientTask,
            JointPositionLimit,
            ManipulabilityTask,
            PostureTask,
            VelocityLimit,
        )
        from . import qp_kernels as QK

        robot = self.robot
        tip = robot.tips[0]
        rows = np.asarray(robot.task.rows, dtype=np.int64)
        err = float(QK.pose_error_sum(frames, T, rows, np.empty(6)))
        if isinstance(self.qp, MMCParameters):
            m = self.qp
            if not err > ZERO_ERROR:  # their slack is 0 there: an equality, not a weight
                raise InputError("mmc at zero servo error holds J q_dot = nu exactly; its "
                                 "composition of weighted tasks needs an error > 0")  # fmt: skip
            mmc: list[Task] = [FrameTrackTask(tip, target, v, mask=robot.task, gain=gain,
                                              weight=1.0 / err),
                               ManipulabilityTask(tip, weight=1.0), DampingTask(m.damping)]  # fmt: skip
            return [mmc], [JointPositionLimit(robot, influence=m.influence, stop=m.stop, gain=1.0)]
        extra: list[Task] = []
        if isinstance(self.qp, LookaheadParameters):
            lp = self.qp
            gp = None if self.plan is None else self.plan.value
            if gp is not None and gp.kind == POSTURE and gp.q_goal is not None and gp.is_for(T):
                p = lp.posture
                extra.append(PostureTask(robot, gp.q_goal, gain=dt, weight=lp.posture_gain))
            else:
                p = lp.reactive
        elif isinstance(self.qp, QPParameters):
            p = self.qp
        else:
            p = QPParameters()
        if p.task != "weighted" or not p.task_weight > 0:
            raise InputError("the QP composition is of the weighted task with task_weight > 0 "
                             f"(beta = beta0 / sum|e|), got task {p.task!r}, task_weight "
                             f"{p.task_weight}")  # fmt: skip
        beta = p.task_weight / max(err, 1e-6)
        tasks: list[Task] = [FrameTrackTask(tip, target, v, mask=robot.task, gain=gain,
                                            weight=beta)]  # fmt: skip
        if p.gradient_gain > 0:
            crit = self.criterion
            if crit is None or type(crit) is Manipulability:
                tasks.append(ManipulabilityTask(tip, weight=p.gradient_gain))
            else:
                tasks.append(GradientTask(crit, weight=p.gradient_gain))
        tasks.append(DampingTask(p.damping))
        tasks += extra
        vmax = np.where(np.isfinite(robot.velocity_limits), robot.velocity_limits, p.free_speed)
        limits: list[Limit] = [
            JointPositionLimit(robot, influence=p.influence, stop=p.stop, gain=p.damper_gain),
            VelocityLimit(robot, vmax),
        ]
        if self.obstacles:
            limits.append(ClearanceRows(robot, self.obstacles, p, self.clearance_mode))
        return [tasks], limits

    def _tasks_law(self, q: np.ndarray, v: np.ndarray) -> tuple[list[list[Task]], list[Limit]]:
        from ..robot import TOOL_FRAME
        from ..tasks import FrameTask, JointPositionLimit, ManipulabilityTask, VelocityLimit
        from .tasks_law import servo_target

        robot = self.robot
        p = self.qp
        if not isinstance(p, TasksParameters):
            raise InputError("tasks-manipulability's composition needs TasksParameters")
        c = robot.chain
        target = np.eye(4)
        servo_target(q, c.parents, c.axes, c.types, np.empty((c.n + 1, 4, 4)),
                     np.ascontiguousarray(v, dtype=float), p.dt, target)  # fmt: skip
        tasks: list[Task] = [FrameTask(TOOL_FRAME, target, mask=robot.task, gain=1.0,
                                       weight=p.task_weight)]  # fmt: skip
        if p.gradient_gain > 0:
            tasks.append(ManipulabilityTask((TOOL_FRAME, robot.task), weight=p.gradient_gain,
                                            log=p.log))  # fmt: skip
        limits: list[Limit] = [
            JointPositionLimit(robot, influence=p.influence, stop=p.stop, gain=p.damper_gain),
            VelocityLimit(robot, np.asarray(robot.velocity_limits, float)),
        ]
        return [tasks], limits

    def step(
        self, q: npt.ArrayLike, pose: npt.ArrayLike, velocity: npt.ArrayLike, dt: float = 0.01
    ) -> np.ndarray:
        """q_dot (n,) [rad/s or m/s] of one step for the desired tool pose (4, 4) and
        velocity (6,) [m/s, rad/s], the tasks' gains read for a step of dt [s]
        (tasks-manipulability's are read for its own ``TasksParameters.dt``).

        Solved through the library (qpsolvers' daqp for a QP, numpy for the null-space
        hierarchy), never through the law's compiled path."""
        from ..tasks import solve_hierarchy, solve_ik

        levels, limits = self.tasks(q, pose, velocity, dt)
        if self.method == "nullspace":
            lam2 = self.damping_at(q)
            if lam2 > 0 and self.criterion is None:  # (5.3) damped: J# = the damped J^+
                return solve_hierarchy(self.robot, q, levels, method="nullspace", dt=dt,
                                       damping=math.sqrt(lam2))  # fmt: skip
            # damped (4.8) is one level of full rank: every singular value is >= lambda,
            # lambda^2 >= lmax^2 2^-53 where it is on, so none may be taken for zero
            tol = 1e-15 if lam2 > 0 else 1e-9
            return solve_hierarchy(self.robot, q, levels, method="nullspace", dt=dt,
                                   rank_tolerance=tol)  # fmt: skip
        if isinstance(self.qp, TasksParameters):
            return solve_ik(self.robot, q, levels[0], limits, dt=self.qp.dt, solver="daqp",
                            damping=self.qp.damping)  # fmt: skip
        return solve_ik(self.robot, q, levels[0], limits, dt=dt, solver="daqp")


def _scalar_feedback(feedback: Any, what: str) -> float | None:
    if feedback is None:
        return None
    h = np.asarray(feedback, dtype=float).reshape(-1)
    if h.size == 0 or not np.all(h == h[0]) or not np.isfinite(h[0]) or not h[0] > 0:
        raise InputError(f"{what}: a composition takes one feedback gain H1 > 0 (the frame "
                         f"task's gain H1 dt), got {np.asarray(feedback).tolist()}")  # fmt: skip
    return float(h[0])


def _name(criterion: Criterion) -> str:
    return str(getattr(criterion, "name", type(criterion).__name__))


def null_space_composition(
    robot: Robot,
    criterion: Criterion | None,
    k1: float = 1.0,
    feedback: float | npt.ArrayLike | None = None,
    *,
    damping: Damping | None = None,
    rate_limit: RateLimit | None = None,
) -> Composition:
    """(5.3) (criterion None) or (4.8) with ``criterion``, with (6.4) where ``feedback``,
    damped least squares where ``damping`` and the k1 rate limit where ``rate_limit``.

    Raises:
        InputError: H1 is not one value > 0 or one per task component, or k1 is not > 0
            (both as the law checks them).
    """
    gains6(robot, feedback)  # the law's own check of H1 (one value or one per component)
    if criterion is not None:
        k1 = positive_number(k1, "k1")  # the law's own check, when composed, not at a step
    fb = "" if feedback is None else ", gain H1 dt (6.4)"
    desc = f"FrameTrackTask(tool{fb})"
    if criterion is not None:
        desc += f" > CriterionTask({_name(criterion)}, k1 {k1:g}"
        desc += f", rate limit k3 {rate_limit.k3:g})" if rate_limit is not None else ")"
    if damping is not None:
        desc += f", damped least squares below sigma_min {damping.threshold:g}"
    return Composition(robot, "nullspace", criterion, float(k1), feedback, None, desc,
                       damping=damping, rate_limit=rate_limit)  # fmt: skip


def qp_composition(
    robot: Robot,
    qp: QPParameters | None = None,
    feedback: float | npt.ArrayLike | None = None,
    *,
    criterion: Criterion | None = None,
    obstacles: Sequence[Any] = (),
    clearance_mode: str = "capsules",
) -> Composition:
    """A QP law (``qp-manipulability`` with ``criterion`` None = w): one weighted QP of
    tasks and limits."""
    p = qp if qp is not None else QPParameters()
    gains6(robot, feedback)
    plain = criterion is None or type(criterion) is Manipulability
    term = (f"ManipulabilityTask(k_w {p.gradient_gain:g})" if plain
            else f"GradientTask({_name(criterion)}, k_w {p.gradient_gain:g})")  # type: ignore[arg-type]  # fmt: skip
    desc = (f"FrameTrackTask(tool, weight {p.task_weight:g}/sum|e|) + {term} + DampingTask("
            f"{p.damping:g}) | JointPositionLimit({p.influence:g} rad) + VelocityLimit")  # fmt: skip
    if obstacles:
        desc += " + ClearanceRows"
    crit = None if plain else criterion
    return Composition(robot, "weighted", crit, 1.0, feedback, p, desc,
                       obstacles=tuple(obstacles), clearance_mode=clearance_mode)  # fmt: skip


def mmc_composition(robot: Robot, params: MMCParameters | None = None) -> Composition:
    """``mmc``: one weighted QP of tasks and limits (their slack folded into the task)."""
    m = params if params is not None else MMCParameters()
    desc = (f"FrameTrackTask(tool, weight 1/sum|e|) + ManipulabilityTask(1) + DampingTask("
            f"{m.damping:g}) | JointPositionLimit({m.influence:g} rad, gain 1)")  # fmt: skip
    return Composition(robot, "weighted", None, 1.0, None, m, desc)


def lookahead_composition(robot: Robot, params: LookaheadParameters | None = None) -> Composition:
    """``qp-lookahead``: the QP composition with a plan (see :meth:`Composition.prepare`)."""
    p = params if params is not None else LookaheadParameters()
    r, g = p.reactive, p.posture
    desc = (f"plan (look-ahead, goal posture q_g); FrameTrackTask(tool, weight "
            f"{r.task_weight:g}/sum|e|) + ManipulabilityTask(k_w {r.gradient_gain:g}), or with a "
            f"posture plan weight {g.task_weight:g}/sum|e|, k_w {g.gradient_gain:g} + "
            f"PostureTask(q_g, k_p {p.posture_gain:g}); + DampingTask({r.damping:g}) | "
            f"JointPositionLimit({r.influence:g} rad) + VelocityLimit")  # fmt: skip
    return Composition(robot, "weighted", None, 1.0, None, p, desc, plan=LookaheadPlan(),
                       planner=GoalPlanner(robot, p))  # fmt: skip


def tasks_composition(
    robot: Robot, params: TasksParameters | None = None, *, obstacles: Sequence[Any] = ()
) -> Composition:
    """``tasks-manipulability``: its own tasks and limits, in one QP.

    Raises:
        InputError: obstacles were given (the law has no clearance limit).
    """
    if obstacles:
        raise InputError("tasks-manipulability has no clearance limit: it takes no obstacles "
                         "(use qp-manipulability for a scene with obstacles)")  # fmt: skip
    p = params if params is not None else TasksParameters()
    desc = (f"FrameTask(tool on the servo's target, weight {p.task_weight:g}) + "
            f"ManipulabilityTask({'log w' if p.log else 'w'}, k_w {p.gradient_gain:g}), damping "
            f"{p.damping:g} | JointPositionLimit({p.influence:g} rad) + VelocityLimit")  # fmt: skip
    return Composition(robot, "weighted", None, 1.0, None, p, desc)
