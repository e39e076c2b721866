"""A criterion of the paper's laws as a task: the joint rates k1 xi(q) to follow where the
levels above leave freedom.

Below a frame task in a null-space hierarchy this gives Yoshikawa's laws as compositions
of tasks (the tests hold them equal to the registry's laws to 1e-9)::

    level 1: FrameTrackTask(tool, r*, r_dot*, gain=h1 dt)   r_dot*_M = r_dot* - H1 (r - r*)  (6.4)
    level 2: CriterionTask(p, k1)                            q_dot_0 = k1 xi,  xi = dp/dq

    q_dot = J^+ r_dot*_M + (I - J^+ J) k1 xi                                          (4.8)

with p the measure of manipulability w (5.2), the taught posture
-1/2 (q - q_r)^T H2 (q - q_r) (6.1-6.3), the joint-limit distance or the clearance;
without level 2 it is the pseudo-inverse law (5.3).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NumericalError
from .base import Task, check_weight, positive
from .state import KinematicState

if TYPE_CHECKING:
    from ..control.criteria import Criterion

__all__ = ["CriterionTask", "check_criterion", "criterion_gradient"]


def check_criterion(criterion: Criterion, what: str) -> Criterion:
    """``criterion`` if it is a criterion of :mod:`redundancy.control.criteria`.

    Raises:
        InputError: it is not (the message names ``what`` and the criteria there are).
    """
    from ..control.criteria import Criterion

    if not isinstance(criterion, Criterion):
        raise InputError(
            f"{what} takes a criterion of redundancy.control.criteria (Manipulability, "
            f"ReferencePosture, JointLimits, Clearance, DynamicManipulability, a weighted sum "
            f"of them, or a CustomCriterion), got {type(criterion).__name__}"
        )
    return criterion


def criterion_gradient(criterion: Criterion, state: KinematicState) -> np.ndarray:
    """xi = dp/dq (n,) of the criterion at the state.

    Raises:
        NumericalError: the gradient is not n finite numbers.
    """
    xi = np.asarray(criterion.gradient(state.robot, state.q), dtype=float)
    if xi.shape != (state.n,) or not np.all(np.isfinite(xi)):
        raise NumericalError(
            f"criterion {getattr(criterion, 'name', type(criterion).__name__)}: "
            f"its gradient is not {state.n} finite numbers at q = {state.q.tolist()}"
        )
    return xi


class CriterionTask(Task):
    """Follow the joint rates k1 xi(q), xi = grad p(q) of a criterion p: the residual
    ``q_dot - k1 xi`` (error 0, Jacobian I, the rates fed forward as
    :class:`~redundancy.tasks.FrameTrackTask` feeds its target's velocity).

    In :func:`~redundancy.tasks.solve_hierarchy` (``method="nullspace"``) below a frame
    task it is the self-motion term k1 (I - J^+ J) xi of (4.8); in
    :func:`~redundancy.tasks.solve_ik` it is the cost ``1/2 W |q_dot - k1 xi|^2``.

    Args:
        criterion: a criterion of :mod:`redundancy.control.criteria` (Manipulability,
            ReferencePosture, JointLimits, Clearance, or a weighted sum of them).
        k1: the gain k1 > 0 of (4.8) [1/s for p in rad, or as p's units ask].
        weight: the cost's weight (a scalar or one per joint).
    """

    def __init__(self, criterion: Criterion, k1: float = 1.0, *, weight: npt.ArrayLike = 1.0):
        self.criterion = check_criterion(criterion, "a criterion task")
        self.k1 = positive(k1, "criterion task k1")
        self.weight = check_weight(weight, "criterion task")

    def rates(self, state: KinematicState) -> np.ndarray:
        """k1 xi(q) (n,) [rad/s or m/s] at the state."""
        return self.k1 * criterion_gradient(self.criterion, state)

    def error(self, state: KinematicState) -> np.ndarray:
        return np.zeros(state.n)

    def jacobian(self, state: KinematicState) -> np.ndarray:
        return np.eye(state.n)

    def feedforward(self, state: KinematicState) -> np.ndarray:
        """f = k1 xi (n,): the rates the residual ``q_dot - f`` asks for."""
        return self.rates(state)

    def qp_terms(self, state: KinematicState, dt: float) -> tuple[np.ndarray | None, np.ndarray]:
        w = np.broadcast_to(np.asarray(self.weight, dtype=float), (state.n,))
        return np.diag(w), -(w * self.rates(state))
