"""``qp-lookahead``'s planner: once per goal, the look-ahead and the goal posture.

:class:`GoalPlanner` plans a reach from q0 to a goal pose and returns an immutable
:class:`GoalPlan`; it is no law and holds none. Both the compiled law
(:class:`~redundancy.control.lookahead.LookaheadQP`) and its composition
(:func:`~redundancy.control.compositions.lookahead_composition`) plan with it, and each
then steps its own way (the compiled box QP, or the tasks solved by the library).

The plan (see :mod:`redundancy.control.lookahead` for why):

1. Look ahead: run the reactive QP (``LookaheadParameters.reactive``, compiled as the
   box-QP plan :data:`~redundancy.control.plan.BOX_QP`) through the compiled servo loop
   of :func:`~redundancy.control.reach.reach` (:func:`~redundancy.control.reach_kernels.reach_plan`)
   with the reach's own settings, on the planner's own buffers. If that run arrives, the
   plan is ``"reactive"``.
2. Otherwise a goal posture q_g (:meth:`GoalPlanner.goal_posture`): of the IK results
   (:func:`~redundancy.control.lookahead_kernels.posture_ik`) from q0 and from
   ``ik_starts`` fixed starts that reach the pose at least ``ik_margin`` inside every
   limit, the one with the highest mean w on the joint path from q0
   (:func:`~redundancy.control.lookahead_kernels.path_w`). The plan is ``"posture"``
   with that q_g, or ``"reactive"`` if no start reaches the pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..robot import Robot
from . import kernels as CK
from . import lookahead_kernels as LK
from . import qp_kernels as QK
from . import reach_kernels as RK
from .criteria import Manipulability
from .kinematic_step import KinematicStep
from .plan import BOX_QP
from .qp import QPParameters

if TYPE_CHECKING:
    from .settings import ReachSettings

__all__ = ["POSTURE", "REACTIVE", "GoalPlan", "GoalPlanner", "LookaheadParameters"]

REACTIVE = "reactive"
POSTURE = "posture"
KINDS = (REACTIVE, POSTURE)


def _reactive_gains() -> QPParameters:
    return QPParameters(gradient_gain=10.0, task_weight=5.0)


def _posture_gains() -> QPParameters:
    return QPParameters(gradient_gain=8.0, task_weight=1.0)


@dataclass(frozen=True)
class LookaheadParameters:
    """The gains of ``qp-lookahead``: its planner's and its two QP laws'.

    Attributes:
        reactive: the QP law run first (and run alone without a plan): QPLaw's
            defaults but k_w = 10.
        posture: the QP law that follows a goal posture: k_w = 8, beta0 = 1.
        posture_gain: k_p, the rate at which the joints are drawn to q_g [1/s].
        ik_margin: how far inside every joint limit q_g must lie [rad or m].
        ik_gradient_gain: the w gradient's weight in the IK steps.
        ik_iterations: IK steps from each start.
        ik_tolerance: sum |e| below which an IK result reaches the pose.
        ik_starts: fixed IK starts besides q0, uniform over the joint ranges.
        ik_seed: the seed that draws them (fixed: the plan is deterministic).
        path_points: configurations on the joint path that score a posture.
        path_rate: their spacing (see :func:`~redundancy.control.lookahead_kernels.path_w`).
    """

    reactive: QPParameters = field(default_factory=_reactive_gains)
    posture: QPParameters = field(default_factory=_posture_gains)
    posture_gain: float = 4.0
    ik_margin: float = 0.15
    ik_gradient_gain: float = 0.1
    ik_iterations: int = 60
    ik_tolerance: float = 1e-3
    ik_starts: int = 16
    ik_seed: int = 12345
    path_points: int = 9
    path_rate: float = 2.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, QPParameters):
                if v.task != "weighted":
                    raise InputError(f"look-ahead {f.name} law needs the weighted task")
                continue
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise InputError(f"look-ahead parameter {f.name} must be a number >= 0, got {v!r}")
        for name in ("ik_iterations", "ik_starts", "path_points", "ik_seed"):
            if not isinstance(getattr(self, name), int):
                raise InputError(f"look-ahead parameter {name} must be an integer")
        if self.path_points < 1 or self.ik_tolerance <= 0:
            raise InputError("look-ahead path_points must be >= 1 and ik_tolerance > 0")


def _frozen(a: npt.ArrayLike, shape: tuple[int, ...], what: str) -> np.ndarray:
    out = np.array(a, dtype=float)
    if out.shape != shape or not np.all(np.isfinite(out)):
        raise InputError(f"a goal plan's {what} must be {shape} finite numbers, got shape "
                         f"{out.shape}")  # fmt: skip
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class GoalPlan:
    """One reach's plan (immutable; its arrays are read-only copies).

    Attributes:
        goal: the goal pose (4, 4) it was planned for.
        kind: ``"reactive"`` (the reactive QP arrives, or no posture reaches the goal)
            or ``"posture"`` (follow the goal posture).
        q_goal: the goal posture q_g (n,) [rad or m] of a ``"posture"`` plan, else None.

    Raises:
        InputError: an unknown kind, a posture plan without q_g or a reactive one with one.
    """

    goal: np.ndarray
    kind: str
    q_goal: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InputError(f"a goal plan's kind is one of {', '.join(KINDS)}, got {self.kind!r}")
        if (self.kind == POSTURE) != (self.q_goal is not None):
            raise InputError("a posture plan has a goal posture q_goal and a reactive one none")
        object.__setattr__(self, "goal", _frozen(self.goal, (4, 4), "goal"))
        if self.q_goal is not None:
            qg = np.asarray(self.q_goal, dtype=float).reshape(-1)
            object.__setattr__(self, "q_goal", _frozen(qg, qg.shape, "q_goal"))

    def is_for(self, pose: npt.ArrayLike) -> bool:
        """Whether this plan is for the pose (4, 4) (the same numbers as its goal)."""
        return bool(np.array_equal(np.asarray(pose, dtype=float), self.goal))


class GoalPlanner:
    """Plans qp-lookahead's reaches (see the module docstring); holds no law.

    Args:
        robot: the arm and its task (the IK starts of a joint without limits are drawn
            from [-pi, pi]).
        params: the gains (:class:`LookaheadParameters`).

    The planner keeps its own compiled buffers (the look-ahead's and the IK's), so that a
    plan leaves the kinematic state of whoever asked for it untouched.
    """

    def __init__(self, robot: Robot, params: LookaheadParameters | None = None) -> None:
        self.robot = robot
        self.params = p = params if params is not None else LookaheadParameters()
        lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
        self._lo, self._hi = lo, hi
        vlim = np.asarray(robot.velocity_limits, float)
        # the look-ahead's kinematic state and the reactive QP's law vector (its box QP)
        self._look = KinematicStep(robot, Manipulability())
        self._reactive_law = QK.pack_law(BOX_QP, p.reactive.scalars(), lo, hi, vlim)
        # the IK's kinematics buffers: xi = dw/dq
        self._kin = KinematicStep(robot, Manipulability())
        rng = np.random.default_rng(p.ik_seed)
        span = (np.maximum(lo, -math.pi), np.minimum(hi, math.pi))
        self._starts = rng.uniform(*span, size=(p.ik_starts, robot.n))

    @property
    def starts(self) -> np.ndarray:
        """(ik_starts, n) the fixed IK starts besides q0 (a copy)."""
        return self._starts.copy()

    def _set_bound(self, settings: ReachSettings, qdot_prev: npt.ArrayLike | None,
                   change_bound: npt.ArrayLike | None) -> None:  # fmt: skip
        """The look-ahead's acceleration bound (the ``acc_*`` fields of its floats)."""
        n = self.robot.n
        on, dv, prev = CK.acceleration_views(self._look.floats, n, self._look.m)
        if change_bound is not None:
            d = np.array(change_bound, dtype=float).reshape(-1)
            if d.shape != (n,) or np.any(np.isnan(d)) or np.any(d <= 0):
                raise InputError(f"change_bound must be n = {n} numbers > 0 (inf for none) "
                                 f"[rad/s or m/s], got {np.asarray(change_bound).tolist()}")  # fmt: skip
        elif settings.acceleration_limits is None:
            d = np.full(n, math.inf)
        else:
            a = np.array(settings.acceleration_limits, dtype=float)
            if a.size == 1:
                a = np.full(n, a[0])
            if a.shape != (n,):
                raise InputError(f"reach acceleration limits need 1 or n = {n} numbers, got "
                                 f"{a.size}")  # fmt: skip
            d = a * settings.dt
        dv[:] = d
        on[0] = 1.0 if bool(np.any(np.isfinite(d))) else 0.0
        if qdot_prev is None:
            prev[:] = 0.0
        else:
            v = np.array(qdot_prev, dtype=float).reshape(-1)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise InputError(f"qdot_prev must be n = {n} finite numbers [rad/s or m/s], "
                                 f"got {np.asarray(qdot_prev).tolist()}")  # fmt: skip
            prev[:] = v

    def plan(
        self,
        q0: npt.ArrayLike,
        goal: npt.ArrayLike,
        settings: ReachSettings,
        *,
        qdot_prev: npt.ArrayLike | None = None,
        change_bound: npt.ArrayLike | None = None,
    ) -> GoalPlan:
        """Plan the reach from q0 (n,) to the goal pose (4, 4) under ``settings``: look
        ahead with the reactive QP, and if it would not arrive, plan a goal posture.

        Args:
            q0: the start (n,) [rad or m].
            goal: the goal pose (4, 4).
            settings: the reach's servo (its dt, gain, threshold, steps and limit check).
            qdot_prev: (n,) q_dot before the first step, for the acceleration bound
                [rad/s or m/s]; default rest (0).
            change_bound: (n,) the most q_dot may change in one look-ahead step, a_max dt
                [rad/s or m/s] (inf: no bound), as the law steps under; None: the
                settings' ``acceleration_limits`` times their dt (no bound without them),
                as :func:`~redundancy.control.reach.reach` sets the law's bound.

        Raises:
            InputError: bad q0, goal, qdot_prev or change_bound.
        """
        s = settings
        q = self.robot.check_q(q0, batch=False)
        Tg = np.ascontiguousarray(goal, dtype=float)
        if Tg.shape != (4, 4) or not np.all(np.isfinite(Tg)):
            raise InputError(f"goal must be a finite (4, 4) pose, got shape {Tg.shape}")
        self._set_bound(s, qdot_prev, change_bound)
        k = self._look
        W = np.empty(s.max_steps + 2)
        path = np.empty((s.max_steps + 2, self.robot.n))
        code, _ = RK.reach_plan(np.array(q, dtype=float), Tg, k.floats, k.ints, k.scratch,
                                self._reactive_law, self._lo, self._hi, s.checked(self.robot.n),
                                s.stop_at_limit, s.dt, s.max_steps, s.gain, s.threshold, W,
                                path)  # fmt: skip
        if code == RK.ARRIVED:
            return GoalPlan(Tg, REACTIVE)
        q_goal = self.goal_posture(q, Tg)
        if q_goal is None:
            return GoalPlan(Tg, REACTIVE)
        return GoalPlan(Tg, POSTURE, q_goal)

    def goal_posture(self, q0: npt.ArrayLike, goal: npt.ArrayLike) -> np.ndarray | None:
        """q_g (n,) for the goal pose (4, 4): of the IK results from q0 (n,) and the fixed
        starts that reach the pose, the one with the highest mean w on the path from q0;
        None if none reaches it."""
        p = self.params
        k = self._kin
        Tg = np.ascontiguousarray(goal, dtype=float)
        q0c = np.ascontiguousarray(q0, dtype=float)
        best, best_score = None, -math.inf
        q_out = np.empty(self.robot.n)
        for start in [q0c, *self._starts]:
            err, _ = LK.posture_ik(np.ascontiguousarray(start), Tg, k.floats, k.ints, k.scratch,
                                   self._lo, self._hi, p.ik_margin, p.ik_gradient_gain,
                                   p.ik_iterations, q_out)  # fmt: skip
            if not err < p.ik_tolerance:
                continue
            score = LK.path_w(q0c, q_out, Tg, k.floats, k.ints, k.scratch, p.path_points,
                              p.path_rate)  # fmt: skip
            if score > best_score:
                best, best_score = q_out.copy(), score
        return best
