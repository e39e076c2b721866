"""Self-collision: the signed distance between pairs of a robot's own links [m].

The pairs to check come from the robot's SRDF where one is at hand (its
``<disable_collisions link1=... link2=...>`` pairs are left out: adjacent links, links
that never meet); without one, every pair of links on different frames that are not
adjacent (one frame's joint the other's parent). Links carrying several collision
elements are measured element by element, through coal (the exact shapes).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import numpy.typing as npt

from ..errors import InputError, ModelError
from ..robot import Robot

__all__ = ["SelfClearance", "collision_pairs", "disabled_pairs", "self_clearance", "srdf_beside"]


@dataclass(frozen=True, eq=False)
class SelfClearance:
    """The smallest signed distance [m] over the checked pairs, and its pair."""

    distance: float
    link_a: str
    link_b: str
    point_a: np.ndarray
    point_b: np.ndarray


def srdf_beside(urdf: str | Path) -> Path | None:
    """The SRDF shipped beside a URDF (``../srdf/NAME.srdf`` or ``NAME.srdf`` next to
    it, as example-robot-data lays them out), or None."""
    u = Path(urdf)
    for cand in (u.parent.parent / "srdf" / f"{u.stem}.srdf", u.with_suffix(".srdf")):
        if cand.is_file():
            return cand
    return None


def disabled_pairs(srdf: str | Path) -> set[frozenset[str]]:
    """The ``<disable_collisions>`` pairs of an SRDF file.

    Raises:
        ModelError: the file cannot be read or is not XML.
    """
    p = Path(srdf)
    try:
        root = ElementTree.parse(p).getroot()
    except (OSError, ElementTree.ParseError) as exc:
        raise ModelError(f"{p}: cannot read the SRDF ({exc.__class__.__name__})") from None
    out = set()
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if a and b:
            out.add(frozenset((a, b)))
    return out


def collision_pairs(
    robot: Robot, disabled: Iterable[frozenset[str]] | None = None
) -> list[tuple[str, str]]:
    """The pairs of link names (with geometry) to check: all pairs less ``disabled``
    (an SRDF's), or without it, the pairs on different frames that are not adjacent."""
    names: list[str] = []
    frame_of: dict[str, int] = {}
    for g in robot.geometry:
        if g.name not in frame_of:
            names.append(g.name)
            frame_of[g.name] = g.frame
    parents = list(robot.parents)
    off = set(disabled) if disabled is not None else None
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if off is not None:
                if frozenset((a, b)) not in off:
                    out.append((a, b))
                continue
            fa, fb = frame_of[a], frame_of[b]
            adjacent = fa == fb or (fb >= 0 and parents[fb] == fa) or (
                fa >= 0 and parents[fa] == fb)  # fmt: skip
            if not adjacent:
                out.append((a, b))
    return out


def self_clearance(
    robot: Robot, q: npt.ArrayLike, pairs: Sequence[tuple[str, str]]
) -> SelfClearance | None:
    """The smallest signed distance between the links of ``pairs`` at q (n,), their
    exact shapes through coal (None without pairs).

    Raises:
        InputError: a pair names a link without geometry, or coal is missing.
    """
    from ..kinematics import forward_kinematics
    from .clearance import frame_pose
    from .exact import coal_shape, pair_distance

    frames = forward_kinematics(robot, np.asarray(q, dtype=float).reshape(-1))
    placed: dict[str, list[tuple[object, np.ndarray]]] = {}
    for g in robot.geometry:
        shape, local = coal_shape(g)
        placed.setdefault(g.name, []).append((shape, frame_pose(robot, frames, g.frame) @ local))
    best: SelfClearance | None = None
    for a, b in pairs:
        if a not in placed or b not in placed:
            missing = a if a not in placed else b
            raise InputError(f"self-collision pair names {missing!r}, which has no geometry")
        for sa, Ta in placed[a]:
            for sb, Tb in placed[b]:
                d, pa, pb = pair_distance(sa, Ta, sb, Tb)
                if best is None or d < best.distance:
                    best = SelfClearance(d, a, b, pa, pb)
    return best
