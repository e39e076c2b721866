"""Clearances between a robot's links and obstacles [m].

Two modes: ``"exact"`` measures each link's own collision shape (its URDF primitive or
its mesh's convex hull, through coal; a catalog link is its capsule) and ``"capsules"``
the link capsules, which enclose those shapes, so that their clearance is never above
the exact one (the fast path of the compiled control laws). ``"fast"`` is another name
for ``"capsules"`` (:func:`check_mode`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NumericalError
from ..robot import Robot
from .distance import separating_normal, signed_distance
from .shapes import Capsule, Mesh, Obstacle

__all__ = [
    "MODES",
    "MODE_ALIASES",
    "Clearance",
    "check_mode",
    "clearance",
    "clearances",
    "frame_pose",
    "link_capsules",
]

#: The clearance modes: the links' exact shapes (coal), or their enclosing capsules.
MODES = ("exact", "capsules")

#: Other names of the modes: "fast" is the capsules (the compiled path of the laws).
MODE_ALIASES = {"fast": "capsules"}


def check_mode(mode: object) -> str:
    """The clearance mode ``mode`` names: "exact" or "capsules" ("fast" is "capsules").

    Raises:
        InputError: not a mode's name (the message lists the valid ones).
    """
    if isinstance(mode, str):
        key = mode.strip().lower()
        key = MODE_ALIASES.get(key, key)
        if key in MODES:
            return key
    valid = ", ".join((*MODES, *MODE_ALIASES))
    raise InputError(f"clearance mode must be one of {valid}, got {mode!r}")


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


def clearances(
    robot: Robot, frames: np.ndarray, obstacles: Sequence[Obstacle], mode: str = "capsules"
) -> list[Clearance]:
    """Every link-obstacle pair's signed distance, from the frames (n + 1, 4, 4) of
    forward kinematics, in ``mode`` ("capsules", alias "fast", or "exact")."""
    mode = check_mode(mode)
    if mode == "exact":
        return _exact_clearances(robot, frames, obstacles)
    compiled = _compiled_clearances(robot, frames, obstacles)
    if compiled is not None:
        return compiled
    out = []
    meshes = {
        oi: _coal_obstacle(ob) for oi, ob in enumerate(obstacles) if isinstance(ob.shape, Mesh)
    }
    for li, (g, cap) in enumerate(zip(robot.geometry, link_capsules(robot, frames), strict=True)):
        for oi, ob in enumerate(obstacles):
            if oi in meshes:
                from .exact import _capsule_geometry, _coal, pair_distance

                sh, T = _capsule_geometry(_coal(), cap)
                d, pa, pb = pair_distance(sh, T, *meshes[oi])
                out.append(Clearance(d, g.name, li, ob.name, oi, pa, pb, g.frame))
                continue
            prox = signed_distance(cap, ob.shape)
            out.append(Clearance(prox.distance, g.name, li, ob.name, oi, prox.point_a, prox.point_b,
                                 g.frame))  # fmt: skip
    return out


def _coal_obstacle(ob: Obstacle) -> tuple[object, np.ndarray]:
    from .exact import obstacle_shape

    return obstacle_shape(ob.shape)


def _exact_clearances(
    robot: Robot, frames: np.ndarray, obstacles: Sequence[Obstacle]
) -> list[Clearance]:
    from .exact import coal_shape, obstacle_shape, pair_distance

    obs = [obstacle_shape(ob.shape) for ob in obstacles]
    out = []
    for li, g in enumerate(robot.geometry):
        shape, local = coal_shape(g)
        T = frame_pose(robot, frames, g.frame) @ local
        for oi, (ob, (osh, oT)) in enumerate(zip(obstacles, obs, strict=True)):
            d, pa, pb = pair_distance(shape, T, osh, oT)
            out.append(Clearance(d, g.name, li, ob.name, oi, pa, pb, g.frame))
    return out


def clearance(
    robot: Robot, q: npt.ArrayLike, obstacles: Sequence[Obstacle], mode: str = "exact"
) -> Clearance | None:
    """The smallest signed distance [m] between the robot's links at joint values q (n,)
    and the obstacles (negative: minus the deepest penetration), with its link, obstacle
    and witness points; None without obstacles or link geometry.

    ``mode``: "exact" (default; the links' own shapes through coal, to about 1e-9 m) or
    "capsules" (alias "fast"; the enclosing link capsules: never above the exact value).

    Raises:
        InputError: an unknown mode, bad q, or "exact" without coal installed.
        NumericalError: a distance that is not finite.
    """
    from ..kinematics import forward_kinematics

    mode = check_mode(mode)
    frames = forward_kinematics(robot, np.asarray(q, dtype=float).reshape(-1))
    cs = clearances(robot, frames, obstacles, mode)
    if not cs:
        return None
    best = min(cs, key=lambda c: c.distance)
    if not np.isfinite(best.distance):
        raise NumericalError(
            f"clearance is not finite ({best.distance}) at q = {np.asarray(q).tolist()}"
        )
    return best


def _compiled_clearances(
    robot: Robot, frames: np.ndarray, obstacles: Sequence[Obstacle]
) -> list[Clearance] | None:
    """The capsule clearances through the compiled kernel of the control laws (None when
    an obstacle is a box, which the Python path measures)."""
    from . import kernels

    obs = kernels.pack_obstacles(obstacles)
    if obs is None or not robot.geometry or not obstacles:
        return None
    geo, geo_frame = kernels.pack_geometry(robot)
    L, n_obs = geo.shape[0], obs.shape[0]
    D = np.empty((L, n_obs))
    PA = np.empty((L, n_obs, 3))
    PB = np.empty((L, n_obs, 3))
    kernels.clearances(np.ascontiguousarray(frames), np.asarray(robot.base, dtype=float), geo,
                       geo_frame, obs, D, PA, PB)  # fmt: skip
    return [Clearance(float(D[li, oi]), g.name, li, ob.name, oi, PA[li, oi].copy(),
                      PB[li, oi].copy(), g.frame)
            for li, g in enumerate(robot.geometry) for oi, ob in enumerate(obstacles)]  # fmt: skip
