"""Tasks on the joints: a posture, one joint's target, and damping."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from . import kernels as K
from .base import Task, check_gain, check_weight
from .state import KinematicState

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["DampingTask", "JointTask", "PostureTask"]


class PostureTask(Task):
    """Drive q to a posture q* (n,): e = q - q*, J = I.

    Args:
        robot: the robot (for n and the check of q*).
        target: (n,) [rad or m]; weight a scalar or one cost per joint.
    """

    def __init__(
        self, robot: Robot, target: npt.ArrayLike, *, gain: float = 1.0,
        weight: npt.ArrayLike = 1.0,
    ) -> None:  # fmt: skip
        self.n = robot.n
        self._robot_name = robot.name
        self.set_target(robot.check_q(target, batch=False))
        self.gain = check_gain(gain, "posture task")
        self.weight = check_weight(weight, "posture task")
        if self.weight.ndim == 1 and self.weight.shape[0] != self.n:
            raise InputError(f"posture task: {self.weight.shape[0]} weights for {self.n} joints")
        self._w = np.ascontiguousarray(np.broadcast_to(self.weight, (self.n,)), dtype=float)

    def set_target(self, target: npt.ArrayLike) -> None:
        """A new posture (n,) [rad or m] (seen by the next step of a solver)."""
        t = np.array(target, dtype=float).reshape(-1)
        if t.shape != (self.n,) or not np.all(np.isfinite(t)):
            raise InputError(f"a posture of robot {self._robot_name!r} is {self.n} finite joint "
                             f"values, got shape {np.shape(target)}")  # fmt: skip
        t.setflags(write=False)
        self._target = t
        self._write_target(t)

    @property
    def target(self) -> np.ndarray:
        """The posture q* (n,) (read-only); assigning it is :meth:`set_target`."""
        return self._target

    @target.setter
    def target(self, value: npt.ArrayLike) -> None:
        self.set_target(value)

    def error(self, state: KinematicState) -> np.ndarray:
        return state.q - self.target

    def add_terms(self, state: KinematicState, dt: float, H: np.ndarray, c: np.ndarray) -> None:
        K.diagonal_terms(self._w, self.gain / dt, state.q, self.target, H, c)

    def jacobian(self, state: KinematicState) -> np.ndarray:
        return np.eye(state.n)


class JointTask(Task):
    """Drive one joint to a value: e = q_j - target (1,), J = the unit row e_j^T.

    Args:
        robot: the robot; ``joint`` a joint name or index.
        target: [rad or m].
    """

    def __init__(
        self, robot: Robot, joint: str | int, target: float, *, gain: float = 1.0,
        weight: float = 1.0,
    ) -> None:  # fmt: skip
        names = robot.joint_names
        if isinstance(joint, str):
            if joint not in names:
                raise InputError(f"joint {joint!r} is not one of {', '.join(names)}")
            j = names.index(joint)
        elif isinstance(joint, int | np.integer) and 0 <= int(joint) < robot.n:
            j = int(joint)
        else:
            raise InputError(f"a joint task's joint is a name or an index 0..{robot.n - 1}, "
                             f"got {joint!r}")  # fmt: skip
        self.joint = j
        self.set_target(target)
        self.gain = check_gain(gain, "joint task")
        self.weight = check_weight(weight, "joint task")
        if self.weight.ndim != 0:
            raise InputError("a joint task's weight is one number")

    def set_target(self, target: float) -> None:
        """A new target [rad or m] (seen by the next step of a solver)."""
        if not isinstance(target, int | float | np.floating | np.integer) \
                or not np.isfinite(target):  # fmt: skip
            raise InputError(f"joint task target must be a finite number, got {target!r}")
        self._target = float(target)
        self._write_target(np.array(self._target))

    @property
    def target(self) -> float:
        """The joint's target [rad or m]; assigning it is :meth:`set_target`."""
        return self._target

    @target.setter
    def target(self, value: float) -> None:
        self.set_target(value)

    def error(self, state: KinematicState) -> np.ndarray:
        return np.array([state.q[self.joint] - self.target])

    def jacobian(self, state: KinematicState) -> np.ndarray:
        J = np.zeros((1, state.n))
        J[0, self.joint] = 1.0
        return J


class DampingTask(Task):
    """Damping: the cost ``1/2 lambda |q_dot|^2`` (lambda = ``weight``; a scalar or per joint)."""

    def __init__(self, weight: npt.ArrayLike = 1e-3) -> None:
        self.weight = check_weight(weight, "damping task")

    def error(self, state: KinematicState) -> np.ndarray:
        return np.zeros(state.n)

    def jacobian(self, state: KinematicState) -> np.ndarray:
        return np.eye(state.n)

    def qp_terms(self, state: KinematicState, dt: float) -> tuple[np.ndarray | None, np.ndarray]:
        w = np.broadcast_to(np.asarray(self.weight, dtype=float), (state.n,))
        if w.shape != (state.n,):
            raise InputError(f"damping task: {w.shape[0]} weights for {state.n} joints")
        return np.diag(w), np.zeros(state.n)

    def add_terms(self, state: KinematicState, dt: float, H: np.ndarray, c: np.ndarray) -> None:
        if self.weight.ndim == 1 and self.weight.shape[0] != state.n:
            raise InputError(f"damping task: {self.weight.shape[0]} weights for {state.n} joints")
        w = np.ascontiguousarray(np.broadcast_to(self.weight, (state.n,)), dtype=float)
        K.diagonal_terms(w, 0.0, state.q, state.q, H, c)
