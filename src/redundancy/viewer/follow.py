"""Drag-follow: the arm servoes its tool to the dragged target, a few steps at a time.

Each call of :meth:`Follower.advance` runs a few servo steps of the chosen
law towards the goal pose, from the posture shown, with q clamped to the
joint limits after every step (the reaching benchmark's rule). The viewer
calls it repeatedly from a worker thread, drawing after each call, so the arm
moves smoothly towards the target while the gizmo is dragged and after it is
let go. The follow ends when the tool is within ``tolerance`` of the goal
("arrived"), or when the error has stopped falling for a while: then the
target is beyond what the arm can reach within its limits, and the tool holds
the closest point it got to ("out of reach").
"""

from __future__ import annotations

from collections.abc import MutableSequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..control import Reference
from ..control.registry import make_controller
from ..kinematics import jacobian, tool_pose
from ..robot import Robot

__all__ = ["FOLLOW_LAWS", "FollowSettings", "FollowStatus", "Follower"]

#: the laws offered in the panel; the first is the default: the constrained QP law
FOLLOW_LAWS = ("qp-manipulability", "manipulability", "joint-limits", "pseudoinverse")


@dataclass(frozen=True)
class FollowSettings:
    """The servo's numbers.

    Attributes:
        dt: Euler step [s].
        gain: servo gain on the pose error [1/s].
        steps: servo steps per call of :meth:`Follower.advance`.
        tolerance: arrival when the position error is below this [m] and the
            rotation error (6-D tasks) below ``tolerance`` [rad].
        stall_steps: steps over which the error must fall by ``stall_gain`` [m]
            for the follow to go on.
        stall_gain: see ``stall_steps``.
    """

    dt: float = 0.05
    gain: float = 2.0
    steps: int = 2
    tolerance: float = 2e-4
    stall_steps: int = 40
    stall_gain: float = 1e-4


@dataclass(frozen=True)
class FollowStatus:
    """Where a follow stands.

    Attributes:
        state: "moving", "arrived" or "out of reach".
        position_error: distance tool - target [m].
        rotation_error: angle between the tool's and the goal's orientation [rad]
            (0 when the task has no rotational rows).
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
            return (f"target out of reach: the tool holds the closest point it can within "
                    f"the joint limits, {mm:.1f} mm from the target")  # fmt: skip
        return f"following: {mm:.1f} mm to go"


def _errors(robot: Robot, T: np.ndarray, goal: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(position error [m], rotation error [rad], 6-vector error in the base frame)."""
    e = np.zeros(6)
    e[:3] = goal[:3, 3] - T[:3, 3]
    Re = goal[:3, :3] @ T[:3, :3].T  # rotation still to make, base frame
    c = np.clip((np.trace(Re) - 1.0) / 2.0, -1.0, 1.0)
    angle = float(np.arccos(c))
    if angle > 1e-9:
        axis = np.array([Re[2, 1] - Re[1, 2], Re[0, 2] - Re[2, 0], Re[1, 0] - Re[0, 1]])
        s = np.linalg.norm(axis)
        e[3:] = angle * axis / s if s > 1e-12 else 0.0
    rows = robot.task.rows
    pos = float(np.linalg.norm(e[[r for r in rows if r < 3]]))
    rot_rows = [r for r in rows if r >= 3]
    rot = float(np.linalg.norm(e[rot_rows])) if rot_rows else 0.0
    return pos, rot, e


class Follower:
    """Servo steps of one law towards a goal pose, for the viewer's drag-follow."""

    def __init__(self, robot: Robot, law: str = FOLLOW_LAWS[0],
                 settings: FollowSettings | None = None) -> None:  # fmt: skip
        self.robot = robot
        self.settings = settings or FollowSettings()
        self.law = law
        self._controller = self._build(law)
        self._goal: np.ndarray | None = None
        self._steps = 0
        self._best = np.inf
        self._best_step = 0

    def _build(self, law: str):  # type: ignore[no-untyped-def]
        if law == "qp-manipulability":
            return None  # interim: the reaching benchmark's QP step (see _velocity)
        return make_controller(law, self.robot, feedback=self.settings.gain)

    def set_law(self, law: str) -> None:
        self.law = law
        self._controller = self._build(law)

    def set_goal(self, goal: npt.ArrayLike) -> None:
        """A new target pose (4, 4): the follow starts over."""
        self._goal = np.array(goal, dtype=float)
        self._steps = 0
        self._best = np.inf
        self._best_step = 0

    def clear(self) -> None:
        """No goal: the follow stops."""
        self._goal = None

    def warm(self, q: npt.ArrayLike) -> None:
        """Compute one step from q (loads the law's compiled kernels); changes nothing."""
        x = self.robot.check_q(q, batch=False)
        self._velocity(x, tool_pose(self.robot, x))

    @property
    def goal(self) -> np.ndarray | None:
        return None if self._goal is None else self._goal.copy()

    def _velocity(self, q: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Joint velocity of the chosen law towards the goal (n,)."""
        if self._controller is not None:
            return np.asarray(self._controller.velocity(q, Reference.hold(goal)))
        from ..analysis import manipulability_gradient
        from ..reaching.kernel import qp_velocity
        from ..reaching.protocol import QP_PARAMS

        r = self.robot
        rows = list(r.task.rows)
        J6 = np.zeros((6, r.n))
        J6[rows] = jacobian(r, q)
        T = tool_pose(r, q)
        _, _, e = _errors(r, T, goal)
        nu = np.zeros(6)
        nu[rows] = self.settings.gain * e[rows]
        xi = manipulability_gradient(r, q)
        qd = np.zeros(r.n)
        err = float(np.abs(e[rows]).sum())
        qp_velocity(q, nu, J6, xi, np.zeros((6, r.n)), np.asarray(r.lower), np.asarray(r.upper),
                    np.asarray(r.velocity_limits), np.asarray(QP_PARAMS, dtype=float), err, qd)  # fmt: skip
        return qd

    def advance(
        self, q: npt.ArrayLike, trace: MutableSequence[np.ndarray] | None = None
    ) -> tuple[np.ndarray, FollowStatus]:
        """Run up to ``settings.steps`` servo steps from q (n,); the new q and the status.

        ``trace``, if given, gets every posture stepped through.
        """
        r, s = self.robot, self.settings
        if self._goal is None:
            raise RuntimeError("no goal set")
        goal = self._goal
        x = r.check_q(q, batch=False).copy()
        lo, hi = np.asarray(r.lower), np.asarray(r.upper)
        for _ in range(s.steps):
            pos, rot, _ = _errors(r, tool_pose(r, x), goal)
            if pos < s.tolerance and rot < s.tolerance:
                return x, FollowStatus("arrived", pos, rot, self._steps)
            qd = self._velocity(x, goal)
            if not np.all(np.isfinite(qd)):
                break
            x = np.clip(x + s.dt * qd, lo, hi)
            self._steps += 1
            if trace is not None:
                trace.append(x.copy())
        pos, rot, _ = _errors(r, tool_pose(r, x), goal)
        if pos < s.tolerance and rot < s.tolerance:
            return x, FollowStatus("arrived", pos, rot, self._steps)
        err = pos + rot
        if err < self._best - s.stall_gain:
            self._best, self._best_step = err, self._steps
        elif self._steps - self._best_step >= s.stall_steps:
            return x, FollowStatus("out of reach", pos, rot, self._steps)
        return x, FollowStatus("moving", pos, rot, self._steps)
