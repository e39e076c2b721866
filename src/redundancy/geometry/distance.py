"""Signed distances between convex shapes, with witness points.

Sphere and capsule pairs are closed-form (distance between their core points
or segments, minus the radii). A capsule against a box uses the exact
point-box distance minimized along the segment (a convex function of the
segment parameter) when the core segment is outside the box, and the
separating-axis penetration depth of segment and box when it is inside.
Distances are negative when the shapes overlap: minus the penetration depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .shapes import Box, Capsule, Mesh, Shape, Sphere

__all__ = ["Proximity", "segment_segment", "signed_distance"]


@dataclass(frozen=True, eq=False)
class Proximity:
    """Signed distance between two shapes and a witness point on each [m]."""

    distance: float
    point_a: np.ndarray
    point_b: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """Unit vector from b's witness towards a's: moving a along it increases the distance."""
        return separating_normal(self.point_a, self.point_b, self.distance)


def separating_normal(point_a: np.ndarray, point_b: np.ndarray, distance: float) -> np.ndarray:
    """The unit direction in which moving a's witness raises the signed distance (0 if undefined)."""
    d = point_a - point_b
    nrm = float(np.linalg.norm(d))
    if nrm < 1e-15:
        return np.zeros(3)
    return d / nrm if distance >= 0 else -d / nrm


def segment_segment(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of segments p1-q1 and p2-q2 (either may be a point)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = float(d1 @ d1)
    e = float(d2 @ d2)
    f = float(d2 @ r)
    eps = 1e-18
    if a <= eps and e <= eps:
        return p1.copy(), p2.copy()
    if a <= eps:
        t = min(max(f / e, 0.0), 1.0)
        return p1.copy(), p2 + t * d2
    c = float(d1 @ r)
    if e <= eps:
        s = min(max(-c / a, 0.0), 1.0)
        return p1 + s * d1, p2.copy()
    b = float(d1 @ d2)
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0)
    return p1 + s * d1, p2 + t * d2


def _capsule_box(cap: Capsule, box: Box) -> Proximity:
    """Capsule-box distance (compiled: :func:`.kernels.capsule_box`). Outside, the
    point-box distance minimised along the core segment (a convex function of the
    segment parameter); core segment inside, the separating-axis penetration depth."""
    from .kernels import capsule_box

    pa = np.empty(3)
    pb = np.empty(3)
    d = capsule_box(np.asarray(cap.a, dtype=float), np.asarray(cap.b, dtype=float),
                    float(cap.radius), np.asarray(box.rotation, dtype=float),
                    np.asarray(box.half_extents, dtype=float),
                    np.asarray(box.center, dtype=float), pa, pb)  # fmt: skip
    return Proximity(float(d), pa, pb)


def _as_capsule(s: Sphere | Capsule) -> Capsule:
    return s if isinstance(s, Capsule) else Capsule(s.center, s.center, s.radius)


def signed_distance(a: Shape, b: Shape) -> Proximity:
    """Signed distance between two shapes (negative when they overlap), with witnesses.

    Supported: any pair of spheres and capsules, and a sphere or capsule against a box.

    Raises:
        InputError: two boxes (not supported).
    """
    if isinstance(a, Mesh) or isinstance(b, Mesh):
        raise InputError("a mesh obstacle is measured through coal (the clearance functions "
                         "do it): pip install 'redundancy[geometry]'")  # fmt: skip
    if isinstance(a, Box) and isinstance(b, Box):
        raise InputError("box-box distance is not supported; approximate one box by capsules")
    if isinstance(a, Box):
        prox = signed_distance(b, a)
        return Proximity(prox.distance, prox.point_b, prox.point_a)
    ca = _as_capsule(a)
    if isinstance(b, Box):
        return _capsule_box(ca, b)
    cb = _as_capsule(b)
    pa, pb = segment_segment(np.asarray(ca.a), np.asarray(ca.b), np.asarray(cb.a), np.asarray(cb.b))
    d = pa - pb
    dist = float(np.linalg.norm(d))
    nrm = d / dist if dist > 1e-15 else np.array([0.0, 0.0, 1.0])
    return Proximity(dist - ca.radius - cb.radius, pa - ca.radius * nrm, pb + cb.radius * nrm)
