"""Controllers by name, as the command line and the scenarios spell them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy.typing as npt

from ..errors import InputError
from ..robot import Robot
from .base import Controller, Damping, RateLimit
from .criteria import Clearance, JointLimits, Manipulability, ReferencePosture
from .laws import GradientProjection, PseudoInverse

__all__ = ["CONTROLLERS", "make_controller"]

CONTROLLERS: dict[str, str] = {
    "pseudoinverse": "q_dot = J+ r_dot* (5.3)",
    "manipulability": "gradient projection (4.8) with p = w, the measure of manipulability (5.2)",
    "reference-posture": "gradient projection with p = -1/2 (q - q_r)' H2 (q - q_r) (6.1-6.3)",
    "joint-limits": "gradient projection with the distance from the joint limits (Liegeois 1977)",
    "clearance": "gradient projection with the clearance from obstacles (Maciejewski & Klein 1985)",
}


def make_controller(
    name: str,
    robot: Robot,
    *,
    k1: float = 1.0,
    feedback: float | npt.ArrayLike | None = None,
    damping: Damping | None = None,
    rate_limit: RateLimit | None = None,
    q_ref: npt.ArrayLike | None = None,
    h2: float | npt.ArrayLike = 1.0,
    obstacles: Sequence[Any] = (),
    influence: float = 0.2,
) -> Controller:
    """Build the named controller for ``robot``.

    Raises:
        InputError: unknown name (the message lists the known ones), or a
            reference-posture controller without ``q_ref``.
    """
    key = name.strip().lower()
    if key == "pseudoinverse":
        return PseudoInverse(robot, feedback=feedback, damping=damping)
    if key == "manipulability":
        criterion = Manipulability()
    elif key == "reference-posture":
        if q_ref is None:
            raise InputError("the reference-posture controller needs a taught posture q_ref")
        criterion = ReferencePosture(q_ref, h2)  # type: ignore[assignment]
    elif key == "joint-limits":
        criterion = JointLimits()  # type: ignore[assignment]
    elif key == "clearance":
        if not obstacles:
            raise InputError("the clearance controller needs obstacles (a scenario that has them)")
        criterion = Clearance(obstacles, influence)  # type: ignore[assignment]
    else:
        raise InputError(
            f"unknown controller {name!r}; known controllers: {', '.join(CONTROLLERS)}"
        )
    ctrl = GradientProjection(
        robot, criterion, k1, feedback=feedback, damping=damping, rate_limit=rate_limit
    )
    ctrl.name = key
    return ctrl
