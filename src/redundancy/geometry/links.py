"""Link geometry: capsules fixed to the robot's frames, and clearances to obstacles."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .distance import separating_normal, signed_distance
from .shapes import Capsule, Obstacle

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = [
    "Clearance",
    "LinkGeometry",
    "VisualMesh",
    "bounding_capsule",
    "clearances",
    "link_capsules",
]


@dataclass(frozen=True, eq=False)
class VisualMesh:
    """A visual mesh file of a URDF, fixed to one frame of the chain (for viewers).

    Attributes:
        name: link name.
        frame: -1 for the base, i for joint i's frame, n for the tool frame.
        path: the mesh file.
        origin: (4, 4) pose of the mesh in that frame.
        scale: (3,) scale factors of the mesh.
    """

    name: str
    frame: int
    path: str
    origin: np.ndarray
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)


@dataclass(frozen=True, eq=False)
class LinkGeometry:
    """A capsule fixed to one frame of the chain.

    Attributes:
        name: link name.
        frame: -1 for the base, i in 0..n-1 for joint i's frame (after its
            motion), n for the tool frame.
        capsule: the capsule in that frame [m].
    """

    name: str
    frame: int
    capsule: Capsule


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


def bounding_capsule(points: np.ndarray) -> Capsule:
    """A capsule enclosing ``points`` (K, 3), along their principal axis."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    c = P.mean(axis=0)
    X = P - c
    _, _, Vt = np.linalg.svd(X, full_matrices=False)
    u = Vt[0]
    t = X @ u
    d = np.linalg.norm(X - np.outer(t, u), axis=1)
    r = float(d.max())
    s = np.sqrt(np.maximum(r * r - d * d, 0.0))
    t0 = float(np.min(t + s))
    t1 = float(np.max(t - s))
    if t0 > t1:
        mid = 0.5 * (t0 + t1)
        t0 = t1 = mid
        r = float(np.linalg.norm(X - mid * u, axis=1).max())
    return Capsule(c + t0 * u, c + t1 * u, max(r, 1e-6))
