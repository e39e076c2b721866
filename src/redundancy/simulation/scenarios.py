"""Named scenarios: the paper's experiments, ready to run."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from ..control import LAWS, Controller, Damping, RateLimit, make_controller
from ..errors import InputError
from ..geometry.shapes import Obstacle, Sphere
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
    task: str | None = None
    obstacles: tuple[Obstacle, ...] = ()
    controller_k1: tuple[tuple[str, float], ...] = ()
    notes: str = ""

    def robot(self) -> Robot:
        return get_model(self.model, task=self.task)

    def default_k1(self, controller: str) -> float:
        """The scenario's gain for a controller (its own, else the scenario's k1)."""
        return dict(self.controller_k1).get(controller, self.k1)

    def shifted(self, offset: npt.ArrayLike) -> Scenario:
        """The same scenario with every obstacle moved by ``offset`` (3,) [m]."""
        return replace(self, obstacles=tuple(o.shifted(offset) for o in self.obstacles))

    def controller(
        self,
        name: str | None = None,
        *,
        k1: float | None = None,
        feedback: float | npt.ArrayLike | None = None,
        damping: Damping | None = None,
        rate_limit: RateLimit | None = None,
        clearance_mode: str = "capsules",
    ) -> Controller:
        """The named controller with this scenario's defaults for what is not given.

        The scenario's own defaults (k1, feedback) go only to a law that reads them;
        what the caller gives goes as given (a law that does not read it refuses it;
        ``clearance_mode`` other than the default "capsules" goes to a law that uses
        clearance only, the others refuse it).
        """
        key = (self.default_controller if name is None else name).strip().lower()
        spec = LAWS.get(key)

        def default(option: str, value: Any) -> Any:
            return value if spec is None or spec.takes(option) else None

        return make_controller(
            key,
            self.robot(),
            k1=default("k1", self.default_k1(key)) if k1 is None else k1,
            feedback=default("feedback", self.feedback) if feedback is None else feedback,
            damping=damping,
            rate_limit=rate_limit,
            q_ref=self.q_ref if self.q_ref is not None else self.q0,
            h2=self.h2,
            obstacles=self.obstacles,
            clearance_mode=clearance_mode,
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
        acceleration_limits: npt.ArrayLike | None = None,
        clearance_mode: str = "capsules",
    ) -> Result:
        """Simulate this scenario with a controller (a name or an object); with
        ``acceleration_limits`` (n,) [rad/s^2] the law's steps are bounded by them.

        ``clearance_mode`` ("capsules", alias "fast", or "exact"): the shapes of the
        recorded clearance, and of the law's when it uses clearance (a named law; a law
        object keeps its own)."""
        from ..geometry.clearance import check_mode

        mode = check_mode(clearance_mode)
        key = self.default_controller if controller is None else controller
        uses = (not isinstance(key, Controller) and key.strip().lower() in LAWS
                and LAWS[key.strip().lower()].takes("clearance_mode"))  # fmt: skip
        ctrl = (controller if isinstance(controller, Controller) else
                self.controller(controller, k1=k1, feedback=feedback, damping=damping,
                                rate_limit=rate_limit,
                                clearance_mode=mode if uses else "capsules"))  # fmt: skip
        return simulate(
            ctrl, self.trajectory, self.q0, duration=self.duration if duration is None else duration,
            dt=self.dt if dt is None else dt, method=method, progress=progress,
            obstacles=self.obstacles, meta={"scenario": self.name},
            acceleration_limits=acceleration_limits, clearance_mode=mode,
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
        Scenario(
            name="yoshikawa-fig8",
            description=(
                "Section 6 obstacle avoidance staged on the Franka Panda (UJIBOT's kinematics "
                "are not published): position task, hand moving along +y at 0.1 m/s for "
                "6.58 s past a ball beside the forearm's path"
            ),
            model="panda",
            task="position",
            q0=(-0.6, 0.3, 0.0, -1.9, 0.0, 2.2, 0.8),
            trajectory=Line(velocity=(0.0, 0.1, 0.0)),
            duration=6.58,
            source=(
                "Yoshikawa 1984, section 6, Figures 6-8: H1 = diag[3, 3, 3], k1 = 1, "
                "H2 = diag[0.3, ..., 0.3]; robot, obstacle and taught posture chosen here"
            ),
            default_controller="reference-posture",
            k1=1.0,
            feedback=3.0,
            q_ref=(-0.84, 1.37, 1.35, -1.84, 0.74, 1.33, 0.22),
            h2=0.3,
            obstacles=(Obstacle("ball", Sphere((0.32, 0.11, 0.53), 0.05)),),
            controller_k1=(("clearance", 20.0), ("joint-limits", 5.0)),
            notes=(
                "The ball (radius 0.05 m) sits where the pseudo-inverse law's forearm passes "
                "at t = 5.5 s. The taught posture q_r is what an operator would show the arm: "
                "the hand at that point of the path, the elbow swung up and out, clear of the "
                "ball and inside the joint limits."
            ),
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
