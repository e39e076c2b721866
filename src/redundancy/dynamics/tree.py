"""M(q) and g(q) of a kinematic tree: the composite rigid body algorithm and the
gravity pass of the recursive Newton-Euler algorithm over the parent array.

The bodies are the robot's :class:`~redundancy.inertia.Inertia` (one per joint, in the
joint frames). On a serial chain these equal :func:`redundancy.dynamics.mass_matrix`
and :func:`redundancy.dynamics.gravity_torque`, which stay the chain's fast path.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import NumericalError
from ..kinematics import tree_kernels as TK
from ..robot import Robot
from .measures import require_inertia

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
