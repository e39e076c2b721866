"""``redundancy reach``: servo a robot's tool to a goal under a law (control.reach)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from ..control import CONTROLLERS, LAWS, ReachSettings, goal_pose, make_controller, reach
from ..control.reach import LIMIT_CHECKS
from ..errors import InputError
from ..transforms import from_rpy
from .common import (
    acceleration_limits_from_args,
    add_acceleration_arguments,
    add_model_argument,
    add_obstacle_arguments,
    clearance_mode,
    fmt,
    obstacles_from_args,
    parse_floats,
    print_json,
    resolve_model,
)

if TYPE_CHECKING:
    from ..robot import Robot

DEFAULT_LAW = "qp-manipulability"
_T = TypeVar("_T")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "reach",
        help="servo the tool to a goal position (and orientation) under a control law",
        description="Servo the tool from --q0 to --goal X,Y,Z[,ROLL,PITCH,YAW] (base frame, "
        "[m] and [rad]; without angles the start's orientation is held), with the reaching "
        "benchmark's servo (Haviland & Corke 2020) and arrival rule.",
    )
    add_model_argument(p)
    p.add_argument("--q0", required=True, help="start joint values, comma-separated [rad or m]")
    p.add_argument(
        "--goal",
        required=True,
        action="append",
        help="X,Y,Z[,ROLL,PITCH,YAW] [m, rad] for the tool; or FRAME=X,Y,Z[,ROLL,PITCH,YAW] "
        "(world frame), repeated, to move several frames together with tasks and limits "
        "(redundancy.tasks: frame tasks, joint, velocity and documented acceleration limits; "
        "defaults --gain 2, --dt 0.01, --threshold 0.001 on position + rotation error, "
        "--max-steps 1000)",
    )
    p.add_argument(
        "--controller",
        default=None,
        help=f"control law (default {DEFAULT_LAW}); one of {', '.join(CONTROLLERS)}",
    )
    p.add_argument("--gain", type=float, default=None, help="servo gain [1/s]")
    p.add_argument(
        "--threshold",
        type=float,
        default=None,
        help=f"arrival: sum |e| [m + rad] below this (default {ReachSettings().threshold:g}, the "
        "benchmark's, so an arrived tool may be ~0.1 m off; for a close reach give a small "
        "threshold and more --max-steps)",
    )
    p.add_argument("--dt", type=float, default=None, help="Euler step [s]")
    p.add_argument("--max-steps", type=int, default=None, help="steps before a miss")
    p.add_argument(
        "--limit-check",
        choices=LIMIT_CHECKS,
        default=None,
        help="joints whose limits fail a run: all, or published (1 to n-2, as the original code)",
    )
    add_obstacle_arguments(p)
    p.add_argument(
        "--d-safe",
        type=float,
        default=None,
        help="with frame goals and obstacles: the clearance [m] the links stop at (default "
        "0.02; an ObstacleLimit); a law's reach passes the obstacles to the law (the "
        "clearance and QP laws avoid them, in capsules unless --clearance-mode is given) "
        "and reports the smallest clearance on its path",
    )
    add_acceleration_arguments(p)
    p.add_argument("--json", action="store_true", help="print the outcome as JSON")
    p.set_defaults(run=run)


def _obstacles(args: argparse.Namespace, robot: Robot) -> tuple[list[Any], str]:
    """``--scene`` and ``--obstacle``'s obstacles and the clearance mode (capsules for a
    model whose shapes are its capsules)."""
    obstacles = obstacles_from_args(args)
    if not obstacles:
        if args.d_safe is not None:
            raise InputError("--d-safe goes with --obstacle or --scene")
        return [], "capsules"
    if not robot.geometry:
        raise InputError(f"model {robot.name!r} has no link geometry to keep clear of "
                         "--obstacle (a URDF's collision elements, or a catalog model)")  # fmt: skip
    mode = clearance_mode(args)
    if all(g.exact is None for g in robot.geometry):
        mode = "capsules"
    return obstacles, mode


def _path_clearance(robot: Robot, path: np.ndarray, obstacles: list[Any], mode: str
                    ) -> dict[str, Any]:  # fmt: skip
    """The smallest clearance [m] over a path's postures, with its link and obstacle."""
    from ..geometry.clearance import clearance

    best = None
    for q in np.asarray(path):
        c = clearance(robot, q, obstacles, mode)
        if c is not None and (best is None or c.distance < best.distance):
            best = c
    assert best is not None  # geometry and obstacles are both present
    return {"clearance": best.distance, "nearest_link": best.link,
            "nearest_obstacle": best.obstacle, "clearance_mode": mode}  # fmt: skip


