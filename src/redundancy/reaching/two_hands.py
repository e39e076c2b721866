"""The reaching benchmark on a two-arm robot (TIAGo dual): both hands reach at once.

The protocol is the single-arm one (:mod:`redundancy.reaching.protocol`) with two end
frames, the robot's two tips (``robot.tips``: TIAGo dual's ``arm_left_tool_link`` and
``arm_right_tool_link``):

- a trial draws a start and a goal configuration per joint from
  [lo + k r, hi - k r], r = |lo| + |hi|, k = 0.27, over all the robot's moving joints
  (TIAGo dual: the torso lift and both arms; the mobile base is not a joint of the model);
  the goal poses of both hands are the forward kinematics of the goal configuration;
- the servo gives each hand its own command nu_h = gain [R t; R rpy] of
  E_h = T_h^-1 T_goal,h (the single-arm servo, per hand, base frame);
- the trial has arrived when both hands' sums |e_h| are below the threshold; it has
  failed when any joint reached or passed its limit (q is clamped after every Euler
  step, as in the single-arm protocol) or the step was not finite or the law found none;
  missed otherwise after the last step;
- w is the manipulability sqrt(det(J J^T)) of both hands' stacked 12 x n Jacobian
  (full pose rows, world axes).

The project's laws here are compositions of the tasks package
(:class:`~redundancy.tasks.IKSolver`), one QP per step:

- ``tasks-two-hands``: a :class:`~redundancy.tasks.FrameTask` per hand (full pose,
  weight 1, gain 1) whose target is [p_h + dt v_h, exp(dt omega_h) R_h] so that it
  commands the hand's nu_h (the task's error is in world axes), a
  :class:`~redundancy.tasks.DampingTask` (1e-3), :class:`~redundancy.tasks.JointPositionLimit`
  velocity dampers and the :class:`~redundancy.tasks.VelocityLimit` of the model;
- ``tasks-two-hands-manipulability``: the same with a
  :class:`~redundancy.tasks.ManipulabilityTask` of both hands' stack (log w, weight
  :data:`MANIPULABILITY_WEIGHT`), which climbs w with what the frame tasks leave free.

A law's step is one compiled call (:meth:`~redundancy.tasks.IKSolver.solve_twists`):
both hands' targets, their checks, the kinematics, the terms and the QP; the same bits
as two ``set_target`` calls and :meth:`~redundancy.tasks.IKSolver.solve`.

The peers (mink, pink) run two frame tasks of theirs (:mod:`.peers.two_hands`).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..control.loop import run_loop
from ..control.reach_kernels import ARRIVED, FAILED, MISSED, servo_command
from ..errors import InputError
from ..kinematics.tree import frame_jacobians, frame_poses
from ..models import get_model
from ..robot import Robot
from ..seeding import generator
from ..tasks.kernels import twist_targets
from .protocol import PROTOCOL, Protocol, TrialRecords, sampling_bounds

__all__ = [
    "DEFAULT_TWO_HAND_LAWS",
    "MANIPULABILITY_WEIGHT",
    "TWO_HAND_LAWS",
    "TWO_HAND_ROBOTS",
    "TasksTwoHands",
    "TwoHandLaw",
    "hands_w",
    "make_two_hand_law",
    "sample_two_hand_trials",
    "two_hand_errors",
    "two_hand_records",
    "two_hand_robot",
    "two_hand_trial",
    "world_twist_target",
]


#: the two-arm robots of the benchmark (their two tips are the hands)
TWO_HAND_ROBOTS = ("tiago_dual",)
#: k of the manipulability task (log w of both hands' stack)
MANIPULABILITY_WEIGHT = 1e-3
DAMPING = 1e-3


def two_hand_robot(name: str) -> Robot:
    """The catalog robot ``name`` with its two tips as the hands.

    Raises:
        InputError: not a two-arm robot of the benchmark (the message lists them).
        ModelError: its model cannot be loaded (a missing package is named).
    """
    if name not in TWO_HAND_ROBOTS:
        raise InputError(f"robot {name!r} is not a two-arm robot of the benchmark; known: "
                         f"{', '.join(TWO_HAND_ROBOTS)}")  # fmt: skip
    robot = get_model(name)
    if len(robot.tips) != 2:
        raise InputError(f"robot {name!r} has {len(robot.tips)} tips; the protocol needs two")
    return robot


def sample_two_hand_trials(
    robot: Robot, trials: int, seed: int, k: float = PROTOCOL.k
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts (N, n), goals (N, n), goal poses (N, 2, 4, 4) of the two hands), drawn as
    :func:`~redundancy.reaching.protocol.sample_trials` draws them, reproducible from seed."""
    if trials < 1:
        raise InputError(f"need at least one trial, got {trials}")
    a, b = sampling_bounds(robot, k)
    rng = generator(seed)
    starts = rng.uniform(a, b, size=(trials, robot.n))
    goals = rng.uniform(a, b, size=(trials, robot.n))
    poses = np.ascontiguousarray(frame_poses(robot, goals, list(robot.tips)))
    return starts, goals, poses


