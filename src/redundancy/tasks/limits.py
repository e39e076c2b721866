"""Limits of a step, each a set of linear inequalities G q_dot <= h.

- :class:`JointPositionLimit`: velocity dampers (Faverjon & Tournassoud), the same as
  the box-QP laws' (:mod:`redundancy.control.qp`): within ``influence`` of a limit a
  joint's speed towards it is bounded by xi_d (d - rho_s) / (rho_i - rho_s), d its
  distance to the limit, so it stops ``stop`` short of it.
- :class:`VelocityLimit`: ``|q_dot_i| <= qdot_max_i``.
- :class:`AccelerationLimit`: ``|q_dot_i - q_dot_prev_i| <= a_max_i dt``.

A joint with an infinite bound gets no row.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..models.catalog import PANDA_ACCELERATION_LIMITS, documented_acceleration_limits
from . import kernels as K
from .base import BoxLimit, positive
from .state import KinematicState

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = [
    "PANDA_ACCELERATION_LIMITS",
    "AccelerationLimit",
    "JointPositionLimit",
    "VelocityLimit",
    "acceleration_limits",
]


def acceleration_limits(robot: Robot) -> np.ndarray:
    """The joint acceleration limits (n,) [rad/s^2 or m/s^2] of ``robot``: its own
    (:attr:`~redundancy.robot.Robot.acceleration_limits`) where it has any, else the
    catalog's documented ones for its joint names (the Panda's, for its URDF).

    Raises:
        InputError: none are given or documented for the robot's joints (give ``a_max``).
    """
    if robot.has_acceleration_limits:
        return robot.acceleration_limits
    a = documented_acceleration_limits(robot.joint_names)
    if a is None:
        raise InputError(f"robot {robot.name!r} has no documented acceleration limits; give "
                         f"a_max (n = {robot.n} values) to AccelerationLimit")  # fmt: skip
    return a


def _per_joint(value: npt.ArrayLike, n: int, what: str) -> np.ndarray:
    a = np.broadcast_to(np.array(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 \
        else np.array(value, dtype=float).reshape(-1)  # fmt: skip
    if a.shape != (n,) or np.any(np.isnan(a)) or np.any(a <= 0):
        raise InputError(f"{what} must be {n} numbers > 0 (inf for none), got {value!r}")
    a.setflags(write=False)
    return a


class JointPositionLimit(BoxLimit):
    """Velocity dampers on the joint position limits.

    Args:
        robot: its ``lower`` and ``upper`` [rad or m] are the limits.
        influence: rho_i, distance from a limit where the damper starts [rad or m].
        stop: rho_s < rho_i, distance from the limit where the joint stops.
        gain: xi_d, the damper's speed scale [rad/s or m/s].
    """

    def __init__(
        self, robot: Robot, *, influence: float = 0.7, stop: float = 0.01, gain: float = 2.0
    ) -> None:
        self.lower = np.ascontiguousarray(robot.lower, dtype=float)
        self.upper = np.ascontiguousarray(robot.upper, dtype=float)
        self.influence = positive(influence, "joint limit influence")
        if not isinstance(stop, int | float) or not 0 <= stop < influence:
            raise InputError(f"joint limit stop must be in [0, influence), got {stop!r}")
        self.stop = float(stop)
        self.gain = positive(gain, "joint limit gain")

    def damper_bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """lo, hi (n,) of the dampers at q (infinite outside their influence)."""
        q = np.ascontiguousarray(q, dtype=float)
        lo = np.empty(q.shape[0])
        hi = np.empty(q.shape[0])
        K.damper_bounds(q, self.lower, self.upper, self.influence, self.stop, self.gain, lo, hi)
        return lo, hi

    def bounds(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        return self.damper_bounds(state.q)


class VelocityLimit(BoxLimit):
    """``|q_dot_i| <= qdot_max_i`` (default: the robot's ``velocity_limits``)."""

    def __init__(self, robot: Robot, limits: npt.ArrayLike | None = None) -> None:
        v = robot.velocity_limits if limits is None else limits
        self.limits = _per_joint(v, robot.n, "velocity limits")

    def bounds(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        return -self.limits, self.limits


class AccelerationLimit(BoxLimit):
    """``|q_dot_i - q_dot_prev_i| <= a_max_i dt``, q_dot_prev the state's ``qdot_prev``.

    Args:
        robot: the robot.
        a_max: (n,) [rad/s^2 or m/s^2] (inf for none); default the documented limits
            (:func:`acceleration_limits`: the Panda's).
    """

    def __init__(self, robot: Robot, a_max: npt.ArrayLike | None = None) -> None:
        a = acceleration_limits(robot) if a_max is None else a_max
        self.a_max = _per_joint(a, robot.n, "acceleration limits")

    def bounds(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        d = self.a_max * dt
        return state.qdot_prev - d, state.qdot_prev + d
