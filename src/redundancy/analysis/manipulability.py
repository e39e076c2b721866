"""The measure of manipulability and its gradient (Yoshikawa sections 2 and 5).

``w(q) = sqrt(det(J(q) J(q)^T))`` (eq. 2.5), over the task rows of the
geometric Jacobian; ``w = sigma_1 ... sigma_m`` and ``w = |det J|`` when m = n
(eq. 2.12). Its gradient (eq. 5.2, standard form)
``dw/dq_l = w trace((J J^T)^-1 J (dJ/dq_l)^T)`` is computed analytically from
the kinematic Hessian's structure, and through the SVD near a singularity so
that it stays finite there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import NumericalError
from ..kinematics import jacobian, kernels, tool_pose
from ..kinematics.chain import Chain
from ..kinematics.tree import FrameSpec
from ..robot import Robot

__all__ = [
    "ManipulabilityAnalysis",
    "analyze",
    "ellipsoid_axes",
    "manipulability",
    "manipulability_and_gradient",
    "manipulability_gradient",
    "singular_values",
    "unit_ball_volume",
]


def unit_ball_volume(m: int) -> float:
    """Volume d_m of the unit ball in R^m (the constant of section 2).

    ``(2 pi)^(m/2) / (2 4 ... m)`` for even m, ``2 (2 pi)^((m-1)/2) / (1 3 ... m)`` for odd m.
    """
    if m < 1:
        raise ValueError(f"dimension must be >= 1, got {m}")
    if m % 2 == 0:
        return float((2 * math.pi) ** (m // 2) / math.prod(range(2, m + 1, 2)))
    return float(2 * (2 * math.pi) ** ((m - 1) // 2) / math.prod(range(1, m + 1, 2)))


class _Buffers:
    """Packed chain and scratch for the single-configuration kernels of one chain."""

    def __init__(self, chain: Chain) -> None:
        self.fb, self.ib, self.sc = kernels.pack_chain(chain.parents, chain.axes, chain.types,
                                                        chain.rows)  # fmt: skip
        self.grad = np.empty(chain.n)  # scratch for the calls that want w alone


def _buffers(chain: Chain) -> _Buffers:
    """This thread's scratch for ``chain``, made once (results are copied out of it)."""
    buf: _Buffers | None = getattr(chain.scratch, "w_gradient", None)
    if buf is None:
        buf = chain.scratch.w_gradient = _Buffers(chain)
    return buf


def _finite(robot: Robot, Q: np.ndarray, *values: float | np.ndarray) -> None:
    """Raise NumericalError unless every value is finite (w is never NaN)."""
    for v in values:
        if not np.all(np.isfinite(v)):
            big = float(np.max(np.abs(Q))) if Q.size else 0.0
            raise NumericalError(
                f"w of {robot.name!r} overflowed at joint values up to {big:.3g}: the tool "
                "is too far from the base for floating point (offsets or prismatic travel "
                "too large)"
            )


def manipulability(robot: Robot, q: npt.ArrayLike) -> float | np.ndarray:
    r"""w(q) for one configuration (a float) or a batch (N,) (eq. 2.5).

    .. math:: w = \sqrt{\det J(q) J^T(q)} \quad (2.5), \qquad w = \sigma_1 \sigma_2 \cdots \sigma_m

    Raises:
        InputError: q of the wrong shape or not finite.
        NumericalError: w overflows (never returned as NaN or infinity).
    """
    Q = robot.check_q(q, copy=False)
    c = robot.chain
    if Q.ndim == 1:
        b = _buffers(c)
        w1 = float(kernels.w_gradient_flat(Q, b.fb, b.ib, b.sc, b.grad))
        _finite(robot, Q, w1)
        return w1
    w = np.empty(Q.shape[0])
    kernels.batch_manipulability(Q, c.parents, c.axes, c.types, c.rows, w, kernels.threads())
    _finite(robot, Q, w)
    return w


def manipulability_and_gradient(
    robot: Robot, q: npt.ArrayLike
) -> tuple[float | np.ndarray, np.ndarray]:
    """w and dw/dq (eq. 5.2) together: (float, (n,)) or ((N,), (N, n))."""
    Q = robot.check_q(q, copy=False)
    c = robot.chain
    n = c.n
    if Q.ndim == 1:
        b = _buffers(c)
        grad = np.empty(n)
        w = kernels.w_gradient_flat(Q, b.fb, b.ib, b.sc, grad)
        _finite(robot, Q, w, grad)
        return float(w), grad
    W = np.empty(Q.shape[0])
    grads = np.empty((Q.shape[0], n))
    kernels.batch_w_gradient(Q, c.parents, c.axes, c.types, c.rows, W, grads, kernels.threads())
    _finite(robot, Q, W, grads)
    return W, grads


