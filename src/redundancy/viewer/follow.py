"""Drag-follow: the arm servoes its tool to the dragged target, a few steps at a time.

Each call of :meth:`Follower.advance` runs a few steps of
:func:`redundancy.control.reach.reach` (the servo of ``redundancy reach`` and
of the reaching benchmark) under the chosen law, from the posture shown,
towards the goal pose: q is clamped to the joint limits after every step, and
a step at a limit does not end the follow (``stop_at_limit=False``). The
viewer calls it again and again from a worker thread, drawing after each call,
so that the arm moves smoothly towards the target while the gizmo is dragged
and after it is let go.

The follow ends truthfully (issue 25). It keeps the best posture it reached,
not the last. It ends "arrived" when ``reach`` reports arrival (sum of the
task's |e| below ``tolerance``). When the error has stopped falling for
``stall_steps`` steps, a bounded inverse-kinematics search
(:func:`bounded_ik`: least squares on the pose error within the joint limits,
from the best posture and from the follow's start) tells the two cases apart:

* the search gets within ``tolerance``: the target is reachable. Under a law
  that takes that posture (the default, ``settings.rescue``), the arm moves
  there along a straight joint-space path (inside the limits' box) and
  arrives; under another law the follow ends "stalled" at the law's best
  posture, naming the joints at their limits (the law stopped short);
* it does not: "out of reach", at the closer of the law's best and the
  search's posture (under the default law), with both distances.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import MutableSequence, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..control.base import Controller
from ..control.loop import ARRIVED, FAILED, Stall, run_loop
from ..control.reach import ReachSettings, reach
from ..control.reach_kernels import servo_command
from ..control.registry import law_names, make_controller
from ..errors import InputError, RedundancyError
from ..kinematics import forward_kinematics, tool_pose
from ..robot import Robot

__all__ = [
    "DEFAULT_LAW",
    "FollowSettings",
    "FollowStatus",
    "Follower",
    "FramesFollower",
    "bounded_ik",
    "follow_laws",
    "pose_error",
]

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
        rescue: laws that, when they stall short of a target the bounded IK search
            reaches, move on to the search's posture (the others end "stalled").
        path_step: the largest joint change per step of that path [rad or m].
        limit_band: a joint this close to a limit counts as at it [rad or m].
        acceleration_limits: a_max (n,) [rad/s^2 or m/s^2] that bound every step of the
            law (the follow keeps q_dot_prev from one call to the next, from rest), or None.
    """

    dt: float = 0.05
    gain: float = 2.0
    steps: int = 2
    tolerance: float = 2e-4
    stall_steps: int = 40
    stall_gain: float = 1e-4
    rescue: tuple[str, ...] = (DEFAULT_LAW,)
    path_step: float = 0.02
    limit_band: float = 1e-3
    acceleration_limits: tuple[float, ...] | None = None

    def reach_settings(self) -> ReachSettings:
        return ReachSettings(gain=self.gain, threshold=self.tolerance, dt=self.dt,
                             max_steps=self.steps, stop_at_limit=False,
                             acceleration_limits=self.acceleration_limits)  # fmt: skip