def _law_mode(args: argparse.Namespace, robot: Robot, obstacles: list[Any]) -> str:
    """The clearance mode of a law's reach: --clearance-mode where given and the law
    uses clearance (the clearance and QP laws), else capsules (the laws' default; the
    path's clearance is still measured in --clearance-mode's shapes); capsules for a
    model whose shapes are its capsules (a catalog model), as the path's clearance."""
    given = getattr(args, "clearance_mode", None)
    spec = LAWS.get(str(args.controller).strip().lower())
    if given is None or not obstacles or spec is None or not spec.takes("clearance_mode"):
        return "capsules"
    if all(g.exact is None for g in robot.geometry):
        return "capsules"
    return clearance_mode(args)


def _given(value: _T | None, default: _T) -> _T:
    return default if value is None else value


def run(args: argparse.Namespace) -> int:
    robot = resolve_model(args)
    q0 = robot.check_q(parse_floats(args.q0, "--q0"), batch=False)
    obstacles, mode = _obstacles(args, robot)
    named = ["=" in g for g in args.goal]
    if any(named):
        if not all(named):
            raise InputError(
                "give every --goal as FRAME=X,Y,Z[,R,P,Y], or one --goal X,Y,Z[,R,P,Y]"
            )
        return _run_frames(args, robot, q0, obstacles, mode)
    if len(args.goal) != 1:
        raise InputError("several --goal need a frame each: FRAME=X,Y,Z[,R,P,Y]")
    if args.d_safe is not None:
        raise InputError("--d-safe goes with frame goals (FRAME=...): a law keeps its own "
                         "clearance margin")  # fmt: skip
    defaults = ReachSettings()
    args.controller = _given(args.controller, DEFAULT_LAW)
    args.gain = _given(args.gain, defaults.gain)
    args.threshold = _given(args.threshold, defaults.threshold)
    args.dt = _given(args.dt, defaults.dt)
    args.max_steps = _given(args.max_steps, defaults.max_steps)
    args.limit_check = _given(args.limit_check, defaults.limit_check)
    g = parse_floats(args.goal[0], "--goal")
    if g.size not in (3, 6):
        raise InputError(f"--goal needs X,Y,Z or X,Y,Z,ROLL,PITCH,YAW, got {g.size} numbers")
    goal = goal_pose(robot, q0, g[:3], g[3:] if g.size == 6 else None)
    accel = acceleration_limits_from_args(args, robot)
    settings = ReachSettings(gain=args.gain, threshold=args.threshold, dt=args.dt,
                             max_steps=args.max_steps, limit_check=args.limit_check,
                             acceleration_limits=None if accel is None else tuple(accel))  # fmt: skip
    # as in `simulate`: the reference-posture law holds the start posture
    law_mode = _law_mode(args, robot, obstacles)
    ctrl = make_controller(args.controller, robot, q_ref=q0, obstacles=obstacles,
                           clearance_mode=law_mode)  # fmt: skip
    res = reach(ctrl, q0, goal, settings)
    clr = _path_clearance(robot, res.path, obstacles, mode) if obstacles else {}
    if obstacles and LAWS[ctrl.name].takes("clearance_mode"):
        clr["law_clearance_mode"] = law_mode
    if args.json:
        print_json({"model": robot.name, "controller": ctrl.name, **res.as_dict(), **clr})
        return 0
    print(f"model           {robot.name} ({robot.n} joints, task {robot.task.name})")
    print(f"controller      {ctrl.name}")
    print(f"outcome         {res.outcome} after {res.steps} steps ({res.steps * settings.dt:g} s; "
          f"arrival: sum |e| < {settings.threshold:g}, see --threshold)")  # fmt: skip
    print(f"position error  {res.position_error:.4g} m")
    print(f"rotation error  {res.rotation_error:.4g} rad")
    print(f"w               {res.w[0]:.4g} -> {res.w_final:.4g}")
    print(f"within limits   {res.within_limits}")
    _print_clearance(clr)
    bounded = "bounded by the joints' limits" if res.acceleration_limits else "not bounded"
    print(f"acceleration    {bounded}")
    print(f"q final         {fmt(res.q_final)}")
    return 0


