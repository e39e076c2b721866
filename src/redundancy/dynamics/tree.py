"""M(q) and g(q) of a kinematic tree: the composite rigid body algorithm and the
gravity pass of the recursive Newton-Euler algorithm over the parent array.

The bodies are the robot's :class:`~redundancy.inertia.Inertia` (one per joint, in the
joint frames). On a serial chain these equal :func:`redundancy.dynamics.mass_matrix`
and :func:`redundancy.dynamics.gravity_torque`, which stay the chain's fast path.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..errors import NumericalError
from ..kinematics import tree_kernels as TK
from ..kinematics.tree import FrameSpec, stacked_jacobian
from ..robot import Robot
from .measures import require_inertia, torque_scale

__all__ = ["tree_gravity_torque", "tree_mass_matrix", "tree_mass_matrix_and_gravity"]


def tree_mass_matrix_and_gravity(robot: Robot, q: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """M(q) (n, n) [kg m^2, kg m, kg] and g(q) (n,) [N m or N] of one configuration (n,).

    Raises:
        ModelError: the robot has no inertia model.
        InputError: bad joint values.
        NumericalError: a non-finite result.
    """
    inertia = require_inertia(robot)
    Q = robot.check_q(q, batch=False)
    t = robot.tree
    poses = np.empty((t.n, 4, 4))
    TK.tree_forward(Q, t.parent, t.origins, t.axes, t.types, poses)
    M = np.empty((t.n, t.n))
    g = np.empty(t.n)
    TK.tree_mass_matrix_gravity(poses, t.parent, t.types, t.axes, inertia.mass, inertia.com,
                                inertia.inertia, inertia.gravity, M, g)  # fmt: skip
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(g))):
        raise NumericalError(f"robot {robot.name!r}: M(q) or g(q) is not finite at q = {Q}")
    return M, g


def tree_mass_matrix(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """Joint-space inertia matrix M(q) (n, n) of a tree (see :func:`tree_mass_matrix_and_gravity`)."""
    return tree_mass_matrix_and_gravity(robot, q)[0]


def tree_gravity_torque(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """Gravity torque g(q) (n,) that holds a tree at rest."""
    return tree_mass_matrix_and_gravity(robot, q)[1]


def stack_dynamic_manipulability(
    robot: Robot, q: npt.ArrayLike, frames: Sequence[FrameSpec], *, torque_limits: bool = False
) -> float:
    """Dynamic manipulability w_d = sqrt(det(A A^T)), A = J_t M(q)^-1 diag(s), of a stack of
    frames (Yoshikawa 1985) on any tree; s the effort limits with ``torque_limits``, else 1.

    On a serial chain's tool frame this is :func:`redundancy.dynamics.dynamic_manipulability`.

    Raises:
        ModelError: no inertia model (or, with ``torque_limits``, a missing effort limit).
        InputError: bad joint values or frames.
        NumericalError: M(q) is not positive definite, or the result is not finite.
    """
    scale = torque_scale(robot, torque_limits)
    M = tree_mass_matrix(robot, q)
    J = stacked_jacobian(robot, q, frames)
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise NumericalError(
            f"robot {robot.name!r}: M(q) is not positive definite; some joint moves no mass"
        ) from None
    # A = J M^-1 diag(s), from M = L L^T
    A = np.linalg.solve(L.T, np.linalg.solve(L, J.T)).T * scale
    S = np.linalg.svd(A, compute_uv=False)
    wd = float(np.prod(S))
    if not np.isfinite(wd):
        raise NumericalError(f"robot {robot.name!r}: w_d is not finite")
    return wd
