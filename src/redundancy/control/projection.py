"""The pseudo-inverse and the null-space projector I - J^+ J of eq. (4.2)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..kinematics import jacobian
from ..robot import Robot

__all__ = ["null_space_projector", "pseudo_inverse"]


def pseudo_inverse(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """J^+ (n, m) of the task Jacobian (singular values below 1e-12 sigma_1 dropped)."""
    return np.linalg.pinv(jacobian(robot, q), rcond=1e-12)


def null_space_projector(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """I - J^+ J (n, n): symmetric, idempotent, J (I - J^+ J) = 0 (eq. 4.2)."""
    J = jacobian(robot, q)
    return np.eye(J.shape[1]) - np.linalg.pinv(J, rcond=1e-12) @ J
