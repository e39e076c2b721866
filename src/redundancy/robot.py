"""The robot: an immutable tree of joints (a serial chain is the special case), its
named frames, its tool frames and its task.

The n joints are described joint by joint, in the order of q. Joint i has a parent
joint ``parents[i]`` (an earlier joint, or -1 for the base) and a fixed transform
``origin`` from its parent's frame (after the parent's motion) to joint i's frame
at q_i = 0, and a unit ``axis`` in that frame: a revolute joint rotates about it by
q_i [rad], a prismatic joint slides along it by q_i [m]. In a serial chain joint
i's parent is joint i - 1. The ``base`` transform places the frame of the base
(the parent -1) in the world.

Every link is a named :class:`Frame`: a fixed transform from the frame of the
joint that moves it (or from the base). The tool frames (``tips``) are named
frames too; in a serial chain the first tip is the ``tool`` transform after the
last joint. The ``task`` selects the m components of end-effector motion that
form the manipulation vector r (Yoshikawa eq. 2.1), so m <= n is explicit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from functools import cached_property
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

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
    from .kinematics.tree import Tree

__all__ = ["BASE_FRAME", "MAX_OFFSET", "TOOL_FRAME", "Frame", "Joint", "JointType", "Robot"]

#: The name of the base frame of a model that does not name its links.
BASE_FRAME = "base"
#: The name of the tool frame of a serial model that does not name its tip.
TOOL_FRAME = "tool"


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
        acceleration_limit: |q_ddot| limit [rad/s^2 or m/s^2]; infinite when unknown (a
            URDF has no field for it: the catalog names its source, or give it with
            :meth:`Robot.with_acceleration_limits`).
    """

    name: str
    type: JointType = JointType.REVOLUTE
    origin: np.ndarray = field(default_factory=lambda: np.eye(4))
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    lower: float = -math.inf
    upper: float = math.inf
    velocity_limit: float = math.inf
    effort_limit: float = math.inf
    acceleration_limit: float = math.inf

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
        try:
            acc = float(self.acceleration_limit)
        except (TypeError, ValueError):
            acc = math.nan
        if not acc > 0:
            raise ModelError(
                f"joint {self.name!r} acceleration limit must be > 0 (inf for none), "
                f"got {self.acceleration_limit!r}"
            )
        object.__setattr__(self, "acceleration_limit", acc)

    @property
    def is_revolute(self) -> bool:
        return self.type is JointType.REVOLUTE


@dataclass(frozen=True, eq=False)
class Frame:
    """A named frame fixed to the frame of one joint (a link, a tool point).

    Attributes:
        name: frame name (the URDF link's name).
        joint: the joint whose frame (after its motion) carries it, or -1 for the base.
        offset: (4, 4) pose of the frame in that joint's frame (or in the base frame).
    """

    name: str
    joint: int = -1
    offset: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"a frame needs a non-empty name, got {self.name!r}")
        if isinstance(self.joint, bool) or not isinstance(self.joint, int | np.integer):
            raise ModelError(f"frame {self.name!r}: joint must be an integer, got {self.joint!r}")
        object.__setattr__(self, "joint", int(self.joint))
        offset = _frozen_array(self.offset, (4, 4), f"frame {self.name!r} offset")
        if not is_rigid(offset):
            raise ModelError(f"frame {self.name!r} offset is not a rigid transform")
        _check_offset(offset, f"frame {self.name!r} offset")
        object.__setattr__(self, "offset", offset)


