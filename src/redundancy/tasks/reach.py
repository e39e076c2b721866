"""Reach goals for several frames at once: a loop of :class:`~redundancy.tasks.IKSolver` steps.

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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..control.loop import ARRIVED, FAILED, MISSED, STOPPED, run_loop
from ..errors import InputError, NumericalError
from .base import Limit, Task
from .frame import FrameTask, rotation_log
from .joint import DampingTask
from .layout import FRAME_SERIES
from .limits import AccelerationLimit, JointPositionLimit, VelocityLimit, acceleration_limits
from .solver import IKSolver
from .state import KinematicState

if TYPE_CHECKING:
    from ..geometry.shapes import Obstacle
    from ..robot import Robot

__all__ = ["FramesFollow", "FramesReach", "follow_frames", "frame_limits", "reach_frames"]


@dataclass(frozen=True)
class FramesReach:
    """The outcome of :func:`reach_frames`.

    Attributes:
        frames: per frame: ``position_error`` [m], ``rotation_error`` [rad], ``arrived``.
        arrived: every frame arrived; ``within_limits``: q stayed within the joint limits
            at every step; ``steps``: the steps taken; ``q_final`` (n,).
        acceleration_limits: whether the robot's acceleration limits were applied.
        position_errors, rotation_errors: per frame, the error at the start and after
            every step, (steps + 1,) [m] and [rad] (not in :meth:`as_dict`).
    """

    frames: dict[str, dict[str, Any]]
    arrived: bool
    within_limits: bool
    steps: int
    q_final: np.ndarray
    acceleration_limits: bool
    position_errors: dict[str, np.ndarray] = field(default_factory=dict)
    rotation_errors: dict[str, np.ndarray] = field(default_factory=dict)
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


def frame_limits(robot: Robot, acceleration: bool = True) -> tuple[list[Limit], bool]:
    """The limits of a frames servo: joint position (dampers) and velocity, and (unless
    ``acceleration`` is False) the documented acceleration limits where the robot has
    them; and whether they were applied."""
    limits: list[Limit] = [JointPositionLimit(robot), VelocityLimit(robot)]
    if not acceleration:
        return limits, False
    try:
        acceleration_limits(robot)
    except InputError:
        return limits, False
    limits.append(AccelerationLimit(robot))
    return limits, True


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
    acceleration_limits: bool = True,
) -> FramesReach:
    """Move every frame of ``goals`` (name -> (4, 4) world pose) to its goal together.

    With ``obstacles``, the links keep ``d_safe`` [m] from them (an
    :class:`~redundancy.tasks.ObstacleLimit` with ``clearance_mode``'s shapes: "capsules",
    alias "fast", or "exact"), and the
    outcome holds the smallest clearance over the run. ``acceleration_limits=False``
    leaves out the robot's acceleration limits (applied from rest where it has them).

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
    limits, accel = frame_limits(robot, acceleration_limits)
    obstacle_limit = None
    if obstacles:
        from ..geometry.clearance import check_mode
        from .collision import ObstacleLimit

        clearance_mode = check_mode(clearance_mode)  # "fast" is reported as "capsules"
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
    within = True
    ik = IKSolver(robot, tasks, limits, dt=dt)  # built once: the compiled step
    series: list[dict[str, tuple[float, float]]] = []

    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        nonlocal within
        if k > 0:  # the configurations the steps reached
            within &= bool(np.all(q >= robot.lower) and np.all(q <= robot.upper))
        state = KinematicState(robot, q, frames)
        errs = _errors(state, targets)
        series.append(errs)
        measure(state)
        return ARRIVED if all(p + r < threshold for p, r in errs.values()) else None

    def step(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        return ik.solve(q, prev)

    end = run_loop(q, step, observe, dt=dt, steps=max_steps, catch=())
    if end.outcome == FAILED:  # (the solver raises where it finds no step)
        raise NumericalError(f"reach_frames: the step at step {end.steps} is not finite")
    steps, q, errs = end.steps, end.q, series[-1]
    out = {f: {"position_error": p, "rotation_error": r, "arrived": bool(p + r < threshold)}
           for f, (p, r) in errs.items()}  # fmt: skip
    arrived = all(v["arrived"] for v in out.values())
    pos = {f: np.array([e[f][0] for e in series]) for f in frames}
    rot = {f: np.array([e[f][1] for e in series]) for f in frames}
    clr = None
    if nearest is not None:
        clr = {"clearance": nearest[0], "nearest_link": nearest[1], "nearest_obstacle": nearest[2],
               "clearance_mode": clearance_mode}  # fmt: skip
    return FramesReach(out, arrived, within, steps, q, accel, pos, rot, clr)


@dataclass(frozen=True)
class FramesFollow:
    """The outcome of :func:`follow_frames`.

    Attributes:
        result: the run as a :class:`~redundancy.simulation.Result` (one row per step:
            ``r`` and ``r_ref`` hold each frame's position and rotation vector from its
            start orientation, 6 per frame in the order of ``frames``;
            ``tracking_error`` the largest frame error |e| [m + rad]; ``w`` the
            manipulability of the stack of the frames' poses).
        frames: per frame: ``position_error`` and ``rotation_error``, each
            ``{"max", "final"}`` [m] and [rad].
        within_limits: q stayed within the joint limits and q_dot within the velocity
            limits at every step.
        acceleration_limits: whether the robot's acceleration limits were applied.
    """

    result: Any
    frames: dict[str, dict[str, dict[str, float]]]
    within_limits: bool
    acceleration_limits: bool


def _exp_so3(phi: np.ndarray) -> np.ndarray:
    """exp([phi]x) (3, 3) (Rodrigues)."""
    th = float(np.linalg.norm(phi))
    K = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + (np.sin(th) / th) * K + ((1.0 - np.cos(th)) / th**2) * (K @ K)


def follow_frames(
    robot: Robot,
    q0: npt.ArrayLike,
    velocities: Mapping[str, npt.ArrayLike],
    duration: float,
    *,
    gain: float = 10.0,
    dt: float = 0.01,
    damping: float = 1e-4,
    meta: Mapping[str, Any] | None = None,
    acceleration_limits: bool = True,
) -> FramesFollow:
    """Move every frame of ``velocities`` along its line from its start pose, together.

    Frame f's target at time t is its start pose moved at its velocity: position
    p_f(0) + v_f t and orientation exp([omega_f t]) R_f(0) (world axes; a velocity of
    3 values holds the start orientation). Each frame has a :class:`FrameTrackTask` (its
    full pose, gain alpha = ``gain`` dt, the target's velocity fed forward); the step
    holds a small damping and the limits of :func:`frame_limits` (the acceleration
    limits unless ``acceleration_limits`` is False); one solve per step
    (an :class:`~redundancy.tasks.IKSolver` built once), q advanced by explicit Euler,
    starting from rest.

    Raises:
        InputError: no frames, an unknown frame, a bad velocity, bad numbers, or
            gain dt > 1.
        SimulationError: a step's QP failed; its ``result`` holds the run so far.
    """
    from ..errors import SimulationError
    from ..simulation.result import Result
    from .track import FrameTrackTask

    if not velocities:
        raise InputError("follow_frames needs at least one frame velocity")
    for name, v in (("gain", gain), ("dt", dt), ("duration", duration)):
        if not isinstance(v, int | float) or not math.isfinite(v) or not v > 0:
            raise InputError(f"follow {name} must be a finite number > 0, got {v!r}")
    if not gain * dt <= 1:
        raise InputError(f"follow gain x dt must be <= 1 (the fraction of the error removed "
                         f"per step), got {gain} x {dt}")  # fmt: skip
    if dt > duration:
        raise InputError(f"dt = {dt:g} s is longer than the duration {duration:g} s")
    from ..simulation.simulator import MAX_RECORD_BYTES

    frames = list(velocities)
    ratio = duration / dt  # a float: inf for 1e308 s / 1e-300 s, which round() refuses
    need = (ratio + 1.0) * 8.0 * (3 * robot.n + 12 * len(frames) + 8)
    if not need <= MAX_RECORD_BYTES:
        raise InputError(f"{ratio:.4g} steps (duration {duration:g} s / dt {dt:g} s) would need "
                         f"{need / 2**30:.4g} GiB for the time series, more than "
                         f"{MAX_RECORD_BYTES / 2**30:.0f} GiB; use a larger dt or a shorter "
                         "duration")  # fmt: skip
    steps = round(ratio)
    q = np.array(robot.check_q(q0, batch=False), dtype=float)
    for f in frames:
        robot.frame(f)  # the InputError that lists the frames
    state = KinematicState(robot, q, frames)
    start = {f: np.array(state.pose(f)) for f in frames}
    vel = {}
    for f, spec in velocities.items():
        a = np.array(spec, dtype=float).reshape(-1)
        if a.shape not in ((3,), (6,)) or not np.all(np.isfinite(a)):
            raise InputError(f"the velocity of frame {f!r} is VX,VY,VZ[,WX,WY,WZ] (6 or 3 "
                             f"finite numbers [m/s, rad/s]), got {spec!r}")  # fmt: skip
        full = np.zeros(6)
        full[: a.shape[0]] = a
        vel[f] = full

    def target(f: str, t: float) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = _exp_so3(vel[f][3:] * t) @ start[f][:3, :3]
        T[:3, 3] = start[f][:3, 3] + vel[f][:3] * t
        return T

    tracks = {f: FrameTrackTask(f, start[f], vel[f], gain=gain * dt) for f in frames}
    tasks: list[Task] = [*tracks.values(), DampingTask(damping)]
    limits, accel = frame_limits(robot, acceleration_limits)
    stack = [(f, "pose") for f in frames]
    n, width = robot.n, FRAME_SERIES.size(0, 0)
    T_ = steps + 1
    ts, qs, qds = np.zeros(T_), np.zeros((T_, n)), np.zeros((T_, n))
    r, r_ref = np.zeros((T_, width * len(frames))), np.zeros((T_, width * len(frames)))
    err, w = np.zeros(T_), np.zeros(T_)
    # r and r_ref as (steps, frames, FRAME_SERIES) views: frame j's entries of step k
    pose, pose_ref = r.reshape(T_, len(frames), width), r_ref.reshape(T_, len(frames), width)
    at_p, at_r = FRAME_SERIES["position"].slice(0, 0), FRAME_SERIES["rotation"].slice(0, 0)
    lim, velhit = np.zeros(T_, dtype=bool), np.zeros(T_, dtype=bool)
    pe = {f: np.zeros(T_) for f in frames}
    re = {f: np.zeros(T_) for f in frames}
    info: dict[str, Any] = {
        "robot": robot.name, "controller": "tasks", "dt": float(dt), "method": "euler",
        "task": "frames", "frames": frames, "links": [], "obstacles": [], **(meta or {}),
    }  # fmt: skip

    def result(k: int, extra: dict[str, Any]) -> Result:
        z = np.zeros(k)
        return Result(t=ts[:k].copy(), q=qs[:k].copy(), qdot=qds[:k].copy(), r=r[:k].copy(),
                      r_ref=r_ref[:k].copy(), tracking_error=err[:k].copy(), w=w[:k].copy(),
                      criterion=w[:k].copy(), null_speed=z, k1=z.copy(),
                      limit_hit=lim[:k].copy(), velocity_hit=velhit[:k].copy(),
                      clearance=np.full(k, np.inf), clearance_link=np.full(k, -1, dtype=np.int64),
                      clearance_obstacle=np.full(k, -1, dtype=np.int64),
                      meta=info | extra)  # fmt: skip

    # built once; FrameTrackTask has no compiled form: each step is build_qp and daqp
    ik = IKSolver(robot, tasks, limits, dt=dt)
    here: list[KinematicState] = [state]  # the state of the configuration being stepped
    failure = ""

    def at(t: float, q: np.ndarray, prev: np.ndarray | None) -> KinematicState:
        """The goal source: every frame's target at t; the state at q (n,)."""
        for f in frames:
            tracks[f].set_reference(target(f, t), vel[f])
        here[0] = KinematicState(robot, q, frames, qdot_prev=prev)
        return here[0]

    def step(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        return ik.solve_state(at(t, q, prev))

    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        nonlocal failure
        state = here[0] if qd is not None else at(t, q, None)
        try:
            w[k], _ = state.manipulability_and_gradient(stack)
        except NumericalError as exc:
            failure = str(exc)
            return STOPPED
        worst = 0.0
        for j, f in enumerate(frames):
            P, G = state.pose(f), tracks[f].target
            dp = P[:3, 3] - G[:3, 3]
            dr = rotation_log(P[:3, :3] @ G[:3, :3].T)
            pe[f][k], re[f][k] = float(np.linalg.norm(dp)), float(np.linalg.norm(dr))
            worst = max(worst, float(np.linalg.norm(np.concatenate([dp, dr]))))
            R0t = start[f][:3, :3].T
            pose[k, j, at_p] = P[:3, 3]
            pose[k, j, at_r] = rotation_log(P[:3, :3] @ R0t)
            pose_ref[k, j, at_p] = G[:3, 3]
            pose_ref[k, j, at_r] = rotation_log(G[:3, :3] @ R0t)
        ts[k], qs[k], err[k] = t, q, worst
        qds[k] = qd if qd is not None else 0.0
        lim[k] = bool(np.any(q < robot.lower) or np.any(q > robot.upper))
        velhit[k] = bool(np.any(np.abs(qds[k]) > robot.velocity_limits + 1e-9))
        return None

    end = run_loop(q, step, observe, dt=dt, steps=steps, step_first=True, step_at_end=False)
    if end.outcome != MISSED:  # a step's QP (FAILED) or the manipulability (STOPPED) failed
        k, t = end.steps, end.steps * dt
        msg = failure if end.outcome == STOPPED else end.message or "the step's q_dot is not finite"
        raise SimulationError(f"simulation stopped at t = {t:.4g} s: {msg}", t=t,
                              result=result(k, {"completed": False, "error": msg,
                                                "t_stop": t}))  # fmt: skip
    out = {f: {"position_error": {"max": float(pe[f].max()), "final": float(pe[f][-1])},
               "rotation_error": {"max": float(re[f].max()), "final": float(re[f][-1])}}
           for f in frames}  # fmt: skip
    within = not (bool(lim.any()) or bool(velhit.any()))
    return FramesFollow(result(T_, {"completed": True}), out, within, accel)
