"""The built-in catalog of robot models, each with the source of its numbers."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cache

import numpy as np

from ..errors import ModelError
from ..geometry.links import LinkGeometry
from ..geometry.shapes import Capsule
from ..inertia import Inertia, RigidBody
from ..robot import Robot
from ..task import Task
from ..transforms import translation
from .dh import DHRow, from_dh
from .planar import planar_arm

__all__ = [
    "CATALOG",
    "PANDA_ACCELERATION_LIMITS",
    "TIAGO_DUAL_HANDS",
    "TIAGO_DUAL_URDF",
    "WHOLE_ROBOTS",
    "ModelSpec",
    "documented_acceleration_limits",
    "get_model",
    "model_names",
    "whole_robot_names",
]

_PI2 = math.pi / 2
_DEG = math.pi / 180


@dataclass(frozen=True)
class ModelSpec:
    """A catalog entry: how to build the model and where its numbers come from."""

    name: str
    summary: str
    source: str
    build: Callable[[], Robot]


def capsules_along_links(robot: Robot, radii: tuple[float, ...]) -> Robot:
    """The robot with a capsule from each joint's origin to the next one's.

    ``radii`` has n + 1 values: the base column (base frame to joint 0) and
    links 1..n (joint i to joint i+1, the last one to the tool point).
    """
    if len(radii) != robot.n + 1:
        raise ModelError(f"{robot.name}: need {robot.n + 1} capsule radii, got {len(radii)}")
    geo = [LinkGeometry("base", -1, Capsule((0, 0, 0), robot.joints[0].origin[:3, 3], radii[0]))]
    for i in range(robot.n):
        end = robot.joints[i + 1].origin[:3, 3] if i + 1 < robot.n else robot.tool[:3, 3]
        geo.append(LinkGeometry(f"link{i + 1}", i, Capsule((0, 0, 0), end, radii[i + 1])))
    return robot.with_geometry(geo)


def _yoshikawa_fig2() -> Robot:
    arm = planar_arm(
        (0.432, 0.432, 0.15),
        0.67,
        name="yoshikawa-fig2",
        source="Yoshikawa 1984, Figure 1/2: l0 = 0.67, l1 = l2 = 0.432, l3 = 0.15 m",
    )
    return capsules_along_links(arm, (0.03, 0.02, 0.02, 0.015))


def _yoshikawa_fig3() -> Robot:
    arm = planar_arm(
        (0.6, 0.85, 0.2),
        0.7,
        name="yoshikawa-fig3",
        source="Yoshikawa 1984, section 5 / Figure 3: l0 = 0.7, l1 = 0.6, l2 = 0.85, l3 = 0.2 m",
    )
    return capsules_along_links(arm, (0.03, 0.02, 0.02, 0.015))


_PANDA_LIMITS = (
    (-2.8973, 2.8973, 2.1750),
    (-1.7628, 1.7628, 2.1750),
    (-2.8973, 2.8973, 2.1750),
    (-3.0718, -0.0698, 2.1750),
    (-2.8973, 2.8973, 2.6100),
    (-0.0175, 3.7525, 2.6100),
    (-2.8973, 2.8973, 2.6100),
)


# Joint torque limits [N m] of the Franka Control Interface documentation (robot and
# interface specifications: tau_max).
_PANDA_EFFORT = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)

#: The Franka Emika Panda's joint acceleration limits [rad/s^2], joints 1..7: libfranka's
#: ``franka::kMaxJointAcceleration`` (include/franka/rate_limiting.h; Franka's
#: "Robot and interface specifications", docs.ros.org/.../libfranka), less its kLimitEps.
#: The one place for these numbers (the catalog ``panda`` and :mod:`redundancy.tasks` read
#: them here).
PANDA_ACCELERATION_LIMITS: np.ndarray = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
PANDA_ACCELERATION_LIMITS.setflags(write=False)

# documented acceleration limits by joint names (a URDF has no field for them): a Panda
# loaded from its URDF has the catalog Panda's joint names
_DOCUMENTED_ACCELERATION: dict[tuple[str, ...], np.ndarray] = {
    tuple(f"panda_joint{i}" for i in range(1, 8)): PANDA_ACCELERATION_LIMITS,
}


def documented_acceleration_limits(joint_names: tuple[str, ...]) -> np.ndarray | None:
    """The documented joint acceleration limits (n,) [rad/s^2] of a robot with these joint
    names (the Panda's, by libfranka), or None when none are documented."""
    return _DOCUMENTED_ACCELERATION.get(tuple(joint_names))


# The Panda's bodies: mass [kg], centre of mass [m] and rotational inertia about it
# (xx, xy, xz, yy, yz, zz) [kg m^2] in each joint's frame, from the <inertial> elements
# of example-robot-data's panda_description/urdf/panda.urdf (whose link frames are the
# modified DH frames here); body 7 is link 7 with the flange (link 8), the hand and both
# fingers at q_finger = 0 lumped in, as load_urdf(..., tip="panda_link8") lumps them.
_PANDA_BODIES = (
    (4.970684, (0.003875, 0.002081, -0.04762),
     (0.70337, -0.000139, 0.006772, 0.70661, 0.019169, 0.009117)),
    (0.646926, (-0.003141, -0.02872, 0.003495),
     (0.007962, -0.003925, 0.010254, 0.02811, 0.000704, 0.025995)),
    (3.228604, (0.027518, 0.039252, -0.066502),
     (0.037242, -0.004761, -0.011396, 0.036155, -0.012805, 0.01083)),
    (3.587895, (-0.05317, 0.104419, 0.027454),
     (0.025853, 0.007796, -0.001332, 0.019552, 0.008641, 0.028323)),
    (1.225946, (-0.011953, 0.041065, -0.038437),
     (0.035549, -0.002117, -0.004037, 0.029474, 0.000229, 0.008627)),
    (1.666555, (0.060149, -0.014117, -0.010517),
     (0.001964, 0.000109, -0.001158, 0.004354, 0.000341, 0.005433)),
    (1.495522, (0.0017208742976286555, 0.0013603544171612296, 0.10048528114865578),
     (0.01652985371263463, 0.0003948922971191778, -0.0007066957106145018,
      0.014107248642161837, -0.0010511053270467077, 0.0066769555566409565)),
)  # fmt: skip


# The Panda's link capsules [m]: (link, frame, end a, end b, radius) in the frame of
# joint i (-1 = base), which are the link frames of example-robot-data's
# panda_description/urdf/panda.urdf (modified DH). Each encloses the convex hull of that
# link's collision mesh (meshes/collision/link0..7.stl, hand.stl); "panda_fingers"
# encloses both fingers' collision boxes at q_finger = 0 together. Fitted by
# geometry.links.enclosing_capsule (400 directions, 300 refinements), ends rounded to
# 0.1 mm and the radius rounded up; tests/test_collision.py re-derives the enclosure
# from the meshes.
_PANDA_CAPSULES = (
    ("panda_link0", -1, (-0.0566, -0.0002, 0.0191), (-0.0016, 0.0001, 0.0514), 0.1053),
    ("panda_link1", 0, (-0.0011, -0.0005, -0.141), (-0.0004, -0.0541, 0.0041), 0.0762),
    ("panda_link2", 1, (-0.0017, -0.1434, 0.0013), (0.0001, 0.0007, 0.0535), 0.0765),
    ("panda_link3", 2, (0.0016, 0.0015, -0.0821), (0.083, 0.0428, 0.001), 0.0695),
    ("panda_link4", 3, (-0.0815, 0.0828, 0.0004), (-0.0004, 0.0, 0.0421), 0.0698),
    ("panda_link5", 4, (-0.0006, 0.0105, -0.2442), (0.0002, 0.0638, 0.0032), 0.0675),
    ("panda_link6", 5, (0.0228, 0.0065, 0.0045), (0.0872, 0.0088, 0.0003), 0.0752),
    ("panda_link7", 6, (-0.005, -0.0049, 0.0737), (0.0335, 0.0336, 0.0784), 0.0494),
    ("panda_hand", 6, (-0.0598, -0.06, 0.1268), (0.0442, 0.0442, 0.1374), 0.0485),
    ("panda_fingers", 6, (0.0, -0.0, 0.1664), (0.0, 0.0, 0.1978), 0.0283),
)


def _panda_inertia() -> Inertia:
    bodies = []
    for mass, com, (xx, xy, xz, yy, yz, zz) in _PANDA_BODIES:
        inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        bodies.append(RigidBody(mass, np.array(com), inertia))
    return Inertia.from_bodies(
        bodies,
        source="example-robot-data panda_description/urdf/panda.urdf <inertial> elements "
        "(hand and fingers lumped into body 7)",
    )


def _panda() -> Robot:
    # (a_{i-1}, alpha_{i-1}, d_i) of the Franka Control Interface documentation.
    table = (
        (0.0, 0.0, 0.333),
        (0.0, -_PI2, 0.0),
        (0.0, _PI2, 0.316),
        (0.0825, _PI2, 0.0),
        (-0.0825, -_PI2, 0.384),
        (0.0, _PI2, 0.0),
        (0.088, _PI2, 0.0),
    )
    rows = [
        DHRow(a=a, alpha=al, d=d, lower=lo, upper=hi, velocity_limit=v, name=f"panda_joint{i + 1}")
        for i, ((a, al, d), (lo, hi, v)) in enumerate(zip(table, _PANDA_LIMITS, strict=True))
    ]
    robot = from_dh(
        "panda",
        rows,
        convention="modified",
        tool=translation(z=0.107),
        source=(
            "Franka Emika Panda: modified DH parameters, joint position and velocity limits "
            "from the Franka Control Interface documentation (robot and interface "
            "specifications), with its joint torque limits; tool point at the flange, "
            "d = 0.107 m; joint acceleration limits of libfranka (kMaxJointAcceleration, "
            "include/franka/rate_limiting.h); inertia of example-robot-data's panda.urdf; "
            "link capsules "
            "fitted to enclose the convex hulls of its collision meshes, the hand and "
            "fingers included"
        ),
    )
    joints = tuple(
        replace(j, effort_limit=e, acceleration_limit=float(a))
        for j, e, a in zip(robot.joints, _PANDA_EFFORT, PANDA_ACCELERATION_LIMITS, strict=True)
    )
    robot = replace(robot, joints=joints, inertia=_panda_inertia())
    return robot.with_geometry(
        [LinkGeometry(name, f, Capsule(a, b, r)) for name, f, a, b, r in _PANDA_CAPSULES]
    )


# The iiwa14's link capsules [m]: (link, frame, end a, end b, radius) in the frame of
# joint i (-1 = base) of the standard DH model below. Each encloses the convex hull of
# the link's collision mesh in rtb-data's kuka_lbr_iiwa/urdf/lbr_iiwa_14_r820.urdf
# (meshes/lbr_iiwa_14_r820/collision/base_link.stl, link_1..7.stl; rtb-data comes with
# roboticstoolbox-python: example-robot-data has no iiwa), carried into the DH frames.
# That URDF puts joints 2 and 4 0.436 mm off the axis the published dimensions give, so
# its links ride the DH frames to within 0.9 mm; the radii carry 1 mm for it. Fitted by
# geometry.links.enclosing_capsule (400 directions, 300 refinements), ends rounded to
# 0.1 mm, the radius recomputed from the rounded ends, plus the 1 mm, rounded up;
# tests/test_collision.py re-derives the enclosure from the meshes.
_IIWA14_CAPSULES = (
    ("base", -1, (0.0, -0.0008, 0.0556), (-0.0375, 0.0032, 0.0667), 0.1352),
    ("link1", 0, (-0.0001, 0.0001, -0.1752), (-0.0002, -0.0315, 0.0032), 0.0919),
    ("link2", 1, (-0.0023, -0.1422, 0.0021), (0.0002, 0.0011, 0.039), 0.0957),
    ("link3", 2, (-0.0003, -0.0001, -0.1731), (-0.0004, 0.0382, -0.0023), 0.0814),
    ("link4", 3, (0.0004, 0.1493, 0.003), (0.0001, -0.0023, 0.0413), 0.0808),
    ("link5", 4, (0.0001, -0.0002, -0.1945), (-0.0038, -0.0404, -0.0102), 0.0725),
    ("link6", 5, (0.0002, 0.0241, -0.0046), (0.0, -0.0235, 0.0), 0.0788),
    ("link7", 6, (0.0001, 0.0, -0.0387), (0.0, 0.0003, -0.038), 0.0537),
)


def _iiwa14() -> Robot:
    d = (0.36, 0.0, 0.42, 0.0, 0.40, 0.0, 0.126)
    alpha = (-_PI2, _PI2, _PI2, -_PI2, -_PI2, _PI2, 0.0)
    lim = (170, 120, 170, 120, 170, 120, 175)
    vel = (85, 85, 100, 75, 130, 135, 135)
    rows = [
        DHRow(
            d=d[i],
            alpha=alpha[i],
            lower=-lim[i] * _DEG,
            upper=lim[i] * _DEG,
            velocity_limit=vel[i] * _DEG,
            name=f"iiwa_joint_{i + 1}",
        )
        for i in range(7)
    ]
    robot = from_dh(
        "iiwa14",
        rows,
        source=(
            "KUKA LBR iiwa 14 R820: standard DH from the published link dimensions "
            "(0.36, 0.42, 0.40 m, flange 0.126 m), axis ranges and rated speeds from "
            "KUKA's LBR iiwa specification; link capsules fitted to enclose the convex hulls "
            "of rtb-data's lbr_iiwa_14_r820.urdf collision meshes"
        ),
    )
    return robot.with_geometry(
        [LinkGeometry(name, f, Capsule(a, b, r)) for name, f, a, b, r in _IIWA14_CAPSULES]
    )


def _puma560() -> Robot:
    a = (0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0)
    d = (0.0, 0.0, 0.15005, 0.4318, 0.0, 0.0)
    alpha = (_PI2, 0.0, -_PI2, _PI2, -_PI2, 0.0)
    lo = (-160, -110, -135, -266, -100, -266)
    hi = (160, 110, 135, 266, 100, 266)
    rows = [
        DHRow(
            a=a[i],
            alpha=alpha[i],
            d=d[i],
            lower=lo[i] * _DEG,
            upper=hi[i] * _DEG,
            name=f"puma_joint{i + 1}",
        )
        for i in range(6)
    ]
    robot = from_dh(
        "puma560",
        rows,
        source=(
            "Unimation PUMA 560: standard DH and joint ranges of Corke & Armstrong-Helouvry "
            "(1994), as in Corke's Robotics Toolbox; velocity limits not published there "
            "(unlimited); link capsules sized here"
        ),
    )
    return capsules_along_links(robot, (0.1, 0.09, 0.08, 0.06, 0.05, 0.05, 0.04))


# The UR5's link capsules [m]: (link, frame, end a, end b, radius) in the frame of joint i
# (-1 = base) of the standard DH model below. Each encloses the convex hull of that
# link's collision mesh in example-robot-data's ur_description/urdf/ur5_robot.urdf
# (meshes/ur5/collision/*.stl; ee_link: its collision box), carried into the DH frames:
# the URDF's base_link is the DH base turned by pi about z, and with that the two
# models' joint frames carry each link rigidly (checked to 1e-11 m at random q). Fitted
# by geometry.links.enclosing_capsule (400 directions, 300 refinements), ends rounded to
# 0.1 mm, the radius then recomputed from the rounded ends and rounded up;
# tests/test_collision.py re-derives the enclosure from the meshes.
_UR5_CAPSULES = (
    ("base_link", -1, (-0.0022, 0.0365, 0.0019), (0.0, -0.0004, 0.0054), 0.0741),
    ("shoulder_link", 0, (0.0001, -0.0036, -0.011), (0.0001, -0.0123, -0.0003), 0.0825),
    ("upper_arm_link", 1, (0.0002, 0.0004, 0.1314), (-0.4245, 0.0007, 0.1309), 0.0846),
    ("forearm_link", 2, (-0.0002, 0.0, 0.0447), (-0.3899, 0.0007, 0.0139), 0.0643),
    ("wrist_1_link", 3, (-0.0007, 0.0131, -0.0086), (0.0001, -0.0051, -0.0004), 0.057),
    ("wrist_2_link", 4, (0.001, -0.0122, -0.0085), (0.0001, 0.0052, -0.0004), 0.057),
    ("wrist_3_link", 5, (-0.0004, -0.0033, -0.0218), (0.0, 0.0002, -0.0212), 0.0401),
    ("ee_link", 5, (0.0, 0.0, -0.01), (0.0, 0.0, -0.01), 0.0087),
)


def _ur5() -> Robot:
    a = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
    d = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
    alpha = (_PI2, 0.0, 0.0, _PI2, -_PI2, 0.0)
    names = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
    rows = [
        DHRow(
            a=a[i],
            alpha=alpha[i],
            d=d[i],
            lower=-2 * math.pi,
            upper=2 * math.pi,
            velocity_limit=math.pi,
            name=f"{names[i]}_joint",
        )
        for i in range(6)
    ]
    robot = from_dh(
        "ur5",
        rows,
        source=(
            "Universal Robots UR5 (CB3): standard DH parameters published by Universal "
            "Robots; ranges +-360 deg and 180 deg/s from its technical specification; "
            "tool point at the tool flange; link capsules fitted to enclose the convex "
            "hulls of example-robot-data's ur5_robot.urdf collision meshes"
        ),
    )
    return robot.with_geometry(
        [LinkGeometry(name, f, Capsule(a, b, r)) for name, f, a, b, r in _UR5_CAPSULES]
    )


CATALOG: dict[str, ModelSpec] = {
    spec.name: spec
    for spec in (
        ModelSpec(
            "yoshikawa-fig2",
            "planar 3R arm of the paper's Figure 2",
            "Yoshikawa 1984, Figure 1",
            _yoshikawa_fig2,
        ),
        ModelSpec(
            "yoshikawa-fig3",
            "planar 3R arm of the paper's Figures 3 and 4",
            "Yoshikawa 1984, section 5",
            _yoshikawa_fig3,
        ),
        ModelSpec("panda", "Franka Emika Panda, 7-DOF", "Franka documentation", _panda),
        ModelSpec("iiwa14", "KUKA LBR iiwa 14 R820, 7-DOF", "KUKA specification", _iiwa14),
        ModelSpec(
            "puma560", "Unimation PUMA 560, 6-DOF", "Corke & Armstrong-Helouvry 1994", _puma560
        ),
        ModelSpec("ur5", "Universal Robots UR5, 6-DOF", "Universal Robots", _ur5),
    )
}


#: example-robot-data's file of TIAGo dual, and its two hands (the robot's tips)
TIAGO_DUAL_URDF = "tiago_description/robots/tiago_dual.urdf"
TIAGO_DUAL_HANDS = ("arm_left_tool_link", "arm_right_tool_link")


def _tiago_dual() -> Robot:
    """TIAGo dual from example-robot-data's URDF: the torso lift and both 7-joint arms
    (15 joints, one tree), tips at the two tool links; the mobile base, the head and
    the grippers are not moved (locked at zero)."""
    from .urdf import example_urdf, load_urdf

    path = example_urdf(TIAGO_DUAL_URDF)
    robot = load_urdf(path, tips=list(TIAGO_DUAL_HANDS), collision=False)
    return replace(robot, name="tiago_dual",
                   source=f"PAL Robotics TIAGo dual: example-robot-data's {TIAGO_DUAL_URDF} "
                          f"({robot.source})")  # fmt: skip


#: whole robots (trees) built from files of another package, loaded when first asked
#: for: not in :data:`CATALOG` (its models are the project's own numbers, serial chains)
WHOLE_ROBOTS: dict[str, ModelSpec] = {
    "tiago_dual": ModelSpec(
        "tiago_dual",
        "PAL Robotics TIAGo dual: torso lift and two 7-DOF arms (15 joints, a tree)",
        "example-robot-data (pip install example-robot-data)",
        _tiago_dual,
    ),
}


def whole_robot_names() -> tuple[str, ...]:
    """Names of the whole robots (trees) that :func:`get_model` also knows."""
    return tuple(WHOLE_ROBOTS)


def model_names() -> tuple[str, ...]:
    """Names of the catalog's models."""
    return tuple(CATALOG)


@cache
def _build(name: str) -> Robot:
    return (CATALOG[name] if name in CATALOG else WHOLE_ROBOTS[name]).build()


def get_model(name: str, task: Task | str | None = None) -> Robot:
    """A catalog model by name, optionally with another task.

    The catalog's models, and the whole robots of :data:`WHOLE_ROBOTS` (``tiago_dual``,
    which needs the ``example-robot-data`` package).

    Raises:
        ModelError: the name is not in the catalog (the message lists the known ones), or
            a whole robot's package is not installed (the message names it).
    """
    key = name.strip().lower()
    if key not in CATALOG and key not in WHOLE_ROBOTS:
        raise ModelError(f"unknown model {name!r}; known models: "
                         f"{', '.join([*CATALOG, *WHOLE_ROBOTS])}")  # fmt: skip
    robot = _build(key)
    return robot if task is None else robot.with_task(task)
