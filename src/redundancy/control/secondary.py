"""Manipulation vectors below the robot's task: r = f(q) with its Jacobian, for the
priority laws (:class:`~redundancy.control.priority.PriorityStack`,
:class:`~redundancy.control.task_priority.TaskPriority`)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..robot import Robot

__all__ = ["JointSubset", "LinkPoint", "SecondaryTask"]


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
