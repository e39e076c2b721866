"""Link geometry: capsules and visual meshes fixed to the robot's frames (clearances to
obstacles: :mod:`redundancy.geometry.clearance`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .shapes import Capsule

__all__ = ["ExactShape", "LinkGeometry", "VisualMesh", "bounding_capsule", "enclosing_capsule"]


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
class ExactShape:
    """A link's collision shape as its URDF gives it, in the link geometry's frame [m].

    Attributes:
        kind: "sphere", "box", "cylinder" (all about ``pose``, a cylinder along its z
            axis) or "convex" (the convex hull of ``vertices``, a mesh's hull).
        pose: (4, 4) pose of the primitive in the frame (identity for "convex").
        size: the radius (sphere), the three half extents (box), or the radius and the
            length (cylinder); empty for "convex".
        vertices: (K, 3) hull vertices in the frame ("convex" only).
    """

    kind: str
    pose: np.ndarray
    size: tuple[float, ...] = ()
    vertices: np.ndarray | None = None

    def points(self) -> np.ndarray:
        """(K, 3) points whose convex hull contains the shape's vertices (a box's
        corners, a hull's vertices; a sphere or cylinder: its centre / axis ends)."""
        R, p = self.pose[:3, :3], self.pose[:3, 3]
        if self.kind == "convex":
            return np.asarray(self.vertices, dtype=float).reshape(-1, 3)
        if self.kind == "box":
            h = np.asarray(self.size)
            c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
            return c @ R.T + p
        if self.kind == "cylinder":
            half = 0.5 * self.size[1]
            return np.array([[0, 0, -half], [0, 0, half]]) @ R.T + p
        return p.reshape(1, 3)


@dataclass(frozen=True, eq=False)
class LinkGeometry:
    """A capsule fixed to one frame of the chain, and the exact shape it encloses.

    Attributes:
        name: link name.
        frame: -1 for the base, i in 0..n-1 for joint i's frame (after its
            motion), n for the tool frame.
        capsule: the capsule in that frame [m]: the fast path's shape, which encloses
            ``exact`` (so that its clearance is never above the exact one).
        exact: the URDF's shape (a primitive, or a mesh's convex hull) in that frame;
            None when the capsule itself is the link's shape (the catalog models).
    """

    name: str
    frame: int
    capsule: Capsule
    exact: ExactShape | None = None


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


def _capsules_along(P: np.ndarray, U: np.ndarray, iters: int = 48) -> tuple[np.ndarray, ...]:
    """Enclosing capsules of points P (K, 3) along each unit direction U (D, 3): the
    axis through a near-minimal enclosing circle of the projected points (Badoiu-Clarkson
    iterations), the radius the exact largest distance to it. Returns the ends a, b
    (D, 3), the radii (D,) and the volumes (D,)."""
    D = U.shape[0]
    helper = np.where(np.abs(U[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    E1 = np.cross(U, helper)
    E1 /= np.linalg.norm(E1, axis=1, keepdims=True)
    E2 = np.cross(U, E1)
    Q = np.stack((P @ E1.T, P @ E2.T), axis=-1).transpose(1, 0, 2)  # (D, K, 2)
    c = Q.mean(axis=1)
    rows = np.arange(D)
    for k in range(iters):
        far = Q[rows, np.argmax(np.sum((Q - c[:, None]) ** 2, axis=2), axis=1)]
        c = c + (far - c) / (k + 2)
    origin = c[:, :1] * E1 + c[:, 1:] * E2  # (D, 3)
    X = P[None] - origin[:, None]  # (D, K, 3)
    t = np.einsum("dkj,dj->dk", X, U)
    d = np.linalg.norm(X - t[..., None] * U[:, None], axis=2)
    r = np.maximum(d.max(axis=1), 1e-6)
    s = np.sqrt(np.maximum(r[:, None] ** 2 - d * d, 0.0))
    t0, t1 = np.min(t + s, axis=1), np.max(t - s, axis=1)
    t1 = np.maximum(t1, t0)  # a sphere: both ends at t0 (the radius still covers)
    A = origin + t0[:, None] * U
    B = origin + t1[:, None] * U
    vol = math.pi * r * r * (t1 - t0) + 4.0 / 3.0 * math.pi * r**3
    return A, B, r, vol


def enclosing_capsule(points: npt.ArrayLike, directions: int = 64, refine: int = 3) -> Capsule:
    """A tight capsule enclosing ``points`` (K, 3) [m]: the smallest in volume over
    ``directions`` axis directions (the principal axes and a spiral over the half
    sphere), then ``refine`` rounds of random directions about the best, each axis
    through a near-minimal enclosing circle. Every point lies within the capsule: its
    radius is recomputed as the largest distance to its segment, not estimated."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    X = P - P.mean(axis=0)
    _, _, Vt = np.linalg.svd(X, full_matrices=False)
    k = np.arange(directions) + 0.5
    z = k / directions
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    rho = np.sqrt(1.0 - z * z)
    U = np.vstack((Vt, np.column_stack((rho * np.cos(phi), rho * np.sin(phi), z))))
    A, B, _, vol = _capsules_along(P, U)
    i = int(np.argmin(vol))
    best = (A[i], B[i], vol[i], U[i])
    rng = np.random.default_rng(0)
    step = 0.1
    for _ in range(refine):
        V = best[3] + step * rng.normal(size=(32, 3))
        V /= np.linalg.norm(V, axis=1, keepdims=True)
        A, B, _, vol = _capsules_along(P, V)
        i = int(np.argmin(vol))
        if vol[i] < best[2]:
            best = (A[i], B[i], vol[i], V[i])
        step *= 0.5
    a, b = best[0], best[1]
    ab = b - a
    L2 = float(ab @ ab)
    t = np.clip(((P - a) @ ab) / L2, 0.0, 1.0) if L2 > 1e-24 else np.zeros(len(P))
    radius = float(np.linalg.norm(P - (a + np.outer(t, ab)), axis=1).max())
    return Capsule(a, b, max(radius, 1e-6))
