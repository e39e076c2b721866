"""``redundancy scenarios``: list the named scenarios."""

from __future__ import annotations

import argparse

from ..control import CONTROLLERS
from ..simulation import SCENARIOS
from .common import print_json


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("scenarios", help="list the named simulation scenarios")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    rows = [
        {"name": s.name, "model": s.model, "duration": s.duration, "controller": s.default_controller,
         "k1": s.k1, "description": s.description, "source": s.source}
        for s in SCENARIOS.values()
    ]  # fmt: skip
    if args.json:
        print_json({"scenarios": rows, "controllers": dict(CONTROLLERS)})
        return 0
    for r in rows:
        print(f"{r['name']}: {r['description']}")
        print(f"    model {r['model']}, {r['duration']:g} s, default controller {r['controller']} "
              f"(k1 = {r['k1']:g}); {r['source']}")  # fmt: skip
    print("\ncontrollers:")
    for name, text in CONTROLLERS.items():
        print(f"    {name:<18} {text}")
    return 0
