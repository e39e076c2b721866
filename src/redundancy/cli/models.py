"""``redundancy models``: list the catalog, or the joints and frames of one robot."""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import InputError
from ..models import CATALOG, get_model
from ..robot import Robot
from .common import add_tree_arguments, print_json, resolve_model


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "models", help="list the built-in robot models, or one robot's joints and frames"
    )
    p.add_argument(
        "model",
        metavar="MODEL",
        nargs="?",
        help="a catalog model: list its joints (q order) and frames",
    )
    p.add_argument("--urdf", metavar="PATH", help="list the joints and frames of a URDF robot")
    p.add_argument("--base", metavar="LINK", help="with --urdf: the robot's base link")
    p.add_argument("--tip", metavar="LINK", help="with --urdf: one tip link (a chain)")
    add_tree_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=run)


def describe_robot(robot: Robot) -> dict[str, Any]:
    """The robot's joints in q order (with parents and limits), frames and tool frames."""
    joints = [
        {
            "name": j.name,
            "type": j.type.value,
            "parent": None if p < 0 else robot.joints[p].name,
            "lower": j.lower,
            "upper": j.upper,
            "velocity_limit": j.velocity_limit,
            "effort_limit": j.effort_limit,
        }
        for j, p in zip(robot.joints, robot.parents, strict=True)
    ]
    return {
        "model": robot.name,
        "n": robot.n,
        "serial": robot.is_serial,
        "task": robot.task.name,
        "joints": joints,
        "frames": list(robot.frame_names),
        "tips": list(robot.tips),
        "source": robot.source,
    }


def run(args: argparse.Namespace) -> int:
    if args.urdf or args.model:
        args.task = None
        robot = resolve_model(args)
        d = describe_robot(robot)
        if args.json:
            print_json(d)
            return 0
        print(f"{robot.describe()}")
        print(f"{'#':>3}  {'joint':<28} {'type':<9} {'parent':<28} limits")
        for k, j in enumerate(d["joints"]):
            print(f"{k:>3}  {j['name']:<28} {j['type']:<9} {j['parent'] or '(base)':<28} "
                  f"[{j['lower']:.4g}, {j['upper']:.4g}]")  # fmt: skip
        print(f"frames ({len(d['frames'])}): {', '.join(d['frames'])}")
        print(f"tips: {', '.join(d['tips'])}")
        return 0
    if args.base or args.tip or args.tips or args.mobile_base:
        raise InputError("--base, --tip, --tips and --mobile-base go with MODEL or --urdf")
    rows: list[dict[str, str | int]] = []
    for name in CATALOG:
        robot = get_model(name)
        rows.append(
            {
                "name": name,
                "joints": robot.n,
                "task": robot.task.name,
                "m": robot.m,
                "source": robot.source,
            }
        )
    if args.json:
        print_json({"models": rows})
        return 0
    width = max(len(str(r["name"])) for r in rows)
    print(f"{'name':<{width}}  joints  task      source")
    for r in rows:
        print(f"{r['name']:<{width}}  {r['joints']:>6}  {r['task']:<8}  {r['source']}")
    return 0
