"""The pseudo-inverse and the null-space projector I - J^+ J of eq. (4.2)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..kinematics import jacobian
from ..robot import Robot
from .base import Damping

__all__ = ["damped_pinv", "null_space_projector", "pseudo_inverse"]


def pseudo_inverse(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """J^+ (n, m) of the task Jacobian (singular values below 1e-12 sigma_1 dropped)."""
    return np.linalg.pinv(jacobian(robot, q), rcond=1e-12)


def null_space_projector(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """I - J^+ J (n, n): symmetric, idempotent, J (I - J^+ J) = 0 (eq. 4.2)."""
    J = jacobian(robot, q)
    return np.eye(J.shape[1]) - np.linalg.pinv(J, rcond=1e-12) @ J


def damped_pinv(A: np.ndarray, damping: Damping | None = None, rcond: float = 1e-10) -> np.ndarray:
    """The pseudo-inverse (n, k) of A (k, n).

    Without damping: by SVD, singular values below rcond * sigma_max dropped. With
    damping: A^T (A A^T + lambda^2 I)^-1, lambda^2 from the smallest singular value as
    in :class:`Damping` (the plain pseudo-inverse while sigma_min >= threshold).
    """
    if A.shape[0] == 0:
        return np.zeros((A.shape[1], 0))
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    if damping is None:
        cut = rcond * (s[0] if s.size else 0.0)
        inv = np.where(s > cut, 1.0 / np.where(s > cut, s, 1.0), 0.0)
    else:
        smin = float(s[-1])
        lam2 = 0.0
        if smin < damping.threshold:
            lam2 = damping.max_damping**2 * (1.0 - (smin / damping.threshold) ** 2)
        inv = (
            s / (s * s + lam2) if lam2 > 0 else np.where(s > 0, 1.0 / np.where(s > 0, s, 1.0), 0.0)
        )
    return (Vt.T * inv) @ U.T
