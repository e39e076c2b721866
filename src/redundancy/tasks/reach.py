"""Reach goals for several frames at once: a loop of :func:`~redundancy.tasks.solve_ik`.

Each named frame gets a :class:`~redundancy.tasks.FrameTask` (its full pose) with gain
alpha = ``gain`` dt, so the frame's commanded rate is ``gain`` times its error [1/s];
the step also holds a small damping and the joint position, velocity and (where the
robot has documented ones) acceleration limits. q advances by explicit Euler. A frame
has arrived when its position error [m] plus its rotation error [rad] is below
``threshold``; the run ends when every frame has arrived, or after ``max_steps``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from .base import Limit, Task
from .frame import FrameTask, rotation_log
from .joint import DampingTask
from .limits import AccelerationLimit, JointPositionLimit, VelocityLimit, acceleration_limits
from .solve import solve_ik
from .state import KinematicState

if TYPE_CHECKING:
    from ..geometry.shapes import Obstacle
    from ..robot import Robot

__all__ = ["FramesReach", "reach_frames"]


@dataclass(frozen=True)
class FramesReach:
    """The outcome of :func:`reach_frames`.

    Attributes:
        frames: per frame: ``position_error`` [m], ``rotation_error`` [rad], ``arrived``.
        arrived: every frame arrived; ``within_limits``: q stayed within the joint limits
            at every step; ``steps``: the steps taken; ``q_final`` (n,).
        acceleration_limits: whether the robot's acceleration limits were applied.
    """

    frames: dict[str, dict[str, Any]]
    arrived: bool
    within_limits: bool
    steps: int
    q_final: np.ndarray
    acceleration_limits: bool
    clearance: dict[str, Any] | None = None

    def as_dict(self) -> dict[str, Any]:
        """The JSON form (``position_error`` and ``rotation_error``: the frames' largest;
        with obstacles also ``clearance`` [m], the smallest over the run, its
        ``nearest_link``, ``nearest_obstacle`` and ``clearance_mode``)."""
        return {
            **(self.clearance or {}),
            "outcome": "arrived" if self.arrived else "missed",
            "arrived": self.arrived,
            "within_limits": self.within_limits,
            "steps": self.steps,
            "position_error": max(f["position_error"] for f in self.frames.values()),
            "rotation_error": max(f["rotation_error"] for f in self.frames.values()),
            "acceleration_limits": self.acceleration_limits,
            "frames": self.frames,
            "q_final": self.q_final.tolist(),
        }


def _errors(
    state: KinematicState, goals: Mapping[str, np.ndarray]
) -> dict[str, tuple[float, float]]:
    out = {}
    for f, T in goals.items():
        P = state.pose(f)
        out[f] = (float(np.linalg.norm(P[:3, 3] - T[:3, 3])),
                  float(np.linalg.norm(rotation_log(P[:3, :3] @ T[:3, :3].T))))  # fmt: skip
    return out


def reach_frames(
    robot: Robot,
    q0: npt.ArrayLike,
    goals: Mapping[str, npt.ArrayLike],
    *,
    gain: float = 2.0,
    dt: float = 0.01,
    threshold: float = 1e-3,
    max_steps: int = 1000,
    damping: float = 1e-4,
    obstacles: Sequence[Obstacle] = (),
    clearance_mode: str = "capsules",
    d_safe: float = 0.02,
) -> FramesReach:
    """Move every frame of ``goals`` (name -> (4, 4) world pose) to its goal together.

    With ``obstacles``, the links keep ``d_safe`` [m] from them (an
    :class:`~redundancy.tasks.ObstacleLimit` with ``clearance_mode``'s shapes), and the
    outcome holds the smallest clearance over the run.

    Raises:
        InputError: no goals, bad numbers, gain dt > 1, or an unknown frame.
        NumericalError: a step's QP is infeasible or not finite.
    """
    if not goals:
        raise InputError("reach_frames needs at least one frame goal")
    for name, v in (("gain", gain), ("dt", dt), ("threshold", threshold)):
        if not isinstance(v, int | float) or not math.isfinite(v) or not v > 0:
            raise InputError(f"reach {name} must be a finite number > 0, got {v!r}")
    if not gain * dt <= 1:
        raise InputError(f"reach gain x dt must be <= 1 (the fraction of the error removed "
                         f"per step), got {gain} x {dt}")  # fmt: skip
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise InputError(f"reach max_steps must be a whole number >= 1, got {max_steps!r}")
    q = np.array(robot.check_q(q0, batch=False), dtype=float)
    tasks: list[Task] = [FrameTask(f, T, gain=gain * dt) for f, T in goals.items()]
    targets = {t.frame: t.target for t in tasks if isinstance(t, FrameTask)}
    tasks.append(DampingTask(damping))
    limits: list[Limit] = [JointPositionLimit(robot), VelocityLimit(robot)]
    try:
        acceleration_limits(robot)
        limits.append(AccelerationLimit(robot))
        accel = True
    except InputError:
        accel = False
    obstacle_limit = None
    if obstacles:
        from .collision import ObstacleLimit

        obstacle_limit = ObstacleLimit(robot, obstacles, d_safe=d_safe, mode=clearance_mode)
        limits.append(obstacle_limit)
    nearest: tuple[float, str, str] | None = None

    def measure(state: KinematicState) -> None:
        nonlocal nearest
        if obstacle_limit is None:
            return
        from ..geometry.clearance import clearances
        from .collision import geometry_frames

        c = min(clearances(robot, geometry_frames(state), obstacle_limit.obstacles,
                           clearance_mode), key=lambda c: c.distance)  # fmt: skip
        if nearest is None or c.distance < nearest[0]:
            nearest = (c.distance, c.link, c.obstacle)

    frames = list(targets)
    qdot = np.zeros(robot.n)
    within = True
    steps = 0
    state = KinematicState(robot, q, frames, qdot_prev=qdot)
    errs = _errors(state, targets)
    measure(state)
    while steps < max_steps and not all(p + r < threshold for p, r in errs.values()):
        qdot = solve_ik(robot, state, tasks, limits, dt=dt)
        q = q + qdot * dt
        steps += 1
        within &= bool(np.all(q >= robot.lower) and np.all(q <= robot.upper))
        state = KinematicState(robot, q, frames, qdot_prev=qdot)
        errs = _errors(state, targets)
        measure(state)
    out = {f: {"position_error": p, "rotation_error": r, "arrived": bool(p + r < threshold)}
           for f, (p, r) in errs.items()}  # fmt: skip
    arrived = all(v["arrived"] for v in out.values())
    clr = None
    if nearest is not None:
        clr = {"clearance": nearest[0], "nearest_link": nearest[1], "nearest_obstacle": nearest[2],
               "clearance_mode": clearance_mode}  # fmt: skip
    return FramesReach(out, arrived, within, steps, q, accel, clr)
