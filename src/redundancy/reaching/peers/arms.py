"""The peers' models of the benchmark's arms: which URDF, which end frame, which base.

pink and PlaCo read a URDF. Where example-robot-data ships the arm, they read that file,
so the FK check (:func:`~redundancy.reaching.peers.check_same_model`) compares two
separately written models:

* ``panda``: ``panda_description/urdf/panda.urdf``, fingers locked, frame
  ``panda_hand`` (the protocol's end frame: the flange turned -pi/4 about z).
* ``ur5``: ``ur_description/urdf/ur5_robot.urdf``, frame ``tool0``, read in the URDF's
  ``base`` frame (UR's base coordinates, turned pi about z from ROS's ``base_link``):
  the catalog's DH model is written in UR's base coordinates and its tool frame is
  ``tool0``.

Other serial arms (the ``iiwa14``: example-robot-data has no iiwa) are the project's own
model written as URDF by :func:`urdf_text`, as mink reads the project's own MJCF; the
FK check then guards the writing.

The peers run the project's joint limits: a URDF whose position or velocity limits differ
(the UR5 file's elbow is limited to +-pi where the catalog's UR5 has +-2 pi) is given
the project's, so that every controller runs the same limits.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ...errors import ModelError
from ...robot import Robot

__all__ = ["EXAMPLE_ROBOT_DATA", "PeerArm", "peer_arm", "urdf_text"]

TOOL_FRAME = "redundancy_tool"  # the end frame of a URDF written by urdf_text


@dataclass(frozen=True)
class PeerArm:
    """A peer's model of an arm.

    Attributes:
        urdf: path of the URDF file.
        frame: the end frame (a URDF link) whose pose is the project's tool pose.
        locked: joints of the URDF that the project's model lacks (locked at 0).
        base_frame: the URDF link in which the project's base sits, or "" for the URDF's
            root (pose in the project's base = inv(T_world_base) T_world_frame).
        origin: where the URDF comes from, in words.
    """

    urdf: str
    frame: str
    locked: tuple[str, ...]
    base_frame: str
    origin: str


# robot name -> (example-robot-data URDF, end frame, joints to lock, base frame)
EXAMPLE_ROBOT_DATA: dict[str, tuple[str, str, tuple[str, ...], str]] = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand",
              ("panda_finger_joint1", "panda_finger_joint2"), ""),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", (), "base"),
}  # fmt: skip


def _num(x: float) -> str:
    return repr(float(x))


def _rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of the rotation R (3, 3): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:  # pitch = +-pi/2: roll and yaw share an axis
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def _origin(T: np.ndarray) -> str:
    r, p, y = _rpy(T[:3, :3])
    xyz = " ".join(_num(v) for v in T[:3, 3])
    return f'<origin xyz="{xyz}" rpy="{_num(r)} {_num(p)} {_num(y)}"/>'


def urdf_text(robot: Robot) -> str:
    """A kinematic URDF of the serial ``robot``: links ``base`` and one per joint, the
    joints with their origins (the base folded into the first), axes and limits, and a
    fixed joint to the link ``redundancy_tool`` at the tool frame. Each moving link gets a
    placeholder inertial (1 kg, 1e-3 kg m^2), which the kinematic peers do not read.

    Raises:
        ModelError: a tree, or a joint without finite position limits.
    """
    if not robot.is_serial:
        raise ModelError(f"robot {robot.name!r} is a tree; the peers' URDF is a serial chain")
    inertial = ('<inertial><mass value="1.0"/><origin xyz="0 0 0"/>'
                '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>')  # fmt: skip
    out = [f"<robot name={quoteattr(robot.name)}>", '  <link name="base"/>']
    parent = "base"
    for i, j in enumerate(robot.joints):
        if not (math.isfinite(j.lower) and math.isfinite(j.upper)):
            raise ModelError(f"joint {j.name!r} needs finite limits for the peers' URDF")
        kind = "revolute" if j.is_revolute else "prismatic"
        T = np.asarray(j.origin, dtype=float)
        if i == 0:
            T = np.asarray(robot.base, dtype=float) @ T
        vel = j.velocity_limit if math.isfinite(j.velocity_limit) else 1e3
        eff = j.effort_limit if math.isfinite(j.effort_limit) else 1e3
        link = f"{j.name}_link"
        out += [
            f"  <link name={quoteattr(link)}>{inertial}</link>",
            f'  <joint name={quoteattr(j.name)} type="{kind}">',
            f"    <parent link={quoteattr(parent)}/><child link={quoteattr(link)}/>",
            f"    {_origin(T)}",
            f'    <axis xyz="{" ".join(_num(v) for v in j.axis)}"/>',
            f'    <limit lower="{_num(j.lower)}" upper="{_num(j.upper)}" '
            f'velocity="{_num(vel)}" effort="{_num(eff)}"/>',
            "  </joint>",
        ]
        parent = link
    out += [
        f'  <link name="{TOOL_FRAME}"/>',
        f'  <joint name="{TOOL_FRAME}_joint" type="fixed">',
        f'    <parent link={quoteattr(parent)}/><child link="{TOOL_FRAME}"/>',
        f"    {_origin(np.asarray(robot.tool, dtype=float))}",
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(out) + "\n"


def _written_urdf(robot: Robot) -> Path:
    """The file of :func:`urdf_text` (a fresh temporary directory of this process)."""
    d = Path(tempfile.mkdtemp(prefix="redundancy-peer-"))
    path = d / f"{robot.name}.urdf"
    path.write_text(urdf_text(robot))
    return path


def peer_arm(robot: Robot) -> PeerArm:
    """The URDF, end frame, locked joints and base frame of ``robot`` for pink and PlaCo."""
    from ...models import example_urdf

    if robot.name in EXAMPLE_ROBOT_DATA:
        suffix, frame, locked, base = EXAMPLE_ROBOT_DATA[robot.name]
        return PeerArm(str(example_urdf(suffix)), frame, locked, base,
                       f"example-robot-data's {suffix}")  # fmt: skip
    return PeerArm(str(_written_urdf(robot)), TOOL_FRAME, (), "",
                   f"the project's {robot.name} written as URDF (example-robot-data has none)")  # fmt: skip


def ros_package_share(urdf: str) -> str | None:
    """The directory that a ``package://example-robot-data/...`` mesh path is relative to,
    or None for a URDF outside example-robot-data."""
    key = os.sep + "example-robot-data" + os.sep
    return urdf.split(key)[0] if key in urdf else None


def placo_robot(urdf: str) -> Any:
    """PlaCo's ``RobotWrapper(urdf, Flags.ignore_collisions)``, with ROS_PACKAGE_PATH set to
    the URDF's example-robot-data share while it loads (its meshes are named
    ``package://example-robot-data/...``) and restored after."""
    import placo

    share = ros_package_share(urdf)
    old = os.environ.get("ROS_PACKAGE_PATH")
    if share is not None:
        os.environ["ROS_PACKAGE_PATH"] = share
    try:
        return placo.RobotWrapper(urdf, placo.Flags.ignore_collisions)
    finally:
        if old is None:
            os.environ.pop("ROS_PACKAGE_PATH", None)
        else:
            os.environ["ROS_PACKAGE_PATH"] = old
