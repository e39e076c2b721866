"""Exact signed distances between link shapes and obstacles through coal (hpp-fcl).

A link's exact shape is its URDF collision geometry: a primitive, or a mesh's convex
hull (:class:`~redundancy.geometry.links.ExactShape`); a link without one (the catalog
models) is its capsule. Obstacles are spheres, capsules and boxes. coal's GJK/EPA gives
the signed distance (negative: minus the penetration depth) and a witness point on
each shape. coal is an optional dependency: ``pip install redundancy[geometry]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from .links import ExactShape, LinkGeometry
from .shapes import Box, Capsule, Mesh, Shape, Sphere

__all__ = [
    "available",
    "coal_shape",
    "obstacle_shape",
    "pair_distance",
    "require",
    "sphere_shape",
]

#: GJK/EPA tolerance [m]: well below the 1e-6 m the clearance is stated to.
TOLERANCE = 1e-9


def _coal() -> Any:
    try:
        import coal
    except ImportError:
        raise InputError(
            "exact clearances need coal: pip install 'redundancy[geometry]' (or use "
            "mode='capsules', the link capsules)"
        ) from None
    return coal


def require() -> None:
    """Raise the InputError that says how to install coal, when it cannot be imported."""
    _coal()


def available() -> bool:
    """Whether coal can be imported (exact clearances are possible)."""
    try:
        import coal  # noqa: F401
    except ImportError:
        return False
    return True


def _segment_pose(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """The pose (4, 4) whose z axis runs from a to b, about their midpoint, and |b - a|."""
    T = np.eye(4)
    T[:3, 3] = 0.5 * (a + b)
    d = b - a
    L = float(np.linalg.norm(d))
    if L > 1e-12:
        z = d / L
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        T[:3, :3] = np.column_stack((x, np.cross(z, x), z))
    return T, L


def _capsule_geometry(coal: Any, cap: Capsule) -> tuple[Any, np.ndarray]:
    T, L = _segment_pose(np.asarray(cap.a), np.asarray(cap.b))
    if L <= 1e-12:
        return coal.Sphere(cap.radius), T
    return coal.Capsule(cap.radius, L), T


_CACHE: dict[int, tuple[LinkGeometry | Mesh, Any, np.ndarray]] = {}


def coal_shape(geo: LinkGeometry) -> tuple[Any, np.ndarray]:
    """coal's geometry of a link's exact shape (its capsule when it has none) and the
    shape's pose (4, 4) in the link geometry's frame (cached per geometry object)."""
    hit = _CACHE.get(id(geo))
    if hit is not None and hit[0] is geo:
        return hit[1], hit[2]
    coal = _coal()
    ex: ExactShape | None = geo.exact
    if ex is None:
        g, T = _capsule_geometry(coal, geo.capsule)
    elif ex.kind == "convex":
        g, T = _convex(coal, np.asarray(ex.vertices)), np.eye(4)
    elif ex.kind == "box":
        g, T = coal.Box(*(2.0 * np.asarray(ex.size))), np.asarray(ex.pose)
    elif ex.kind == "cylinder":
        g, T = coal.Cylinder(ex.size[0], ex.size[1]), np.asarray(ex.pose)
    else:
        g, T = coal.Sphere(ex.size[0]), np.asarray(ex.pose)
    if len(_CACHE) > 4096:
        _CACHE.clear()
    _CACHE[id(geo)] = (geo, g, T)
    return g, T


def obstacle_shape(shape: Shape) -> tuple[Any, np.ndarray]:
    """coal's geometry of an obstacle shape and its world pose (4, 4)."""
    coal = _coal()
    if isinstance(shape, Sphere):
        T = np.eye(4)
        T[:3, 3] = np.asarray(shape.center)
        return coal.Sphere(shape.radius), T
    if isinstance(shape, Capsule):
        return _capsule_geometry(coal, shape)
    if isinstance(shape, Box):
        T = np.eye(4)
        T[:3, :3] = np.asarray(shape.rotation)
        T[:3, 3] = np.asarray(shape.center)
        return coal.Box(*(2.0 * np.asarray(shape.half_extents))), T
    if isinstance(shape, Mesh):
        hit = _CACHE.get(id(shape))
        if hit is not None and hit[0] is shape:
            return hit[1], hit[2]
        g = _convex(coal, np.asarray(shape.vertices))
        if len(_CACHE) > 4096:
            _CACHE.clear()
        _CACHE[id(shape)] = (shape, g, np.eye(4))
        return g, np.eye(4)
    raise InputError(f"unsupported obstacle shape {type(shape).__name__}")


def _convex(coal: Any, vertices: np.ndarray) -> Any:
    v = coal.StdVec_Vec3s()
    for p in np.asarray(vertices, dtype=np.float64).reshape(-1, 3):
        v.append(p)
    return coal.Convex.convexHull(v, False, "")


def sphere_shape(center: np.ndarray, radius: float) -> tuple[Any, np.ndarray]:
    """coal's ball of ``radius`` [m] about ``center`` (3,) and its pose (4, 4)."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(center, dtype=float)
    return _coal().Sphere(float(radius)), T


def _tf(coal: Any, T: np.ndarray) -> Any:
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def pair_distance(
    g1: Any, T1: np.ndarray, g2: Any, T2: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Signed distance [m] of two coal shapes at world poses T1, T2 (4, 4), and the
    witness point (3,) on each (on the first, the deepest point when they overlap)."""
    coal = _coal()
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = TOLERANCE
    req.epa_tolerance = TOLERANCE
    res = coal.DistanceResult()
    d = float(coal.distance(g1, _tf(coal, T1), g2, _tf(coal, T2), req, res))
    return d, np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
