"""``qp-lookahead``: a QP law that plans once per goal, by looking ahead over the whole reach.

Why: a purely reactive law servoes the tool along the straight path to the goal.
On the reaching benchmark about one trial in ten ends short of the goal (MMC and
``qp-manipulability`` alike): the straight path leads the arm towards another
branch of the goal's self-motion set, a joint stops at its damper, and the
error stays large (median 0.55 of sum |e| at the end). Joint weighting and
pushes away from the nearest limit do not change the branch (see
docs/guide/reaching.md); knowing where the arm should end does.

The plan (once, when :func:`~redundancy.control.reach.reach` starts a reach), made by
the law's :class:`~redundancy.control.planner.GoalPlanner` (which holds no law), an
immutable :class:`~redundancy.control.planner.GoalPlan`:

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
from typing import TYPE_CHECKING

import numpy as np
from numba.core.errors import TypingError

from ..errors import InputError
from ..robot import Robot
from . import qp_kernels as QK
from .base import ControlInfo, Controller, check_step_inputs
from .criteria import Manipulability
from .kinematic_step import KinematicStep
from .plan import BOX_QP, CompiledPlan, plan_step
from .planner import POSTURE, REACTIVE, GoalPlan, GoalPlanner, LookaheadParameters  # noqa: F401 (POSTURE: still importable here)

if TYPE_CHECKING:
    from .settings import ReachSettings

__all__ = ["LookaheadParameters", "LookaheadQP"]


class LookaheadQP(Controller):
    """The planning QP law of the module docstring (registry name ``qp-lookahead``).

    Args:
        robot: the arm and its task (the IK starts of a joint without limits are drawn
            from [-pi, pi]).
        params: the gains (:class:`LookaheadParameters`).
        planner: the :class:`~redundancy.control.planner.GoalPlanner` that plans for the
            law (its composition's, when the registry makes the law); default a new one
            for ``robot`` and ``params``.

    :func:`~redundancy.control.reach.reach` calls :meth:`prepare` with the start,
    the goal and its settings before its loop; :attr:`plan` is then the plan's law, and
    :attr:`goal_plan` the plan (a :class:`~redundancy.control.planner.GoalPlan`), which
    the law's :attr:`composition` then follows too.

    Raises:
        InputError: a planner for another robot or other gains.
    """

    name = "qp-lookahead"
    plans_ahead = True

    def __init__(
        self,
        robot: Robot,
        params: LookaheadParameters | None = None,
        planner: GoalPlanner | None = None,
    ) -> None:
        lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
        self.robot = robot
        self.params = p = params if params is not None else LookaheadParameters()
        if planner is None:
            planner = GoalPlanner(robot, p)
        elif planner.robot is not robot or planner.params != p:
            raise InputError("qp-lookahead's planner must be for the law's robot and gains")
        self.planner = planner
        vlim = np.asarray(robot.velocity_limits, float)
        # the kinematic state (J, J+, w, dw/dq) that every plan's step computes and reads,
        # and the law vectors of the reactive and the posture QP (no law inside this one)
        self._state = KinematicStep(robot, Manipulability())
        self._reactive_law = QK.pack_law(BOX_QP, p.reactive.scalars(), lo, hi, vlim)
        self._posture_base = QK.pack_law(BOX_QP, p.posture.scalars(), lo, hi, vlim)
        self._posture_law: np.ndarray | None = None  # the posture QP's law vector, if planned
        self._bind()
        self._goal_plan: GoalPlan | None = None
        self._settings: ReachSettings | None = None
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
        """Plan the reach from q0 (n,) to the goal pose (4, 4) under ``settings`` with the
        :attr:`planner` (the look-ahead runs under the law's acceleration bound, from its
        q_dot_prev), and step by that plan; the law's :attr:`composition` is given the
        plan too (its step then follows it).

        The plan is kept while the goal and the settings stay the same (a reach that goes
        on from where the last one stopped, as the viewer's drag-follow does)."""
        s = settings
        Tg = np.ascontiguousarray(goal, dtype=float)
        gp = self._goal_plan
        if gp is not None and gp.is_for(Tg) and s == self._settings:
            return  # one plan per goal: the viewer's follow calls reach every few steps
        on, dv, prev = self._acceleration_views()
        bound = dv.copy() if on[0] != 0.0 else np.full(self.robot.n, math.inf)
        gp = self.planner.plan(q0, Tg, s, qdot_prev=prev.copy(), change_bound=bound)
        self._settings = s
        self._goal_plan = gp
        rp = self._reactive_plan
        self._plan, self._posture_law = rp, None
        if gp.q_goal is not None:
            law = QK.with_posture(self._posture_base, self.params.posture_gain,
                                  np.array(gp.q_goal))  # fmt: skip
            self._posture_law = law
            self._plan = CompiledPlan(rp.floats, rp.ints, rp.scratch, law, rp.n, rp.m)
        comp = self.composition
        if comp is not None and comp.plan is not None:
            comp.plan.value = gp  # the composition follows the plan the law made

    def goal_posture(self, q0: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        """q_g (n,) for the goal pose (the planner's
        :meth:`~redundancy.control.planner.GoalPlanner.goal_posture`)."""
        return self.planner.goal_posture(q0, goal)

    @property
    def goal_plan(self) -> GoalPlan | None:
        """The last plan (None before any)."""
        return self._goal_plan

    @property
    def planned(self) -> str:
        """Which law the last plan chose: ``"reactive"`` or ``"posture"``."""
        return REACTIVE if self._goal_plan is None else self._goal_plan.kind

    @property
    def goal_posture_planned(self) -> np.ndarray | None:
        """q_g (n,) of the last plan, or None when it chose the reactive law."""
        gp = self._goal_plan
        return None if gp is None or gp.q_goal is None else np.array(gp.q_goal)

    # -- the step -----------------------------------------------------------
    @property
    def plan(self) -> CompiledPlan:
        """The compiled form of the law the last plan chose (the reactive law before any)."""
        return self._plan

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        p = self._plan
        gp = self._goal_plan
        if gp is not None and not np.array_equal(pose, gp.goal):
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
