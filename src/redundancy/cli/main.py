"""Entry point of the ``redundancy`` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import RedundancyError
from . import (
    analyze,
    benchmark,
    models,
    reach,
    reproduce,
    scenarios,
    self_motion,
    simulate,
    view,
    workspace,
)

COMMANDS = (
    models,
    analyze,
    self_motion,
    scenarios,
    simulate,
    reach,
    reproduce,
    benchmark,
    workspace,
    view,
)

# Options whose values are number lists that may start with a minus sign
# ("--q -0.5,1.2"), which argparse would otherwise take for an option.
VALUE_LIST_OPTIONS = ("--q", "--position", "--q0", "--goal", "--velocity")


def _glue_negative_values(argv: Sequence[str]) -> list[str]:
    out: list[str] = []
    it = iter(range(len(argv)))
    for i in it:
        tok = argv[i]
        if tok in VALUE_LIST_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            nxt = argv[i + 1]
            if len(nxt) > 1 and (nxt[1].isdigit() or nxt[1] == "."):
                out.append(f"{tok}={nxt}")
                next(it, None)
                continue
        out.append(tok)
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="redundancy",
        description="Analysis and control of redundant manipulators (Yoshikawa 1984).",
    )
    parser.add_argument("--version", action="version", version=f"redundancy {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        command.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(_glue_negative_values(sys.argv[1:] if argv is None else argv))
    try:
        return int(args.run(args))
    except RedundancyError as exc:
        print(f"redundancy: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("redundancy: error: out of memory: ask for less work (a coarser grid, fewer "
              "samples or steps)", file=sys.stderr)  # fmt: skip
        return 2
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("redundancy: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
