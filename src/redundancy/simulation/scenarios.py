"""Named scenarios: the paper's experiments, ready to run."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..control import CONTROLLERS, Controller, Damping, RateLimit, make_controller
from ..errors import InputError
from ..models import get_model
from ..robot import Robot
from .result import Result
from .simulator import simulate
from .trajectory import Line, Trajectory

__all__ = ["SCENARIOS", "Scenario", "get_scenario", "scenario_names"]


@dataclass(frozen=True, eq=False)
class Scenario:
    """A robot, an initial posture, a desired trajectory and the law's default gains.

    Attributes:
        q0: (n,) initial joint values [rad or m].
        k1: default gain of the null-space term.
        feedback: default H1 of (6.4), or None.
        q_ref, h2: taught posture and weights for the reference-posture law.
        dt: default integration step [s].
    """

    name: str
    description: str
    model: str
    q0: tuple[float, ...]
    trajectory: Trajectory
    duration: float
    source: str
    default_controller: str = "manipulability"
    k1: float = 1.0
    feedback: float | tuple[float, ...] | None = None
    q_ref: tuple[float, ...] | None = None
    h2: float = 1.0
    dt: float = 0.01

    def robot(self) -> Robot:
        return get_model(self.model)

    def controller(
        self,
        name: str | None = None,
        *,
        k1: float | None = None,
        feedback: float | npt.ArrayLike | None = None,
        damping: Damping | None = None,
        rate_limit: RateLimit | None = None,
    ) -> Controller:
        """The named controller with this scenario's defaults for what is not given."""
        return make_controller(
            name or self.default_controller,
            self.robot(),
            k1=self.k1 if k1 is None else k1,
            feedback=self.feedback if feedback is None else feedback,
            damping=damping,
            rate_limit=rate_limit,
            q_ref=self.q_ref if self.q_ref is not None else self.q0,
            h2=self.h2,
        )

    def run(
        self,
        controller: str | Controller | None = None,
        *,
        k1: float | None = None,
        feedback: float | npt.ArrayLike | None = None,
        damping: Damping | None = None,
        rate_limit: RateLimit | None = None,
        dt: float | None = None,
        method: str = "rk4",
        duration: float | None = None,
        progress: Callable[[float], None] | None = None,
    ) -> Result:
        """Simulate this scenario with a controller (a name or an object)."""
        ctrl = (controller if isinstance(controller, Controller) else
                self.controller(controller, k1=k1, feedback=feedback, damping=damping,
                                rate_limit=rate_limit))  # fmt: skip
        return simulate(
            ctrl, self.trajectory, self.q0, duration=duration or self.duration,
            dt=self.dt if dt is None else dt, method=method, progress=progress,
            meta={"scenario": self.name},
        )  # fmt: skip


_DEG = math.pi / 180

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            name="yoshikawa-fig3",
            description=(
                "Section 5 singularity avoidance: planar 3R arm, end point moving down at "
                "0.01 m/s for 10 s from theta(0) = [-90, 175, 0] deg"
            ),
            model="yoshikawa-fig3",
            q0=tuple(np.radians([-90.0, 175.0, 0.0])),
            trajectory=Line(velocity=(0.0, -0.01, 0.0)),
            duration=10.0,
            source="Yoshikawa 1984, section 5, Figures 3 and 4 (k1 = 5.0)",
            default_controller="manipulability",
            k1=5.0,
        ),
    )
}


def scenario_names() -> tuple[str, ...]:
    return tuple(SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """A scenario by name.

    Raises:
        InputError: unknown name (the message lists the known ones).
    """
    key = name.strip().lower()
    if key not in SCENARIOS:
        raise InputError(f"unknown scenario {name!r}; known scenarios: {', '.join(SCENARIOS)}")
    return SCENARIOS[key]


def known_controllers() -> tuple[str, ...]:
    return tuple(CONTROLLERS)
