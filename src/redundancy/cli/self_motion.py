"""``redundancy self-motion``: the range of w over every posture of one end point."""

from __future__ import annotations

import argparse

import numpy as np

from ..analysis import self_motion
from .common import add_model_argument, fmt, parse_floats, print_json, resolve_model


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("self-motion", help="range of w over the self-motion of an end point")
    add_model_argument(p)
    p.add_argument("--position", required=True, help="end-point position, comma-separated [m]")
    p.add_argument("--step", type=float, default=0.01, help="joint-space sample spacing [rad]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    robot = resolve_model(args)
    sm = self_motion(robot, parse_floats(args.position, "--position"), step=args.step)
    revolute = robot.revolute
    if args.json:
        print_json(
            {
                "model": robot.name,
                "position": sm.position,
                "w_min": sm.w_min,
                "w_max": sm.w_max,
                "q_best": sm.q_best,
                "q_worst": sm.q_worst,
                "q_best_deg": np.where(revolute, np.degrees(sm.q_best), sm.q_best),
                "branches": [
                    {
                        "samples": len(b.w),
                        "closed": b.closed,
                        "w_min": float(b.w.min()),
                        "w_max": float(b.w.max()),
                    }
                    for b in sm.branches
                ],
            }
        )
        return 0
    print(f"model     {robot.name}, end point {fmt(sm.position)} m")
    kinds = ", ".join("closed" if b.closed else "arc" for b in sm.branches)
    print(f"branches  {len(sm.branches)} ({kinds})")
    print(f"w range   {sm.w_min:.6g} .. {sm.w_max:.6g}")
    print(f"q best    {fmt(sm.q_best)} rad = {fmt(np.degrees(sm.q_best), 5)} deg")
    print(f"q worst   {fmt(sm.q_worst)} rad")
    return 0