def world_twist_target(Te: np.ndarray, nu: np.ndarray, dt: float) -> np.ndarray:
    """(4, 4) [p + dt v, exp(dt omega) R]: the target of a world-axes frame task (error
    [p - p*; log(R R*^T)]) that commands the base-frame twist nu (6,) with gain 1 over dt."""
    out = np.empty((1, 4, 4))
    twist_targets(np.ascontiguousarray(Te, dtype=float)[None],
                  np.ascontiguousarray(nu, dtype=float)[None], float(dt), out)  # fmt: skip
    return out[0]


def hands_w(J: np.ndarray) -> float:
    """w = sqrt(det(J J^T)) of the hands' Jacobians (2, 6, n) stacked (12, n)."""
    Js = J.reshape(-1, J.shape[-1])
    return math.sqrt(max(float(np.linalg.det(Js @ Js.T)), 0.0))


def two_hand_errors(
    poses: np.ndarray, goals: np.ndarray, gain: float, nus: np.ndarray
) -> np.ndarray:
    """Each hand's servo error sum |e_h| (2,); writes each hand's command into nus (2, 6)."""
    rows = np.arange(6, dtype=np.int64)
    return np.array([servo_command(poses[h : h + 1], goals[h], rows, gain, nus[h])
                     for h in range(poses.shape[0])])  # fmt: skip


class TwoHandLaw(ABC):
    """A law of the two-hand protocol: q_dot from q and each hand's pose and command.

    Attributes:
        name: the law's name in the table.
        robot: the robot; ``dt`` the protocol's step [s].
        step_seconds: the law's own step time of every step of the current trial [s].
    """

    name: str = ""
    peer: str = ""  # the library's name for a peer, "" for the project's laws

    def __init__(self, robot: Robot, dt: float) -> None:
        self.robot = robot
        self.dt = float(dt)
        self.hands = tuple(robot.tips)

    def prepare(self, q0: np.ndarray) -> None:
        """Called at the start of every trial (a posture target is set here)."""
        return None

    @abstractmethod
    def step(self, q: np.ndarray, poses: np.ndarray, nus: np.ndarray) -> np.ndarray:
        """q_dot (n,) at q (n,) for the hands at ``poses`` (2, 4, 4) commanded ``nus``
        (2, 6) [m/s, rad/s] (base frame). Raises NumericalError when it finds no step."""


class TasksTwoHands(TwoHandLaw):
    """The project's two-hand law: an :class:`~redundancy.tasks.IKSolver` of two frame
    tasks (targets that command each hand's nu), damping, optionally a manipulability
    task of both hands, joint position dampers and velocity limits (module docstring)."""

    def __init__(self, robot: Robot, dt: float, manipulability: bool = False) -> None:
        super().__init__(robot, dt)
        from ..tasks import (
            DampingTask,
            FrameTask,
            IKSolver,
            JointPositionLimit,
            ManipulabilityTask,
            Task,
            VelocityLimit,
        )

        self.name = "tasks-two-hands" + ("-manipulability" if manipulability else "")
        self.frame_tasks = [FrameTask(h, np.eye(4)) for h in self.hands]
        tasks: list[Task] = [*self.frame_tasks, DampingTask(DAMPING)]
        if manipulability:
            tasks.append(ManipulabilityTask(list(self.hands), weight=MANIPULABILITY_WEIGHT,
                                            log=True))  # fmt: skip
        self.ik = IKSolver(robot, tasks, [JointPositionLimit(robot), VelocityLimit(robot)], dt=dt)

    def step(self, q: np.ndarray, poses: np.ndarray, nus: np.ndarray) -> np.ndarray:
        """Each hand's target [p_h + dt v_h, exp(dt omega_h) R_h], its checks and the QP,
        in one compiled call (:meth:`~redundancy.tasks.IKSolver.solve_twists`)."""
        return self.ik.solve_twists(q, poses, nus)


