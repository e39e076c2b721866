"""``redundancy analyze``: manipulability of one posture (section 2)."""

from __future__ import annotations

import argparse

from ..analysis import analyze
from .common import add_model_argument, fmt, joint_values, print_json, resolve_model


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("analyze", help="manipulability, ellipsoid and gradient of one posture")
    add_model_argument(p)
    p.add_argument("--q", required=True, help="joint values, comma-separated [rad or m]")
    p.add_argument("--deg", action="store_true", help="revolute joint values are in degrees")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    robot = resolve_model(args)
    a = analyze(robot, joint_values(robot, args.q, args.deg))
    if args.json:
        print_json(
            {
                "model": robot.name,
                "task": robot.task.name,
                "q": a.q,
                "w": a.w,
                "singular_values": a.singular_values,
                "ellipsoid_axes": a.axes,
                "ellipsoid_volume": a.volume,
                "condition_number": a.condition_number,
                "sigma_min": a.sigma_min,
                "gradient": a.gradient,
                "end_point": a.center,
            }
        )
        return 0
    print(f"model       {robot.name} (n = {robot.n}, task {robot.task.name}, m = {robot.m})")
    print(f"q [rad/m]   {fmt(a.q)}")
    print(f"w           {a.w:.6g}")
    print(f"sigma       {fmt(a.singular_values)}")
    print(f"cond        {a.condition_number:.6g}")
    print(f"volume      {a.volume:.6g}  (d_m w, m = {robot.m})")
    for i, axis in enumerate(a.axes, start=1):
        print(f"axis {i:<6} {fmt(axis)}  (sigma_{i} u_{i})")
    print(f"dw/dq       {fmt(a.gradient)}")
    return 0
