"""Manipulability as a task: climb w (or log w) of a frame or a stack of frames."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError, NumericalError
from ..kinematics.tree import FrameSpec
from .base import Task, positive
from .state import KinematicState

__all__ = ["ManipulabilityTask"]


class ManipulabilityTask(Task):
    """Maximise w = sqrt(det(J J^T)) of a stack of frames (eq. 2.5): the linear cost
    -k grad(w) . q_dot, or -k grad(log w) . q_dot = -(k / w) grad(w) . q_dot.

    It adds no curvature, so it needs a damping or another task with curvature in the
    same step (the damping then sets the step: q_dot = (k / lambda) grad(w) alone).

    Args:
        frames: a frame name, or a list of names or (name, task) pairs, as for
            :func:`~redundancy.stack_manipulability`.
        weight: k > 0.
        log: climb log w instead of w (scale-free; refused where w = 0).
    """

    def __init__(
        self, frames: FrameSpec | Sequence[FrameSpec], *, weight: float = 1.0, log: bool = False
    ) -> None:
        stack = [frames] if isinstance(frames, str | tuple) else list(frames)
        if not stack:
            raise InputError("a manipulability task needs at least one frame")
        self.stack: tuple[FrameSpec, ...] = tuple(stack)
        self.frames = tuple(s if isinstance(s, str) else s[0] for s in stack)
        self.k = positive(weight, "manipulability task weight")
        self.log = bool(log)

    def value(self, state: KinematicState) -> float:
        """w (or log w) at the state."""
        w, _ = state.manipulability_and_gradient(self.stack)
        return float(np.log(w)) if self.log else w

    def qp_terms(self, state: KinematicState, dt: float) -> tuple[np.ndarray | None, np.ndarray]:
        w, grad = state.manipulability_and_gradient(self.stack)
        if self.log:
            if not w > 0:
                raise NumericalError(f"log w of {', '.join(self.frames)} is undefined: w = {w}")
            return None, -(self.k / w) * grad
        return None, -self.k * grad
