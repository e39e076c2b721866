"""A criterion's gradient as a linear cost: climb any criterion p(q) in one QP.

In :func:`~redundancy.tasks.solve_ik` the task adds ``-k xi(q)^T q_dot`` (xi = dp/dq,
k the weight), the term ``-k_w xi^T q_dot`` of the QP laws (:mod:`redundancy.control.qp`)
for a criterion other than w (for w itself, :class:`~redundancy.tasks.ManipulabilityTask`
is the same cost from the step's shared kinematics). Like that task it adds no
curvature: give a damping or a task with curvature in the same step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Task, positive
from .criterion import check_criterion, criterion_gradient
from .state import KinematicState

if TYPE_CHECKING:
    from ..control.criteria import Criterion

__all__ = ["GradientTask"]


class GradientTask(Task):
    """Maximise a criterion p(q): the linear cost ``-k xi(q)^T q_dot``, xi = dp/dq (n,).

    Args:
        criterion: a criterion of :mod:`redundancy.control.criteria` (JointLimits,
            ReferencePosture, DynamicManipulability, Clearance, a weighted sum, ...).
        weight: k > 0 [the cost's units per unit of p].
    """

    def __init__(self, criterion: Criterion, *, weight: float = 1.0) -> None:
        self.criterion = check_criterion(criterion, "a gradient task")
        self.k = positive(weight, "gradient task weight")

    def gradient(self, state: KinematicState) -> np.ndarray:
        """xi = dp/dq (n,) at the state."""
        return criterion_gradient(self.criterion, state)

    def value(self, state: KinematicState) -> float:
        """p(q) at the state."""
        return float(self.criterion.value(state.robot, state.q))

    def qp_terms(self, state: KinematicState, dt: float) -> tuple[np.ndarray | None, np.ndarray]:
        return None, -self.k * self.gradient(state)
