"""Robots from Denavit-Hartenberg tables (standard and modified/Craig).

Standard DH (Denavit & Hartenberg 1955; as in Spong's and Corke's texts):
``T_{i-1,i} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, joint i moving about
z_{i-1}.

Modified DH (Craig 1986): ``T_{i-1,i} = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``,
joint i moving about z_i; a row holds (a_{i-1}, alpha_{i-1}, d_i, theta_i).

For a revolute joint ``theta = q + offset``; for a prismatic one ``d = q + offset``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from ..robot import Joint, JointType, Robot, joints_from_sequence
from ..task import Task
from ..transforms import rot_x, rot_z, translation

__all__ = ["DHRow", "from_dh"]


@dataclass(frozen=True)
class DHRow:
    """One row of a DH table [m, rad].

    ``offset`` is added to q (to theta for revolute joints, to d for prismatic
    ones); ``theta`` is the fixed angle of a prismatic joint.
    """

    a: float = 0.0
    alpha: float = 0.0
    d: float = 0.0
    offset: float = 0.0
    theta: float = 0.0
    type: JointType = JointType.REVOLUTE
    lower: float = -math.inf
    upper: float = math.inf
    velocity_limit: float = math.inf
    name: str = ""


def _motion_free(row: DHRow) -> np.ndarray:
    """The part of Rz(theta) Tz(d) that does not move with q."""
    if JointType(row.type) is JointType.REVOLUTE:
        return rot_z(row.offset) @ translation(z=row.d)
    return rot_z(row.theta) @ translation(z=row.offset)


def from_dh(
    name: str,
    rows: Sequence[DHRow],
    *,
    convention: str = "standard",
    tool: np.ndarray | None = None,
    base: np.ndarray | None = None,
    task: Task | str = "pose",
    source: str = "",
) -> Robot:
    """A robot from a DH table.

    Args:
        name: model name.
        rows: one :class:`DHRow` per joint, base to tip.
        convention: ``"standard"`` or ``"modified"``.
        tool: (4, 4) transform after the last DH frame (e.g. a flange offset).
        base: (4, 4) world pose of the DH base frame.
        task: the manipulation variables (default the 6-D pose).
        source: where the numbers come from.
    """
    if convention not in ("standard", "modified"):
        raise ModelError(f"unknown DH convention {convention!r}; valid: standard, modified")
    if not rows:
        raise ModelError(f"DH table of {name!r} is empty")
    joints: list[Joint] = []
    post = np.eye(4)  # fixed part after the previous joint's motion
    for i, row in enumerate(rows):
        if convention == "standard":
            origin = post @ _motion_free(row)
            post = translation(x=row.a) @ rot_x(row.alpha)
        else:
            origin = rot_x(row.alpha) @ translation(x=row.a) @ _motion_free(row)
        joints.append(
            Joint(
                name=row.name or f"joint{i + 1}",
                type=JointType(row.type),
                origin=origin,
                lower=row.lower,
                upper=row.upper,
                velocity_limit=row.velocity_limit,
            )
        )
    last = post if convention == "standard" else np.eye(4)
    return Robot(
        name=name,
        joints=joints_from_sequence(joints),
        task=Task.parse(task),
        tool=last @ (np.eye(4) if tool is None else tool),
        base=np.eye(4) if base is None else base,
        source=source,
    )
