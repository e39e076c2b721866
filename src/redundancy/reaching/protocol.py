"""The reaching benchmark of Haviland & Corke (2020), and the laws it compares.

A trial: start and goal configurations drawn per joint from
[lo + k r, hi - k r], r = |lo| + |hi|, k = 0.27; the goal pose is the forward
kinematics of the goal configuration. The servo commands nu = 1.0 [t; rpy] of
E = T_e^-1 T_goal (end-effector frame, ZYX roll-pitch-yaw); arrival when the
sum of |e| is below 0.17; explicit Euler, dt = 0.05 s, q clamped to the limits
after every step, at most 101 steps. Failed: a joint reached or passed its
limit, or the step was not finite; missed: neither by the last step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..control import (
    Damping,
    GradientProjection,
    JointLimits,
    Manipulability,
    PseudoInverse,
    RateLimit,
)
from ..control.laws import _FusedLaw
from ..errors import InputError
from ..kinematics import tool_pose
from ..models import get_model
from ..robot import Robot
from ..transforms import rot_z
from . import kernel as RK

__all__ = ["LAWS", "PROTOCOL", "Protocol", "benchmark_robot", "make_law", "sample_trials"]


@dataclass(frozen=True)
class Protocol:
    """The numbers of the protocol (defaults: Haviland & Corke 2020)."""

    k: float = 0.27
    gain: float = 1.0
    threshold: float = 0.17
    dt: float = 0.05
    max_steps: int = 101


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
    rng = np.random.default_rng(seed)
    starts = rng.uniform(a, b, size=(trials, robot.n))
    goals = rng.uniform(a, b, size=(trials, robot.n))
    poses = np.ascontiguousarray(tool_pose(robot, goals))
    return starts, goals, poses


# -- the laws ----------------------------------------------------------------
LAMBDA_PARK = 0.01


def _rrmc(robot: Robot) -> _FusedLaw:
    return PseudoInverse(robot)


def _park(robot: Robot) -> _FusedLaw:
    return GradientProjection(robot, Manipulability(), k1=1.0 / LAMBDA_PARK)


def _park_rate(robot: Robot) -> _FusedLaw:
    return GradientProjection(
        robot, Manipulability(), k1=1.0 / LAMBDA_PARK, rate_limit=RateLimit(k3=0.5)
    )


def _park_dls(robot: Robot) -> _FusedLaw:
    return GradientProjection(robot, Manipulability(), k1=1.0 / LAMBDA_PARK, damping=Damping())


def _w_limits(robot: Robot) -> _FusedLaw:
    return GradientProjection(robot, Manipulability() + 0.05 * JointLimits(), k1=1.0 / LAMBDA_PARK)


# The project's reaching law (see kernel.qp_velocity): lambda, k_w, rho_i, rho_s, xi_d, beta0.
# Chosen on 600 trials of seed 1 (most arrivals with no failure, then the highest w),
# checked on 2,000 trials of seed 2, then run on seed 0 for the README table.
QP_PARAMS = (0.01, 5.0, 0.7, 0.01, 2.0, 5.0)


def _qp_plan(robot: Robot) -> _FusedLaw:
    # the plan computes J, w and dw/dq; the QP in kernel.qp_velocity makes the step
    return GradientProjection(robot, Manipulability(), k1=1.0)


@dataclass(frozen=True)
class Law:
    name: str
    summary: str
    build: Callable[[Robot], _FusedLaw]
    ours: bool
    qp: tuple[float, ...] | None = None


LAWS: dict[str, Law] = {
    law.name: law
    for law in (
        Law("rrmc", "resolved-rate motion control: q_dot = J+ nu", _rrmc, False),
        Law("park", "Park's law: (4.8) with w and k1 = 1/lambda, lambda = 0.01", _park, False),
        Law("park-rate-limit", "Park's law with the paper's k1 rate limit, k3 = 0.5", _park_rate, True),
        Law("park-dls", "Park's law with damped least squares near singularities", _park_dls, True),
        Law("w-joint-limits", "(4.8) with w + 0.05 x the joint-limit criterion, k1 = 100", _w_limits, True),
        Law("qp-manipulability",
            "box-constrained least squares: task weighted 5/|e|, w gradient k_w = 5, "
            "damping 0.01, velocity dampers within 0.7 rad of a limit", _qp_plan, True, QP_PARAMS),
    )
}  # fmt: skip
BEST = "qp-manipulability"


def make_law(name: str, robot: Robot) -> _FusedLaw:
    """A benchmark law by name (the message of an unknown one lists the known ones)."""
    if name not in LAWS:
        raise InputError(f"unknown controller {name!r}; known controllers: {', '.join(LAWS)}")
    return LAWS[name].build(robot)


def run_trials(
    law: _FusedLaw,
    starts: np.ndarray,
    poses: np.ndarray,
    protocol: Protocol,
    progress: Callable[[int], None] | None = None,
    qp: Sequence[float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(outcomes (N,), steps (N,), w series (N, max_steps + 2) with NaN after the end).

    With ``qp`` the step is the box-constrained law of :func:`kernel.qp_velocity`.
    """
    robot = law.robot
    N = starts.shape[0]
    vlim = np.ascontiguousarray(robot.velocity_limits)
    params = np.asarray(qp if qp is not None else (), dtype=np.float64)
    outcome = np.empty(N, dtype=np.int64)
    steps = np.empty(N, dtype=np.int64)
    W = np.full((N, protocol.max_steps + 2), np.nan)
    lo = np.ascontiguousarray(robot.lower)
    hi = np.ascontiguousarray(robot.upper)
    for i in range(N):
        o, s = RK.run_trial(np.ascontiguousarray(starts[i]), poses[i], law._fb, law._ib, law._sc,
                            lo, hi, vlim, params, protocol.dt, protocol.max_steps, protocol.gain,
                            protocol.threshold, W[i])  # fmt: skip
        outcome[i] = o
        steps[i] = s
        if progress is not None:
            progress(i)
    return outcome, steps, W


def names_or_default(names: Sequence[str] | None) -> list[str]:
    if not names:
        return ["rrmc", "park", BEST]
    for n in names:
        if n not in LAWS:
            raise InputError(f"unknown controller {n!r}; known controllers: {', '.join(LAWS)}")
    return list(names)
