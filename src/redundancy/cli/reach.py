"""``redundancy reach``: servo a robot's tool to a goal under a law (control.reach)."""

from __future__ import annotations

import argparse

from ..control import CONTROLLERS, ReachSettings, goal_pose, make_controller, reach
from ..control.reach import LIMIT_CHECKS
from ..errors import InputError
from .common import add_model_argument, fmt, parse_floats, print_json, resolve_model

DEFAULT_LAW = "qp-manipulability"


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    defaults = ReachSettings()
    p = sub.add_parser(
        "reach",
        help="servo the tool to a goal position (and orientation) under a control law",
        description="Servo the tool from --q0 to --goal X,Y,Z[,ROLL,PITCH,YAW] (base frame, "
        "[m] and [rad]; without angles the start's orientation is held), with the reaching "
        "benchmark's servo (Haviland & Corke 2020) and arrival rule.",
    )
    add_model_argument(p)
    p.add_argument("--q0", required=True, help="start joint values, comma-separated [rad or m]")
    p.add_argument("--goal", required=True, help="X,Y,Z[,ROLL,PITCH,YAW] [m, rad]")
    p.add_argument(
        "--controller",
        default=DEFAULT_LAW,
        help=f"control law (default {DEFAULT_LAW}); one of {', '.join(CONTROLLERS)}",
    )
    p.add_argument("--gain", type=float, default=defaults.gain, help="servo gain [1/s]")
    p.add_argument(
        "--threshold",
        type=float,
        default=defaults.threshold,
        help=f"arrival: sum |e| [m + rad] below this (default {defaults.threshold:g}, the "
        "benchmark's, so an arrived tool may be ~0.1 m off; for a close reach give a small "
        "threshold and more --max-steps)",
    )
    p.add_argument("--dt", type=float, default=defaults.dt, help="Euler step [s]")
    p.add_argument("--max-steps", type=int, default=defaults.max_steps, help="steps before a miss")
    p.add_argument(
        "--limit-check",
        choices=LIMIT_CHECKS,
        default=defaults.limit_check,
        help="joints whose limits fail a run: all, or published (1 to n-2, as the original code)",
    )
    p.add_argument("--json", action="store_true", help="print the outcome as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    robot = resolve_model(args)
    q0 = robot.check_q(parse_floats(args.q0, "--q0"), batch=False)
    g = parse_floats(args.goal, "--goal")
    if g.size not in (3, 6):
        raise InputError(f"--goal needs X,Y,Z or X,Y,Z,ROLL,PITCH,YAW, got {g.size} numbers")
    goal = goal_pose(robot, q0, g[:3], g[3:] if g.size == 6 else None)
    settings = ReachSettings(gain=args.gain, threshold=args.threshold, dt=args.dt,
                             max_steps=args.max_steps, limit_check=args.limit_check)  # fmt: skip
    # as in `simulate`: the reference-posture law holds the start posture
    ctrl = make_controller(args.controller, robot, q_ref=q0)
    res = reach(ctrl, q0, goal, settings)
    if args.json:
        print_json({"model": robot.name, "controller": ctrl.name, **res.as_dict()})
        return 0
    print(f"model           {robot.name} ({robot.n} joints, task {robot.task.name})")
    print(f"controller      {ctrl.name}")
    print(f"outcome         {res.outcome} after {res.steps} steps ({res.steps * settings.dt:g} s; "
          f"arrival: sum |e| < {settings.threshold:g}, see --threshold)")  # fmt: skip
    print(f"position error  {res.position_error:.4g} m")
    print(f"rotation error  {res.rotation_error:.4g} rad")
    print(f"w               {res.w[0]:.4g} -> {res.w_final:.4g}")
    print(f"within limits   {res.within_limits}")
    print(f"q final         {fmt(res.q_final)}")
    return 0
