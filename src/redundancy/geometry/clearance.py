"""Clearances between a robot's link capsules and obstacles [m]."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..robot import Robot
from .distance import separating_normal, signed_distance
from .shapes import Capsule, Obstacle

__all__ = ["Clearance", "clearances", "frame_pose", "link_capsules"]


@dataclass(frozen=True, eq=False)
class Clearance:
    """Signed distance between one link and one obstacle, with witness points [m]."""

    distance: float
    link: str
    link_index: int
    obstacle: str
    obstacle_index: int
    point_link: np.ndarray
    point_obstacle: np.ndarray
    frame: int

    @property
    def normal(self) -> np.ndarray:
        """Unit vector along which moving the link point raises the distance."""
        return separating_normal(self.point_link, self.point_obstacle, self.distance)


def frame_pose(robot: Robot, frames: np.ndarray, frame: int) -> np.ndarray:
    """World pose of a geometry frame (-1 = base) from the kinematics frames."""
    return np.asarray(robot.base) if frame < 0 else frames[frame]


def link_capsules(robot: Robot, frames: np.ndarray) -> list[Capsule]:
    """World capsules of every link from the frames (n + 1, 4, 4) of forward kinematics."""
    return [g.capsule.transformed(frame_pose(robot, frames, g.frame)) for g in robot.geometry]


def clearances(robot: Robot, frames: np.ndarray, obstacles: Sequence[Obstacle]) -> list[Clearance]:
    """Every link-obstacle pair's signed distance."""
    out = []
    for li, (g, cap) in enumerate(zip(robot.geometry, link_capsules(robot, frames), strict=True)):
        for oi, ob in enumerate(obstacles):
            prox = signed_distance(cap, ob.shape)
            out.append(Clearance(prox.distance, g.name, li, ob.name, oi, prox.point_a, prox.point_b,
                                 g.frame))  # fmt: skip
    return out
