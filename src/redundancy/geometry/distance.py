"""Signed distances between convex shapes, with witness points.

Sphere and capsule pairs are closed-form (distance between their core points
or segments, minus the radii). A capsule against a box uses the exact
point-box distance minimized along the segment (a convex function of the
segment parameter) when the core segment is outside the box, and the
separating-axis penetration depth of segment and box when it is inside.
Distances are negative when the shapes overlap: minus the penetration depth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .shapes import Box, Capsule, Shape, Sphere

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


def _point_box(p: np.ndarray, box: Box) -> tuple[float, np.ndarray]:
    """Signed distance of a point to a box and the nearest point of the box surface."""
    R = np.asarray(box.rotation)
    h = np.asarray(box.half_extents)
    c = np.asarray(box.center)
    local = R.T @ (p - c)
    excess = np.abs(local) - h
    if np.any(excess > 0):
        nearest = np.clip(local, -h, h)
        return float(np.linalg.norm(local - nearest)), R @ nearest + c
    k = int(np.argmax(excess))
    nearest = local.copy()
    nearest[k] = math.copysign(h[k], local[k]) if local[k] != 0 else h[k]
    return float(excess[k]), R @ nearest + c


def _segment_hits_box(p: np.ndarray, q: np.ndarray, box: Box) -> bool:
    R = np.asarray(box.rotation)
    h = np.asarray(box.half_extents)
    a = R.T @ (p - np.asarray(box.center))
    d = R.T @ (q - p)
    t0, t1 = 0.0, 1.0
    for k in range(3):
        if abs(d[k]) < 1e-300:
            if abs(a[k]) > h[k]:
                return False
            continue
        u = (-h[k] - a[k]) / d[k]
        v = (h[k] - a[k]) / d[k]
        if u > v:
            u, v = v, u
        t0, t1 = max(t0, u), min(t1, v)
        if t0 > t1:
            return False
    return True


def _capsule_box(cap: Capsule, box: Box) -> Proximity:
    p = np.asarray(cap.a)
    q = np.asarray(cap.b)
    r = cap.radius
    if not _segment_hits_box(p, q, box):
        # f(t) = distance from p + t (q - p) to the box: convex, minimized by golden section
        def f(t: float) -> float:
            return _point_box(p + t * (q - p), box)[0]

        lo, hi = 0.0, 1.0
        g = (math.sqrt(5) - 1) / 2
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = f(x1), f(x2)
        for _ in range(80):
            if f1 <= f2:
                hi, x2, f2 = x2, x1, f1
                x1 = hi - g * (hi - lo)
                f1 = f(x1)
            else:
                lo, x1, f1 = x1, x2, f2
                x2 = lo + g * (hi - lo)
                f2 = f(x2)
        best = min(
            (0.0, f(0.0)), (1.0, f(1.0)), ((lo + hi) / 2, f((lo + hi) / 2)), key=lambda z: z[1]
        )
        s = p + best[0] * (q - p)
        d, on_box = _point_box(s, box)
        nrm = (s - on_box) / d if d > 0 else np.zeros(3)
        return Proximity(d - r, s - r * nrm, on_box)
    # core segment inside the box: separating-axis penetration depth
    R = np.asarray(box.rotation)
    h = np.asarray(box.half_extents)
    c = np.asarray(box.center)
    seg = q - p
    axes = [R[:, k] for k in range(3)]
    for k in range(3):
        cr = np.cross(seg, R[:, k])
        nrm = float(np.linalg.norm(cr))
        if nrm > 1e-9 * max(float(np.linalg.norm(seg)), 1e-300):
            axes.append(cr / nrm)
    best_depth, best_axis = math.inf, axes[0]
    for u in axes:
        rb = float(np.sum(h * np.abs(R.T @ u)))
        cb = float(c @ u)
        sp, sq = float(p @ u), float(q @ u)
        smin, smax = min(sp, sq), max(sp, sq)
        up = cb + rb - smin  # push the segment along +u
        down = smax - (cb - rb)  # along -u
        depth, direction = (up, u) if up <= down else (down, -u)
        if depth < best_depth:
            best_depth, best_axis = depth, direction
    # witness: the segment point deepest along the push direction
    s = p if float(p @ best_axis) <= float(q @ best_axis) else q
    return Proximity(-(best_depth + r), s - r * best_axis, s + best_depth * best_axis)


def _as_capsule(s: Sphere | Capsule) -> Capsule:
    return s if isinstance(s, Capsule) else Capsule(s.center, s.center, s.radius)


def signed_distance(a: Shape, b: Shape) -> Proximity:
    """Signed distance between two shapes (negative when they overlap), with witnesses.

    Supported: any pair of spheres and capsules, and a sphere or capsule against a box.

    Raises:
        InputError: two boxes (not supported).
    """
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
