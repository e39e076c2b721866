"""The robot: an immutable serial chain of joints, its tool and its task.

A chain of n joints is described joint by joint. Joint i has a fixed transform
``origin`` from the frame of joint i-1 (after its motion) to joint i's frame at
q_i = 0, and a unit ``axis`` in that frame: a revolute joint rotates about it by
q_i [rad], a prismatic joint slides along it by q_i [m]. The ``tool`` transform
follows the last joint; the ``base`` transform places joint 0's parent frame in
the world. The ``task`` selects the m components of end-effector motion that
form the manipulation vector r (Yoshikawa eq. 2.1), so m <= n is explicit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .checks import all_finite
from .errors import InputError, ModelError
from .inertia import Inertia
from .task import Task
from .transforms import is_rigid

if TYPE_CHECKING:
    from .geometry.links import LinkGeometry, VisualMesh
    from .kinematics.chain import Chain

__all__ = ["MAX_OFFSET", "Joint", "JointType", "Robot"]


class JointType(StrEnum):
    """Kind of a joint: rotation [rad] or translation [m] along its axis."""

    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"


# the largest offset of a joint, tool or base transform [m]: far beyond any arm,
# and small enough that w (a product of up to six lengths) cannot overflow
MAX_OFFSET = 1e6


def _check_offset(T: np.ndarray, what: str) -> None:
    d = float(np.max(np.abs(T[:3, 3])))
    if d > MAX_OFFSET:
        raise ModelError(f"{what} is {d:g} m away; offsets up to {MAX_OFFSET:g} m are accepted")


def _frozen_array(a: npt.ArrayLike, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.array(a, dtype=float)
    if arr.shape != shape:
        raise ModelError(f"{what} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{what} must be finite")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Joint:
    """One joint of a serial chain.

    Attributes:
        name: joint name.
        type: revolute or prismatic.
        origin: (4, 4) fixed transform from the previous joint's frame.
        axis: (3,) unit axis in this joint's frame.
        lower, upper: position limits [rad or m]; infinite when unlimited.
        velocity_limit: rate limit [rad/s or m/s]; infinite when unknown.
        effort_limit: torque or force limit [N m or N]; infinite when unknown.
    """

    name: str
    type: JointType = JointType.REVOLUTE
    origin: np.ndarray = field(default_factory=lambda: np.eye(4))
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    lower: float = -math.inf
    upper: float = math.inf
    velocity_limit: float = math.inf
    effort_limit: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "type", JointType(self.type))
        origin = _frozen_array(self.origin, (4, 4), f"joint {self.name!r} origin")
        if not is_rigid(origin):
            raise ModelError(f"joint {self.name!r} origin is not a rigid transform")
        _check_offset(origin, f"joint {self.name!r} origin")
        axis = np.array(self.axis, dtype=float).reshape(-1)
        norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
        if axis.shape != (3,) or not math.isfinite(norm) or norm < 1e-12:
            raise ModelError(f"joint {self.name!r} axis must be a non-zero 3-vector")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "axis", _frozen_array(axis / norm, (3,), "axis"))
        lower, upper, vel = float(self.lower), float(self.upper), float(self.velocity_limit)
        if math.isnan(lower) or math.isnan(upper) or lower > upper:
            raise ModelError(f"joint {self.name!r} limits [{lower}, {upper}] are not ordered")
        if not vel > 0:
            raise ModelError(f"joint {self.name!r} velocity limit must be > 0, got {vel}")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "velocity_limit", vel)
        effort = float(self.effort_limit)
        if not effort > 0:
            raise ModelError(f"joint {self.name!r} effort limit must be > 0, got {effort}")
        object.__setattr__(self, "effort_limit", effort)

    @property
    def is_revolute(self) -> bool:
        return self.type is JointType.REVOLUTE


@dataclass(frozen=True, eq=False)
class Robot:
    """An immutable serial manipulator with a task.

    Attributes:
        name: model name (catalog key or file stem).
        joints: the n joints from base to tip.
        task: the manipulation variables (m of the 6 motion components).
        tool: (4, 4) transform from the last joint's frame to the tool point.
        base: (4, 4) world pose of joint 0's parent frame.
        source: where the model's numbers come from.
        planar: True for arms that move in the world x-y plane (drawn in 2-D).
        geometry: capsules fixed to the chain's frames, for clearances.
        visuals: visual meshes of a URDF fixed to the chain's frames (for viewers).
        inertia: the bodies the joints move (one per joint), or None when the
            model has no inertial data (then no dynamic quantity is defined).
    """

    name: str
    joints: tuple[Joint, ...]
    task: Task
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    source: str = ""
    planar: bool = False
    geometry: tuple[LinkGeometry, ...] = ()
    visuals: tuple[VisualMesh, ...] = ()
    inertia: Inertia | None = None

    def __post_init__(self) -> None:
        joints = tuple(self.joints)
        if not joints:
            raise ModelError(f"robot {self.name!r} has no joints")
        if not all(isinstance(j, Joint) for j in joints):
            raise ModelError(f"robot {self.name!r}: joints must be Joint objects")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "task", Task.parse(self.task))
        for attr in ("tool", "base"):
            T = _frozen_array(getattr(self, attr), (4, 4), f"robot {self.name!r} {attr}")
            if not is_rigid(T):
                raise ModelError(f"robot {self.name!r} {attr} is not a rigid transform")
            _check_offset(T, f"robot {self.name!r} {attr}")
            object.__setattr__(self, attr, T)
        object.__setattr__(self, "geometry", tuple(self.geometry))
        object.__setattr__(self, "visuals", tuple(self.visuals))
        for g in self.geometry:
            if not -1 <= g.frame <= len(joints):
                raise ModelError(
                    f"robot {self.name!r}: link geometry {g.name!r} names frame {g.frame}, "
                    f"valid -1..{len(joints)}"
                )
        if self.inertia is not None:
            if not isinstance(self.inertia, Inertia):
                raise ModelError(f"robot {self.name!r}: inertia must be an Inertia or None")
            if self.inertia.n != len(joints):
                raise ModelError(
                    f"robot {self.name!r} has {len(joints)} joints but its inertia model "
                    f"has {self.inertia.n} bodies; give one body per joint"
                )
        if self.task.m > len(joints):
            raise InputError(
                f"task {self.task.name!r} has m = {self.task.m} components but robot "
                f"{self.name!r} has only n = {len(joints)} joints; m must be <= n"
            )

    # -- sizes ---------------------------------------------------------------
    @cached_property
    def n(self) -> int:
        """Number of joints n."""
        return len(self.joints)

    @property
    def m(self) -> int:
        """Dimension m of the manipulation vector."""
        return self.task.m

    @property
    def redundancy(self) -> int:
        """Degree of redundancy n - m (when max rank J = m, eq. 2.3)."""
        return self.n - self.m

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @cached_property
    def lower(self) -> np.ndarray:
        """(n,) lower position limits [rad or m]."""
        return _readonly(np.array([j.lower for j in self.joints]))

    @cached_property
    def upper(self) -> np.ndarray:
        """(n,) upper position limits [rad or m]."""
        return _readonly(np.array([j.upper for j in self.joints]))

    @cached_property
    def velocity_limits(self) -> np.ndarray:
        """(n,) joint rate limits [rad/s or m/s]."""
        return _readonly(np.array([j.velocity_limit for j in self.joints]))

    @cached_property
    def effort_limits(self) -> np.ndarray:
        """(n,) joint torque or force limits [N m or N]; infinite when unknown."""
        return _readonly(np.array([j.effort_limit for j in self.joints]))

    @cached_property
    def revolute(self) -> np.ndarray:
        """(n,) boolean mask of revolute joints."""
        return _readonly(np.array([j.is_revolute for j in self.joints]))

    @cached_property
    def chain(self) -> Chain:
        """The compact array form used by the compiled kernels."""
        from .kinematics.chain import Chain

        n = self.n
        parents = np.empty((n + 1, 4, 4))
        for i, joint in enumerate(self.joints):
            parents[i] = joint.origin
        parents[0] = self.base @ parents[0]
        parents[n] = self.tool
        return Chain.from_arrays(parents, [j.axis for j in self.joints],
                                 [j.is_revolute for j in self.joints], self.task.rows)  # fmt: skip

    # -- variants ------------------------------------------------------------
    def with_task(self, task: Task | str | tuple[str, ...]) -> Robot:
        """The same chain with another task."""
        return replace(self, task=Task.parse(task))

    def with_geometry(self, geometry: Sequence[LinkGeometry]) -> Robot:
        """The same chain with other link geometry."""
        return replace(self, geometry=tuple(geometry))

    def with_tool(self, tool: npt.ArrayLike) -> Robot:
        """The same chain with another tool transform (4 x 4)."""
        return replace(self, tool=np.asarray(tool, dtype=float))

    def with_inertia(self, inertia: Inertia | None) -> Robot:
        """The same chain with another inertia model (None: none)."""
        return replace(self, inertia=inertia)

    # -- validation at the boundary -----------------------------------------
    def check_q(
        self, q: npt.ArrayLike, *, batch: bool | None = None, copy: bool = True
    ) -> np.ndarray:
        """Validate joint values and return them as a float array.

        Args:
            q: (n,) joint values [rad or m], or (N, n) for a batch.
            batch: require a batch (True), a single configuration (False), or
                accept either (None).
            copy: False lets a float64 C-contiguous batch through without a copy (for
                callers that only read it: a 100,000-configuration batch copies in 2 ms).

        Raises:
            InputError: wrong number of values, wrong rank, NaN or infinity.

        A float64 C-contiguous (n,) array that passes is returned as it is (not copied).
        """
        if (
            type(q) is np.ndarray
            and q.dtype == np.float64
            and q.ndim == 1
            and q.shape[0] == self.n
            and batch is not True
            and q.flags.c_contiguous
            and all_finite(q)
        ):
            return q  # the common case, checked cheaply
        try:
            arr = np.array(q, dtype=float, copy=True if copy else None)
        except (TypeError, ValueError) as exc:
            raise InputError(f"joint values must be numbers: {exc}") from None
        if (
            arr.ndim not in (1, 2)
            or (batch is True and arr.ndim != 2)
            or (batch is False and arr.ndim != 1)
        ):
            want = {True: "(N, n)", False: "(n,)", None: "(n,) or (N, n)"}[batch]
            raise InputError(f"joint values must have shape {want}, got {arr.shape}")
        if arr.shape[-1] != self.n:
            raise InputError(
                f"robot {self.name!r} has {self.n} joints "
                f"({', '.join(self.joint_names)}), got {arr.shape[-1]} joint values"
            )
        if not np.all(np.isfinite(arr)):
            bad = tuple(int(b) for b in np.argwhere(~np.isfinite(arr))[0])
            raise InputError(f"joint values must be finite; got {arr[bad]} at index {bad}")
        return np.ascontiguousarray(arr)

    def describe(self) -> str:
        """One line: name, joints, task and source."""
        return f"{self.name}: n = {self.n}, task {self.task.name} (m = {self.m}); {self.source}"


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def joints_from_sequence(joints: Sequence[Joint]) -> tuple[Joint, ...]:
    """Tuple of joints, with a clear error for duplicate names."""
    names = [j.name for j in joints]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ModelError(f"joint names repeat: {', '.join(dupes)}")
    return tuple(joints)