@dataclass(frozen=True)
class FollowStatus:
    """Where a follow stands.

    Attributes:
        state: "moving", "arrived", "stalled" (the law stopped short of a target the
            bounded IK search reaches), "out of reach" (the search does not get within
            the tolerance either) or "failed" (the law gave no finite step).
        position_error: distance tool - target [m].
        rotation_error: angle between the tool's and the goal's orientation [rad].
        steps: servo steps taken since the target was last moved.
        at_limits: the joints at a limit (within ``limit_band``) at the end.
        ik_error: the bounded IK search's distance to the target [m] (NaN: not run).
        tolerance: the arrival tolerance, sum of the task's |e| [m + rad].
        law: the law followed with.
        ik_reaches: whether the bounded IK search got within the tolerance.
        frames: on a tree, per named frame (name, position error [m], rotation error
            [rad]) to its goal (the dragged frame's target, the others' held poses).
    """

    state: str
    position_error: float
    rotation_error: float
    steps: int
    at_limits: tuple[str, ...] = ()
    ik_error: float = math.nan
    tolerance: float = math.nan
    law: str = ""
    ik_reaches: bool = False
    frames: tuple[tuple[str, float, float], ...] = ()

    def describe(self) -> str:
        """One line for the panel."""
        if self.frames:
            return self._describe_frames()
        mm = 1000.0 * self.position_error
        deg = math.degrees(self.rotation_error)
        limits = (f"; at their limits: {', '.join(self.at_limits)}" if self.at_limits
                  else "; no joint at a limit")  # fmt: skip
        tol = (f" (tolerance: sum of |e| below {self.tolerance:.2g} m + rad)"
               if self.tolerance > 0 else "")  # fmt: skip
        if self.state == "arrived":
            return f"target reached: tool {mm:.2f} mm, {deg:.2f}° from it{tol}"
        if self.state == "stalled":
            d = 1000.0 * self.ik_error
            where = (f"a bounded IK search reaches it ({d:.2f} mm)" if self.ik_reaches
                     else f"a bounded IK search gets {d:.1f} mm (out of reach within the limits)")  # fmt: skip
            return (f"**stalled at {mm:.1f} mm**: {self.law or 'the law'} stops short; "
                    f"{where}{limits}")  # fmt: skip
        if self.state == "out of reach":
            ik = (f"; a bounded IK search gets no closer than {1000.0 * self.ik_error:.1f} mm"
                  if math.isfinite(self.ik_error) else "")  # fmt: skip
            return (f"**target out of reach** within the joint limits: the tool stops "
                    f"{mm:.1f} mm from it{ik}{limits}")  # fmt: skip
        if self.state == "failed":
            return f"the law gave no finite step here; the tool stopped {mm:.1f} mm from the target"
        return f"following: {mm:.1f} mm to go"

    def _describe_frames(self) -> str:
        """The line for a tree's frames: the dragged frame (the first) and the others held."""
        name, pos, rot = self.frames[0]
        mm, deg = 1000.0 * pos, math.degrees(rot)
        others = self.frames[1:]
        held = (f"; the others held within {1000.0 * max(p for _, p, _ in others):.2f} mm "
                f"({', '.join(n for n, _, _ in others)})" if others else "")  # fmt: skip
        limits = f"; at their limits: {', '.join(self.at_limits)}" if self.at_limits else ""
        if self.state == "arrived":
            return f"target reached: {name} {mm:.2f} mm, {deg:.2f}° from it{held}"
        if self.state == "stalled":
            return (f"**stalled at {mm:.1f} mm**: {name} stops short (the joint limits, or "
                    f"the other frames held){held}{limits}")  # fmt: skip
        if self.state == "failed":
            return f"the frame tasks gave no step here; {name} stopped {mm:.1f} mm from its target"
        return f"following: {name} {mm:.1f} mm to go{held}"


def pose_error(robot: Robot, q: npt.ArrayLike, goal: np.ndarray) -> tuple[float, np.ndarray]:
    """The servo's error at q (n,) for the goal pose (4, 4): (sum of the task's |e|
    [m + rad], the error vector on the task rows (m,), base frame), as ``reach`` measures
    arrival."""
    frames = forward_kinematics(robot, np.asarray(q, dtype=float))
    rows = np.asarray(robot.task.rows, dtype=np.int64)
    nu = np.zeros(6)
    err = float(servo_command(frames, goal, rows, 1.0, nu))
    return err, nu[rows]


