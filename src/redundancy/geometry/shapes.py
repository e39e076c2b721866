"""Convex shapes for link geometry and obstacles: spheres, capsules, boxes and mesh
hulls [m]."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError

__all__ = ["Box", "Capsule", "Mesh", "Obstacle", "Shape", "Sphere"]


def _vec(v: npt.ArrayLike, what: str, size: int = 3) -> np.ndarray:
    a = np.array(v, dtype=float).reshape(-1)
    if a.shape != (size,) or not np.all(np.isfinite(a)):
        raise InputError(f"{what} must be {size} finite numbers, got {np.asarray(v).tolist()}")
    a.setflags(write=False)
    return a


def _positive(x: float, what: str, allow_zero: bool = False) -> float:
    x = float(x)
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        raise InputError(f"{what} must be {'>= 0' if allow_zero else '> 0'}, got {x}")
    return x


@dataclass(frozen=True, eq=False)
class Sphere:
    """A ball of ``radius`` about ``center``."""

    center: npt.ArrayLike
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec(self.center, "sphere center"))
        object.__setattr__(self, "radius", _positive(self.radius, "sphere radius"))

    def transformed(self, T: np.ndarray) -> Sphere:
        c = np.asarray(self.center)
        return Sphere(T[:3, :3] @ c + T[:3, 3], self.radius)


@dataclass(frozen=True, eq=False)
class Capsule:
    """All points within ``radius`` of the segment from ``a`` to ``b`` (a sphere when a = b)."""

    a: npt.ArrayLike
    b: npt.ArrayLike
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _vec(self.a, "capsule end a"))
        object.__setattr__(self, "b", _vec(self.b, "capsule end b"))
        object.__setattr__(self, "radius", _positive(self.radius, "capsule radius"))

    def transformed(self, T: np.ndarray) -> Capsule:
        R, p = T[:3, :3], T[:3, 3]
        return Capsule(R @ np.asarray(self.a) + p, R @ np.asarray(self.b) + p, self.radius)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.asarray(self.b) - np.asarray(self.a)))


@dataclass(frozen=True, eq=False)
class Box:
    """A box of ``half_extents`` about ``center``, its axes the columns of ``rotation``."""

    center: npt.ArrayLike
    half_extents: npt.ArrayLike
    rotation: npt.ArrayLike = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec(self.center, "box center"))
        h = _vec(self.half_extents, "box half extents")
        if np.any(h <= 0):
            raise InputError(f"box half extents must be > 0, got {h.tolist()}")
        object.__setattr__(self, "half_extents", h)
        R = np.array(self.rotation, dtype=float)
        if (
            R.shape != (3, 3)
            or not np.allclose(R @ R.T, np.eye(3), atol=1e-9)
            or np.linalg.det(R) < 0
        ):
            raise InputError("box rotation must be a 3 x 3 rotation matrix")
        R.setflags(write=False)
        object.__setattr__(self, "rotation", R)

    def transformed(self, T: np.ndarray) -> Box:
        R = np.asarray(self.rotation)
        return Box(T[:3, :3] @ np.asarray(self.center) + T[:3, 3], self.half_extents, T[:3, :3] @ R)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A mesh obstacle as its convex hull: ``vertices`` (K, 3) [m] and the hull's
    triangles ``faces`` (F, 3) (vertex indices; may be empty). Measured through coal
    (either clearance mode); a hull encloses its mesh, so a clearance to it is never
    above the distance to the mesh itself. ``source``: the file it came from."""

    vertices: npt.ArrayLike
    faces: npt.ArrayLike = ()
    source: str = ""

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.all(np.isfinite(v)):
            raise InputError(f"a mesh needs 4 or more finite vertices (K, 3), got shape "
                             f"{np.shape(self.vertices)}")  # fmt: skip
        f = np.array(self.faces, dtype=np.int64).reshape(-1, 3)
        if f.size and (f.min() < 0 or f.max() >= v.shape[0]):
            raise InputError("mesh faces must index its vertices")
        v.setflags(write=False)
        f.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)

    def transformed(self, T: np.ndarray) -> Mesh:
        v = np.asarray(self.vertices)
        return Mesh(v @ T[:3, :3].T + T[:3, 3], self.faces, self.source)


Shape = Sphere | Capsule | Box | Mesh


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A named shape placed in the world."""

    name: str
    shape: Shape

    def shifted(self, offset: npt.ArrayLike) -> Obstacle:
        """The same obstacle moved by ``offset`` (3,) [m]."""
        T = np.eye(4)
        T[:3, 3] = _vec(offset, "offset")
        return Obstacle(self.name, self.shape.transformed(T))