def manipulability_gradient(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """dw/dq [1/rad or 1/m]: (n,) or (N, n) (eq. 5.2)."""
    return manipulability_and_gradient(robot, q)[1]


def singular_values(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """sigma_1 >= ... >= sigma_m of the task Jacobian: (m,) or, for a batch, (N, m) on all cores."""
    Q = robot.check_q(q)
    if Q.ndim == 1:
        J = jacobian(robot, Q)
        _finite(robot, Q, J)
        return np.abs(np.linalg.svd(J, compute_uv=False))
    return ellipsoid_axes(robot, Q)[0]


def ellipsoid_axes(robot: Robot, q: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Manipulability ellipsoids: (sigma (..., m), directions (..., m, m) with columns u_i).

    The semi-axes are sigma_i u_i. A batch (N, n) runs on all cores.
    """
    Q = robot.check_q(q)
    if Q.ndim == 1:
        J = jacobian(robot, Q)
        _finite(robot, Q, J)
        U, S, _ = np.linalg.svd(J, full_matrices=False)
        return np.abs(S), U
    c = robot.chain
    S = np.empty((Q.shape[0], c.m))
    U = np.empty((Q.shape[0], c.m, c.m))
    kernels.batch_singular_values(Q, c.parents, c.axes, c.types, c.rows, S, U, kernels.threads())
    return S, U


@dataclass(frozen=True, eq=False)
class ManipulabilityAnalysis:
    """Everything section 2 says about one configuration.

    Attributes:
        q: (n,) joint values [rad or m].
        w: manipulability measure (eq. 2.5).
        singular_values: (m,) sigma_1 >= ... >= sigma_m.
        directions: (m, m) columns u_i, the ellipsoid's principal directions.
        volume: d_m w, the manipulability ellipsoid's volume.
        condition_number: sigma_1 / sigma_m (inf at a singularity).
        gradient: (n,) dw/dq (eq. 5.2).
        center: (m,) task coordinates of the tool point when the task is
            position-only, else None.
    """

    robot_name: str
    task: str
    q: np.ndarray
    w: float
    singular_values: np.ndarray
    directions: np.ndarray
    volume: float
    condition_number: float
    gradient: np.ndarray
    center: np.ndarray | None

    @property
    def axes(self) -> np.ndarray:
        """(m, m): row i is the principal semi-axis sigma_i u_i."""
        return (self.directions * self.singular_values).T

    @property
    def sigma_min(self) -> float:
        """The smallest singular value (distance to a singularity)."""
        return float(self.singular_values[-1])


def analyze(
    robot: Robot, q: npt.ArrayLike, *, frames: Sequence[FrameSpec] | None = None
) -> ManipulabilityAnalysis:
    """Manipulability, ellipsoid and gradient of one configuration (section 2).

    Args:
        robot: the robot (a serial chain, or a tree when ``frames`` are named).
        q: (n,) joint values [rad or m].
        frames: the task as a stack of named frames, each a name (the robot's task
            rows) or ``(name, task)`` (e.g. ``[("arm_left_tool_link", "position"),
            ("arm_right_tool_link", "position")]``: both hands' positions, 6 rows).
            Default: the robot's tool and task (a serial chain's).

    With ``frames``, ``task`` reads ``frame:task`` for each frame, joined by ``+``, and
    ``center`` is the frame's position rows for one position-only frame.
    """
    if frames is not None:
        return _analyze_stack(robot, q, frames)
    Q = robot.check_q(q, batch=False)
    J = jacobian(robot, Q)
    _finite(robot, Q, J)
    U, S, _ = np.linalg.svd(J, full_matrices=False)
    S = np.abs(S)  # LAPACK may return -0.0 for an exactly zero singular value
    w, grad = manipulability_and_gradient(robot, Q)
    cond = float(S[0] / S[-1]) if S[-1] > 1e-15 * max(S[0], 1e-300) else math.inf
    center = tool_pose(robot, Q)[list(robot.task.rows), 3] if robot.task.is_position_only else None
    return ManipulabilityAnalysis(
        robot_name=robot.name,
        task=robot.task.name,
        q=Q.copy(),
        w=float(w),
        singular_values=S,
        directions=U,
        volume=unit_ball_volume(robot.m) * float(w),
        condition_number=cond,
        gradient=grad,
        center=center,
    )


def _analyze_stack(
    robot: Robot, q: npt.ArrayLike, frames: Sequence[FrameSpec]
) -> ManipulabilityAnalysis:
    from ..kinematics import tree as KT

    Q = robot.check_q(q, batch=False)
    st = KT.parse_stack(robot, frames)
    fposes, Jf = KT.frame_jacobians(robot, Q, list(st.names))
    J = Jf[st.slot, st.comp]
    _finite(robot, Q, J)
    U, S, _ = np.linalg.svd(J, full_matrices=False)
    S = np.abs(S)
    w, grad = KT.stack_manipulability_and_gradient(robot, Q, frames)
    cond = float(S[0] / S[-1]) if S[-1] > 1e-15 * max(S[0], 1e-300) else math.inf
    center = None
    if len(st.names) == 1 and st.tasks[0].is_position_only:
        center = fposes[0][list(st.tasks[0].rows), 3]
    return ManipulabilityAnalysis(
        robot_name=robot.name,
        task="+".join(f"{nm}:{t.name}" for nm, t in zip(st.names, st.tasks, strict=True)),
        q=Q.copy(),
        w=float(w),
        singular_values=S,
        directions=U,
        volume=unit_ball_volume(J.shape[0]) * float(w),
        condition_number=cond,
        gradient=grad,
        center=center,
    )
