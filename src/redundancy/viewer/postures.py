"""The viewer's start posture: one with margin.

A model the viewer knows gets its maker's "ready" posture, from which the tool
can move some way in every direction within the joint limits (the Panda's:
Franka's ``ready`` posture of franka_ros and MoveIt, the tool 0.41 m from the
shoulder, where a 15 cm move in any of 26 directions, the orientation held, is
reachable). Any other robot starts at the middle of each joint's range plus
0.3 rad (clipped to the range; ±pi for a joint without limits).
"""

from __future__ import annotations

import numpy as np

from ..robot import Robot

__all__ = ["READY_POSTURES", "default_posture"]

#: known models' ready postures [rad], by model name (used when the joint count agrees)
READY_POSTURES: dict[str, tuple[float, ...]] = {
    "panda": (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4),
}


def default_posture(robot: Robot) -> np.ndarray:
    """(n,) the posture the viewer starts at when none is given [rad or m]."""
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    ready = READY_POSTURES.get(robot.name)
    if ready is not None and len(ready) == robot.n:
        q = np.array(ready, dtype=float)
        if np.all(q >= robot.lower) and np.all(q <= robot.upper):
            return q
    return np.asarray(np.clip(0.5 * (lo + hi) + 0.3, lo, hi))
