"""A MuJoCo model of a project robot, written from the robot's own numbers.

The model is the robot as the project sees it: one MuJoCo body per joint, placed by
the joint's ``origin`` in its parent's body and carrying the joint's lumped
:class:`~redundancy.inertia.RigidBody` (the links fixed to it folded in, as the URDF
loader folds them); the link capsules of ``robot.geometry`` as collision geoms; the
obstacles as world geoms. So MuJoCo's M(q) and bias forces are those of the
project's inertia, and a test holds them against the project's CRBA and RNEA (and,
for a URDF robot, against MuJoCo's own URDF import of the same file).

The options keep MuJoCo from adding anything the URDF does not state:
``inertiafromgeom="false"`` and ``balanceinertia="false"`` (the bodies' inertia is
used as given), no armature, damping or friction loss, joint limits as stated (a
limit constraint engages only at a limit), and collisions only between the arm and
the obstacles (arm-arm pairs are excluded by their bit masks).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import InputError, ModelError
from ..geometry.shapes import Box, Capsule, Obstacle, Sphere
from ..robot import Robot

__all__ = [
    "DEFAULT_TIMESTEP",
    "PhysicsModel",
    "mujoco_model",
    "mujoco_xml",
    "require_mujoco",
    "tree_xml",
]

#: MuJoCo's integration step [s] unless another is given.
DEFAULT_TIMESTEP = 1e-3

# collision bit masks: arm geoms collide with obstacle geoms only
_ARM_TYPE, _ARM_AFFINITY = 1, 2
_OBSTACLE_TYPE, _OBSTACLE_AFFINITY = 2, 1


def require_mujoco() -> Any:
    """The ``mujoco`` module, or an InputError that names the extra to install."""
    try:
        import mujoco
    except ImportError:
        raise InputError(
            "physics needs MuJoCo, which is not installed: pip install 'redundancy[physics]'"
        ) from None
    return mujoco


def _f(x: float) -> str:
    return repr(float(x))


def _vec(v: np.ndarray) -> str:
    return " ".join(_f(x) for x in np.asarray(v, dtype=float).reshape(-1))


def _quat(R: np.ndarray) -> str:
    """MuJoCo's (w, x, y, z) quaternion of the rotation matrix R (3, 3)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = ((R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s)
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = ((R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = ((R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s)
    return _vec(np.array(q))


def _pose(T: np.ndarray) -> str:
    return f'pos="{_vec(T[:3, 3])}" quat="{_quat(T[:3, :3])}"'


def _shape_geom(name: str, shape: object, masks: tuple[int, int]) -> str:
    bits = f'contype="{masks[0]}" conaffinity="{masks[1]}"'
    if isinstance(shape, Sphere):
        return (
            f'<geom name={quoteattr(name)} type="sphere" pos="{_vec(shape.center)}" '  # type: ignore[arg-type]
            f'size="{_f(shape.radius)}" {bits}/>'
        )
    if isinstance(shape, Capsule):
        a, b = np.asarray(shape.a, float), np.asarray(shape.b, float)
        if np.linalg.norm(b - a) < 1e-9:  # a ball: MuJoCo's fromto needs a length
            return (
                f'<geom name={quoteattr(name)} type="sphere" pos="{_vec(a)}" '
                f'size="{_f(shape.radius)}" {bits}/>'
            )
        return (
            f'<geom name={quoteattr(name)} type="capsule" fromto="{_vec(a)} {_vec(b)}" '
            f'size="{_f(shape.radius)}" {bits}/>'
        )
    if isinstance(shape, Box):
        T = np.eye(4)
        T[:3, :3] = np.asarray(shape.rotation, float)
        T[:3, 3] = np.asarray(shape.center, float)
        return (
            f'<geom name={quoteattr(name)} type="box" {_pose(T)} '
            f'size="{_vec(np.asarray(shape.half_extents))}" {bits}/>'
        )
    raise ModelError(f"obstacle {name!r}: MuJoCo has no geom for a {type(shape).__name__} "
                     "here; a physics run takes sphere, capsule and box obstacles")  # fmt: skip


def mujoco_xml(
    robot: Robot,
    obstacles: Sequence[Obstacle] = (),
    *,
    timestep: float = DEFAULT_TIMESTEP,
    contacts: bool = True,
    sites: Sequence[str] = (),
    kinematic: bool = False,
) -> str:
    """The MJCF text of ``robot`` with ``obstacles`` (see the module docstring).

    Args:
        robot: a robot with inertia (``robot.inertia``): MuJoCo needs the bodies' mass.
        obstacles: world obstacles (spheres, boxes, capsules) as collision geoms.
        timestep: MuJoCo's integration step [s].
        contacts: False turns every contact off (distances are still measured).
        sites: frame names of the robot (kinematic models only): each gets a site of
            that name at the frame's pose, on the body of the joint that moves it.
        kinematic: write a kinematic-only model (see :func:`tree_xml`): for a tree, or
            a robot without inertia, whose model serves forward kinematics and IK only.

    Raises:
        ModelError: the robot has no inertia (and ``kinematic`` is False), is a tree
            (and ``kinematic`` is False), or a body has no mass and no inertia.
        InputError: a bad time step, or ``sites`` without ``kinematic``.
    """
    if kinematic:
        return tree_xml(robot, sites, obstacles, timestep=timestep, contacts=contacts)
    if sites:
        raise InputError("sites are written on kinematic models only: give kinematic=True")
    if robot.inertia is None:
        raise ModelError(
            f"robot {robot.name!r} has no inertial data, so it cannot be simulated in "
            "physics; load a URDF with <inertial>"
        )
    if not robot.is_serial:
        raise ModelError(
            f"robot {robot.name!r} is a tree; physics runs a serial chain (load it with tip=), "
            "and a tree's MJCF is kinematic-only (kinematic=True)"
        )
    if not (math.isfinite(timestep) and 0 < timestep <= 0.1):
        raise InputError(f"MuJoCo time step must be in (0, 0.1] s, got {timestep}")
    inertia = robot.inertia
    g = inertia.gravity
    n = robot.n
    parents = [i - 1 for i in range(n)]  # a serial chain: joint i hangs on joint i - 1
    children: list[list[int]] = [[] for _ in range(n + 1)]  # index 0 is the base
    for i in range(n):
        children[int(parents[i]) + 1].append(i)
    geoms: list[list[str]] = [[] for _ in range(n + 1)]
    for k, link in enumerate(robot.geometry):
        frame = link.frame
        shape = link.capsule
        if frame == n:  # the tool frame: fixed to the last joint's frame by ``tool``
            shape = shape.transformed(robot.tool)
            frame = n - 1
        geoms[frame + 1].append(_shape_geom(f"{link.name}#{k}", shape, (_ARM_TYPE, _ARM_AFFINITY)))

    def body(i: int, depth: int) -> list[str]:
        j = robot.joints[i]
        b = inertia.body(i)
        rot = b.inertia
        if b.mass <= 0 or np.trace(rot) <= 0:
            raise ModelError(
                f"robot {robot.name!r}: the body moved by joint {j.name!r} has no mass or no "
                "rotational inertia; MuJoCo cannot simulate it"
            )
        pad = "  " * depth
        kind = "hinge" if j.is_revolute else "slide"
        limited = math.isfinite(j.lower) and math.isfinite(j.upper)
        rng = f' range="{_f(j.lower)} {_f(j.upper)}"' if limited else ""
        lines = [
            f"{pad}<body name={quoteattr(j.name)} {_pose(j.origin)}>",
            f'{pad}  <joint name={quoteattr(j.name)} type="{kind}" axis="{_vec(j.axis)}" '
            f'limited="{"true" if limited else "false"}"{rng}/>',
            f'{pad}  <inertial pos="{_vec(b.com)}" mass="{_f(b.mass)}" '
            f'fullinertia="{_f(rot[0, 0])} {_f(rot[1, 1])} {_f(rot[2, 2])} {_f(rot[0, 1])} '
            f'{_f(rot[0, 2])} {_f(rot[1, 2])}"/>',
        ]
        lines += [f"{pad}  {s}" for s in geoms[i + 1]]
        for c in children[i + 1]:
            lines += body(c, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    flag = "" if contacts else '<flag contact="disable"/>'
    out = [
        f"<mujoco model={quoteattr(robot.name)}>",
        '  <compiler angle="radian" inertiafromgeom="false" balanceinertia="false" '
        'autolimits="false"/>',
        f'  <option timestep="{_f(timestep)}" gravity="{_vec(g)}">{flag}</option>',
        '  <default><joint armature="0" damping="0" frictionloss="0"/>'
        '<geom density="0"/></default>',
        "  <worldbody>",
        f'    <body name="{robot.name}-base" {_pose(robot.base)}>',
    ]
    out += [f"      {s}" for s in geoms[0]]
    for c in children[0]:
        out += body(c, 3)
    out.append("    </body>")
    for ob in obstacles:
        out.append("    " + _shape_geom(ob.name, ob.shape, (_OBSTACLE_TYPE, _OBSTACLE_AFFINITY)))
    out += ["  </worldbody>", "</mujoco>"]
    return "\n".join(out) + "\n"


#: the placeholder body of a kinematic-only model [kg] and [kg m^2] (read by no IK)
KINEMATIC_MASS = 1.0
KINEMATIC_INERTIA = 0.01


def tree_xml(
    robot: Robot,
    sites: Sequence[str] = (),
    obstacles: Sequence[Obstacle] = (),
    *,
    timestep: float = DEFAULT_TIMESTEP,
    contacts: bool = True,
) -> str:
    """The kinematic-only MJCF text of ``robot`` (a tree or a serial chain).

    One body per joint, placed by the tree's joint origin in its parent joint's body
    (a root joint in the world), the joint about its axis with the robot's limits, and
    a site per frame of ``sites`` (named as the frame, at its pose). Every body carries
    the placeholder inertia :data:`KINEMATIC_MASS`, :data:`KINEMATIC_INERTIA` (MuJoCo
    needs a mass; forward kinematics and differential IK never read it), and no link
    geometry, so the model is for kinematics only (mink's IK), not for simulation.
    Body ``i`` is named after joint ``i``, so ``qpos`` follows the robot's joint order.

    Raises:
        ModelError: a frame of ``sites`` is not one of the robot's.
        InputError: a bad time step.
    """
    if not (math.isfinite(timestep) and 0 < timestep <= 0.1):
        raise InputError(f"MuJoCo time step must be in (0, 0.1] s, got {timestep}")
    t = robot.tree
    at: dict[int, list[str]] = {}
    for f in sites:
        if f not in t.index:
            raise ModelError(f"robot {robot.name!r} has no frame {f!r} for a site")
        k = t.index[f]
        at.setdefault(int(t.fjoint[k]), []).append(
            f"<site name={quoteattr(f)} {_pose(np.asarray(t.foffset[k]))}/>"
        )
    children: dict[int, list[int]] = {}
    for i, p in enumerate(t.parent.tolist()):
        children.setdefault(int(p), []).append(i)
    inertial = (f'<inertial pos="0 0 0" mass="{_f(KINEMATIC_MASS)}" '
                f'diaginertia="{_vec(np.full(3, KINEMATIC_INERTIA))}"/>')  # fmt: skip

    def body(i: int, depth: int) -> list[str]:
        j = robot.joints[i]
        pad = "  " * depth
        kind = "hinge" if j.is_revolute else "slide"
        lo, hi = float(robot.lower[i]), float(robot.upper[i])
        limited = math.isfinite(lo) and math.isfinite(hi)
        rng = f' range="{_f(lo)} {_f(hi)}"' if limited else ""
        lines = [
            f"{pad}<body name={quoteattr(j.name)} {_pose(np.asarray(t.origins[i]))}>",
            f"{pad}  {inertial}",
            f'{pad}  <joint name={quoteattr(j.name)} type="{kind}" '
            f'axis="{_vec(np.asarray(t.axes[i]))}" limited="{"true" if limited else "false"}"{rng}/>',
        ]
        lines += [f"{pad}  {s}" for s in at.get(i, [])]
        for c in children.get(i, []):
            lines += body(c, depth + 1)
        lines.append(f"{pad}</body>")
        return lines

    flag = "" if contacts else '<flag contact="disable"/>'
    out = [
        f"<mujoco model={quoteattr(robot.name)}>",
        '  <compiler angle="radian" autolimits="false"/>',
        f'  <option timestep="{_f(timestep)}">{flag}</option>',
        "  <worldbody>",
    ]
    out += [f"    {s}" for s in at.get(-1, [])]
    for c in children.get(-1, []):
        out += body(c, 2)
    for ob in obstacles:
        out.append("    " + _shape_geom(ob.name, ob.shape, (_OBSTACLE_TYPE, _OBSTACLE_AFFINITY)))
    out += ["  </worldbody>", "</mujoco>"]
    return "\n".join(out) + "\n"


@dataclass(frozen=True, eq=False)
class PhysicsModel:
    """A compiled MuJoCo model of a robot and its obstacles.

    Attributes:
        robot: the project's robot (joint i is MuJoCo's joint i, q in the same order).
        model: the ``mujoco.MjModel``.
        xml: the MJCF it was compiled from.
        arm_geoms: MuJoCo geom ids of the robot's link geometry.
        obstacle_geoms: geom id of each obstacle, by obstacle name.
    """

    robot: Robot
    model: object
    xml: str
    arm_geoms: tuple[int, ...]
    obstacle_geoms: dict[str, int]


def mujoco_model(
    robot: Robot,
    obstacles: Sequence[Obstacle] = (),
    *,
    timestep: float = DEFAULT_TIMESTEP,
    contacts: bool = True,
) -> PhysicsModel:
    """Compile :func:`mujoco_xml` of ``robot`` (same arguments) into a :class:`PhysicsModel`.

    Raises:
        InputError: MuJoCo is not installed (the message names the extra), or bad options.
        ModelError: the robot cannot be simulated (no inertia), or MuJoCo refuses the model.
    """
    mujoco = require_mujoco()
    names = [ob.name for ob in obstacles]
    if len(set(names)) != len(names):
        raise InputError(f"obstacle names must be distinct, got {names}")
    xml = mujoco_xml(robot, obstacles, timestep=timestep, contacts=contacts)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ModelError(f"MuJoCo refused the model of {robot.name!r}: {exc}") from None
    if model.nv != robot.n:
        raise ModelError(f"MuJoCo's model of {robot.name!r} has {model.nv} dofs, not {robot.n}")
    obstacle_ids = {
        name: int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)) for name in names
    }
    arm = tuple(i for i in range(model.ngeom) if i not in set(obstacle_ids.values()))
    return PhysicsModel(robot, model, xml, arm, obstacle_ids)
