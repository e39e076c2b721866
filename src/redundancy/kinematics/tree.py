"""Kinematics of any named frames of a robot (a tree, or a serial chain), compiled.

One pass over the parent array gives the world poses of the joints; from them the
poses and frame Jacobians of any set of frames, and the manipulability of a stack of
frames (each with its own task mask, e.g. both hands' positions: 6 rows) with its
gradient.

Jacobians follow Pinocchio's ``LOCAL_WORLD_ALIGNED`` convention: rows
``[vx, vy, vz, wx, wy, wz]``, the linear velocity of the frame's origin and the
angular velocity, both in world axes; a joint that does not move the frame has a
zero column. Each function takes one configuration q (n,) [rad or m], in the
robot's joint order (``robot.joint_names``); :func:`frame_poses` and
:func:`frame_jacobians` also take a batch (N, n).

A frame list (``frames``) holds frame names, or ``(name, task)`` pairs whose task
(``"position"``, ``"pose"``, ``"x,y,rz"``, a :class:`~redundancy.task.Task`) selects
the frame's rows in the stack; a bare name takes the robot's task.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NumericalError
from ..task import Task
from . import tree_kernels as TK
from .chain import PRISMATIC, REVOLUTE

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = [
    "FrameSpec",
    "Tree",
    "frame_hessian",
    "frame_jacobian",
    "frame_jacobians",
    "frame_pose",
    "frame_poses",
    "joint_poses",
    "stack_manipulability",
    "stack_manipulability_and_gradient",
    "stacked_jacobian",
]

#: A frame of a stack: its name, or (name, task) to select its rows.
FrameSpec = str | tuple[str, Task | str | tuple[str, ...]]


@dataclass(frozen=True, eq=False)
class Tree:
    """Contiguous arrays of a robot's joint tree and its named frames.

    Attributes:
        parent: (n,) parent joint of each joint, -1 for the base.
        origins: (n, 4, 4) joint origins, the base folded into the base's children.
        axes: (n, 3) unit joint axes; ``types`` (n,) ``REVOLUTE`` or ``PRISMATIC``.
        fjoint: (F,) joint carrying each frame (-1: the base).
        foffset: (F, 4, 4) frame offsets in their joint's frame (the base's folded in
            for frames on the base).
        names: the F frame names; ``index`` maps a name to its row.
    """

    parent: np.ndarray
    origins: np.ndarray
    axes: np.ndarray
    types: np.ndarray
    fjoint: np.ndarray
    foffset: np.ndarray
    names: tuple[str, ...]
    index: dict[str, int]
    scratch: threading.local = field(
        default_factory=threading.local, init=False, repr=False, compare=False
    )

    @classmethod
    def from_robot(cls, robot: Robot) -> Tree:
        B = robot.base
        parent = np.array(robot.parents, dtype=np.int64)
        origins = np.array(
            [B @ j.origin if p < 0 else j.origin for j, p in zip(robot.joints, robot.parents,
                                                                 strict=True)]
        )  # fmt: skip
        axes = np.array([j.axis for j in robot.joints])
        types = np.array([REVOLUTE if j.is_revolute else PRISMATIC for j in robot.joints],
                         dtype=np.int64)  # fmt: skip
        frames = list(robot.frames.values())
        fjoint = np.array([f.joint for f in frames], dtype=np.int64)
        foffset = np.array([B @ f.offset if f.joint < 0 else f.offset for f in frames])
        for a in (parent, origins, axes, types, fjoint, foffset):
            a.setflags(write=False)
        names = tuple(f.name for f in frames)
        return cls(parent, origins, axes, types, fjoint, foffset, names,
                   {nm: k for k, nm in enumerate(names)})  # fmt: skip

    @property
    def n(self) -> int:
        return int(self.axes.shape[0])


def _select(robot: Robot, frames: Sequence[str] | None) -> np.ndarray:
    tree = robot.tree
    if frames is None:
        return np.arange(len(tree.names), dtype=np.int64)
    if isinstance(frames, str):
        frames = [frames]
    sel = np.empty(len(frames), dtype=np.int64)
    for k, name in enumerate(frames):
        idx = tree.index.get(name) if isinstance(name, str) else None
        if idx is None:
            robot.frame(name)  # the InputError that lists the frames
            raise InputError(f"frame names must be strings, got {name!r}")
        sel[k] = idx
    return sel


def _kinematics(robot: Robot, q: npt.ArrayLike, sel: np.ndarray) -> tuple[np.ndarray, ...]:
    Q = robot.check_q(q, batch=False)
    t = robot.tree
    poses = np.empty((t.n, 4, 4))
    fposes = np.empty((sel.shape[0], 4, 4))
    J = np.empty((sel.shape[0], 6, t.n))
    TK.frames_kinematics(Q, t.parent, t.origins, t.axes, t.types, t.fjoint, t.foffset, sel,
                         poses, fposes, J)  # fmt: skip
    return poses, fposes, J


def joint_poses(robot: Robot, q: npt.ArrayLike) -> np.ndarray:
    """World poses (n, 4, 4) of the joint frames after their motion."""
    Q = robot.check_q(q, batch=False)
    t = robot.tree
    poses = np.empty((t.n, 4, 4))
    TK.tree_forward(Q, t.parent, t.origins, t.axes, t.types, poses)
    return poses


def frame_poses(robot: Robot, q: npt.ArrayLike, frames: Sequence[str] | None = None) -> np.ndarray:
    """World poses (k, 4, 4) of the named frames (default: every frame, in
    ``robot.frame_names`` order); for a batch q (N, n), (N, k, 4, 4) on all cores.

    Raises:
        InputError: bad joint values, or a name that is not a frame (the message lists them).
    """
    sel = _select(robot, frames)
    Q = robot.check_q(q)
    if Q.ndim == 2:
        return _batch(robot, Q, sel)[0]
    t = robot.tree
    poses = np.empty((t.n, 4, 4))
    out = np.empty((sel.shape[0], 4, 4))
    TK.tree_forward(Q, t.parent, t.origins, t.axes, t.types, poses)
    TK.frame_poses(poses, t.fjoint, t.foffset, sel, out)
    return out


def _batch(robot: Robot, Q: np.ndarray, sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = robot.tree
    fposes = np.empty((Q.shape[0], sel.shape[0], 4, 4))
    J = np.empty((Q.shape[0], sel.shape[0], 6, t.n))
    TK.batch_frames_kinematics(Q, t.parent, t.origins, t.axes, t.types, t.fjoint, t.foffset,
                               sel, fposes, J)  # fmt: skip
    return fposes, J


def frame_pose(robot: Robot, q: npt.ArrayLike, frame: str) -> np.ndarray:
    """World pose (4, 4) of one named frame."""
    return frame_poses(robot, q, [frame])[0]


def frame_jacobians(
    robot: Robot, q: npt.ArrayLike, frames: Sequence[str] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Poses (k, 4, 4) and ``LOCAL_WORLD_ALIGNED`` Jacobians (k, 6, n) of the named frames
    (default: every frame), in one pass; for a batch q (N, n), (N, k, 4, 4) and
    (N, k, 6, n) on all cores."""
    sel = _select(robot, frames)
    Q = robot.check_q(q)
    if Q.ndim == 2:
        return _batch(robot, Q, sel)
    _, fposes, J = _kinematics(robot, Q, sel)
    return fposes, J


