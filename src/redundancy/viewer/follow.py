"""Drag-follow: the arm servoes its tool to the dragged target, a few steps at a time.

Each call of :meth:`Follower.advance` runs a few steps of
:func:`redundancy.control.reach.reach` (the servo of ``redundancy reach`` and
of the reaching benchmark) under the chosen law, from the posture shown,
towards the goal pose: q is clamped to the joint limits after every step, and
a step at a limit does not end the follow (``stop_at_limit=False``). The
viewer calls it again and again from a worker thread, drawing after each call,
so that the arm moves smoothly towards the target while the gizmo is dragged
and after it is let go. The follow ends when ``reach`` reports arrival (sum of
the task's |e| below ``tolerance``), or when the error has stopped falling
for ``stall_steps`` steps: then the target is beyond what the arm can reach
within its limits, and the tool stays at the closest point it got to
("out of reach").
"""

from __future__ import annotations

from collections.abc import MutableSequence, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..control.base import Controller
from ..control.reach import ReachSettings, reach
from ..control.registry import law_names, make_controller
from ..errors import InputError, RedundancyError
from ..kinematics import tool_pose
from ..robot import Robot

__all__ = ["DEFAULT_LAW", "FollowSettings", "FollowStatus", "Follower", "follow_laws"]

#: the default: the constrained QP law (velocity dampers at the joint limits)
DEFAULT_LAW = "qp-manipulability"


def follow_laws(robot: Robot, q_ref: npt.ArrayLike, obstacles: Sequence[Any] = ()) -> list[str]:
    """The registry's laws that can be built for ``robot`` (the default first); a
    reference-posture law takes ``q_ref`` (n,) as its taught posture."""
    names = []
    for name in [DEFAULT_LAW] + [n for n in law_names() if n != DEFAULT_LAW]:
        try:
            make_controller(name, robot, q_ref=q_ref, obstacles=obstacles)
        except RedundancyError:  # needs something this robot lacks (obstacles, inertia)
            continue
        names.append(name)
    return names


@dataclass(frozen=True)
class FollowSettings:
    """The servo's numbers.

    Attributes:
        dt: Euler step [s].
        gain: servo gain on the pose error [1/s].
        steps: servo steps per call of :meth:`Follower.advance`.
        tolerance: arrival when the sum of the task's |e| falls below this [m + rad].
        stall_steps: steps over which the error must fall by ``stall_gain`` [m + rad]
            for the follow to go on.
        stall_gain: see ``stall_steps``.
    """

    dt: float = 0.05
    gain: float = 2.0
    steps: int = 2
    tolerance: float = 2e-4
    stall_steps: int = 40
    stall_gain: float = 1e-4

    def reach_settings(self) -> ReachSettings:
        return ReachSettings(gain=self.gain, threshold=self.tolerance, dt=self.dt,
                             max_steps=self.steps, stop_at_limit=False)  # fmt: skip


@dataclass(frozen=True)
class FollowStatus:
    """Where a follow stands.

    Attributes:
        state: "moving", "arrived", "out of reach" or "failed" (the law gave no finite
            step).
        position_error: distance tool - target [m].
        rotation_error: angle between the tool's and the goal's orientation [rad].
        steps: servo steps taken since the target was last moved.
    """

    state: str
    position_error: float
    rotation_error: float
    steps: int

    def describe(self) -> str:
        """One line for the panel."""
        mm = 1000.0 * self.position_error
        if self.state == "arrived":
            return f"target reached: tool {mm:.2f} mm from it"
        if self.state == "out of reach":
            return (f"**target out of reach**: the tool holds the closest point it can "
                    f"within the joint limits, {mm:.1f} mm from the target")  # fmt: skip
        if self.state == "failed":
            return f"the law gave no finite step here; the tool stopped {mm:.1f} mm from the target"
        return f"following: {mm:.1f} mm to go"


class Follower:
    """Steps of :func:`~redundancy.control.reach.reach` towards a goal, for the drag-follow."""

    def __init__(
        self,
        robot: Robot,
        law: str = DEFAULT_LAW,
        settings: FollowSettings | None = None,
        *,
        q_ref: npt.ArrayLike | None = None,
        obstacles: Sequence[Any] = (),
    ) -> None:
        self.robot = robot
        self.settings = settings or FollowSettings()
        self._reach = self.settings.reach_settings()
        self._q_ref = q_ref
        self._obstacles = tuple(obstacles)
        self.law = law
        self._controller = self._build(law)
        self._goal: np.ndarray | None = None
        self._steps = 0
        self._best = np.inf
        self._best_step = 0

    def _build(self, law: str) -> Controller:
        try:
            return make_controller(law, self.robot, q_ref=self._q_ref, obstacles=self._obstacles)
        except RedundancyError as exc:
            raise InputError(f"the drag-follow cannot use {law!r}: {exc}") from None

    def set_law(self, law: str) -> None:
        """Follow with the registry's law ``law`` from now on."""
        self._controller = self._build(law)
        self.law = law

    def set_goal(self, goal: npt.ArrayLike) -> None:
        """A new target pose (4, 4): the follow starts over.

        Raises:
            InputError: ``goal`` is not a finite (4, 4) array (the follow goes on as it was).
        """
        try:
            T = np.array(goal, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise InputError("the follow's goal must be a (4, 4) array of numbers") from None
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(
                f"the follow's goal must be a finite (4, 4) pose, got shape {T.shape}"
                + ("" if T.shape != (4, 4) else " with non-finite values")
            )
        self._goal = T
        self._steps = 0
        self._best = np.inf
        self._best_step = 0

    def clear(self) -> None:
        """No goal: the follow stops."""
        self._goal = None

    @property
    def goal(self) -> np.ndarray | None:
        return None if self._goal is None else self._goal.copy()

    def warm(self, q: npt.ArrayLike) -> None:
        """One step from q towards its own pose (loads the law's compiled kernels)."""
        x = self.robot.check_q(q, batch=False)
        reach(self._controller, x, tool_pose(self.robot, x), self._reach)

    def advance(
        self, q: npt.ArrayLike, trace: MutableSequence[np.ndarray] | None = None
    ) -> tuple[np.ndarray, FollowStatus]:
        """Run up to ``settings.steps`` servo steps from q (n,); the new q and the status.

        ``trace``, if given, gets every posture stepped through.
        """
        if self._goal is None:
            raise InputError("the follower has no goal: call set_goal first")
        s = self.settings
        res = reach(self._controller, q, self._goal, self._reach)
        if trace is not None:
            trace.extend(p.copy() for p in res.path[1:])
        self._steps += res.steps
        pos, rot = res.position_error, res.rotation_error
        if res.arrived:
            return res.q_final, FollowStatus("arrived", pos, rot, self._steps)
        err = pos + rot
        if err < self._best - s.stall_gain:
            self._best, self._best_step = err, self._steps
        elif self._steps - self._best_step >= s.stall_steps:
            return res.q_final, FollowStatus("out of reach", pos, rot, self._steps)
        if res.outcome == "failed":  # a step that was not finite, or a singular solve
            return res.q_final, FollowStatus("failed", pos, rot, self._steps)
        return res.q_final, FollowStatus("moving", pos, rot, self._steps)
