"""``redundancy models``: list the catalog."""

from __future__ import annotations

import argparse

from ..models import CATALOG, get_model
from .common import print_json


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("models", help="list the built-in robot models")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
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
