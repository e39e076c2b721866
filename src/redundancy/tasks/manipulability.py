"""Manipulability as a task: climb w (or log w) of a frame or a stack of frames, or the
dynamic manipulability w_d of a serial chain's tool."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InputError, NumericalError
from ..kinematics.tree import FrameSpec
from .base import Task, positive
from .state import KinematicState

__all__ = ["DynamicManipulabilityTask", "ManipulabilityTask"]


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


class DynamicManipulabilityTask(Task):
    """Maximise the dynamic manipulability of a serial chain's tool (Yoshikawa 1985),
    w_d = sqrt(det(J (M^T M)^-1 J^T)), J (m, n) the tool's Jacobian and M (n, n) the
    joint-space inertia: the linear cost -k grad(w_d) . q_dot, or, by default,
    -k grad(log w_d) . q_dot = -(k / w_d) grad(w_d) . q_dot.

    log w_d is the default because w_d scales with the arm's masses (about 7e3 on the
    URDF Panda, 1e11 on a light wrist arm), so that a weight k means the same on every
    robot; its gradient points the same way. Like :class:`ManipulabilityTask` it adds no
    curvature: give a damping or another task with curvature in the same step. It has no
    compiled form (a step that holds it goes through :func:`~redundancy.tasks.build_qp`
    and qpsolvers); the value and gradient are
    :func:`~redundancy.dynamics.dynamic_manipulability_and_gradient`'s, computed once per
    step.

    Args:
        weight: k > 0.
        log: climb log w_d (refused where w_d = 0, at a singularity) instead of w_d.
        torque_limits: normalize each joint torque by its effort limit (w_d of
            effort-scaled torques).

    Raises:
        ModelError: (at the step) the robot is a tree or has no inertia model, or (with
            ``torque_limits``) a joint has no effort limit.
        NumericalError: (at the step, with ``log``) w_d = 0.
    """

    def __init__(
        self, *, weight: float = 1.0, log: bool = True, torque_limits: bool = False
    ) -> None:
        self.k = positive(weight, "dynamic manipulability task weight")
        self.log = bool(log)
        self.torque_limits = bool(torque_limits)

    def value_and_gradient(self, state: KinematicState) -> tuple[float, np.ndarray]:
        """w_d (or log w_d) at the state and its gradient (n,)."""
        from ..dynamics import dynamic_manipulability_and_gradient

        wd, grad = dynamic_manipulability_and_gradient(
            state.robot, state.q, torque_limits=self.torque_limits
        )
        wd = float(wd)
        if not self.log:
            return wd, grad
        if not wd > 0:
            raise NumericalError(f"log w_d is undefined at q = {state.q.tolist()}: w_d = {wd}")
        return float(np.log(wd)), grad / wd

    def value(self, state: KinematicState) -> float:
        """w_d (or log w_d) at the state."""
        return self.value_and_gradient(state)[0]

    def qp_terms(self, state: KinematicState, dt: float) -> tuple[np.ndarray | None, np.ndarray]:
        return None, -self.k * self.value_and_gradient(state)[1]