def _print_clearance(clr: dict[str, Any]) -> None:
    if clr:
        d = clr["clearance"]
        print(f"clearance       {d:.6g} m{' (penetration)' if d < 0 else ''}, smallest on the "
              f"path: {clr['nearest_link']} to {clr['nearest_obstacle']} "
              f"({clr['clearance_mode']} geometry)")  # fmt: skip


def _run_frames(args: argparse.Namespace, robot: Robot, q0: np.ndarray,
                obstacles: list[Any], mode: str) -> int:  # fmt: skip
    """``--goal FRAME=...`` repeated: every frame's goal at once (redundancy.tasks)."""
    from ..kinematics.tree import frame_pose
    from ..tasks import reach_frames

    accel = acceleration_limits_from_args(args, robot) is not None  # refuses a flag it can't honour
    for flag, value in (("--controller", args.controller), ("--limit-check", args.limit_check)):
        if value is not None:
            raise InputError(f"{flag} does not apply to frame goals (FRAME=...): they are "
                             "solved with tasks and limits, not a control law")  # fmt: skip
    goals: dict[str, np.ndarray] = {}
    for text in args.goal:
        name, _, numbers = text.partition("=")
        name = name.strip()
        if name in goals:
            raise InputError(f"--goal names frame {name!r} twice")
        robot.frame(name)  # the InputError that lists the frames
        g = parse_floats(numbers, f"--goal {name}")
        if g.size not in (3, 6):
            raise InputError(f"--goal {name}= needs X,Y,Z or X,Y,Z,ROLL,PITCH,YAW, "
                             f"got {g.size} numbers")  # fmt: skip
        T = frame_pose(robot, q0, name).copy() if g.size == 3 else from_rpy(g[:3], g[3:])
        T[:3, 3] = g[:3]
        goals[name] = T
    res = reach_frames(robot, q0, goals, gain=_given(args.gain, 2.0), dt=_given(args.dt, 0.01),
                       threshold=_given(args.threshold, 1e-3),
                       max_steps=_given(args.max_steps, 1000), obstacles=obstacles,
                       clearance_mode=mode, d_safe=_given(args.d_safe, 0.02),
                       acceleration_limits=accel)  # fmt: skip
    if args.json:
        print_json({"model": robot.name, "controller": "tasks", **res.as_dict()})
        return 0
    print(f"model           {robot.name} ({robot.n} joints)")
    print(f"outcome         {'arrived' if res.arrived else 'missed'} after {res.steps} steps")
    for name, f in res.frames.items():
        print(f"{name}: position error {f['position_error']:.4g} m, rotation error "
              f"{f['rotation_error']:.4g} rad, arrived {f['arrived']}")  # fmt: skip
    print(f"within limits   {res.within_limits}")
    _print_clearance(res.clearance or {})
    print(f"q final         {fmt(res.q_final)}")
    return 0