@dataclass(frozen=True, eq=False)
class Robot:
    """An immutable manipulator (a tree of joints; a serial chain by default) with a task.

    Attributes:
        name: model name (catalog key or file stem).
        joints: the n joints, in the order of q (each after its parent).
        task: the manipulation variables (m of the 6 motion components).
        tool: (4, 4) transform from the last joint's frame to the tool point of a
            serial chain (the frame named ``tips[0]``); identity, and unused, on a tree.
        base: (4, 4) world pose of the base frame (joint 0's parent frame).
        source: where the model's numbers come from.
        planar: True for arms that move in the world x-y plane (drawn in 2-D).
        geometry: capsules fixed to the chain's frames, for clearances.
        visuals: visual meshes of a URDF fixed to the chain's frames (for viewers).
        inertia: the bodies the joints move (one per joint), or None when the
            model has no inertial data (then no dynamic quantity is defined).
        parents: (n,) parent joint of each joint (-1: the base), each before its child;
            empty means a serial chain (-1, 0, 1, ..., n - 2).
        links: the named frames fixed to the joints (the URDF's links). Empty means
            ``base`` on the base and ``link1`` .. ``linkn`` on the joints' frames.
        tips: names of the tool frames. On a serial chain the first is the tool
            frame (``tool`` after the last joint; default name ``tool``) and the
            others are links; on a tree every tip is a link.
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
    parents: tuple[int, ...] = ()
    links: tuple[Frame, ...] = ()
    tips: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        joints = tuple(self.joints)
        if not joints:
            raise ModelError(f"robot {self.name!r} has no joints")
        if not all(isinstance(j, Joint) for j in joints):
            raise ModelError(f"robot {self.name!r}: joints must be Joint objects")
        object.__setattr__(self, "joints", joints)
        self._check_tree(len(joints))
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

    def _check_tree(self, n: int) -> None:
        parents = tuple(range(-1, n - 1)) if not self.parents else tuple(self.parents)
        if len(parents) != n:
            raise ModelError(
                f"robot {self.name!r} has {n} joints but {len(parents)} parent indices"
            )
        for i, p in enumerate(parents):
            if isinstance(p, bool) or not isinstance(p, int | np.integer) or not -1 <= p < i:
                raise ModelError(
                    f"robot {self.name!r}: joint {i}'s parent is {p!r}; a parent is -1 (the "
                    f"base) or an earlier joint (0..{i - 1}), so that the joints form a tree"
                )
        parents = tuple(int(p) for p in parents)
        object.__setattr__(self, "parents", parents)
        serial = parents == tuple(range(-1, n - 1))
        links = tuple(self.links)
        if not links:
            links = (Frame(BASE_FRAME), *(Frame(f"link{i + 1}", i) for i in range(n)))
        if not all(isinstance(f, Frame) for f in links):
            raise ModelError(f"robot {self.name!r}: links must be Frame objects")
        for f in links:
            if not -1 <= f.joint < n:
                raise ModelError(
                    f"robot {self.name!r}: frame {f.name!r} is on joint {f.joint}, "
                    f"valid -1..{n - 1}"
                )
        tips = tuple(self.tips) or ((TOOL_FRAME,) if serial else ())
        names = [f.name for f in links]
        if serial:
            # the tool frame is the tool transform after the last joint
            names = [nm for nm in names if nm != tips[0]]
            links = tuple(f for f in links if f.name != tips[0])
        dupes = sorted({nm for nm in names if names.count(nm) > 1})
        if dupes:
            raise ModelError(f"robot {self.name!r}: frame names repeat: {', '.join(dupes)}")
        if not tips:
            raise ModelError(f"robot {self.name!r} is a tree: name its tool frames (tips)")
        known = set(names) | ({tips[0]} if serial else set())
        unknown = [t for t in tips if t not in known]
        if unknown:
            raise ModelError(
                f"robot {self.name!r}: tip(s) {', '.join(unknown)} are not frames of the robot"
            )
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "tips", tips)

    def __getstate__(self) -> dict[str, Any]:
        """The robot's fields without what its cached properties computed (the packed
        tree, the frames' read-only mapping): they are rebuilt on first use, so a robot
        pickles the same whether or not they were computed."""
        cached = {k for k, v in vars(type(self)).items() if isinstance(v, cached_property)}
        return {k: v for k, v in self.__dict__.items() if k not in cached}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    # -- the tree and its frames ----------------------------------------------
    @cached_property
    def is_serial(self) -> bool:
        """Whether the joints form one chain (joint i's parent is joint i - 1)."""
        return self.parents == tuple(range(-1, len(self.joints) - 1))

    @cached_property
    def frames(self) -> Mapping[str, Frame]:
        """Every named frame by name (read-only): the links, then the tool frame of a chain."""
        out = {f.name: f for f in self.links}
        if self.is_serial:
            out[self.tips[0]] = Frame(self.tips[0], len(self.joints) - 1, self.tool)
        return MappingProxyType(out)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """The names of :attr:`frames`, in order."""
        return tuple(self.frames)

    def frame(self, name: str) -> Frame:
        """The frame called ``name``.

        Raises:
            InputError: no frame has that name (the message lists the frames).
        """
        f = self.frames.get(name) if isinstance(name, str) else None
        if f is None:
            raise InputError(
                f"robot {self.name!r} has no frame {name!r}; frames: {', '.join(self.frames)}"
            )
        return f

    def ancestors(self, joint: int) -> tuple[int, ...]:
        """The joints that move joint ``joint``'s frame (itself included), base first."""
        out = []
        while joint >= 0:
            out.append(joint)
            joint = self.parents[joint]
        return tuple(reversed(out))

    @cached_property
    def tree(self) -> Tree:
        """The compact array form of the tree and its frames (for the frame kernels)."""
        from .kinematics.tree import Tree

        return Tree.from_robot(self)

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
    def acceleration_limits(self) -> np.ndarray:
        """(n,) joint acceleration limits [rad/s^2 or m/s^2]; infinite when unknown."""
        return _readonly(np.array([j.acceleration_limit for j in self.joints]))

    @property
    def has_acceleration_limits(self) -> bool:
        """Whether any joint has a finite acceleration limit."""
        return bool(np.any(np.isfinite(self.acceleration_limits)))

    @cached_property
    def revolute(self) -> np.ndarray:
        """(n,) boolean mask of revolute joints."""
        return _readonly(np.array([j.is_revolute for j in self.joints]))

    @cached_property
    def chain(self) -> Chain:
        """The compact array form used by the compiled kernels of a serial chain.

        Raises:
            ModelError: the robot is a tree (use the frame functions of
                :mod:`redundancy.kinematics.tree`, or load one chain with ``tip=``).
        """
        from .kinematics.chain import Chain

        if not self.is_serial:
            raise ModelError(
                f"robot {self.name!r} is a tree (tool frames {', '.join(self.tips)}); this "
                "works on a serial chain: name one frame (e.g. load with tip=...) or use the "
                "frame functions (frame_jacobian, analyze(..., frames=...))"
            )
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
        """The same chain with another tool transform (4 x 4).

        Raises:
            ModelError: the robot is a tree (its tool frames are links: move them instead).
        """
        if not self.is_serial:
            raise ModelError(
                f"robot {self.name!r} is a tree; its tool frames ({', '.join(self.tips)}) "
                "are links, a serial chain's tool transform does not apply"
            )
        return replace(self, tool=np.asarray(tool, dtype=float))

    def with_mobile_base(
        self,
        kind: str = "planar",
        *,
        lower: npt.ArrayLike | None = None,
        upper: npt.ArrayLike | None = None,
        velocity_limits: npt.ArrayLike | None = None,
        names: Sequence[str] = ("base_x", "base_y", "base_yaw"),
    ) -> Robot:
        """The robot on a holonomic planar base: x and y prismatic joints along the world
        axes and a yaw revolute joint about the world z axis, in front of the joints.

        q becomes (x [m], y [m], yaw [rad], the robot's q). The robot's ``base`` transform
        rides on the yaw joint; the new base is the world. Frames on the old base ride on
        the yaw joint (the base link of a URDF is then the mobile base's frame). The base
        joints carry no mass: the inertia model, if any, gains three empty bodies in front
        (links fixed to the old base still carry none).

        Args:
            kind: ``"planar"`` (the only kind).
            lower, upper: (3,) position limits of x, y, yaw [m, m, rad]; default unlimited.
            velocity_limits: (3,) rate limits [m/s, m/s, rad/s]; default unlimited.
            names: the three joint names.

        Raises:
            InputError: another kind, limits of the wrong shape or unordered, or joint
                names that the robot already has.
        """
        if kind != "planar":
            raise InputError(f"mobile base kind {kind!r} is not known; valid: planar")
        lo = _three(lower, -math.inf, "lower")
        hi = _three(upper, math.inf, "upper")
        vel = _three(velocity_limits, math.inf, "velocity_limits")
        names = tuple(names)
        if len(names) != 3 or len(set(names)) != 3:
            raise InputError(f"a planar base needs three distinct joint names, got {names}")
        clash = [nm for nm in names if nm in self.joint_names]
        if clash:
            raise InputError(f"robot {self.name!r} already has joint(s) {', '.join(clash)}")
        try:
            base_joints = (
                Joint(names[0], JointType.PRISMATIC, axis=np.array([1.0, 0.0, 0.0]), lower=lo[0],
                      upper=hi[0], velocity_limit=vel[0]),
                Joint(names[1], JointType.PRISMATIC, axis=np.array([0.0, 1.0, 0.0]), lower=lo[1],
                      upper=hi[1], velocity_limit=vel[1]),
                Joint(names[2], JointType.REVOLUTE, axis=np.array([0.0, 0.0, 1.0]), lower=lo[2],
                      upper=hi[2], velocity_limit=vel[2]),
            )  # fmt: skip
        except ModelError as exc:
            raise InputError(f"mobile base: {exc}") from None
        B = self.base
        joints = base_joints + tuple(
            replace(j, origin=B @ j.origin) if p < 0 else j
            for j, p in zip(self.joints, self.parents, strict=True)
        )
        parents = (-1, 0, 1, *(p + 3 if p >= 0 else 2 for p in self.parents))
        links = tuple(
            Frame(f.name, f.joint + 3, f.offset) if f.joint >= 0 else Frame(f.name, 2, B @ f.offset)
            for f in self.links
        )
        if self.is_serial:
            links = tuple(f for f in links if f.name != self.tips[0])
        geometry = tuple(
            replace(g, frame=g.frame + 3, capsule=g.capsule)
            if g.frame >= 0
            else replace(g, frame=2, capsule=g.capsule.transformed(B))
            for g in self.geometry
        )
        visuals = tuple(
            replace(v, frame=v.frame + 3) if v.frame >= 0
            else replace(v, frame=2, origin=B @ v.origin)
            for v in self.visuals
        )  # fmt: skip
        inertia = None
        if self.inertia is not None:
            bodies = self.inertia
            inertia = Inertia(
                np.concatenate([np.zeros(3), bodies.mass]),
                np.concatenate([np.zeros((3, 3)), bodies.com]),
                np.concatenate([np.zeros((3, 3, 3)), bodies.inertia]),
                bodies.gravity,
                bodies.source,
            )
        return replace(
            self,
            joints=joints,
            parents=parents,
            links=links,
            base=np.eye(4),
            geometry=geometry,
            visuals=visuals,
            inertia=inertia,
            source=f"{self.source}; on a planar mobile base ({', '.join(names)})",
        )

    def with_acceleration_limits(self, limits: npt.ArrayLike | None) -> Robot:
        """The same robot with joint acceleration limits (n,) [rad/s^2 or m/s^2] (one value
        for every joint; inf for a joint without one; None: none at all).

        Raises:
            InputError: not 1 or n numbers > 0.
        """
        n = self.n
        if limits is None:
            a = np.full(n, math.inf)
        else:
            try:
                a = np.array(limits, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise InputError(
                    f"acceleration limits must be numbers [rad/s^2 or m/s^2], got {limits!r}"
                ) from None
            if a.size == 1:
                a = np.full(n, a[0])
            if a.shape != (n,) or np.any(np.isnan(a)) or np.any(a <= 0):
                raise InputError(
                    f"acceleration limits need 1 or n = {n} numbers > 0 (inf for none) "
                    f"[rad/s^2 or m/s^2], got {np.asarray(limits).tolist()}"
                )
        joints = tuple(
            replace(j, acceleration_limit=float(x)) for j, x in zip(self.joints, a, strict=True)
        )
        return replace(self, joints=joints)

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


def _three(value: npt.ArrayLike | None, default: float, what: str) -> tuple[float, ...]:
    if value is None:
        return (default,) * 3
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"mobile base {what} must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or np.any(np.isnan(arr)):
        raise InputError(f"mobile base {what} must be 3 numbers (x, y, yaw), got {value!r}")
    return tuple(float(v) for v in arr)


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
