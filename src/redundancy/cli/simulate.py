"""``redundancy simulate``: run a scenario, or any robot along a line or waypoints, with a law."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..control import CONTROLLERS, Controller, Damping, RateLimit, make_controller
from ..errors import InputError, SimulationError
from ..kinematics import tool_pose
from ..models import model_names
from ..progress import ProgressBar
from ..robot import Robot
from ..simulation import (
    METHODS,
    Result,
    get_scenario,
    read_waypoints,
    scenario_names,
    simulate,
    task_line,
)
from ..simulation.scenarios import Scenario
from ..simulation.trajectory import Trajectory
from .common import (
    acceleration_limits_from_args,
    add_acceleration_arguments,
    add_scene_argument,
    add_tree_arguments,
    animation_file,
    obstacles_from_args,
    output_folder,
    parse_floats,
    print_json,
    resolve_model,
)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "simulate",
        help="simulate a named scenario, or any robot (MODEL or --urdf) along a line or waypoints",
        description="Simulate a scenario (see `redundancy scenarios`), or a catalog MODEL or "
        "--urdf arm whose tool follows r*(t) = r(0) + v t (--velocity, one value per task "
        "row) or the waypoints of a CSV file (--waypoints). A name that is both a scenario "
        "and a model means the scenario unless --velocity or --waypoints is given.",
    )
    p.add_argument("target", metavar="SCENARIO|MODEL", nargs="?")
    p.add_argument("--urdf", metavar="PATH", help="simulate the arm of this URDF file")
    p.add_argument("--base", metavar="LINK", help="with --urdf: the chain's base link")
    p.add_argument("--tip", metavar="LINK", help="with --urdf: the chain's tip link")
    add_tree_arguments(p)
    p.add_argument("--task", help="with a robot: planar, position, pose or a list like x,y,rz")
    p.add_argument("--q0", help="with a robot: initial joint values, comma-separated [rad or m]")
    p.add_argument(
        "--velocity",
        action="append",
        help="with a robot: tool velocity, one value per task row [m/s; rad/s = 0]; or "
        "FRAME=VX,VY,VZ[,WX,WY,WZ] (world axes [m/s, rad/s]; without angular rates the "
        "frame's start orientation is held), repeated, to move several frames along their "
        "lines together with tasks and limits (redundancy.tasks: a frame task per frame "
        "with the line's velocity fed forward, joint, velocity and documented acceleration "
        "limits; explicit Euler, --dt default 0.01, --feedback the frames' gain [1/s], "
        "default 10; the JSON adds frames, within_limits and acceleration_limits)",
    )
    p.add_argument(
        "--waypoints",
        metavar="CSV",
        help="with a robot: waypoints file with columns t and the task's rows",
    )
    p.add_argument(
        "--controller",
        help=f"control law (default: the scenario's, or manipulability); one of {', '.join(CONTROLLERS)}",
    )
    p.add_argument("--k1", type=float, help="gain of the null-space term (default: the scenario's)")
    p.add_argument("--dt", type=float, help="integration step [s] (default: the scenario's)")
    p.add_argument("--method", choices=METHODS, help="integrator (default rk4)")
    p.add_argument("--duration", type=float, help="simulated time [s] (default: the scenario's)")
    p.add_argument("--feedback", help="H1 gains of (6.4): one value or one per task component")
    p.add_argument(
        "--damping",
        type=float,
        metavar="SIGMA",
        help="damped least squares below this smallest singular value",
    )
    p.add_argument("--k3", type=float, help="rate limit ||q_dot_0|| <= k3 q_dot_H (paper, sec. 4)")
    p.add_argument(
        "--out", type=output_folder, help="write result.npz, result.csv and plots to this folder"
    )
    p.add_argument(
        "--obstacle",
        action="append",
        metavar="SPEC",
        help="an obstacle whose clearance to the links (--clearance-mode's shapes) is "
        "measured, and kept by the laws that keep clearance (clearance, the qp- laws), "
        "repeatable: sphere:X,Y,Z,R, box:X,Y,Z,SX,SY,SZ[,ROLL,PITCH,YAW], "
        "capsule:X1,Y1,Z1,X2,Y2,Z2,R [m, rad]; with a scenario, added to its obstacles",
    )
    add_scene_argument(p)
    p.add_argument(
        "--clearance-mode",
        choices=("capsules", "fast", "exact"),
        default=None,
        help="the links' shapes for the obstacles' clearance, in the law that keeps it (the "
        "clearance and QP laws) and in the recorded clearance: capsules or its other name "
        "fast (the default: the enclosing capsules, compiled, never above the exact value) "
        "or exact (the URDF's primitives and mesh hulls through coal, slower); a catalog "
        "model's shapes are its capsules",
    )
    add_acceleration_arguments(p)
    p.add_argument("--json", action="store_true", help="print summary and 100 Hz series as JSON")
    p.add_argument(
        "--physics",
        choices=("mujoco",),
        help="run the law on the robot in MuJoCo at torque level (pip install "
        "'redundancy[physics]'): computed torque on the project's M(q), C(q, q_dot) q_dot, g(q)",
    )
    p.add_argument("--kp", help="with --physics: PD gain [1/s^2], one value or one per joint")
    p.add_argument("--kd", help="with --physics: PD gain [1/s], one value or one per joint")
    p.add_argument(
        "--contacts",
        choices=("on", "off"),
        help="with --physics: arm-obstacle contacts (default on; distances are measured either way)",
    )
    p.add_argument(
        "--timestep", type=float, help="with --physics: MuJoCo's step [s] (default 0.001)"
    )
    p.add_argument(
        "--reference",
        choices=("ramp", "hold"),
        help="with --physics: the torque loop's reference within a control tick: ramp (default: "
        "the law's q_dot ramped from the last command across the tick, its change fed "
        "forward) or hold (q_dot held, no feed-forward)",
    )
    p.add_argument(
        "--animate",
        metavar="FILE",
        type=animation_file,
        help="write an animation of the run (.gif, or .mp4 with ffmpeg)",
    )
    p.set_defaults(run=run)


def _series(result: Result) -> dict[str, Any]:
    s = result.sample(100.0)
    return {"t": s.t, "w": s.w, "q": s.q, "qdot": s.qdot, "r": s.r, "r_ref": s.r_ref,
            "tracking_error": s.tracking_error, "criterion": s.criterion, "clearance": s.clearance}  # fmt: skip


_PHYSICS_FLAGS = ("kp", "kd", "contacts", "timestep", "reference")


def _physics_options(args: argparse.Namespace) -> dict[str, Any] | None:
    """The options of simulate_physics from --physics and its flags (None without it)."""
    if args.physics is None:
        given = [f"--{f}" for f in _PHYSICS_FLAGS if getattr(args, f) is not None]
        if given:
            raise InputError(f"{', '.join(given)} go with --physics mujoco")
        return None
    if args.method is not None:
        raise InputError("--physics samples the law once per control tick: --method does not apply")
    opts: dict[str, Any] = {"contacts": args.contacts != "off"}
    for flag in ("kp", "kd"):
        if getattr(args, flag) is not None:
            opts[flag] = parse_floats(getattr(args, flag), f"--{flag}")
    if args.timestep is not None:
        opts["timestep"] = args.timestep
    if args.reference is not None:
        opts["reference"] = args.reference
    return opts


def _run_physics(
    ctrl: Controller,
    trajectory: Trajectory,
    q0: np.ndarray,
    opts: dict[str, Any],
    *,
    duration: float,
    dt: float,
    obstacles: tuple[Any, ...],
    progress: ProgressBar,
    meta: dict[str, Any],
    acceleration_limits: np.ndarray | None,
) -> tuple[Result, dict[str, Any]]:
    from ..physics import simulate_physics  # MuJoCo: only with --physics

    run = simulate_physics(ctrl, trajectory, q0, duration=duration, dt=dt, obstacles=obstacles,
                           progress=progress, meta=meta, acceleration_limits=acceleration_limits,
                           **opts)  # fmt: skip
    return run.result, run.physics


def _write(result: Result, out: Path, robot: Robot, title: str, robot_label: str) -> list[Path]:
    from ..plotting import plot_stroboscopic, plot_time_series  # matplotlib: only when plotting

    out.mkdir(parents=True, exist_ok=True)
    files = [result.save_npz(out / "result.npz"), result.save_csv(out / "result.csv")]
    label = str(result.meta.get("controller"))
    plot_stroboscopic(
        robot, [(label, result)], path=out / "arm.png", suptitle=f"{title}: {robot_label}"
    )
    plot_time_series([(label, result)], path=out / "w.png", title=f"{title}: manipulability")
    return [*files, out / "arm.png", out / "w.png"]


def _robot_mode(args: argparse.Namespace) -> bool:
    """Whether the command names a robot (MODEL or --urdf) rather than a scenario."""
    if args.urdf or args.velocity is not None or args.waypoints is not None:
        return True
    if args.target is None:
        raise InputError(
            f"give a SCENARIO ({', '.join(scenario_names())}), or a MODEL "
            f"({', '.join(model_names())}) or --urdf PATH with --velocity or --waypoints"
        )
    if args.target.strip().lower() in scenario_names():
        return False
    if args.target.strip().lower() in model_names():
        raise InputError(
            f"{args.target!r} is a model: give --velocity (one value per task row) or "
            "--waypoints FILE.csv, and --q0"
        )
    raise InputError(
        f"unknown scenario {args.target!r}; known scenarios: {', '.join(scenario_names())} "
        f"(or a model: {', '.join(model_names())}, with --velocity or --waypoints)"
    )


def _robot_setup(
    args: argparse.Namespace,
    feedback: np.ndarray | None,
    damping: Damping | None,
    rate: RateLimit | None,
    obstacles: tuple[Any, ...],
) -> tuple[Robot, Controller, Trajectory, np.ndarray]:
    """A robot along --velocity or --waypoints: (robot, controller, trajectory, q0); the
    law is given ``obstacles`` (--obstacle, --scene) where the robot has link geometry."""
    args.model = None if args.urdf else args.target
    robot = resolve_model(args)
    if args.q0 is None:
        raise InputError(
            f"give the initial joint values --q0 ({robot.n} values for {robot.name!r})"
        )
    q0 = robot.check_q(parse_floats(args.q0, "--q0"), batch=False)
    if (args.velocity is None) == (args.waypoints is None):
        raise InputError("give either --velocity or --waypoints, not both")
    trajectory: Trajectory
    if args.velocity is not None:
        if args.duration is None:
            raise InputError("--velocity needs --duration [s]")
        trajectory = task_line(robot.task, parse_floats(args.velocity[0], "--velocity"),
                               args.duration)  # fmt: skip
    else:
        trajectory = read_waypoints(args.waypoints, robot.task, tool_pose(robot, q0)[:3, 3])
    name = args.controller or "manipulability"
    # the obstacles go to the law too: the clearance law and the QP laws keep away from
    # them (a law that cannot says so); the others read none
    ctrl = make_controller(name, robot, k1=args.k1, feedback=feedback, damping=damping,
                           rate_limit=rate, q_ref=q0,
                           obstacles=obstacles if robot.geometry else (),
                           clearance_mode=_law_mode(args, name))  # fmt: skip
    return robot, ctrl, trajectory, q0


_NOT_FOR_FRAMES = ("waypoints", "controller", "k1", "damping", "k3", "physics", "kp", "kd",
                   "contacts", "timestep", "reference", "animate", "obstacle", "task",
                   "clearance_mode")  # fmt: skip


def _clearance_mode(args: argparse.Namespace) -> str:
    """``--clearance-mode`` ("capsules" when not given; "fast" is "capsules").

    Raises:
        InputError: exact without coal installed, or exact with --physics (whose run
            records the capsules' clearance).
    """
    from ..geometry.clearance import check_mode

    mode = check_mode(args.clearance_mode or "capsules")
    if mode == "exact":
        if getattr(args, "physics", None) is not None:
            raise InputError("--clearance-mode exact does not apply with --physics (the "
                             "MuJoCo run records the capsules' clearance); use capsules")  # fmt: skip
        from ..geometry.exact import available

        if not available():
            raise InputError("--clearance-mode exact needs coal: pip install "
                             "'redundancy[geometry]' (or use --clearance-mode capsules)")  # fmt: skip
    return mode


def _law_mode(args: argparse.Namespace, name: str) -> str:
    """The clearance mode for law ``name``: --clearance-mode where the law uses clearance
    (the clearance and QP laws), else the default (the others do not take the option)."""
    from ..control import LAWS

    spec = LAWS.get(name.strip().lower())
    takes = spec is not None and spec.takes("clearance_mode")
    return _clearance_mode(args) if takes else "capsules"


def _frame_velocities(args: argparse.Namespace) -> dict[str, np.ndarray] | None:
    """The FRAME=VX,... forms of --velocity (None for the tool's --velocity VX,...)."""
    named = ["=" in v for v in args.velocity or ()]
    if not any(named):
        if len(named) > 1:
            raise InputError("several --velocity need a frame each: FRAME=VX,VY,VZ[,WX,WY,WZ]")
        return None
    if not all(named):
        raise InputError("give every --velocity as FRAME=VX,VY,VZ[,WX,WY,WZ], or one "
                         "--velocity with one value per task row")  # fmt: skip
    out: dict[str, np.ndarray] = {}
    for text in args.velocity:
        name, _, numbers = text.partition("=")
        name = name.strip()
        if name in out:
            raise InputError(f"--velocity names frame {name!r} twice")
        v = parse_floats(numbers, f"--velocity {name}")
        if v.size not in (3, 6):
            raise InputError(f"--velocity {name}= needs VX,VY,VZ or VX,VY,VZ,WX,WY,WZ, "
                             f"got {v.size} numbers")  # fmt: skip
        out[name] = v
    return out


def _run_frames(args: argparse.Namespace, velocities: dict[str, np.ndarray]) -> int:
    """``--velocity FRAME=...`` repeated: every frame along its line (redundancy.tasks)."""
    from ..tasks import follow_frames

    given = [f"--{f.replace('_', '-')}" for f in _NOT_FOR_FRAMES
             if getattr(args, f, None) is not None]  # fmt: skip
    if args.method not in (None, "euler"):
        given.append("--method rk4")
    if given:
        raise InputError(f"{', '.join(given)} {'does' if len(given) == 1 else 'do'} not apply to frame velocities (FRAME=...): "
                         "they are followed with tasks and limits, one solve per step "
                         "(explicit Euler), not a control law")  # fmt: skip
    args.model = None if args.urdf else args.target
    robot = resolve_model(args)
    if args.q0 is None:
        raise InputError(
            f"give the initial joint values --q0 ({robot.n} values for {robot.name!r})"
        )
    q0 = robot.check_q(parse_floats(args.q0, "--q0"), batch=False)
    for name in velocities:
        robot.frame(name)  # the InputError that lists the frames
    if args.duration is None:
        raise InputError("--velocity needs --duration [s]")
    gain = 10.0
    if args.feedback is not None:
        g = parse_floats(args.feedback, "--feedback")
        if g.size != 1:
            raise InputError(f"with frame velocities --feedback is one gain [1/s], got {g.size}")
        gain = float(g[0])
    try:
        run = follow_frames(robot, q0, velocities, args.duration, gain=gain,
                            dt=0.01 if args.dt is None else args.dt, meta={"model": robot.name},
                            acceleration_limits=acceleration_limits_from_args(args, robot)
                            is not None)  # fmt: skip
    except SimulationError as exc:
        if args.out and exc.result is not None:
            out = Path(args.out)
            out.mkdir(parents=True, exist_ok=True)
            path = exc.result.save_npz(out / "result.npz")
            print(f"redundancy: error: {exc} (the run so far is in {path})", file=sys.stderr)
        else:
            print(f"redundancy: error: {exc}", file=sys.stderr)
        return 2
    result = run.result
    files: list[Path] = []
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        files = [result.save_npz(out / "result.npz"), result.save_csv(out / "result.csv")]
    if args.json:
        print_json({"model": robot.name, "summary": result.summary(), "series": _series(result),
                    "frames": run.frames, "within_limits": run.within_limits,
                    "acceleration_limits": run.acceleration_limits})  # fmt: skip
        return 0
    s = result.summary()
    print(f"model         {robot.name} ({robot.n} joints)")
    print(f"controller    tasks (frame tasks and limits), euler, dt = {result.meta['dt']:g} s, "
          f"acceleration limits {'on' if run.acceleration_limits else 'none documented'}")  # fmt: skip
    for name, f in run.frames.items():
        print(f"{name}: position error max {f['position_error']['max']:.3g} m "
              f"(final {f['position_error']['final']:.3g}), rotation error max "
              f"{f['rotation_error']['max']:.3g} rad")  # fmt: skip
    print(f"w             {s['w_initial']:.4g} -> {s['w_final']:.4g} (min {s['w_min']:.4g})")
    print(f"within limits {run.within_limits}")
    print(f"q final       [{', '.join(f'{v:.4f}' for v in s['q_final'])}]")
    if files:
        print("wrote " + ", ".join(str(f) for f in files))
    return 0


def run(args: argparse.Namespace) -> int:
    velocities = _frame_velocities(args)
    if velocities is not None:
        return _run_frames(args, velocities)
    feedback = parse_floats(args.feedback, "--feedback") if args.feedback else None
    damping = Damping(threshold=args.damping) if args.damping is not None else None
    rate = RateLimit(k3=args.k3) if args.k3 is not None else None
    sc: Scenario | None = None
    extra = tuple(obstacles_from_args(args))
    if _robot_mode(args):
        robot, ctrl, trajectory, q0 = _robot_setup(args, feedback, damping, rate, extra)
        title = robot.name
    else:
        for flag in ("urdf", "base", "tip", "task", "q0"):
            if getattr(args, flag) is not None:
                also = args.target.strip().lower() in model_names()
                raise InputError(
                    f"--{flag} goes with a MODEL or --urdf, not with a scenario"
                    + (f" ({args.target!r} is also a model: give --velocity or --waypoints "
                       "to simulate it as one)" if also else "")
                )  # fmt: skip
        sc = get_scenario(args.target)
        robot, title = sc.robot(), sc.name
    if extra and not robot.geometry:
        raise InputError(f"model {robot.name!r} has no link geometry to measure --obstacle by")
    if sc is not None and extra:
        sc = replace(sc, obstacles=(*sc.obstacles, *extra))
    physics_opts = _physics_options(args)
    cmode = _clearance_mode(args)  # checked here for every run (--physics refuses exact)
    accel = acceleration_limits_from_args(args, robot)
    physics: dict[str, Any] | None = None
    bar = ProgressBar(f"simulate {title}")
    try:
        if physics_opts is not None:
            dt = 0.01 if args.dt is None else args.dt
            if sc is None:
                result, physics = _run_physics(ctrl, trajectory, q0, physics_opts,
                                               duration=args.duration, dt=dt, obstacles=extra,
                                               progress=bar, meta={"model": robot.name},
                                               acceleration_limits=accel)  # fmt: skip
            else:
                law = sc.controller(args.controller, k1=args.k1, feedback=feedback,
                                    damping=damping, rate_limit=rate,
                                    clearance_mode=_law_mode(args, args.controller
                                                             or sc.default_controller))  # fmt: skip
                result, physics = _run_physics(
                    law, sc.trajectory, np.asarray(sc.q0), physics_opts,
                    duration=sc.duration if args.duration is None else args.duration,
                    dt=sc.dt if args.dt is None else args.dt, obstacles=sc.obstacles,
                    progress=bar, meta={"scenario": sc.name}, acceleration_limits=accel,
                )  # fmt: skip
        elif sc is None:
            result = simulate(ctrl, trajectory, q0, duration=args.duration, obstacles=extra,
                              dt=0.01 if args.dt is None else args.dt, method=args.method or "rk4",
                              progress=bar, meta={"model": robot.name},
                              acceleration_limits=accel, clearance_mode=cmode)  # fmt: skip
        else:
            result = sc.run(args.controller, k1=args.k1, feedback=feedback, damping=damping,
                            rate_limit=rate, dt=args.dt, method=args.method or "rk4",
                            duration=args.duration, progress=bar,
                            acceleration_limits=accel, clearance_mode=cmode)  # fmt: skip
    except SimulationError as exc:
        if args.out and exc.result is not None:
            files = _write(exc.result, Path(args.out), robot, title, "stopped early")
            print(f"redundancy: error: {exc} (the run so far is in {files[0]})", file=sys.stderr)
        else:
            print(f"redundancy: error: {exc}", file=sys.stderr)
        return 2
    label = str(result.meta.get("controller"))
    files = _write(result, Path(args.out), robot, title, label) if args.out else []
    if args.animate:
        from ..plotting.animation import animate

        obstacles = sc.obstacles if sc is not None else extra
        files.append(animate(robot, result, args.animate, obstacles=obstacles))
    head = {"scenario": sc.name} if sc is not None else {"model": robot.name}
    if args.json:
        series = _series(result)
        out: dict[str, Any] = {**head, "summary": result.summary(), "series": series,
                               "acceleration_limits": accel is not None}  # fmt: skip
        if physics is not None:
            series["true_q"] = series["q"]
            series["true_tool_error"] = series["tracking_error"]
            out["physics"] = physics
        print_json(out)
        return 0
    s = result.summary()
    if sc is not None:
        print(f"scenario      {sc.name} ({sc.description})")
    else:
        print(f"model         {robot.name} ({robot.n} joints, task {robot.task.name})")
    print(f"controller    {s['controller']}, {result.meta['method']}, dt = {result.meta['dt']:g} s")
    print(f"w             {s['w_initial']:.4g} -> {s['w_final']:.4g} (min {s['w_min']:.4g}, "
          f"max {s['w_max']:.4g})")  # fmt: skip
    print(f"tracking      max error {s['max_tracking_error']:.3g} m")
    if accel is not None:
        print("acceleration  every step bounded by the joints' acceleration limits, from rest")
    print(f"q final       [{', '.join(f'{v:.4f}' for v in s['q_final'])}]")
    print(
        f"limits        joint limit hit: {s['limit_hit']}, rate limit hit: {s['velocity_limit_hit']}"
    )
    if s["min_clearance"] is not None:
        hit = s["collision"]
        print(f"clearance     min {s['min_clearance']:.4g} m ({s['clearance_mode']} geometry); "
              + ("no contact" if hit is None else
                 f"first contact {hit['t']:.3f} s: {hit['link']} in {hit['obstacle']}"))  # fmt: skip
    if physics is not None:
        dist = ", ".join(f"{k} {v:.4g} m" for k, v in physics["min_distance"].items()) or "none"
        contact = physics["first_contact"]
        print(f"physics       MuJoCo, step {physics['timestep']:g} s, reference {physics['reference']}; "
              f"true minimum distance: {dist}; "
              f"first contact: {'none' if contact is None else f'{contact:.3f} s'}")  # fmt: skip
        peak = physics["peak_torque_ratio"]
        print(f"torque        peak |tau|/effort {'n/a' if peak is None else f'{peak:.3g}'}"
              + (f", clipped in {physics['torque_clipped_steps']} steps" if physics["torque_clipped"]
                 else ", never clipped")
              + f"; velocity overshoot {100 * physics['velocity_overshoot']:.3g}% (true peak "
              f"{physics['velocity_peak']:.4g} of the limit, commanded "
              f"{physics['commanded_velocity_peak']:.4g})")  # fmt: skip
    if files:
        print("wrote " + ", ".join(str(f) for f in files))
    return 0
