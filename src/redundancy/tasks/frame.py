"""The pose of a frame, any of its six rows, against a target in the world."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..task import Task as Mask
from . import kernels as K
from .base import Task, check_gain, check_weight
from .state import KinematicState

__all__ = ["FrameTask", "inverse_left_jacobian", "rotation_log"]


def rotation_log(R: np.ndarray) -> np.ndarray:
    """The rotation vector phi (3,) [rad] with exp([phi]x) = R (3, 3), ``|phi| <= pi``."""
    c = min(1.0, max(-1.0, (np.trace(R) - 1.0) / 2.0))
    th = float(np.arccos(c))
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-9:
        return 0.5 * v
    if np.pi - th < 1e-6:
        # near pi: the axis from the symmetric part
        B = (R + np.eye(3)) / 2.0
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / np.sqrt(max(B[k, k], 1e-300))
        if axis @ v < 0:
            axis = -axis
        return th * axis / np.linalg.norm(axis)
    return th / (2.0 * np.sin(th)) * v


def inverse_left_jacobian(phi: npt.ArrayLike) -> np.ndarray:
    """J_l^{-1}(phi) (3, 3) of SO(3): d(log(R))/dt = J_l^{-1} omega for dR/dt = [omega]x R."""
    p = np.asarray(phi, dtype=float)
    th = float(np.linalg.norm(p))
    K = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    if th < 1e-6:
        return np.eye(3) - 0.5 * K + K @ K / 12.0
    b = 1.0 / th**2 - (1.0 + np.cos(th)) / (2.0 * th * np.sin(th))
    return np.eye(3) - 0.5 * K + b * (K @ K)


class FrameTask(Task):
    """Drive a frame's pose to a world target, on the rows of ``mask``.

    The error is e = [p - p*; log(R R*^T)] (6,) [m; rad], both in world axes, and its
    Jacobian [J_v; J_l^{-1}(e_r) J_w] (the frame's ``LOCAL_WORLD_ALIGNED`` Jacobian,
    with the exact rate of the rotation error), restricted to the mask's rows.

    Args:
        frame: a frame name of the robot.
        target: (4, 4) world pose, or (3,) world position (then only position rows
            may be masked in).
        mask: the rows, as for :class:`redundancy.task.Task` (``"pose"``, ``"position"``,
            ``"x,y,rz"``, ...).
        gain: alpha in (0, 1].
        weight: a scalar, or one cost per masked row.
        relative_to: another frame B: the target is then B's pose times ``target``
            (``target`` is the pose in B), so the task follows B as it moves; the error
            is still in world axes, and its Jacobian holds B's motion too.
    """

    #: how many frame targets have been set, by any task (a count, only ever increased):
    #: an IKSolver whose tasks last read its solve_twists views at this count knows
    #: that no target has been set since, and skips binding them again
    _retargets: ClassVar[int] = 0

    def __init__(
        self,
        frame: str,
        target: npt.ArrayLike,
        *,
        mask: str | Mask | tuple[str, ...] = "pose",
        gain: float = 1.0,
        weight: npt.ArrayLike = 1.0,
        relative_to: str | None = None,
    ) -> None:
        if not isinstance(frame, str):
            raise InputError(f"a frame task names its frame by a string, got {frame!r}")
        if relative_to is not None and (not isinstance(relative_to, str) or relative_to == frame):
            raise InputError(f"relative_to names another frame than {frame!r}, got {relative_to!r}")
        self.frame = frame
        self.relative_to = relative_to
        self.frames = (frame,) if relative_to is None else (frame, relative_to)
        self.rows = np.array(Mask.parse(mask).rows, dtype=np.int64)
        self.gain = check_gain(gain, "frame task")
        self.weight = check_weight(weight, "frame task")
        if self.weight.ndim == 1 and self.weight.shape[0] != self.rows.shape[0]:
            raise InputError(f"frame task: {self.weight.shape[0]} weights for "
                             f"{self.rows.shape[0]} masked rows")  # fmt: skip
        self._w = np.ascontiguousarray(np.broadcast_to(self.weight, self.rows.shape), dtype=float)
        self.set_target(target)

    def set_target(self, target: npt.ArrayLike) -> None:
        """A new target: (4, 4) world pose or (3,) world position."""
        if (isinstance(target, np.ndarray) and target.shape == (4, 4)
                and target.dtype == np.float64):  # fmt: skip
            # the servo's path, every step: one compiled check of the whole pose
            T = np.array(target, order="C")
            if K.pose_defect(T) <= 1e-6:
                T.setflags(write=False)
                self._target = T
                FrameTask._retargets += 1
                self._write_target(T)
                return
        T = np.array(target, dtype=float)
        if T.shape == (3,):
            if np.any(self.rows >= 3):
                raise InputError("a position target (3,) needs a position mask; give a 4 x 4 "
                                 "pose for rotation rows")  # fmt: skip
            full = np.eye(4)
            full[:3, 3] = T
            T = full
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"a frame target is a finite (4, 4) pose or (3,) position, "
                             f"got shape {T.shape}")  # fmt: skip
        R = T[:3, :3]
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise InputError("a frame target's rotation is not a rotation matrix")
        T = np.ascontiguousarray(T)
        T.setflags(write=False)
        self._target = T
        FrameTask._retargets += 1
        self._write_target(T)

    @property
    def target(self) -> np.ndarray:
        """The target (4, 4) (in ``relative_to``'s frame if given; read-only); assigning
        it is :meth:`set_target`."""
        return self._target

    @target.setter
    def target(self, value: npt.ArrayLike) -> None:
        self.set_target(value)

    def world_target(self, state: KinematicState) -> np.ndarray:
        """The target's world pose (4, 4) at the state."""
        if self.relative_to is None:
            return self.target
        return state.pose(self.relative_to) @ self.target

    def full_error(self, state: KinematicState) -> np.ndarray:
        """The six-row error [p - p*; log(R R*^T)] (6,)."""
        T = state.pose(self.frame)
        G = self.world_target(state)
        e = np.empty(6)
        e[:3] = T[:3, 3] - G[:3, 3]
        e[3:] = rotation_log(T[:3, :3] @ G[:3, :3].T)
        return e

    def error(self, state: KinematicState) -> np.ndarray:
        return self.full_error(state)[self.rows]

    def jacobian(self, state: KinematicState) -> np.ndarray:
        J = np.array(state.jacobian(self.frame))
        if self.relative_to is not None:
            # d(p - p_B - R_B p_rel) = v - v_B + [R_B p_rel]x w_B; the rotation error's
            # spatial rate is w - M w_B, M = R R*^T
            JB = state.jacobian(self.relative_to)
            TB = state.pose(self.relative_to)
            r = TB[:3, :3] @ self.target[:3, 3]
            K = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
            J[:3] += -JB[:3] + K @ JB[3:]
            M = state.pose(self.frame)[:3, :3] @ self.world_target(state)[:3, :3].T
            J[3:] -= M @ JB[3:]
        if np.any(self.rows >= 3):
            J[3:] = inverse_left_jacobian(self.full_error(state)[3:]) @ J[3:]
        return J[self.rows]

    def add_terms(self, state: KinematicState, dt: float, H: np.ndarray, c: np.ndarray) -> None:
        """The terms of :meth:`Task.qp_terms`, compiled (:func:`.kernels.frame_terms`) for a
        world target."""
        if self.relative_to is not None:
            super().add_terms(state, dt, H, c)
            return
        K.frame_terms(state.pose(self.frame), self.target, state.jacobian(self.frame),
                      self.rows, self._w, self.gain / dt, H, c)  # fmt: skip