def bounded_ik(
    robot: Robot, starts: Sequence[np.ndarray], goal: np.ndarray
) -> tuple[np.ndarray, float]:
    """A bounded least-squares IK search for the goal pose (4, 4) from each posture of
    ``starts`` (each (n,)): ``scipy.optimize.least_squares`` on the servo's error, within
    the joint limits (its dogbox method: here far faster than trf, which crawls along a
    bound). The best posture found (n,) and its error sum |e| [m + rad]."""
    from scipy.optimize import least_squares

    from ..kinematics import kernels as K

    c = robot.chain
    rows = np.asarray(robot.task.rows, dtype=np.int64)
    Tg = np.ascontiguousarray(goal, dtype=float)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.inf)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.inf)
    frames = np.empty((c.n + 1, 4, 4))
    nu = np.zeros(6)

    def residual(x: np.ndarray) -> np.ndarray:  # the servo's error on the task rows
        K.forward(np.ascontiguousarray(x, dtype=float), c.parents, c.axes, c.types, frames)
        servo_command(frames, Tg, rows, 1.0, nu)
        return nu[rows].copy()

    best_q, best = np.asarray(starts[0], dtype=float).copy(), math.inf
    for q0 in starts:
        x0 = np.clip(np.asarray(q0, dtype=float), lo, hi)
        try:
            sol = least_squares(residual, x0, bounds=(lo, hi), method="dogbox",
                                xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=600)  # fmt: skip
        except (ValueError, FloatingPointError):  # a non-finite residual
            continue
        x = np.clip(sol.x, lo, hi)
        err = pose_error(robot, x, goal)[0]
        if math.isfinite(err) and err < best:
            best_q, best = x, err
    return best_q, best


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
        self._qdot_prev: np.ndarray | None = None  # the last step's q_dot (None: at rest)
        self._reset()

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
        self._reset()

    def _reset(self) -> None:
        self._steps = 0
        self._best = np.inf
        self._best_step = 0
        self._best_q: np.ndarray | None = None
        self._start_q: np.ndarray | None = None
        self._path: list[np.ndarray] = []
        self._ik_error = math.nan

    def clear(self) -> None:
        """No goal: the follow stops."""
        self._goal = None
        self._qdot_prev = None

    @property
    def goal(self) -> np.ndarray | None:
        return None if self._goal is None else self._goal.copy()

    def warm(self, q: npt.ArrayLike) -> None:
        """One step from q towards its own pose (loads the law's compiled kernels)."""
        x = self.robot.check_q(q, batch=False)
        reach(self._controller, x, tool_pose(self.robot, x), self._reach)

    def at_limits(self, q: np.ndarray) -> tuple[str, ...]:
        """The names of the joints of q (n,) at a limit (within ``limit_band``)."""
        r, band = self.robot, self.settings.limit_band
        at = (q <= r.lower + band) | (q >= r.upper - band)
        return tuple(j.name for j, a in zip(r.joints, at, strict=True) if a)

    def _status(
        self, state: str, q: np.ndarray, ik_error: float = math.nan, ik_reaches: bool = False
    ) -> FollowStatus:
        goal = self._need_goal()
        T = tool_pose(self.robot, q)
        pos = float(np.linalg.norm(goal[:3, 3] - T[:3, 3]))
        R = goal[:3, :3] @ T[:3, :3].T
        rot = math.acos(max(-1.0, min(1.0, 0.5 * (float(np.trace(R)) - 1.0))))
        return FollowStatus(state, pos, rot, self._steps, self.at_limits(q), ik_error,
                            self.settings.tolerance, self.law, ik_reaches)  # fmt: skip

    def _end(self, q: np.ndarray) -> tuple[np.ndarray, FollowStatus]:
        """The law has stalled: the bounded IK search decides what the follow says."""
        goal = self._need_goal()
        s = self.settings
        best_q = q if self._best_q is None else self._best_q
        starts = [best_q] + ([self._start_q] if self._start_q is not None else [])
        q_ik, ik_err = bounded_ik(self.robot, starts, goal)
        ik = self._status("moving", q_ik)
        ik_pos = ik.position_error
        rescue = self.law in s.rescue
        if ik_err < s.tolerance:
            if not rescue:
                return best_q, self._status("stalled", best_q, ik_pos, ik_reaches=True)
            # the law's own posture falls short: move on to the search's along a
            # straight joint-space path (inside the box of the limits)
            self._path_to(q, q_ik)
            return q, self._status("moving", q)
        closer = ik.position_error + ik.rotation_error
        if rescue and closer < self._best:
            self._path_to(q, q_ik)
            self._ik_error = ik_pos
            return q, self._status("moving", q)
        if not rescue and closer < self._best - max(1e-3, 0.1 * self._best):
            # beyond reach all the same, but the law stopped well short of what it could get
            return best_q, self._status("stalled", best_q, ik_pos)
        return best_q, self._status("out of reach", best_q, ik_pos)

    def _path_to(self, q: np.ndarray, q_ik: np.ndarray) -> None:
        """A straight joint-space path q -> q_ik (inside the box of the limits), steps of at
        most ``path_step``."""
        k = max(1, math.ceil(float(np.max(np.abs(q_ik - q))) / self.settings.path_step))
        self._path = [q + (q_ik - q) * (i / k) for i in range(1, k + 1)]

    def _walk(self, trace: MutableSequence[np.ndarray] | None) -> tuple[np.ndarray, FollowStatus]:
        """The next steps along the path to the search's posture."""
        goal = self._need_goal()
        s = self.settings
        take, self._path = self._path[: s.steps], self._path[s.steps :]
        self._qdot_prev = None  # the search's path is not the law's: the law restarts at rest
        if trace is not None:
            trace.extend(p.copy() for p in take)
        q = take[-1]
        self._steps += len(take)
        if self._path:
            return q, self._status("moving", q)
        if pose_error(self.robot, q, goal)[0] < s.tolerance:
            return q, self._status("arrived", q)
        return q, self._status("out of reach", q, self._ik_error)

    def _need_goal(self) -> np.ndarray:
        if self._goal is None:
            raise InputError("the follower has no goal: call set_goal first")
        return self._goal

    def advance(
        self, q: npt.ArrayLike, trace: MutableSequence[np.ndarray] | None = None
    ) -> tuple[np.ndarray, FollowStatus]:
        """Run up to ``settings.steps`` servo steps from q (n,); the new q and the status.

        ``trace``, if given, gets every posture stepped through.
        """
        if self._goal is None:
            raise InputError("the follower has no goal: call set_goal first")
        if self._path:
            return self._walk(trace)
        s = self.settings
        x = self.robot.check_q(q, batch=False)
        if self._start_q is None:
            self._start_q = x.copy()
        res = reach(self._controller, x, self._goal, self._reach, qdot_prev=self._qdot_prev)
        self._qdot_prev = res.qdot_final if res.acceleration_limits else None
        if trace is not None:
            trace.extend(p.copy() for p in res.path[1:])
        self._steps += res.steps
        q_end = res.q_final
        if res.arrived:
            return q_end, self._status("arrived", q_end)
        err = res.position_error + res.rotation_error
        if self._best_q is None or err < self._best:
            if err < self._best - s.stall_gain:
                self._best_step = self._steps
            self._best, self._best_q = err, q_end.copy()
        if self._steps - self._best_step >= s.stall_steps:
            return self._end(q_end)
        if res.outcome == "failed":  # a step that was not finite, or a singular solve
            best = self._best_q if self._best_q is not None else q_end
            return best, self._status("failed", best)
        return q_end, FollowStatus("moving", res.position_error, res.rotation_error,
                                   self._steps, law=self.law)  # fmt: skip


