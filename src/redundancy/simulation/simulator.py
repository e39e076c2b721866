"""The kinematic simulator: integrate q_dot = controller(q, t) along r*(t)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ..control.base import Controller
from ..control.kernels import rotation_error
from ..control.loop import MISSED, NONFINITE, SPEED, STOPPED, Plant, run_loop
from ..control.plan import FUSED, CompiledPlan
from ..errors import InputError, NumericalError, SimulationError
from ..geometry import kernels as GK
from ..geometry.clearance import clearances
from ..geometry.shapes import Obstacle
from ..kinematics import kernels as K
from ..robot import Robot
from . import kernels as SK
from .result import Result
from .trajectory import Hold, Line, Trajectory

__all__ = ["METHODS", "Plant", "simulate"]

METHODS = ("rk4", "euler")  # control.loop.INTEGRATORS, the default first


# the largest time series a run may allocate (the recorder holds every step)
MAX_RECORD_BYTES = 4 * 2**30


class _Recorder:
    @staticmethod
    def bytes_per_row(n: int, m: int) -> int:
        """Memory of one recorded instant: the float64 fields below, two bool flags and
        two int64 indices."""
        return 8 * (2 * n + 2 * m + 7) + 2 + 16

    def __init__(self, n: int, m: int, steps: int) -> None:
        T = steps + 1
        self.k = 0
        self.t = np.empty(T)
        self.q = np.empty((T, n))
        self.qdot = np.empty((T, n))
        self.r = np.empty((T, m))
        self.r_ref = np.empty((T, m))
        self.err = np.empty(T)
        self.w = np.empty(T)
        self.p = np.empty(T)
        self.null = np.empty(T)
        self.k1 = np.empty(T)
        self.lim = np.empty(T, dtype=bool)
        self.vel = np.empty(T, dtype=bool)
        self.clr = np.full(T, np.inf)
        self.clr_link = np.full(T, -1, dtype=np.int64)
        self.clr_obs = np.full(T, -1, dtype=np.int64)

    def result(self, meta: dict[str, Any]) -> Result:
        k = self.k
        return Result(
            t=self.t[:k].copy(), q=self.q[:k].copy(), qdot=self.qdot[:k].copy(),
            r=self.r[:k].copy(), r_ref=self.r_ref[:k].copy(), tracking_error=self.err[:k].copy(),
            w=self.w[:k].copy(), criterion=self.p[:k].copy(), null_speed=self.null[:k].copy(),
            k1=self.k1[:k].copy(), limit_hit=self.lim[:k].copy(), velocity_hit=self.vel[:k].copy(),
            clearance=self.clr[:k].copy(), clearance_link=self.clr_link[:k].copy(),
            clearance_obstacle=self.clr_obs[:k].copy(), meta=meta,
        )  # fmt: skip


def simulate(
    controller: Controller,
    trajectory: Trajectory,
    q0: npt.ArrayLike,
    *,
    duration: float | None = None,
    dt: float = 0.01,
    method: str = "rk4",
    max_tracking_error: float = 0.05,
    max_joint_speed: float = 1e3,
    clamp_to_limits: bool = False,
    obstacles: Sequence[Obstacle] = (),
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
    plant: Plant | None = None,
    acceleration_limits: npt.ArrayLike | None = None,
    qdot_prev: npt.ArrayLike | None = None,
    clearance_mode: str = "capsules",
) -> Result:
    """Integrate the controller's q_dot from q0 along the trajectory with a fixed step.

    Args:
        controller: any :class:`Controller` (its robot is the simulated one).
        trajectory: desired tool position r*(t); an unset start is the initial tool point.
            The desired orientation is the initial one.
        q0: (n,) initial joint values.
        duration: simulated time [s]; default the trajectory's.
        dt: integration step [s].
        method: ``"rk4"`` (classical Runge-Kutta, the default: the paper's runs
            track to 1e-6 m at dt = 0.01 s) or ``"euler"``.
        max_tracking_error: stop when |r - r*| exceeds this [m]: the trajectory
            has left what the arm can follow.
        max_joint_speed: stop when |q_dot| exceeds this [rad/s]: the step diverged.
        clamp_to_limits: clamp q to the joint limits after every step.
        obstacles: obstacles whose clearance to the robot's link geometry is
            recorded at every step (a collision does not stop the run).
        progress: called with the fraction done.
        plant: where the motion comes from (default: the law's q_dot integrated by
            ``method``). With a plant the law is sampled once per step at the plant's
            true q (zero-order hold), so ``method`` must be ``"euler"``, and the plant
            keeps the joints where its physics puts them (no ``clamp_to_limits``).
        acceleration_limits: a_max (n,) [rad/s^2 or m/s^2] (e.g.
            ``robot.acceleration_limits``; inf for a joint without one): every step's
            q_dot then changes from the last by at most a_max dt
            (:meth:`~redundancy.control.base.Controller.limit_acceleration`); None (the
            default): no bound. With ``rk4`` the stages of a step are bounded against the
            step's q_dot_prev too, and the step's recorded q_dot (its first stage) becomes
            the next step's q_dot_prev.
        qdot_prev: (n,) q_dot before t = 0 [rad/s or m/s] for the bound; default rest.
        clearance_mode: the links' shapes for the recorded clearance: ``"capsules"``
            (the default, alias ``"fast"``: the enclosing capsules, compiled, never above
            the exact clearance) or ``"exact"`` (the URDF primitives and mesh hulls
            through coal); with obstacles the run's meta records it. The law keeps its
            own mode (``LawOptions.clearance_mode``).

    Raises:
        InputError: bad step, method, duration or q0.
        SimulationError: the run stopped early; its ``result`` holds the run so far.
    """
    robot = controller.robot
    q = robot.check_q(q0, batch=False).copy()
    if method not in METHODS:
        raise InputError(f"unknown integration method {method!r}; valid: {', '.join(METHODS)}")
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"time step dt must be > 0, got {dt}")
    if plant is not None and (method != "euler" or clamp_to_limits):
        raise InputError(
            "a plant samples the law once per step: use method='euler' and no clamp_to_limits"
        )
    T_end = duration if duration is not None else trajectory.duration
    if T_end is None or not (math.isfinite(T_end) and T_end > 0):
        raise InputError(f"simulation duration must be > 0 s, got {T_end}")
    if dt > T_end:
        raise InputError(
            f"time step dt = {dt:g} s is longer than the duration {T_end:g} s; give dt <= duration"
        )
    ratio = T_end / dt  # a float: 1e308 s / 0.01 s is inf, which round() would refuse
    need = (ratio + 1.0) * _Recorder.bytes_per_row(robot.n, robot.m)
    if not need <= MAX_RECORD_BYTES:
        raise InputError(
            f"{ratio:.4g} steps (duration {T_end:g} s / dt {dt:g} s) would need "
            f"{need / 2**30:.4g} GiB for the time series, more than "
            f"{MAX_RECORD_BYTES / 2**30:.0f} GiB; use a larger dt or a shorter duration"
        )
    steps = round(ratio)  # >= 1 since dt <= T_end; the run ends within dt / 2 of T_end
    c = robot.chain
    rows = list(robot.task.rows)
    frames = np.empty((c.n + 1, 4, 4))
    K.forward(q, c.parents, c.axes, c.types, frames)
    R0 = frames[-1, :3, :3].copy()
    traj = trajectory.anchored(frames[-1, :3, 3].copy())
    rec = _Recorder(c.n, c.m, steps)
    obstacles = tuple(obstacles)
    if obstacles and not robot.geometry:
        raise InputError(f"robot {robot.name!r} has no link geometry to measure clearances with")
    from ..geometry.clearance import check_mode

    clearance_mode = check_mode(clearance_mode)
    if clearance_mode == "exact" and obstacles:
        from ..geometry.exact import require

        require()
    info_meta = {
        "robot": robot.name, "controller": controller.name, "dt": dt, "method": method,
        "task": robot.task.name, "links": [g.name for g in robot.geometry] if obstacles else [],
        "obstacles": [o.name for o in obstacles],
        **({"clearance_mode": clearance_mode} if obstacles else {}), **(meta or {}),
    }  # fmt: skip
    pose = np.eye(4)
    pose[:3, :3] = R0
    vel6 = np.zeros(6)
    e6 = np.zeros(6)
    # a law that plans per goal (qp-lookahead) hands out the plan of its last goal, which a
    # moving reference is not: its step() then runs its reactive law, so the run goes there
    plan = None if controller.plans_ahead else controller.plan
    controller.limit_acceleration(acceleration_limits, dt, qdot_prev)
    limited = controller.acceleration_limited
    if limited:  # (a run without the bound keeps the meta it always had)
        info_meta["acceleration_limits"] = True
    packed_obs = (
        GK.pack_obstacles(obstacles) if obstacles and clearance_mode == "capsules" else None
    )
    geo, gframe = GK.pack_geometry(robot)
    base = np.ascontiguousarray(robot.base)
    D = np.empty((len(geo), len(obstacles)))
    PA = np.empty((len(geo), len(obstacles), 3))
    PB = np.empty((len(geo), len(obstacles), 3))
    if (plan is not None and plan.kind == FUSED and not obstacles and not clamp_to_limits
            and plant is None and not limited and isinstance(traj, Line | Hold)):  # fmt: skip
        return _simulate_compiled(robot, plan, traj, q, R0, dt, steps, method,
                                  max_tracking_error, max_joint_speed, rec, info_meta, progress)  # fmt: skip

    def reference(t: float) -> tuple[np.ndarray, np.ndarray]:
        p, v = traj.at(t)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise NumericalError(f"the desired trajectory is not finite at t = {t:.4g} s")
        pose[:3, 3] = p
        vel6[:3] = v
        return pose, vel6

    def step(t: float, qq: np.ndarray, prev: np.ndarray) -> np.ndarray:
        if limited:  # every stage of an rk4 step is bounded against the step's q_dot_prev
            controller.reset_motion(prev)
        P, V = reference(t)
        return np.array(controller.step(qq, P, V, t), dtype=float)

    def record(t: float, qq: np.ndarray, qd: np.ndarray) -> float:
        k = rec.k
        K.forward(qq, c.parents, c.axes, c.types, frames)
        P, _ = reference(t)
        e6[:3] = frames[-1, :3, 3] - P[:3, 3]
        # the reference keeps the start orientation R0, so this error is also the
        # rotation from R0 that r records for rotational task rows
        rotation_error(frames[-1, :3, :3], P[:3, :3], e6[3:])
        r6 = np.concatenate([frames[-1, :3, 3], e6[3:]])
        rr6 = np.concatenate([P[:3, 3], np.zeros(3)])
        info = controller.info
        rec.t[k] = t
        rec.q[k] = qq
        rec.qdot[k] = qd
        rec.r[k] = r6[rows]
        rec.r_ref[k] = rr6[rows]
        rec.err[k] = float(np.linalg.norm(e6[rows]))
        rec.w[k] = info.w
        rec.p[k] = info.p
        rec.null[k] = info.null_speed
        rec.k1[k] = info.k1
        rec.lim[k] = bool(np.any(qq < robot.lower) or np.any(qq > robot.upper))
        rec.vel[k] = bool(np.any(np.abs(qd) > robot.velocity_limits))
        if obstacles and packed_obs is not None:
            GK.clearances(frames, base, geo, gframe, packed_obs, D, PA, PB)
            li, oi = np.unravel_index(int(np.argmin(D)), D.shape)
            rec.clr[k] = D[li, oi]
            rec.clr_link[k] = li
            rec.clr_obs[k] = oi
        elif obstacles:
            nearest = min(clearances(robot, frames, obstacles, clearance_mode),
                          key=lambda c: c.distance)  # fmt: skip
            rec.clr[k] = nearest.distance
            rec.clr_link[k] = nearest.link_index
            rec.clr_obs[k] = nearest.obstacle_index
        rec.k = k + 1
        return rec.err[k]

    def observe(k: int, t: float, qq: np.ndarray, qd: np.ndarray | None) -> int | None:
        # (step_first and step_at_end: every configuration comes with its q_dot)
        stop = qd is not None and record(t, qq, qd) > max_tracking_error
        return STOPPED if stop else None

    report_every = max(1, steps // 100)

    def report(k: int) -> None:
        if progress is not None and k % report_every == 0:
            progress(k / steps)

    end = run_loop(q, step, observe, dt=dt, steps=steps, step_first=True,
                   integrator=plant if plant is not None else method,
                   lower=robot.lower if clamp_to_limits else None,
                   upper=robot.upper if clamp_to_limits else None, max_speed=max_joint_speed,
                   catch=(NumericalError, InputError),
                   qdot_prev=controller.qdot_prev if limited else None,
                   progress=report)  # fmt: skip
    if end.outcome == MISSED:  # the time is up: the run completed
        if progress is not None:
            progress(1.0)
        return rec.result(info_meta | {"completed": True})
    t = end.steps * dt
    if end.outcome == STOPPED:
        message = stop_message(SK.STOP_TRACKING, info_w(rec), max_joint_speed,
                               float(rec.err[rec.k - 1]), max_tracking_error)  # fmt: skip
    elif end.reason == NONFINITE:
        message = stop_message(SK.STOP_NONFINITE, controller.info.w, max_joint_speed)
    elif end.reason == SPEED:
        message = stop_message(SK.STOP_SPEED, controller.info.w, max_joint_speed)
    else:  # a value the run itself produced (a step's or the plant's error)
        message = end.message
    meta_f = info_meta | {"completed": False, "error": message, "t_stop": t}
    raise SimulationError(
        f"simulation stopped at t = {t:.4g} s: {message}", t=t, result=rec.result(meta_f)
    )


def info_w(rec: _Recorder) -> float:
    """w at the last recorded instant (NaN before the first)."""
    return float(rec.w[rec.k - 1]) if rec.k > 0 else math.nan


def stop_message(
    code: int, w: float, max_speed: float, err: float = math.nan, max_err: float = math.nan
) -> str:
    """Why a run stopped early: one table for the compiled and the Python loop."""
    if code == SK.STOP_NONFINITE:
        return f"joint velocity is not finite (w = {w:.3g})"
    if code == SK.STOP_SPEED:
        return f"step diverged: |q_dot| > {max_speed:g} rad/s (w = {w:.3g}, near a singularity)"
    if code == SK.STOP_TRACKING:
        return (f"tracking error {err:.4g} m exceeds {max_err:g} m: the desired trajectory "
                "leaves what the arm can reach or follow")  # fmt: skip
    raise ValueError(f"internal error: unknown stop code {code}")


def _simulate_compiled(
    robot: Robot,
    plan: CompiledPlan,
    traj: Line | Hold,
    q0: np.ndarray,
    R0: np.ndarray,
    dt: float,
    steps: int,
    method: str,
    max_err: float,
    max_speed: float,
    rec: _Recorder,
    meta: dict[str, Any],
    progress: Callable[[float], None] | None,
) -> Result:
    """The whole run in one compiled loop (see :mod:`redundancy.simulation.kernels`)."""
    start, vel = traj.at(0.0)
    k, code = SK.integrate_line(
        q0, np.ascontiguousarray(R0), start, vel, dt, steps, method == "rk4",
        plan.floats, plan.ints, plan.scratch,
        np.ascontiguousarray(robot.lower), np.ascontiguousarray(robot.upper),
        np.ascontiguousarray(robot.velocity_limits), max_err, max_speed,
        rec.q, rec.qdot, rec.r, rec.r_ref, rec.err, rec.w, rec.p, rec.null, rec.k1,
        rec.lim, rec.vel,
    )  # fmt: skip
    rec.t[:k] = np.arange(k) * dt
    rec.k = int(k)
    if progress is not None:
        progress(1.0)
    if code == SK.STOP_NONE:
        return rec.result(meta | {"completed": True})
    t_stop = (k - 1 if code == SK.STOP_TRACKING else k) * dt
    err = float(rec.err[k - 1]) if k > 0 else math.nan
    message = stop_message(int(code), info_w(rec), max_speed, err, max_err)
    meta_f = meta | {"completed": False, "error": message, "t_stop": t_stop}
    raise SimulationError(
        f"simulation stopped at t = {t_stop:.4g} s: {message}", t=t_stop, result=rec.result(meta_f)
    )
