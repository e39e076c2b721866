"""Homogeneous transforms (4 x 4) used to describe kinematic chains.

All angles are in radians, all lengths in metres.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = [
    "from_rpy",
    "is_rigid",
    "rot_x",
    "rot_y",
    "rot_z",
    "translation",
]


def translation(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """Pure translation by (x, y, z) [m]; shape (4, 4)."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def rot_x(angle: float) -> np.ndarray:
    """Rotation about x by ``angle`` [rad]; shape (4, 4)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def rot_y(angle: float) -> np.ndarray:
    """Rotation about y by ``angle`` [rad]; shape (4, 4)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[0, 0], T[0, 2], T[2, 0], T[2, 2] = c, s, -s, c
    return T


def rot_z(angle: float) -> np.ndarray:
    """Rotation about z by ``angle`` [rad]; shape (4, 4)."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[0:2, 0:2] = [[c, -s], [s, c]]
    return T


def from_rpy(
    xyz: npt.ArrayLike = (0.0, 0.0, 0.0), rpy: npt.ArrayLike = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """Transform from a translation and fixed-axis roll-pitch-yaw angles.

    The rotation is ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, the convention of URDF
    ``<origin xyz=... rpy=...>``. Returns shape (4, 4).
    """
    r, p, y = (float(v) for v in np.asarray(rpy, dtype=float).reshape(3))
    T = rot_z(y) @ rot_y(p) @ rot_x(r)
    T[:3, 3] = np.asarray(xyz, dtype=float).reshape(3)
    return T


def is_rigid(T: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether ``T`` is a 4 x 4 rigid transform (orthonormal rotation, det +1)."""
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return bool(
        np.allclose(R @ R.T, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
        and np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=tol)
    )