def frame_jacobian(
    robot: Robot, q: npt.ArrayLike, frame: str, *, task: Task | str | None = None
) -> np.ndarray:
    """The ``LOCAL_WORLD_ALIGNED`` Jacobian (6, n) of one frame, or its ``task`` rows (m, n)."""
    _, J = frame_jacobians(robot, q, [frame])
    if task is None:
        return J[0]
    return J[0][list(Task.parse(task).rows)]


def frame_hessian(
    robot: Robot, q: npt.ArrayLike, frame: str, *, task: Task | str | None = None
) -> np.ndarray:
    """The kinematic Hessian (n, 6, n) of one frame's Jacobian, ``H[l] = dJ/dq_l``
    (``LOCAL_WORLD_ALIGNED``; the ``task`` rows only: (n, m, n)).

    Only the joints on the frame's path have non-zero entries; along the path the
    serial structure holds (:func:`.kernels.hessian`), computed from J in O(k^2) for a
    path of k joints.
    """
    from . import kernels as KK

    f = robot.frame(frame)
    J = frame_jacobian(robot, q, frame)
    n = robot.n
    H = np.zeros((n, 6, n))
    if f.joint >= 0:
        path = np.array(robot.ancestors(f.joint), dtype=np.int64)
        Jp = np.ascontiguousarray(J[:, path])
        Hp = np.empty((path.shape[0], 6, path.shape[0]))
        KK.hessian(Jp, np.ascontiguousarray(robot.tree.types[path]), Hp)
        H[np.ix_(path, np.arange(6), path)] = Hp
    if task is None:
        return H
    return H[:, list(Task.parse(task).rows), :]


