"""Link geometry: capsules and visual meshes fixed to the robot's frames (clearances to
obstacles: :mod:`redundancy.geometry.clearance`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .shapes import Capsule

__all__ = ["LinkGeometry", "VisualMesh", "bounding_capsule"]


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
