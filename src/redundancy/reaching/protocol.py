"""The reaching benchmark of Haviland & Corke (2020), and the laws it compares.

A trial: start and goal configurations drawn per joint from
[lo + k r, hi - k r], r = |lo| + |hi|, k = 0.27; the goal pose is the forward
kinematics of the goal configuration. The servo commands nu = 1.0 [t; rpy] of
E = T_e^-1 T_goal (end-effector frame, ZYX roll-pitch-yaw); arrival when the
sum of |e| is below 0.17; explicit Euler, dt = 0.05 s, q clamped to the limits
after every step, at most 101 steps. Failed: a joint reached or passed its
limit, or the step was not finite; missed: neither by the last step.

Which joints count for "failed" is ``Protocol.limit_check``: ``"all"`` (the
default, the stricter rule) or ``"published"``, the original code's rule,
which checks joints 1 to n - 2 only (``range(n - 2)``: joints 1 to 5 of the
Panda); q is clamped to every joint's limits under both.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..control.base import Controller
from ..control.reach import ReachSettings, reach
from ..control.reach_kernels import ARRIVED, FAILED, MISSED
from ..control.registry import LAWS, law_names, make_controller
from ..errors import InputError
from ..kinematics import tool_pose
from ..models import get_model
from ..robot import Robot
from ..seeding import generator
from ..transforms import rot_z

__all__ = [
    "BEST",
    "LAWS",
    "PROTOCOL",
    "REFERENCE",
    "Protocol",
    "TrialRecords",
    "benchmark_robot",
    "make_law",
    "sample_trials",
    "trial_records",
]


@dataclass(frozen=True)
class Protocol:
    """The numbers of the protocol (defaults: Haviland & Corke 2020).

    ``acceleration_limits``: step every law under the robot's joint acceleration limits
    (off by default: the published protocol has none, and its table is run without).
    """

    k: float = 0.27
    gain: float = 1.0
    threshold: float = 0.17
    dt: float = 0.05
    max_steps: int = 101
    limit_check: str = "all"
    acceleration_limits: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.acceleration_limits, bool):
            raise InputError(
                f"protocol acceleration_limits must be True or False, got "
                f"{self.acceleration_limits!r}"
            )
        ReachSettings(gain=self.gain, threshold=self.threshold, dt=self.dt,
                      max_steps=self.max_steps, limit_check=self.limit_check)  # fmt: skip

    def settings(self, robot: Robot | None = None) -> ReachSettings:
        """The servo's numbers for :func:`~redundancy.control.reach.reach` (with
        ``acceleration_limits``, those of ``robot``, which must have some)."""
        acc = None
        if self.acceleration_limits:
            if robot is None or not robot.has_acceleration_limits:
                name = "the robot" if robot is None else repr(robot.name)
                raise InputError(f"the protocol's acceleration limits need a robot that has "
                                 f"them; {name} has none")  # fmt: skip
            acc = tuple(float(a) for a in robot.acceleration_limits)
        return ReachSettings(gain=self.gain, threshold=self.threshold, dt=self.dt,
                             max_steps=self.max_steps, limit_check=self.limit_check,
                             acceleration_limits=acc)  # fmt: skip


PROTOCOL = Protocol()


def benchmark_robot(name: str = "panda") -> Robot:
    """The robot with the protocol's end frame: the Panda's flange rotated -pi/4 about z;
    other catalog arms at their tool frame. Always the 6-D task."""
    robot = get_model(name, task="pose")
    if name == "panda":
        robot = robot.with_tool(np.asarray(robot.tool) @ rot_z(-math.pi / 4))
    return robot


def sampling_bounds(robot: Robot, k: float = PROTOCOL.k) -> tuple[np.ndarray, np.ndarray]:
    """[lo + k r, hi - k r] with r = |lo| + |hi| for every joint."""
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise InputError(
            f"robot {robot.name!r} needs finite joint limits for the reaching benchmark"
        )
    r = np.abs(lo) + np.abs(hi)
    return lo + k * r, hi - k * r


def sample_trials(
    robot: Robot, trials: int, seed: int, k: float = PROTOCOL.k
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(starts (N, n), goals (N, n), goal poses (N, 4, 4)), reproducible from ``seed``."""
    if trials < 1:
        raise InputError(f"need at least one trial, got {trials}")
    a, b = sampling_bounds(robot, k)
    rng = generator(seed)
    starts = rng.uniform(a, b, size=(trials, robot.n))
    goals = rng.uniform(a, b, size=(trials, robot.n))
    poses = np.ascontiguousarray(tool_pose(robot, goals))
    return starts, goals, poses


