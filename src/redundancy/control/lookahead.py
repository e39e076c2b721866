"""``qp-lookahead``: a QP law that plans once per goal, by looking ahead over the whole reach.

Why: a purely reactive law servoes the tool along the straight path to the goal.
On the reaching benchmark about one trial in ten ends short of the goal (MMC and
``qp-manipulability`` alike): the straight path leads the arm towards another
branch of the goal's self-motion set, a joint stops at its damper, and the
error stays large (median 0.55 of sum |e| at the end). Joint weighting and
pushes away from the nearest limit do not change the branch (see
docs/guide/reaching.md); knowing where the arm should end does.

The plan (once, when :func:`~redundancy.control.reach.reach` starts a reach):

1. Look ahead: run the reactive QP law (:class:`~redundancy.control.qp.QPLaw`
   with ``reactive`` gains) through the whole servo loop of
   :func:`~redundancy.control.reach.reach` on the kinematic model, with the
   reach's own settings. If that run arrives, the reach uses that law.
2. Otherwise, a goal posture: a posture q_g for the goal pose by
   :func:`~redundancy.control.lookahead_kernels.posture_ik` from q0 and from
   ``ik_starts`` fixed postures spread over the joint ranges, at least
   ``ik_margin`` inside every limit; of the postures that reach the pose, the one
   with the highest mean w along the joint path from q0
   (:func:`~redundancy.control.lookahead_kernels.path_w`). The reach then uses the
   QP law with ``posture`` gains and the posture term
   1/2 k_p |q_dot - (q_g - q)|^2 added to its objective::

       minimise 1/2 beta |J q_dot - nu|^2 + 1/2 lambda |q_dot|^2 - k_w dw/dq' q_dot
                + 1/2 k_p |q_dot - (q_g - q)|^2,      beta = beta0 / sum|e|,
       subject to the joint velocity dampers and velocity limits of QPLaw.

Each step of either law uses only the current state, the goal pose and the plan.
Without a plan for the pose it is given (``simulate`` follows a moving
reference), :meth:`LookaheadQP.step` is the reactive law.

The gains (:class:`LookaheadParameters`) were chosen on the reaching benchmark's
seeds 1 and 2 (2,000 trials each) and confirmed on seeds 3 to 5; see
docs/guide/reaching.md for the search and what the law still misses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np
from numba.core.errors import TypingError

from ..errors import InputError
from ..robot import Robot
from . import lookahead_kernels as LK
from . import qp_kernels as QK
from . import reach_kernels as RK
from .base import ControlInfo, Controller, check_step_inputs
from .criteria import Manipulability
from .kinematic_step import KinematicStep
from .plan import BOX_QP, CompiledPlan, plan_step
from .qp import QPParameters

if TYPE_CHECKING:
    from .settings import ReachSettings

__all__ = ["LookaheadParameters", "LookaheadQP"]

REACTIVE = "reactive"
POSTURE = "posture"


def _reactive_gains() -> QPParameters:
    return QPParameters(gradient_gain=10.0, task_weight=5.0)


def _posture_gains() -> QPParameters:
    return QPParameters(gradient_gain=8.0, task_weight=1.0)


@dataclass(frozen=True)
class LookaheadParameters:
    """The gains of :class:`LookaheadQP`.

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