@dataclass(frozen=True)
class _Stack:
    names: tuple[str, ...]
    tasks: tuple[Task, ...]
    sel: np.ndarray
    slot: np.ndarray
    comp: np.ndarray


def parse_stack(robot: Robot, frames: Sequence[FrameSpec] | str) -> _Stack:
    """The frames and rows of a stack (see the module's docstring)."""
    if isinstance(frames, str | tuple):
        frames = [frames]
    names: list[str] = []
    tasks: list[Task] = []
    for spec in frames:
        if isinstance(spec, tuple):
            if len(spec) != 2:
                raise InputError(f"a stack entry is a frame name or (name, task), got {spec!r}")
            name, task = spec[0], Task.parse(spec[1])
        else:
            name, task = spec, robot.task
        names.append(name)
        tasks.append(task)
    if not names:
        raise InputError("a stack needs at least one frame")
    dupes = sorted({nm for nm in names if names.count(nm) > 1})
    if dupes:
        raise InputError(f"frames repeat in the stack: {', '.join(dupes)}")
    sel = _select(robot, names)
    slot = np.array([s for s, t in enumerate(tasks) for _ in t.rows], dtype=np.int64)
    comp = np.array([r for t in tasks for r in t.rows], dtype=np.int64)
    if comp.shape[0] > robot.n:
        raise InputError(
            f"the stack of {', '.join(names)} has {comp.shape[0]} rows but robot "
            f"{robot.name!r} has {robot.n} joints; m must be <= n (give position tasks?)"
        )
    return _Stack(tuple(names), tuple(tasks), sel, slot, comp)


def stacked_jacobian(robot: Robot, q: npt.ArrayLike, frames: Sequence[FrameSpec]) -> np.ndarray:
    """The stacked task Jacobian (m, n): each frame's task rows, in the order given."""
    st = parse_stack(robot, frames)
    _, _, J = _kinematics(robot, q, st.sel)
    return J[st.slot, st.comp]


def stack_manipulability_and_gradient(
    robot: Robot, q: npt.ArrayLike, frames: Sequence[FrameSpec]
) -> tuple[float, np.ndarray]:
    """w = sqrt(det(J_t J_t^T)) of the stacked task (eq. 2.5) and dw/dq (n,), compiled.

    Raises:
        NumericalError: the result is not finite.
    """
    st = parse_stack(robot, frames)
    _, _, J = _kinematics(robot, q, st.sel)
    t = robot.tree
    grad = np.empty(robot.n)
    w = float(TK.stack_w_gradient(J, t.fjoint[st.sel], t.parent, t.types, st.slot, st.comp,
                                  grad))  # fmt: skip
    if not (np.isfinite(w) and np.all(np.isfinite(grad))):
        raise NumericalError(f"robot {robot.name!r}: w of {', '.join(st.names)} is not finite")
    return w, grad


def stack_manipulability(robot: Robot, q: npt.ArrayLike, frames: Sequence[FrameSpec]) -> float:
    """w of the stacked task (see :func:`stack_manipulability_and_gradient`)."""
    return stack_manipulability_and_gradient(robot, q, frames)[0]
