"""Obstacles written as text, as the command line's ``--obstacle`` takes them.

- ``sphere:X,Y,Z,R``: a ball of radius R about (X, Y, Z);
- ``box:X,Y,Z,SX,SY,SZ[,ROLL,PITCH,YAW]``: a box of full sizes SX, SY, SZ about its
  centre, turned by roll, pitch, yaw [rad] (R = Rz(yaw) Ry(pitch) Rx(roll));
- ``capsule:X1,Y1,Z1,X2,Y2,Z2,R``: all points within R of the segment.

Lengths in metres, in the robot's world frame. Numbers are read by the strict rule of
:mod:`redundancy.parsing` (finite, no NaN).
"""

from __future__ import annotations

from ..errors import InputError
from ..parsing import parse_numbers
from ..transforms import from_rpy
from .shapes import Box, Capsule, Obstacle, Sphere

__all__ = ["OBSTACLE_FORMS", "parse_obstacle"]

#: the forms of an obstacle spec, for messages and help texts
OBSTACLE_FORMS = (
    "sphere:X,Y,Z,R",
    "box:X,Y,Z,SX,SY,SZ[,ROLL,PITCH,YAW]",
    "capsule:X1,Y1,Z1,X2,Y2,Z2,R",
)


def parse_obstacle(spec: str, name: str = "obstacle") -> Obstacle:
    """The obstacle that ``spec`` writes (see the module's forms), named ``name``.

    Raises:
        InputError: an unknown kind, a wrong count of numbers, a token that is not a
            finite number, or a radius or size that is not positive; the message names
            the spec and gives the valid forms.
    """
    forms = "; valid forms: " + ", ".join(OBSTACLE_FORMS)
    kind, sep, rest = spec.partition(":")
    kind = kind.strip().lower()
    if not sep:
        raise InputError(f"obstacle {spec!r}: expected KIND:NUMBERS{forms}")
    if kind not in ("sphere", "box", "capsule"):
        raise InputError(f"obstacle {spec!r}: unknown kind {kind!r}{forms}")
    v = parse_numbers(rest, f"obstacle {spec!r}")
    counts = {"sphere": (4,), "box": (6, 9), "capsule": (7,)}[kind]
    if len(v) not in counts:
        want = " or ".join(str(c) for c in counts)
        raise InputError(f"obstacle {spec!r}: a {kind} takes {want} numbers, got {len(v)}{forms}")
    if kind == "sphere":
        if v[3] <= 0:
            raise InputError(f"obstacle {spec!r}: the radius must be > 0, got {v[3]:g}")
        return Obstacle(name, Sphere(v[:3], v[3]))
    if kind == "capsule":
        if v[6] <= 0:
            raise InputError(f"obstacle {spec!r}: the radius must be > 0, got {v[6]:g}")
        return Obstacle(name, Capsule(v[:3], v[3:6], v[6]))
    if min(v[3:6]) <= 0:
        raise InputError(f"obstacle {spec!r}: the sizes must be > 0, got {v[3:6]}")
    R = from_rpy((0.0, 0.0, 0.0), v[6:9])[:3, :3] if len(v) == 9 else None
    half = [0.5 * s for s in v[3:6]]
    return Obstacle(name, Box(v[:3], half) if R is None else Box(v[:3], half, R))