class LookaheadQP(Controller):
    """The planning QP law of the module docstring (registry name ``qp-lookahead``).

    Args:
        robot: the arm and its task (the IK starts of a joint without limits are drawn
            from [-pi, pi]).
        params: the gains (:class:`LookaheadParameters`).

    :func:`~redundancy.control.reach.reach` calls :meth:`prepare` with the start,
    the goal and its settings before its loop; :attr:`plan` is then the plan's law.
    """

    name = "qp-lookahead"
    plans_ahead = True

    def __init__(self, robot: Robot, params: LookaheadParameters | None = None) -> None:
        lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
        self.robot = robot
        self.params = p = params if params is not None else LookaheadParameters()
        vlim = np.asarray(robot.velocity_limits, float)
        # the kinematic state (J, J+, w, dw/dq) that every plan's step computes and reads,
        # and the law vectors of the reactive and the posture QP (no law inside this one)
        self._state = KinematicStep(robot, Manipulability())
        self._reactive_law = QK.pack_law(BOX_QP, p.reactive.scalars(), lo, hi, vlim)
        self._posture_base = QK.pack_law(BOX_QP, p.posture.scalars(), lo, hi, vlim)
        self._lo, self._hi = lo, hi
        # the planner's own kinematics buffers: xi = dw/dq
        self._kin = KinematicStep(robot, Manipulability())
        rng = np.random.default_rng(p.ik_seed)
        span = (np.maximum(lo, -math.pi), np.minimum(hi, math.pi))
        self._starts = rng.uniform(*span, size=(p.ik_starts, robot.n))
        self._posture_law: np.ndarray | None = None  # the posture QP's law vector, if planned
        self._bind()
        self._goal: np.ndarray | None = None
        self._settings: ReachSettings | None = None
        self._kind = REACTIVE
        self._q_goal: np.ndarray | None = None
        self._qdot = np.empty(robot.n)

    # the plans step the kinematic state's buffers (see Controller._VIEWS)
    _VIEWS = ("_reactive_plan", "_plan")

    def _bind(self) -> None:
        st = self._state
        rp = CompiledPlan(st.floats, st.ints, st.scratch, self._reactive_law, st.n, st.m)
        self._reactive_plan = rp
        self._plan = rp
        if self._posture_law is not None:
            self._plan = CompiledPlan(rp.floats, rp.ints, rp.scratch, self._posture_law, rp.n, rp.m)

    def _acceleration_buffer(self) -> np.ndarray | None:
        return self._state.floats  # every plan steps these floats

    # -- the plan -----------------------------------------------------------
    def prepare(self, q0: np.ndarray, goal: np.ndarray, settings: ReachSettings) -> None:
        """Plan the reach from q0 (n,) to the goal pose (4, 4) under ``settings``: look
        ahead with the reactive law, and if it would not arrive, plan a goal posture.

        The plan is kept while the goal and the settings stay the same (a reach that goes
        on from where the last one stopped, as the viewer's drag-follow does)."""
        s = settings
        rp = self._reactive_plan
        Tg = np.ascontiguousarray(goal, dtype=float)
        if self._goal is not None and np.array_equal(Tg, self._goal) and s == self._settings:
            return  # one plan per goal: the viewer's follow calls reach every few steps
        self._settings = s
        W = np.empty(s.max_steps + 2)
        path = np.empty((s.max_steps + 2, self.robot.n))
        prev = self.qdot_prev  # the look-ahead run starts where the reach does
        code, _ = RK.reach_plan(np.array(q0, dtype=float), Tg, rp.floats, rp.ints, rp.scratch,
                                rp.law, self._lo, self._hi, s.checked(self.robot.n),
                                s.stop_at_limit, s.dt, s.max_steps, s.gain, s.threshold, W,
                                path)  # fmt: skip
        self.reset_motion(prev)
        self._goal = Tg.copy()
        self._plan, self._kind, self._q_goal = rp, REACTIVE, None
        self._posture_law = None
        if code == RK.ARRIVED:
            return
        q_goal = self.goal_posture(q0, Tg)
        if q_goal is None:
            return
        law = QK.with_posture(self._posture_base, self.params.posture_gain, q_goal)
        self._posture_law = law
        self._plan = CompiledPlan(rp.floats, rp.ints, rp.scratch, law, rp.n, rp.m)
        self._kind, self._q_goal = POSTURE, q_goal

    def goal_posture(self, q0: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """q_g (n,) for the goal pose: of the IK results from q0 and the fixed starts that
        reach the pose, the one with the highest mean w on the path from q0; None if none."""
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

    @property
    def planned(self) -> str:
        """Which law the last plan chose: ``"reactive"`` or ``"posture"``."""
        return self._kind

    @property
    def goal_posture_planned(self) -> np.ndarray | None:
        """q_g (n,) of the last plan, or None when it chose the reactive law."""
        return None if self._q_goal is None else self._q_goal.copy()

    # -- the step -----------------------------------------------------------
    @property
    def plan(self) -> CompiledPlan:
        """The compiled form of the law the last plan chose (the reactive law before any)."""
        return self._plan

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        p = self._plan
        if self._goal is not None and not np.array_equal(pose, self._goal):
            p = self._reactive_plan  # a pose the plan is not for
        try:
            plan_step(q, pose, velocity, p.floats, p.ints, p.scratch, p.law, self._qdot)
        except TypingError:  # numba could not type the arguments (a list, a 2-D q)
            check_step_inputs(self.robot.n, q, pose, velocity)
            raise
        return self._qdot

    @property
    def info(self) -> ControlInfo:
        return self._state.step_info
