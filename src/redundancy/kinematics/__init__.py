"""Forward kinematics, the geometric Jacobian and the kinematic Hessian.

Every function takes a :class:`~redundancy.robot.Robot` and joint values ``q``
of shape (n,) or, for a batch, (N, n) [rad or m], and returns arrays with the
batch axis first. The work is done by the compiled kernels in
:mod:`redundancy.kinematics.kernels`; batches run on all cores.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..robot import Robot
from . import kernels
from .chain import Chain
from .tree import (
    frame_hessian,
    frame_jacobian,
    frame_jacobians,
    frame_pose,
    frame_poses,
    stack_manipulability,
    stack_manipulability_and_gradient,
    stacked_jacobian,
)

__all__ = [
    "Chain",
    "forward_kinematics",
    "frame_hessian",
    "frame_jacobian",
    "frame_jacobians",
    "frame_pose",
    "frame_poses",
    "hessian",
    "jacobian",
    "manipulation_vector",
    "stack_manipulability",
    "stack_manipulability_and_gradient",
    "stacked_jacobian",
    "tool_pose",
]


def forward_kinematics(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """World poses of every joint frame and of the tool.

    Returns:
        (n + 1, 4, 4), or (N, n + 1, 4, 4) for a batch: entry i is joint i's
        frame after its motion, entry n the tool frame.
    """
    Q = robot.check_q(q)
    c = robot.chain
    if Q.ndim == 1:
        frames = np.empty((c.n + 1, 4, 4))
        kernels.forward(Q, c.parents, c.axes, c.types, frames)
        return frames
    frames = np.empty((Q.shape[0], c.n + 1, 4, 4))
    kernels.batch_forward(Q, c.parents, c.axes, c.types, frames)
    return frames


def tool_pose(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """World pose of the tool frame: (4, 4), or (N, 4, 4) for a batch."""
    return forward_kinematics(robot, q)[..., -1, :, :]


def jacobian(robot: Robot, q: npt.ArrayLike, *, full: bool = False) -> np.ndarray:
    """Geometric Jacobian at the tool point, in the base frame.

    Rows are the task's components (m of ``x, y, z, rx, ry, rz``) or all six
    when ``full`` is set. Returns (m, n) or (6, n), with a leading N for a batch.
    """
    Q = robot.check_q(q)
    c = robot.chain
    if Q.ndim == 1:
        frames = np.empty((c.n + 1, 4, 4))
        J = np.empty((6, c.n))
        kernels.forward(Q, c.parents, c.axes, c.types, frames)
        kernels.jacobian(frames, c.axes, c.types, J)
    else:
        J = np.empty((Q.shape[0], 6, c.n))
        kernels.batch_jacobian(Q, c.parents, c.axes, c.types, J, kernels.threads())
    return J if full else J[..., c.rows, :]


def hessian(robot: Robot, q: npt.ArrayLike, *, full: bool = False) -> np.ndarray:
    """Kinematic Hessian dJ/dq.

    Returns (n, m, n) with ``H[l] = dJ/dq_l`` (task rows, or all six with
    ``full``), with a leading N for a batch.
    """
    Q = robot.check_q(q)
    c = robot.chain
    if Q.ndim == 1:
        frames = np.empty((c.n + 1, 4, 4))
        J = np.empty((6, c.n))
        H = np.empty((c.n, 6, c.n))
        kernels.forward(Q, c.parents, c.axes, c.types, frames)
        kernels.jacobian(frames, c.axes, c.types, J)
        kernels.hessian(J, c.types, H)
    else:
        H = np.empty((Q.shape[0], c.n, 6, c.n))
        kernels.batch_hessian(Q, c.parents, c.axes, c.types, H, kernels.threads())
    return H if full else H[..., c.rows, :]


def manipulation_vector(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """The manipulation vector r = f(q) (eq. 2.1) for a position-only task.

    Returns the task's coordinates of the tool point [m]: (m,) or (N, m).

    Raises:
        InputError: the task has rotational components, for which r is not a
            function of q alone (use :func:`tool_pose`).
    """
    if not robot.task.is_position_only:
        raise InputError(
            f"task {robot.task.name!r} has rotational components; r = f(q) is defined "
            "only for position tasks (x, y, z): use tool_pose() for the full pose"
        )
    T = tool_pose(robot, q)
    return T[..., list(robot.task.rows), 3]
