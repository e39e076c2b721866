"""The second approach of section 3: a second manipulation vector under strict priority.

Nakamura, Hanafusa and Yoshikawa's task-priority scheme (the paper's ref. [9]):

    q_dot = J1^+ v1 + (J2 N1)^+ (v2 - J2 J1^+ v1) + N12 k1 xi,

N1 = I - J1^+ J1 and N12 = N1 - (J2 N1)^+ (J2 N1) the null space left by both
subtasks, still available to a criterion xi. v1 and v2 carry the feedback
(6.4) of their own subtask.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..kinematics import kernels as K
from ..robot import Robot
from . import kernels as CK
from .base import (
    ControlInfo,
    Controller,
    Damping,
    check_step_inputs,
    gains6,
    positive_number,
)
from .criteria import Criterion
from .projection import damped_pinv

__all__ = ["JointSubset", "LinkPoint", "SecondaryTask", "TaskPriority"]

SecondaryReference = Callable[[float], tuple[npt.ArrayLike, npt.ArrayLike]]


class SecondaryTask(ABC):
    """A second manipulation vector r2 = f2(q) with its Jacobian J2."""

    @abstractmethod
    def value(self, robot: Robot, frames: np.ndarray, q: np.ndarray) -> np.ndarray:
        """r2, shape (k,)."""

    @abstractmethod
    def jacobian(self, robot: Robot, frames: np.ndarray, J: np.ndarray) -> np.ndarray:
        """J2 = d r2 / dq, shape (k, n)."""


@dataclass(frozen=True)
class LinkPoint(SecondaryTask):
    """The position (some of x, y, z) of a point fixed to joint frame ``frame``.

    ``frame`` is a joint index 0..n-1 (the frame after that joint's motion) or n
    for the tool frame; ``offset`` (3,) is the point in that frame [m].
    """

    frame: int
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    components: tuple[int, ...] = (0, 1, 2)

    def __post_init__(self) -> None:
        comps = tuple(self.components)
        if not comps or any(not isinstance(c, int | np.integer) or not 0 <= c <= 2 for c in comps):
            raise InputError(
                f"link point components must be indices 0 (x), 1 (y) or 2 (z), got {comps!r}"
            )
        if not isinstance(self.frame, int | np.integer) or self.frame < 0:
            raise InputError(f"link frame must be a joint index >= 0, got {self.frame!r}")
        if np.asarray(self.offset, dtype=float).shape != (3,):
            raise InputError(f"link point offset must be 3 numbers [m], got {self.offset!r}")

    def _point(self, frames: np.ndarray) -> np.ndarray:
        F = frames[self.frame]
        return F[:3, :3] @ np.asarray(self.offset, dtype=float) + F[:3, 3]

    def value(self, robot: Robot, frames: np.ndarray, q: np.ndarray) -> np.ndarray:
        return self._point(frames)[list(self.components)]

    def jacobian(self, robot: Robot, frames: np.ndarray, J: np.ndarray) -> np.ndarray:
        if not 0 <= self.frame <= robot.n:
            raise InputError(f"link frame {self.frame} out of range 0..{robot.n}")
        p = self._point(frames)
        Jp = np.zeros((3, robot.n))
        for i in range(min(self.frame + 1, robot.n)):
            if robot.revolute[i]:
                z = J[3:, i]
                Jp[:, i] = np.cross(z, p - frames[i, :3, 3])
            else:
                Jp[:, i] = J[:3, i]
        return Jp[list(self.components)]


@dataclass(frozen=True)
class JointSubset(SecondaryTask):
    """r2 = the joint values q[indices]: the paper's section 6 idea of taking q itself
    as the second manipulation vector."""

    indices: Sequence[int]

    def value(self, robot: Robot, frames: np.ndarray, q: np.ndarray) -> np.ndarray:
        return q[list(self.indices)]

    def jacobian(self, robot: Robot, frames: np.ndarray, J: np.ndarray) -> np.ndarray:
        return np.eye(robot.n)[list(self.indices)]


def _pinv(A: np.ndarray, damping: Damping | None) -> np.ndarray:
    return damped_pinv(A, damping, rcond=1e-12)


class TaskPriority(Controller):
    """Two subtasks with strict priority, and a criterion in what remains (section 3).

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
        if criterion is not None:
            k1 = positive_number(k1, "k1 (with a criterion)")
        self.robot = robot
        self.secondary = secondary
        self.secondary_reference = secondary_reference
        self.criterion = criterion
        self.k1 = float(k1)
        self._h1 = gains6(robot, feedback)
        self._h2 = None if secondary_feedback is None else np.asarray(secondary_feedback, float)
        if self._h2 is not None and (not np.all(np.isfinite(self._h2)) or np.any(self._h2 <= 0)):
            raise InputError(f"secondary feedback gains must be > 0, got {self._h2.tolist()}")
        self.damping = damping
        c = robot.chain
        self._frames = np.empty((c.n + 1, 4, 4))
        self._J = np.empty((6, c.n))
        self._e6 = np.zeros(6)
        self._info = ControlInfo(0.0, 0.0, 0.0, 0.0)

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        robot, c = self.robot, self.robot.chain
        check_step_inputs(robot.n, q, pose, velocity)
        Q = q
        K.forward(Q, c.parents, c.axes, c.types, self._frames)
        K.jacobian(self._frames, c.axes, c.types, self._J)
        rows = list(robot.task.rows)
        J1 = self._J[rows]
        v1 = np.asarray(velocity, dtype=float)[rows].copy()
        if np.any(self._h1):
            CK.task_error(self._frames, np.ascontiguousarray(pose, float), self._e6)
            v1 -= self._h1[rows] * self._e6[rows]
        J1p = _pinv(J1, self.damping)
        N1 = np.eye(robot.n) - J1p @ J1
        J2 = self.secondary.jacobian(robot, self._frames, self._J)
        r2_ref, r2dot_ref = (
            np.asarray(a, dtype=float).reshape(-1) for a in self.secondary_reference(t)
        )
        v2 = r2dot_ref.copy()
        if self._h2 is not None:
            v2 -= self._h2 * (self.secondary.value(robot, self._frames, Q) - r2_ref)
        J2N1 = J2 @ N1
        J2N1p = _pinv(J2N1, self.damping)
        qdot = J1p @ v1 + J2N1p @ (v2 - J2 @ (J1p @ v1))
        w = float(np.sqrt(max(np.linalg.det(J1 @ J1.T), 0.0)))
        p, null = 0.0, 0.0
        if self.criterion is not None:
            xi = self.criterion.gradient(robot, Q)
            N12 = N1 - J2N1p @ J2N1
            q0 = self.k1 * (N12 @ xi)
            qdot = qdot + q0
            p = self.criterion.value(robot, Q)
            null = float(np.linalg.norm(q0))
        self._info = ControlInfo(w=w, p=p, k1=self.k1, null_speed=null)
        return self._limit_change(np.ascontiguousarray(qdot, dtype=float))

    @property
    def info(self) -> ControlInfo:
        return self._info
