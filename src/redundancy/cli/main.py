"""Entry point of the ``redundancy`` command.

The one boundary between the command line and the library: whatever a command
raises ends here as exactly one line on stderr.

* bad input (a usage error, or any :class:`~redundancy.errors.RedundancyError`,
  or a file the system refuses): ``redundancy: error: ...``, exit status 2;
* a bug (any other exception): ``redundancy: internal error: <Type>: ...`` with a
  hint that ``--debug`` shows the traceback, exit status 1.

A command that writes an ``--out`` folder holds a lock on it for the whole run
(:func:`~redundancy.outdir.folder_lock`): a second run into the same folder says so on
stderr and waits for the first to finish.

``--debug`` (anywhere on the line) lets every exception through with its traceback,
shows NumPy's floating-point warnings, which are otherwise silenced here, and prints
the package's debug log on stderr with wall-clock times (for example the viewer's
start-up stages).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import warnings
from collections.abc import Sequence

from .. import __version__
from ..errors import RedundancyError
from ..kernel_cache import process_cache
from ..outdir import folder_lock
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
from .common import CommandLineError, Parser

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

EXIT_ERROR = 2  # bad input: the promised one-line error
EXIT_BUG = 1  # an exception nobody meant to raise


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
    parser = Parser(
        prog="redundancy",
        description="Analysis and control of redundant manipulators (Yoshikawa 1984).",
    )
    parser.add_argument("--version", action="version", version=f"redundancy {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error (anywhere on the line)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        command.register(sub)
    return parser


def one_line(text: object) -> str:
    """A message on one line (newlines and runs of blanks become one space)."""
    return " ".join(str(text).split())


def _error(message: object) -> int:
    print(f"redundancy: error: {one_line(message) or 'failed'}", file=sys.stderr)
    return EXIT_ERROR


def _os_error(exc: OSError) -> str:
    what = exc.strerror or type(exc).__name__
    where = f"{exc.filename}: " if exc.filename is not None else ""
    return f"{where}{what}"


def debug_log() -> None:
    """The package's debug log on stderr, each line with its wall-clock time (to the ms)."""
    logger = logging.getLogger("redundancy")
    if any(h.get_name() == "redundancy --debug" for h in logger.handlers):
        return  # main() called again in this process
    handler = logging.StreamHandler(sys.stderr)
    handler.set_name("redundancy --debug")
    handler.setFormatter(logging.Formatter(
        "redundancy: debug: %(asctime)s.%(msecs)03d %(name)s: %(message)s", "%H:%M:%S"))  # fmt: skip
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)


_LESS_WORK = "ask for less work (a coarser grid, fewer samples or steps)"
#: what to do after a MemoryError, by command (the others: ``_LESS_WORK``)
OUT_OF_MEMORY_ADVICE = {
    "analyze": "the chain is too long to analyze here: analyze a shorter one (--base, --tip), "
    "or leave out --dynamic",
    "workspace": "ask for a smaller map (a coarser --resolution, fewer --samples or --chunks)",
    "design": "ask for fewer variants or a coarser --resolution",
    "reach": "ask for fewer --max-steps",
}


def _out_folder_lock(args: argparse.Namespace) -> contextlib.AbstractContextManager[object]:
    """The lock on the command's ``--out`` folder, held for the whole run (nothing without
    one): two runs into one folder take turns, the second saying that it waits."""
    out = getattr(args, "out", None)
    if not out:
        return contextlib.nullcontext()

    def waiting(pid: int | None) -> None:
        who = f"another run (pid {pid})" if pid is not None else "another run"
        print(f"redundancy: {who} is writing into {out}; waiting for it to finish "
              "(this run's files will then replace its files)", file=sys.stderr, flush=True)  # fmt: skip

    return folder_lock(out, on_wait=waiting)


def main(argv: Sequence[str] | None = None) -> int:
    tokens = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in tokens
    tokens = [t for t in tokens if t != "--debug"]
    if debug:
        debug_log()
    try:
        with warnings.catch_warnings():
            if not debug:
                # floating-point warnings of intermediate steps (an overflow while a
                # solver explores a far-away point) are not results: every result that
                # matters is checked for being finite where it is made
                warnings.simplefilter("ignore", RuntimeWarning)
            args = build_parser().parse_args(_glue_negative_values(tokens))
            # this process's own numba cache, merged back into the shared one at the end:
            # several commands may compile at once (kernel_cache)
            with process_cache(), _out_folder_lock(args):
                return int(args.run(args))
    except SystemExit as exc:  # --help and --version; argparse's own errors are ours below
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else EXIT_ERROR)
    except KeyboardInterrupt:
        print("redundancy: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): not an error of ours
        sys.stderr.close()
        return 0
    except Exception as exc:
        if debug:
            raise
        if isinstance(exc, CommandLineError | RedundancyError):
            return _error(exc)
        if isinstance(exc, MemoryError):
            command = next((t for t in tokens if not t.startswith("-")), "")
            return _error(f"out of memory: {OUT_OF_MEMORY_ADVICE.get(command, _LESS_WORK)}")
        if isinstance(exc, OSError):
            return _error(_os_error(exc))
        print(f"redundancy: internal error: {type(exc).__name__}: {one_line(exc)} "
              "(a bug; run again with --debug for the traceback)", file=sys.stderr)  # fmt: skip
        return EXIT_BUG


if __name__ == "__main__":
    sys.exit(main())