# -- the laws ----------------------------------------------------------------
# The benchmark's laws are the registry's (redundancy.control.registry): rrmc and
# park are its aliases of pseudoinverse and manipulability with the published gains.
BEST = "qp-lookahead"
REFERENCE = "mmc"  # the published law the best one is compared with, trial by trial
DEFAULT_LAWS = ("rrmc", "park", REFERENCE, "qp-manipulability", BEST)


def make_law(name: str, robot: Robot) -> Controller:
    """A registry law by name (the message of an unknown one lists the known ones)."""
    return make_controller(name, robot)


@dataclass(frozen=True, eq=False)
class TrialRecords:
    """What one law did on N trials.

    Attributes:
        outcome: (N,) ARRIVED, FAILED or MISSED.
        steps: (N,) steps taken.
        w: (N, max_steps + 2) w at each configuration, NaN after the end.
        seconds: (N,) wall time of each trial, planning included [s].
        plan_seconds: (N,) wall time the law spent planning before the first step [s].
    """

    outcome: np.ndarray
    steps: np.ndarray
    w: np.ndarray
    seconds: np.ndarray
    plan_seconds: np.ndarray

    @property
    def step_seconds(self) -> np.ndarray:
        """(N,) wall time per step of each trial, planning excluded [s]."""
        return (self.seconds - self.plan_seconds) / np.maximum(self.steps + 1, 1)


def trial_records(
    law: Controller,
    starts: np.ndarray,
    poses: np.ndarray,
    protocol: Protocol,
    progress: Callable[[int], None] | None = None,
) -> TrialRecords:
    """Each trial is :func:`~redundancy.control.reach.reach` from a start (N, n) to a
    goal pose (N, 4, 4), timed (after untimed reaches that compile what they need)."""
    settings = protocol.settings(law.robot if protocol.acceleration_limits else None)
    N = starts.shape[0]
    outcome = np.empty(N, dtype=np.int64)
    steps = np.empty(N, dtype=np.int64)
    W = np.full((N, protocol.max_steps + 2), np.nan)
    seconds = np.empty(N)
    plan_seconds = np.empty(N)
    codes = {"arrived": ARRIVED, "failed": FAILED, "missed": MISSED}
    if N:  # untimed first: a reach, and one of no steps (a law that plans ahead then plans
        # its fallback), so that the times leave out the kernels' first-call compilation
        reach(law, starts[0], poses[0], settings)
        reach(law, starts[0], poses[0], replace(settings, max_steps=0))
    for i in range(N):
        t0 = time.perf_counter()
        res = reach(law, starts[i], poses[i], settings)
        seconds[i] = time.perf_counter() - t0
        plan_seconds[i] = res.plan_time
        outcome[i] = codes[res.outcome]
        steps[i] = res.steps
        W[i, : res.w.size] = res.w
        if progress is not None:
            progress(i)
    return TrialRecords(outcome, steps, W, seconds, plan_seconds)


def run_trials(
    law: Controller,
    starts: np.ndarray,
    poses: np.ndarray,
    protocol: Protocol,
    progress: Callable[[int], None] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(outcomes (N,), steps (N,), w series (N, max_steps + 2) with NaN after the end)
    of :func:`trial_records`."""
    r = trial_records(law, starts, poses, protocol, progress)
    return r.outcome, r.steps, r.w


def names_or_default(names: Sequence[str] | None) -> list[str]:
    if not names:
        return list(DEFAULT_LAWS)
    for n in names:
        if n not in LAWS:
            raise InputError(
                f"unknown controller {n!r}; known controllers: {', '.join(law_names())}"
            )
    return list(names)
