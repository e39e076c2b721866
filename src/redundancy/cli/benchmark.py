"""``redundancy benchmark reaching``: controllers on thousands of random reaching tasks."""

from __future__ import annotations

import argparse
import sys

from ..progress import ProgressBar
from ..reaching import LAWS, Protocol, reaching_benchmark
from ..reaching.two_hands import TWO_HAND_LAWS, TWO_HAND_ROBOTS
from .common import output_folder, print_json


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("benchmark", help="controller benchmarks")
    kinds = p.add_subparsers(dest="kind", metavar="KIND", required=True)
    r = kinds.add_parser("reaching", help="random reaching tasks (Haviland & Corke 2020)")
    r.add_argument(
        "--robot", default="panda",
        help="catalog model (default panda); tiago_dual runs the two-hand protocol "
        "(needs example-robot-data)",
    )  # fmt: skip
    r.add_argument("--trials", type=int, default=2000, help="number of trials (default 2000)")
    r.add_argument("--seed", type=int, default=0, help="seed of the trials (default 0)")
    r.add_argument(
        "--controllers",
        help=f"comma list from: {', '.join(LAWS)}; on tiago_dual from: {', '.join(TWO_HAND_LAWS)}",
    )
    r.add_argument(
        "--limit-check", choices=("all", "published"), default="all",
        help="joints whose limits count for 'failed': all (default) or published "
        "(joints 1 to n-2, as the original code checks them)",
    )  # fmt: skip
    r.add_argument(
        "--peers",
        help="comma list of peer libraries to run on the same trials: mink, pink, placo "
        "(the 'peers' extra; one not installed is skipped with a note)",
    )
    r.add_argument(
        "--acceleration-limits",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="step every law under the robot's joint acceleration limits (the panda's, "
        "libfranka's); off by default: the published protocol has none",
    )
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.add_argument("--out", type=output_folder, help="write trials.csv and w.png to this folder")
    r.add_argument(
        "--scheduler", help="address of a Dask distributed scheduler to run the trials on"
    )
    r.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    names = (
        [c.strip() for c in args.controllers.split(",") if c.strip()] if args.controllers else None
    )
    peers: list[str] = []
    if args.peers:
        from ..reaching.peers import PEERS, available, check_names
        from ..reaching.peers.two_hands import TWO_HAND_PEERS

        for p in check_names([c.strip() for c in args.peers.split(",") if c.strip()]):
            if args.robot in TWO_HAND_ROBOTS and p not in TWO_HAND_PEERS:
                print(f"redundancy: note: peer {p} skipped: it has no two-hand adapter "
                      f"(two-hand peers: {', '.join(TWO_HAND_PEERS)})", file=sys.stderr)  # fmt: skip
            elif available(p):
                peers.append(p)
            else:
                print(f"redundancy: note: peer {p} skipped: {PEERS[p].distribution} is not "
                      "installed (pip install 'redundancy[peers]')", file=sys.stderr)  # fmt: skip
    bar = ProgressBar(f"reaching x {args.trials}")
    protocol = Protocol(limit_check=args.limit_check, acceleration_limits=args.acceleration_limits)
    result = reaching_benchmark(args.robot, args.trials, args.seed, names, protocol, progress=bar,
                                scheduler=args.scheduler, peers=peers)  # fmt: skip
    files = result.write(args.out) if args.out else []
    if args.json:
        print_json(result.as_json())
        return 0
    print(f"robot {result.robot}, {args.trials} trials of seed {args.seed}, limit check "
          f"{args.limit_check}{', acceleration limits on' if args.acceleration_limits else ''}; "
          f"mean and final w over the {int(result.all_arrived.sum())} trials "
          f"every controller arrived in")  # fmt: skip
    print(result.table())
    print(f"best of this project's laws: {result.best or 'none in this run'}")
    if result.paired is not None:
        print(result.paired_line())
    for pp in (result.paired_peers or {}).values():
        print(result.paired_line(pp))
    if files:
        print("wrote " + ", ".join(str(f) for f in files))
    return 0
