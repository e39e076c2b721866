"""``redundancy reproduce``: the paper's figures and a table of its numbers beside ours."""

from __future__ import annotations

import argparse
import sys

from ..reproduction import reproduce
from .common import output_folder, print_json


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("reproduce", help="reproduce the paper's figures and numbers")
    p.add_argument(
        "--out",
        type=output_folder,
        default="reproduction",
        help="output folder (default: ./reproduction)",
    )
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument(
        "--physics",
        action="store_true",
        help="add Figure 8 run in MuJoCo at torque level (pip install 'redundancy[physics]')",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    def progress(name: str) -> None:
        print(f"reproducing {name} ...", file=sys.stderr, flush=True)

    if args.physics:
        from ..physics import require_mujoco

        require_mujoco()  # one line naming the extra, before any work
    result = reproduce(args.out, progress=progress, physics=args.physics)
    if args.json:
        print_json(result.as_json())
    else:
        print(result.as_markdown())
        print()
        print("wrote " + ", ".join(str(f) for f in result.files))
    return 0 if result.all_agree else 1
