"""The second approach of section 3: a second manipulation vector under strict priority.

Nakamura, Hanafusa and Yoshikawa's task-priority scheme (the paper's ref. [9]):

    q_dot = J1^+ v1 + (J2 N1)^+ (v2 - J2 J1^+ v1) + N12 k1 xi,

N1 = I - J1^+ J1 and N12 = N1 - (J2 N1)^+ (J2 N1) the null space left by both
subtasks, still available to a criterion xi. v1 and v2 carry the feedback
(6.4) of their own subtask.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..robot import Robot
from .base import Damping
from .criteria import Criterion
from .priority import PriorityStack, TaskLevel
from .secondary import JointSubset, LinkPoint, SecondaryTask

__all__ = ["JointSubset", "LinkPoint", "SecondaryTask", "TaskPriority"]

SecondaryReference = Callable[[float], tuple[npt.ArrayLike, npt.ArrayLike]]
RCOND = 1e-12  # the SVD cut of the pseudo-inverses (singular values below 1e-12 sigma_max)


class TaskPriority(PriorityStack):
    """Two subtasks with strict priority, and a criterion in what remains (section 3): the
    :class:`~redundancy.control.priority.PriorityStack` of one level below the robot's task
    (method ``"recursive"``; pseudo-inverses by SVD with rcond 1e-12).

    Args:
        robot: the robot; its task is the first subtask.
        secondary: the second manipulation vector r2 = f2(q).
        secondary_reference: t -> (r2*(t), r2_dot*(t)).
        criterion, k1: optional criterion for the remaining null space N12.
        feedback: H1 of (6.4) for the first subtask.
        secondary_feedback: the same for the second subtask.
        damping: damped least squares for both inverses.
    """

    name = "task-priority"

    def __init__(
        self,
        robot: Robot,
        secondary: SecondaryTask,
        secondary_reference: SecondaryReference,
        *,
        criterion: Criterion | None = None,
        k1: float = 0.0,
        feedback: float | npt.ArrayLike | None = None,
        secondary_feedback: float | npt.ArrayLike | None = None,
        damping: Damping | None = None,
    ) -> None:
        h2 = None if secondary_feedback is None else np.asarray(secondary_feedback, float)
        if h2 is not None and (not np.all(np.isfinite(h2)) or np.any(h2 <= 0)):
            raise InputError(f"secondary feedback gains must be > 0, got {h2.tolist()}")
        super().__init__(robot, [TaskLevel(secondary, secondary_reference, h2)],
                         method="recursive", criterion=criterion, k1=k1, feedback=feedback,
                         damping=damping, rcond=RCOND)  # fmt: skip
        self.secondary = secondary
        self.secondary_reference = secondary_reference
