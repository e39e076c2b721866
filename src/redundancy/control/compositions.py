"""The registry's laws written as compositions of tasks and limits (issue 21).

A :class:`Composition` is one law's step built from the :mod:`redundancy.tasks` package
alone: at each step it sets the tool's frame task from the reference and solves

- for the gradient-projection family, the null-space hierarchy::

      level 1: FrameTrackTask(tool, r*, r_dot*, gain = H1 dt)    r_dot*_M = r_dot* - H1 (r - r*)  (6.4)
      level 2: CriterionTask(p, k1)                               k1 (I - J^+ J) xi               (4.8)

  ((5.3) without level 2; (6.3) with the taught posture);
- for ``qp-manipulability``, one weighted QP of the tool's FrameTrackTask (weight
  beta0 / sum|e|, e the servo error), a ManipulabilityTask (k_w), a DampingTask, the
  joint dampers (JointPositionLimit) and the VelocityLimit;
- for ``mmc`` (Haviland & Corke 2020), one weighted QP of the tool's FrameTrackTask on
  nu with the weight 1 / sum|e| (their slack delta = nu - J q_dot, whose cost
  1/2 |delta|^2 / e is this task's), a ManipulabilityTask (weight 1), a DampingTask
  (0.01) and their joint dampers (0.9 rad, 0.05 rad, gain 1 rad/s).

:func:`~redundancy.control.registry.compose` builds the one a registry entry names;
``tests/test_tasks_laws.py`` holds every such entry's law equal to its composition (to
1e-9 on the null-space laws, 1e-8 on the QP). The registry's laws themselves run fused
compiled kernels, 100x and more faster than these Python compositions; a composition is
the definition that a reader can take apart and extend.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..kinematics import forward_kinematics
from ..robot import Robot
from .criteria import Criterion
from .mmc import ZERO_ERROR, MMCParameters
from .qp import QPParameters

if TYPE_CHECKING:
    from ..tasks import Limit, Task

__all__ = ["Composition", "mmc_composition", "null_space_composition", "qp_composition"]

#: the two ways a composition is solved
METHODS = ("nullspace", "weighted")


@dataclass(frozen=True)
class Composition:
    """A law as tasks and limits (see the module's docstring).

    Attributes:
        robot: a serial chain (its tool frame is the frame task's).
        method: ``"nullspace"`` (strict priorities, :func:`~redundancy.tasks.solve_hierarchy`)
            or ``"weighted"`` (one QP, :func:`~redundancy.tasks.solve_ik`).
        criterion: the criterion of level 2 (``"nullspace"``; None for (5.3)); None for
            ``"weighted"``, whose criterion is the tool's ManipulabilityTask.
        k1: the null-space gain of (4.8).
        feedback: H1 of (6.4) [1/s] (None: no feedback; the frame task then holds the
            tool's own pose, so that only r_dot* counts, as in the law).
        qp: the gains of the weighted QP (``method="weighted"``): the QP laws'
            (:class:`~redundancy.control.qp.QPParameters`) or MMC's
            (:class:`~redundancy.control.mmc.MMCParameters`).
        description: the composition in one line.
    """

    robot: Robot
    method: str
    criterion: Criterion | None = None
    k1: float = 1.0
    feedback: float | None = None
    qp: QPParameters | MMCParameters | None = None
    description: str = ""

    def tasks(
        self, q: npt.ArrayLike, pose: npt.ArrayLike, velocity: npt.ArrayLike, dt: float
    ) -> tuple[list[list[Task]], list[Limit]]:
        """The step's levels of tasks (one level for ``"weighted"``) and its limits."""
        from ..tasks import (
            DampingTask,
            FrameTrackTask,
            JointPositionLimit,
            ManipulabilityTask,
            VelocityLimit,
        )

        robot = self.robot
        Q = robot.check_q(q, batch=False)
        T = np.asarray(pose, dtype=float)
        v = np.asarray(velocity, dtype=float)
        frames = forward_kinematics(robot, Q)
        tip = robot.tips[0]
        if self.feedback is None:  # the law reads no pose error: hold the tool's own pose
            target, gain = frames[-1], 1.0
        else:
            target, gain = T, self.feedback * dt
            if not 0 < gain <= 1:
                raise InputError(f"feedback H1 = {self.feedback} needs dt <= 1 / H1, got dt = {dt}")
        if self.method == "nullspace":
            track = FrameTrackTask(tip, target, v, mask=robot.task, gain=gain)
            levels: list[list[Task]] = [[track]]
            if self.criterion is not None:
                from ..tasks import CriterionTask

                levels.append([CriterionTask(self.criterion, self.k1)])
            return levels, []
        from . import qp_kernels as QK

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
        p = self.qp if self.qp is not None else QPParameters()
        beta = p.task_weight / max(err, 1e-6)
        track = FrameTrackTask(tip, target, v, mask=robot.task, gain=gain, weight=beta)
        vmax = np.where(np.isfinite(robot.velocity_limits), robot.velocity_limits, p.free_speed)
        tasks: list[Task] = [track, ManipulabilityTask(tip, weight=p.gradient_gain),
                             DampingTask(p.damping)]  # fmt: skip
        limits: list[Limit] = [
            JointPositionLimit(robot, influence=p.influence, stop=p.stop, gain=p.damper_gain),
            VelocityLimit(robot, vmax),
        ]
        return [tasks], limits

    def step(
        self, q: npt.ArrayLike, pose: npt.ArrayLike, velocity: npt.ArrayLike, dt: float = 0.01
    ) -> np.ndarray:
        """q_dot (n,) [rad/s or m/s] of one step for the desired tool pose (4, 4) and
        velocity (6,) [m/s, rad/s], the tasks' gains read for a step of dt [s]."""
        from ..tasks import solve_hierarchy, solve_ik

        levels, limits = self.tasks(q, pose, velocity, dt)
        if self.method == "nullspace":
            return solve_hierarchy(self.robot, q, levels, method="nullspace", dt=dt)
        return solve_ik(self.robot, q, levels[0], limits, dt=dt)


def _scalar_feedback(feedback: Any, what: str) -> float | None:
    if feedback is None:
        return None
    h = np.asarray(feedback, dtype=float).reshape(-1)
    if h.size == 0 or not np.all(h == h[0]) or not np.isfinite(h[0]) or not h[0] > 0:
        raise InputError(f"{what}: a composition takes one feedback gain H1 > 0 (the frame "
                         f"task's gain H1 dt), got {np.asarray(feedback).tolist()}")  # fmt: skip
    return float(h[0])


def null_space_composition(
    robot: Robot,
    criterion: Criterion | None,
    k1: float = 1.0,
    feedback: float | Sequence[float] | None = None,
) -> Composition:
    """(5.3) (criterion None) or (4.8) with ``criterion``, with (6.4) where ``feedback``."""
    h1 = _scalar_feedback(feedback, "null-space composition")
    fb = "" if h1 is None else f", gain {h1:g} dt (6.4)"
    desc = f"FrameTrackTask(tool{fb})"
    if criterion is not None:
        desc += (
            f" > CriterionTask({getattr(criterion, 'name', type(criterion).__name__)}, k1 {k1:g})"
        )
    return Composition(robot, "nullspace", criterion, float(k1), h1, None, desc)


def qp_composition(
    robot: Robot, qp: QPParameters | None = None, feedback: float | Sequence[float] | None = None
) -> Composition:
    """``qp-manipulability``: one weighted QP of tasks and limits."""
    p = qp if qp is not None else QPParameters()
    if p.task != "weighted":
        raise InputError(f"the QP composition is of the weighted task, not {p.task!r}")
    h1 = _scalar_feedback(feedback, "QP composition")
    desc = (f"FrameTrackTask(tool, weight {p.task_weight:g}/sum|e|) + ManipulabilityTask(k_w "
            f"{p.gradient_gain:g}) + DampingTask({p.damping:g}) | JointPositionLimit("
            f"{p.influence:g} rad) + VelocityLimit")  # fmt: skip
    return Composition(robot, "weighted", None, 1.0, h1, p, desc)


def mmc_composition(robot: Robot, params: MMCParameters | None = None) -> Composition:
    """``mmc``: one weighted QP of tasks and limits (their slack folded into the task)."""
    m = params if params is not None else MMCParameters()
    desc = (f"FrameTrackTask(tool, weight 1/sum|e|) + ManipulabilityTask(1) + DampingTask("
            f"{m.damping:g}) | JointPositionLimit({m.influence:g} rad, gain 1)")  # fmt: skip
    return Composition(robot, "weighted", None, 1.0, None, m, desc)
