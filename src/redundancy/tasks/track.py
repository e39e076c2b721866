"""A frame task whose target moves: the pose error, and the target's velocity fed forward."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..task import Task as Mask
from .base import Task
from .frame import FrameTask, inverse_left_jacobian
from .state import KinematicState

__all__ = ["FrameTrackTask"]


class FrameTrackTask(Task):
    """Follow a moving world target: a :class:`FrameTask` plus the target's velocity.

    Its cost is ``1/2 |J q_dot + (alpha / dt) e - f|_W^2`` with e and J the frame
    task's, and f the rate at which e's rows must change to follow the target: for a
    target moving at (v*, omega*) [m/s, rad/s] (world axes),
    ``f = [v*; J_l^{-1}(e_r) R R*^T omega*]`` on the mask's rows (the rotation error
    log(R R*^T) moves at J_l^{-1}(e_r) (omega - R R*^T omega*)). With f = 0 it is the
    frame task. :meth:`feedforward` gives f; :func:`~redundancy.tasks.solve_hierarchy`
    reads it as part of the residual.

    Args:
        frame: a frame name.
        target: (4, 4) world pose, or (3,) position for a position mask.
        velocity: (6,) the target's (v*, omega*), or (3,) v* alone (omega* = 0).
        mask, gain, weight: as for :class:`FrameTask`.
    """

    def __init__(
        self,
        frame: str,
        target: npt.ArrayLike,
        velocity: npt.ArrayLike = (0.0, 0.0, 0.0),
        *,
        mask: str | Mask | tuple[str, ...] = "pose",
        gain: float = 1.0,
        weight: npt.ArrayLike = 1.0,
    ) -> None:
        self.task = FrameTask(frame, target, mask=mask, gain=gain, weight=weight)
        self.frame = frame
        self.frames = self.task.frames
        self.gain = self.task.gain
        self.weight = self.task.weight
        self.rows = self.task.rows
        self.velocity = np.zeros(6)
        self.set_reference(target, velocity)

    def set_reference(self, target: npt.ArrayLike, velocity: npt.ArrayLike) -> None:
        """A new target and its velocity (6,) or (3,) [m/s, rad/s]."""
        v = np.array(velocity, dtype=float).reshape(-1)
        if v.shape not in ((3,), (6,)) or not np.all(np.isfinite(v)):
            raise InputError(f"a target velocity is 6 finite numbers (vx, vy, vz, wx, wy, wz) "
                             f"or 3 (vx, vy, vz), got {velocity!r}")  # fmt: skip
        self.task.set_target(target)
        self.target = self.task.target
        vel = np.zeros(6)
        vel[: v.shape[0]] = v
        vel.setflags(write=False)
        self.velocity = vel

    def error(self, state: KinematicState) -> np.ndarray:
        return self.task.error(state)

    def jacobian(self, state: KinematicState) -> np.ndarray:
        return self.task.jacobian(state)

    def feedforward(self, state: KinematicState) -> np.ndarray:
        """f (k,): the rate the error's rows must follow [m/s, rad/s]."""
        f = np.empty(6)
        f[:3] = self.velocity[:3]
        if np.any(self.rows >= 3):
            e = self.task.full_error(state)
            E = state.pose(self.frame)[:3, :3] @ self.target[:3, :3].T
            f[3:] = inverse_left_jacobian(e[3:]) @ (E @ self.velocity[3:])
        else:
            f[3:] = 0.0
        return f[self.rows]

    def _feedforward_c(self, state: KinematicState) -> np.ndarray:
        J = self.jacobian(state)
        w = np.broadcast_to(np.asarray(self.weight, dtype=float), (J.shape[0],))
        return -(J.T @ (w * self.feedforward(state)))

    def qp_terms(self, state: KinematicState, dt: float) -> tuple[np.ndarray | None, np.ndarray]:
        H, c = self.task.qp_terms(state, dt)
        return H, c + self._feedforward_c(state)

    def add_terms(self, state: KinematicState, dt: float, H: np.ndarray, c: np.ndarray) -> None:
        self.task.add_terms(state, dt, H, c)
        if np.any(self.velocity):
            c += self._feedforward_c(state)
