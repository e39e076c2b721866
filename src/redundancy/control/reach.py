"""Servo the tool to a goal pose under any law: ``redundancy reach``, the reaching
benchmark's trial and the viewer's drag-follow are this one function.

The servo (Haviland & Corke 2020): at every step the pose error
e = [t; rpy] of E = T_e^-1 T_goal (tool frame, ZYX roll-pitch-yaw) gives the
command nu = gain [R t; R rpy] (base frame), the law turns nu into q_dot, and
q advances by explicit Euler, clamped to the joint limits. The tool has
arrived when sum |e| < threshold. A step that reaches or passes a checked
joint's limit, or whose q_dot is not finite, ends the run as failed
(``stop_at_limit=False`` clamps and goes on, as the viewer wants); no arrival
after ``max_steps`` steps is a miss. For a task of fewer than six rows the error
is the base-frame task error on those rows.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..analysis.manipulability import manipulability
from ..errors import InputError
from ..kinematics import forward_kinematics
from ..robot import MAX_OFFSET, Robot
from ..transforms import from_rpy
from . import reach_kernels as RK
from .base import Controller
from .loop import AT_LIMIT, run_loop
from .settings import LIMIT_CHECKS, ReachSettings

__all__ = ["LIMIT_CHECKS", "ReachResult", "ReachSettings", "goal_pose", "reach"]


@dataclass(frozen=True, eq=False)
class ReachResult:
    """How a reach ended.

    Attributes:
        outcome: ``"arrived"``, ``"failed"`` or ``"missed"``.
        steps: steps taken.
        position_error: |p_goal - p| at the end [m].
        rotation_error: angle of R_goal R^T at the end [rad].
        q_final: (n,) the last joint values.
        within_limits: every joint strictly inside its limits at every configuration.
        w_final: manipulability at the last configuration, q_final (also after a failed
            step, whose entry in ``w`` is NaN).
        w: (steps + 1,) w at each configuration (NaN where a failed step ended).
        path: (steps + 1, n) joint values at each configuration.
        plan_time: wall time the law spent planning before the first step [s]
            (:meth:`~redundancy.control.base.Controller.prepare`; 0 for a reactive law).
        acceleration_limits: whether the law's steps were acceleration-bounded.
        qdot_final: (n,) the last step's q_dot [rad/s or m/s] (zeros before any step, or
            the q_dot_prev the reach was given): where a reach that goes on starts from.
    """

    outcome: str
    steps: int
    position_error: float
    rotation_error: float
    q_final: np.ndarray
    within_limits: bool
    w_final: float
    w: np.ndarray
    path: np.ndarray
    plan_time: float = 0.0
    acceleration_limits: bool = False
    qdot_final: np.ndarray | None = None

    @property
    def arrived(self) -> bool:
        """Whether the tool arrived."""
        return self.outcome == "arrived"

    def as_dict(self) -> dict[str, object]:
        """The JSON keys of ``redundancy reach``."""
        return {
            "arrived": self.arrived, "outcome": self.outcome, "steps": self.steps,
            "position_error": self.position_error, "rotation_error": self.rotation_error,
            "q_final": self.q_final.tolist(), "within_limits": self.within_limits,
            "w_final": self.w_final, "plan_time": self.plan_time,
            "acceleration_limits": self.acceleration_limits,
        }  # fmt: skip


def goal_pose(
    robot: Robot, q0: npt.ArrayLike, position: npt.ArrayLike, rpy: npt.ArrayLike | None = None
) -> np.ndarray:
    """(4, 4) goal: ``position`` (3,) [m] with roll-pitch-yaw ``rpy`` (3,) [rad] (ZYX, base
    frame), or with the tool orientation at q0 when ``rpy`` is None."""
    p = np.asarray(position, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InputError(f"goal position must be 3 finite numbers [m], got {p.tolist()}")
    _check_goal_distance(p)
    T = np.eye(4)
    if rpy is None:
        T[:3, :3] = forward_kinematics(robot, q0)[-1, :3, :3]
    else:
        a = np.asarray(rpy, dtype=float).reshape(-1)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise InputError(
                f"goal roll, pitch, yaw must be 3 finite numbers [rad], got {a.tolist()}"
            )
        T[:3, :3] = from_rpy(rpy=a)[:3, :3]
    T[:3, 3] = p
    return T


def _check_goal_distance(p: np.ndarray) -> None:
    """Refuse a goal position (3,) [m] farther from the base than any offset a model may
    have (``MAX_OFFSET``): no chain reaches it, and its error would overflow."""
    big = float(np.abs(p).max())
    d = big * float(np.linalg.norm(p / big)) if big > 0 else 0.0  # scaled: no overflow
    if not d <= MAX_OFFSET:
        raise InputError(
            f"goal position {p.tolist()} is {d:.3g} m from the base; goals up to "
            f"{MAX_OFFSET:g} m away (the largest offset of a model) are accepted"
        )


def reach(
    controller: Controller,
    q0: npt.ArrayLike,
    goal: npt.ArrayLike,
    settings: ReachSettings | None = None,
    qdot_prev: npt.ArrayLike | None = None,
    *,
    compiled: bool = True,
) -> ReachResult:
    """Servo the tool of ``controller.robot`` from q0 to the goal pose under the law.

    Args:
        controller: any law (a compiled plan runs the whole loop compiled).
        q0: (n,) start joint values [rad or m].
        goal: (4, 4) goal tool pose (see :func:`goal_pose`).
        settings: the servo's numbers (default: the reaching benchmark's). Its
            ``acceleration_limits`` set the law's acceleration bound for this reach
            (None turns it off).
        qdot_prev: (n,) q_dot before the first step, for the acceleration bound
            [rad/s or m/s]; default rest (0).
        compiled: run a law that has a compiled plan in the compiled loop
            (:func:`RK.reach_plan`); False steps it from the Python loop
            (:func:`~redundancy.control.loop.run_loop`), which gives the same outcome,
            steps and path.

    Returns:
        A :class:`ReachResult`; a goal beyond reach is ``"missed"`` (or ``"failed"``),
        with the closest error reached, not an exception.

    Raises:
        InputError: bad q0, a goal that is not a finite pose, or one farther than
            ``MAX_OFFSET`` from the base.
    """
    s = settings if settings is not None else ReachSettings()
    robot = controller.robot
    q = robot.check_q(q0, batch=False).copy()
    Tg = np.ascontiguousarray(goal, dtype=float)
    if Tg.shape != (4, 4) or not np.all(np.isfinite(Tg)):
        raise InputError(f"goal must be a finite (4, 4) pose, got shape {Tg.shape}")
    _check_goal_distance(Tg[:3, 3])
    lo = np.ascontiguousarray(robot.lower, dtype=float)
    hi = np.ascontiguousarray(robot.upper, dtype=float)
    checked = s.checked(robot.n)
    W = np.full(s.max_steps + 2, np.nan)
    path = np.empty((s.max_steps + 2, robot.n))
    plan_time = 0.0
    controller.limit_acceleration(s.acceleration_limits, s.dt, qdot_prev)
    limited = controller.acceleration_limited
    if controller.plans_ahead:
        t0 = time.perf_counter()
        controller.prepare(q.copy(), Tg, s)
        plan_time = time.perf_counter() - t0
    plan = controller.plan if compiled else None
    if plan is not None:
        code, k = RK.reach_plan(q, Tg, plan.floats, plan.ints, plan.scratch, plan.law, lo, hi,
                                checked, s.stop_at_limit, s.dt, s.max_steps, s.gain, s.threshold,
                                W, path)  # fmt: skip
    else:
        code, k = _reach_python(controller, q, Tg, lo, hi, checked, s, W, path)
    steps = int(k)
    P = path[: steps + 1]
    q_end = P[-1].copy()
    frames = forward_kinematics(robot, q_end)
    T = frames[-1]
    R = Tg[:3, :3] @ T[:3, :3].T
    angle = math.acos(max(-1.0, min(1.0, 0.5 * (float(np.trace(R)) - 1.0))))
    w = W[: steps + 1].copy()
    # a failed step leaves NaN in the series; w_final is w at q_final all the same
    w_end = float(w[-1]) if math.isfinite(w[-1]) else float(manipulability(robot, q_end))
    inside = bool(np.all((lo < P) & (hi > P)))
    return ReachResult(
        outcome=RK.OUTCOMES[int(code)], steps=steps,
        position_error=float(np.linalg.norm(Tg[:3, 3] - T[:3, 3])), rotation_error=angle,
        q_final=q_end, within_limits=inside, w_final=w_end,
        w=w, path=P.copy(), plan_time=plan_time, acceleration_limits=limited,
        qdot_final=controller.qdot_prev if limited else _last_rate(P, s.dt, qdot_prev, robot.n),
    )  # fmt: skip


def _last_rate(P: np.ndarray, dt: float, qdot_prev: npt.ArrayLike | None, n: int) -> np.ndarray:
    """The last step's q_dot (n,) from the path without the bound (the law keeps none):
    (q_k - q_{k-1}) / dt, which is q_dot unless the step was clamped at a limit."""
    if P.shape[0] >= 2:
        out: np.ndarray = (P[-1] - P[-2]) / dt
        return out
    return np.zeros(n) if qdot_prev is None else np.array(qdot_prev, dtype=float).reshape(-1)


def _reach_python(
    controller: Controller,
    q: np.ndarray,
    Tg: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    checked: np.ndarray,
    s: ReachSettings,
    W: np.ndarray,
    path: np.ndarray,
) -> tuple[int, int]:
    """The servo on :func:`~redundancy.control.loop.run_loop`: the semantics of the
    compiled :func:`RK.reach_plan`, for any law; q is advanced in place."""
    robot = controller.robot
    rows = np.asarray(robot.task.rows, dtype=np.int64)
    nu = np.zeros(6)

    def observe(k: int, t: float, x: np.ndarray, qd: np.ndarray | None) -> int | None:
        frames = forward_kinematics(robot, x)
        W[k] = float(manipulability(robot, x))
        path[k] = x
        err = RK.servo_command(frames, Tg, rows, s.gain, nu)
        return RK.ARRIVED if err < s.threshold else None

    def step(t: float, x: np.ndarray, prev: np.ndarray) -> np.ndarray:
        # the law keeps its own q_dot_prev (Controller.limit_acceleration)
        return controller.step(x, Tg, nu.copy())

    end = run_loop(q, step, observe, dt=s.dt, steps=s.max_steps, lower=lo, upper=hi,
                   checked=checked, stop_at_limit=s.stop_at_limit)  # fmt: skip
    q[:] = end.q
    if end.reason == AT_LIMIT:
        W[end.steps] = math.nan
        path[end.steps] = end.q
    return end.outcome, end.steps