#: the project's two-hand laws: name -> whether the manipulability task is on
TWO_HAND_LAWS: dict[str, bool] = {
    "tasks-two-hands": False,
    "tasks-two-hands-manipulability": True,
}
DEFAULT_TWO_HAND_LAWS = tuple(TWO_HAND_LAWS)


def make_two_hand_law(name: str, robot: Robot, dt: float) -> TwoHandLaw:
    """A two-hand law by name (an unknown one: InputError listing the known ones)."""
    if name not in TWO_HAND_LAWS:
        raise InputError(f"unknown two-hand controller {name!r}; known controllers: "
                         f"{', '.join(TWO_HAND_LAWS)}")  # fmt: skip
    return TasksTwoHands(robot, dt, manipulability=TWO_HAND_LAWS[name])


@dataclass(frozen=True)
class TwoHandTrial:
    """One trial: outcome (ARRIVED, FAILED, MISSED), steps, w series, the law's time."""

    outcome: int
    steps: int
    w: np.ndarray
    step_seconds: float


def two_hand_trial(
    law: TwoHandLaw, q0: np.ndarray, goals: np.ndarray, protocol: Protocol = PROTOCOL
) -> TwoHandTrial:
    """Run the protocol from q0 (n,) to the hands' goal poses (2, 4, 4) (module docstring).

    ``step_seconds`` is the mean of the law's own step (its :meth:`TwoHandLaw.step`)."""
    robot = law.robot
    s = protocol.settings()
    hands = list(law.hands)
    W = np.full(s.max_steps + 2, np.nan)
    nus = np.zeros((len(hands), 6))
    law.prepare(np.array(q0, dtype=float))
    poses = np.zeros((len(hands), 4, 4))
    spent, taken = 0.0, 0

    def observe(k: int, t: float, q: np.ndarray, qd: np.ndarray | None) -> int | None:
        nonlocal poses
        poses, J = frame_jacobians(robot, q, hands)
        W[k] = hands_w(J)
        err = two_hand_errors(poses, goals, s.gain, nus)
        return ARRIVED if np.all(err < s.threshold) else None

    def step(t: float, q: np.ndarray, prev: np.ndarray) -> np.ndarray:
        nonlocal spent, taken
        t0 = time.perf_counter()
        try:
            return law.step(q.copy(), poses, nus.copy())
        finally:
            spent += time.perf_counter() - t0
            taken += 1

    end = run_loop(q0, step, observe, dt=s.dt, steps=s.max_steps,
                   lower=np.asarray(robot.lower, dtype=float),
                   upper=np.asarray(robot.upper, dtype=float), checked=s.checked(robot.n),
                   stop_at_limit=s.stop_at_limit)  # fmt: skip
    return TwoHandTrial(end.outcome, end.steps, W, spent / taken if taken else math.nan)


def two_hand_records(
    law: TwoHandLaw,
    starts: np.ndarray,
    goal_poses: np.ndarray,
    protocol: Protocol = PROTOCOL,
    progress: Callable[[int], None] | None = None,
) -> tuple[TrialRecords, np.ndarray]:
    """(records of N trials, (N,) the law's own mean step time per trial [s]), after one
    untimed trial that compiles what the law needs."""
    N = starts.shape[0]
    outcome = np.empty(N, dtype=np.int64)
    steps = np.empty(N, dtype=np.int64)
    W = np.full((N, protocol.max_steps + 2), np.nan)
    seconds = np.empty(N)
    own = np.empty(N)
    if N:
        two_hand_trial(law, starts[0], goal_poses[0], protocol)
    for i in range(N):
        t0 = time.perf_counter()
        r = two_hand_trial(law, starts[i], goal_poses[i], protocol)
        seconds[i] = time.perf_counter() - t0
        outcome[i], steps[i], own[i] = r.outcome, r.steps, r.step_seconds
        W[i] = r.w
        if progress is not None:
            progress(i)
    return TrialRecords(outcome, steps, W, seconds, np.zeros(N)), own


def names_or_default(names: Sequence[str] | None) -> list[str]:
    """The two-hand laws asked for, or the default ones."""
    if not names:
        return list(DEFAULT_TWO_HAND_LAWS)
    for n in names:
        if n not in TWO_HAND_LAWS:
            raise InputError(f"unknown two-hand controller {n!r}; known controllers: "
                             f"{', '.join(TWO_HAND_LAWS)}")  # fmt: skip
    return list(names)


OUTCOME_NAMES = {ARRIVED: "arrived", FAILED: "failed", MISSED: "missed"}
