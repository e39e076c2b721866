"""Planar revolute arms in the paper's convention (Yoshikawa, Figure 1).

Joint angles are measured from the vertical y axis, positive towards +x; the
first joint sits on a column of height l0. With link lengths l1..ln,

    x = l1 s1 + l2 s12 + ...,    y = l0 + l1 c1 + l2 c12 + ...,

whose Jacobian for n = 3 is the paper's eq. (2.13).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import ModelError
from ..robot import Joint, JointType, Robot
from ..task import Task
from ..transforms import translation

__all__ = ["planar_arm"]

# Rotation about -z turns the +y direction towards +x for a positive angle.
_AXIS = np.array([0.0, 0.0, -1.0])


def planar_arm(
    lengths: Sequence[float],
    base_height: float = 0.0,
    *,
    name: str = "planar",
    source: str = "",
    lower: Sequence[float] | None = None,
    upper: Sequence[float] | None = None,
    velocity_limits: Sequence[float] | None = None,
) -> Robot:
    """A planar nR arm with links ``lengths`` [m] on a column of ``base_height`` [m].

    The task is the end point's (x, y). Limits default to none.
    """
    ls = [float(v) for v in lengths]
    if not ls:
        raise ModelError("a planar arm needs at least one link length")
    if not all(math.isfinite(v) and v > 0 for v in ls):
        raise ModelError(f"link lengths must be positive and finite, got {ls}")
    if not math.isfinite(base_height) or base_height < 0:
        raise ModelError(f"base height must be >= 0, got {base_height}")
    n = len(ls)
    lo = list(lower) if lower is not None else [-math.inf] * n
    hi = list(upper) if upper is not None else [math.inf] * n
    vel = list(velocity_limits) if velocity_limits is not None else [math.inf] * n
    if not (len(lo) == len(hi) == len(vel) == n):
        raise ModelError(f"limits must have one value per joint ({n})")
    joints = []
    for i in range(n):
        origin = translation(0.0, base_height, 0.0) if i == 0 else translation(0.0, ls[i - 1])
        joints.append(
            Joint(
                name=f"theta{i + 1}",
                type=JointType.REVOLUTE,
                origin=origin,
                axis=_AXIS,
                lower=lo[i],
                upper=hi[i],
                velocity_limit=vel[i],
            )
        )
    return Robot(
        name=name,
        joints=tuple(joints),
        task=Task.parse("planar"),
        tool=translation(0.0, ls[-1]),
        source=source
        or f"planar {n}R arm, l0 = {base_height:g}, l = {', '.join(f'{v:g}' for v in ls)} m",
        planar=True,
    )