class FramesFollower:
    """The drag-follow of a tree's named frames: each frame has a goal pose; a drag moves one
    frame's goal, and every step solves one QP of :mod:`redundancy.tasks` (a
    :class:`~redundancy.tasks.FrameTask` per frame, full pose, plus a small damping task,
    under :class:`~redundancy.tasks.JointPositionLimit` and
    :class:`~redundancy.tasks.VelocityLimit`), so the dragged frame moves while the others
    hold their poses.

    Args:
        robot: the robot (a tree or a chain).
        frames: the frames that have a goal (at least one).
        dt: step [s]; gain: the tasks' gain [1/s] (each step removes gain x dt of the error).
        steps: QP steps per :meth:`advance`.
        tolerance: arrival when every frame's position + rotation error is below this
            [m + rad].
        stall_steps: steps over which the largest error must fall by ``stall_gain`` [m + rad]
            for the follow to go on.
    """

    law = "frame tasks + joint position and velocity limits (redundancy.tasks)"

    def __init__(
        self,
        robot: Robot,
        frames: Sequence[str],
        *,
        dt: float = 0.05,
        gain: float = 2.0,
        steps: int = 4,
        tolerance: float = 2e-4,
        stall_steps: int = 60,
        stall_gain: float = 1e-5,
        damping: float = 1e-4,
    ) -> None:
        from ..tasks import DampingTask, FrameTask, JointPositionLimit, VelocityLimit

        if not frames:
            raise InputError("a frames follower needs at least one frame")
        for name in frames:
            robot.frame(name)  # an unknown frame is refused with the list of frames
        if not gain * dt <= 1:
            raise InputError(f"gain x dt must be <= 1, got {gain} x {dt}")
        self.robot = robot
        self.frames = tuple(frames)
        self.dt, self.steps, self.tolerance = float(dt), int(steps), float(tolerance)
        self.stall_steps, self.stall_gain = int(stall_steps), float(stall_gain)
        self._tasks = [FrameTask(f, np.eye(4), gain=gain * dt) for f in self.frames]
        self._damping = DampingTask(damping)
        self._limits: list[Any] = [JointPositionLimit(robot)]
        # a robot without velocity limits: the position limits only
        with contextlib.suppress(InputError):
            self._limits.append(VelocityLimit(robot))
        self._active: str | None = None
        self._reset()

    def _reset(self) -> None:
        self._steps = 0
        self._stall = Stall(self.stall_steps, self.stall_gain)  # the best posture, kept
        self._qdot = np.zeros(self.robot.n)

    def hold(self, q: npt.ArrayLike) -> None:
        """Every frame's goal becomes its pose at q (n,); no follow is active."""
        from ..kinematics import frame_poses

        x = self.robot.check_q(q, batch=False)
        poses = frame_poses(self.robot, x, list(self.frames))
        for task, T in zip(self._tasks, poses, strict=True):
            task.set_target(T)
        self._active = None

    def goal(self, frame: str) -> np.ndarray:
        """The goal pose (4, 4) of ``frame``."""
        return np.array(self._tasks[self._index(frame)].target)

    def _index(self, frame: str) -> int:
        try:
            return self.frames.index(frame)
        except ValueError:
            raise InputError(f"no target for frame {frame!r}; the frames with targets: "
                             f"{', '.join(self.frames)}") from None  # fmt: skip

    def set_target(self, frame: str, position: npt.ArrayLike) -> None:
        """Move ``frame``'s goal to ``position`` (3,) [m], its orientation kept; the other
        frames keep their goals. The follow starts over, for that frame.

        Raises:
            InputError: an unknown frame, or a position that is not 3 finite numbers.
        """
        k = self._index(frame)
        p = np.array(position, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"a frame's target is 3 finite numbers, got {position!r}")
        T = self.goal(frame)
        T[:3, 3] = p
        self._tasks[k].set_target(T)
        self._active = frame
        self._reset()

    @property
    def active(self) -> str | None:
        """The frame being followed (None: no follow)."""
        return self._active

    def clear(self) -> None:
        """The follow stops (the goals are kept)."""
        self._active = None

    def errors(self, q: npt.ArrayLike) -> list[tuple[str, float, float]]:
        """Per frame (name, position error [m], rotation error [rad]) to its goal at q."""
        from ..kinematics import frame_poses
        from ..tasks.frame import rotation_log

        poses = frame_poses(self.robot, np.asarray(q, dtype=float), list(self.frames))
        out = []
        for task, P in zip(self._tasks, poses, strict=True):
            G = task.target
            out.append((task.frame, float(np.linalg.norm(P[:3, 3] - G[:3, 3])),
                        float(np.linalg.norm(rotation_log(P[:3, :3] @ G[:3, :3].T)))))  # fmt: skip
        return out

    def warm(self, q: npt.ArrayLike) -> None:
        """One solve at q (loads the tasks' compiled kernels and the QP solver)."""
        from ..tasks import solve_ik

        x = self.robot.check_q(q, batch=False)
        self.hold(x)
        solve_ik(self.robot, x, [*self._tasks, self._damping], self._limits, dt=self.dt)

    def _status(self, state: str, q: np.ndarray) -> FollowStatus:
        errs = self.errors(q)
        k = self.frames.index(self._active) if self._active in self.frames else 0
        ordered = (errs[k], *errs[:k], *errs[k + 1 :])
        r, band = self.robot, 1e-3
        at = (q <= r.lower + band) | (q >= r.upper - band)
        names = tuple(j.name for j, a in zip(r.joints, at, strict=True) if a)
        return FollowStatus(state, ordered[0][1], ordered[0][2], self._steps, names,
                            tolerance=self.tolerance, law=self.law, frames=ordered)  # fmt: skip

    def advance(
        self, q: npt.ArrayLike, trace: MutableSequence[np.ndarray] | None = None
    ) -> tuple[np.ndarray, FollowStatus]:
        """Up to ``steps`` QP steps from q (n,) (q kept within the joint limits), stepped by
        the project's one loop (:func:`~redundancy.control.loop.run_loop`); the new q and
        the status ("moving", "arrived", "stalled" or "failed")."""
        from ..tasks import solve_ik

        if self._active is None:
            raise InputError("the frames follower has no target: call set_target first")
        r = self.robot
        tasks = [*self._tasks, self._damping]

        def step(t: float, x: np.ndarray, qdot_prev: np.ndarray) -> np.ndarray:
            return solve_ik(r, x, tasks, self._limits, dt=self.dt)

        def observe(k: int, t: float, x: np.ndarray, qdot: np.ndarray | None) -> int | None:
            if k == 0:  # the start: stepped first, as a drag has just moved the target
                return None
            self._steps += 1
            if trace is not None:
                trace.append(x.copy())
            err = max(p + a for _, p, a in self.errors(x))
            self._stall.see(self._steps, err, x)
            return ARRIVED if err < self.tolerance else None

        end = run_loop(q, step, observe, dt=self.dt, steps=self.steps, lower=r.lower,
                       upper=r.upper)  # fmt: skip
        x = end.q
        best = self._stall.best_q if self._stall.best_q is not None else x
        if end.outcome == ARRIVED:
            return x, self._status("arrived", x)
        if end.outcome == FAILED:
            return best, self._status("failed", best)
        if self._steps - self._stall.best_step >= self.stall_steps:
            return best, self._status("stalled", best)
        return x, self._status("moving", x)
