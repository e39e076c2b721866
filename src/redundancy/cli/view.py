"""``redundancy view``: the interactive web viewer."""

from __future__ import annotations

import argparse
import atexit
import contextlib
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from types import FrameType
from typing import Any

from ..errors import InputError
from ..models import get_model
from ..parsing import parse_whole
from ..simulation import Result, get_scenario
from ..viewer.address import check_listen_host, is_loopback_host, listen_host
from ..viewer.follow import DEFAULT_LAW
from .common import add_model_argument, add_obstacle_arguments, obstacles_from_args, resolve_model

log = logging.getLogger(__name__)


def _port(text: str) -> int:
    try:
        return parse_whole(text, "", high=65535)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _host(text: str) -> str:
    """The ``--host`` value, normalised once (see :func:`redundancy.viewer.address.listen_host`):
    the string that is checked, served and shown."""
    try:
        return listen_host(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine's loopback interface only."""
    return is_loopback_host(host)


def exposure_warning(host: str) -> str | None:
    """The warning printed before serving on ``host``: None on loopback."""
    if is_loopback(host):
        return None
    return (f"redundancy: warning: the viewer has no authentication; on --host {host} "
            "anyone who can reach this machine on the network can use it")  # fmt: skip


def check_listen_address(host: str) -> None:
    """Refuse a ``--host`` this machine cannot listen on, before the server starts
    (the server would otherwise keep trying further ports, and never listen)."""
    check_listen_host(listen_host(host))


# set by a stop signal: the serving loop checks it too, since the KeyboardInterrupt the
# handler raises is lost when it lands in a finalizer ("Exception ignored in: ..."), and the
# viewer then served on after a SIGTERM (seen once in the --host test)
_STOP = threading.Event()


def _interrupt(signum: int, _frame: FrameType | None) -> None:
    signal.signal(signum, signal.SIG_DFL)  # a second one ends the process at once
    _STOP.set()
    raise KeyboardInterrupt(f"signal {signum}")


def _end_process_now(code: int) -> None:
    """The last step of the exit (an ``atexit`` hook), without the interpreter's teardown.

    Used when a viewer thread is still compiling a kernel as the command stops: a
    compilation cannot be interrupted, and tearing the interpreter down under it
    aborts inside LLVM. By the time ``atexit`` runs, the command has returned and its
    kernels are merged into the shared cache (``kernel_cache``), so nothing is lost.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


@contextlib.contextmanager
def stop_signals_interrupt() -> Iterator[None]:
    """SIGTERM and SIGHUP stop the viewer as Ctrl-C does (so that it closes cleanly and the
    kernels it compiled are kept in the shared numba cache, see ``kernel_cache``). Only in
    the main thread, the one Python delivers signals to (elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    kinds = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    _STOP.clear()
    old = {k: signal.signal(k, _interrupt) for k in kinds}
    try:
        yield
    finally:
        for k, handler in old.items():
            signal.signal(k, handler)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("view", help="an interactive web viewer (viser)")
    add_model_argument(p)
    p.add_argument("--scenario", help="show a scenario's robot, start posture and obstacles")
    p.add_argument("--result", metavar="RUN.npz", help="replay a saved simulation")
    p.add_argument(
        "--host",
        type=_host,
        default="127.0.0.1",
        help="address to listen on (default: loopback only); an IPv6 address with or "
        "without brackets",
    )
    p.add_argument("--port", type=_port, default=8080, help="port, 0 to 65535 (default 8080)")
    p.add_argument(
        "--controller",
        default=DEFAULT_LAW,
        metavar="LAW",
        help="the registry's law the arm follows a dragged target with (default: %(default)s, "
        "the constrained QP law with joint limits); the panel can change it",
    )
    p.add_argument(
        "--frame",
        action="append",
        metavar="FRAME",
        help="a named frame that gets its own velocity ellipsoid (repeatable; a tree's "
        "default: its tips)",
    )
    add_obstacle_arguments(p, mode=False)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    with stop_signals_interrupt():
        return _serve(args)


def _serve(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    log.debug("arguments read")
    result = Result.load(args.result) if args.result else None
    obstacles: tuple[Any, ...] = ()
    q0 = None
    if args.scenario:
        sc = get_scenario(args.scenario)
        robot, obstacles, q0 = sc.robot(), sc.obstacles, sc.q0
    elif result is not None and not (args.model or args.urdf):
        name = str(result.meta.get("robot"))
        scenario = result.meta.get("scenario")
        robot = get_scenario(scenario).robot() if scenario else get_model(name)
        obstacles = get_scenario(scenario).obstacles if scenario else ()
    else:
        robot = resolve_model(args)
    obstacles = (*obstacles, *obstacles_from_args(args))
    if result is not None and result.q.shape[1] != robot.n:
        raise InputError(
            f"{args.result} holds a run of {result.q.shape[1]} joints, {robot.name} has {robot.n}"
        )
    check_listen_address(args.host)
    loopback = is_loopback(args.host)
    warning = exposure_warning(args.host)
    if warning:
        print(warning, file=sys.stderr)
    where = "loopback only" if loopback else f"host {args.host}"

    def listening(url: str) -> None:
        print(f"viewer for {robot.name} at {url} (listening on {where}; --host changes it). "
              "Ctrl-C stops it.", flush=True)  # fmt: skip

    from ..viewer import RobotViewer

    log.debug("model ready; starting the viewer")

    viewer = RobotViewer(robot, host=args.host, port=args.port, q0=q0, obstacles=obstacles,
                         law=args.controller, on_listening=listening,
                         frames=args.frame or ())  # fmt: skip
    try:  # from here on a stop signal closes the viewer (it may come right after the line)
        if result is not None:
            viewer.replay(result)
        print(f"page ready: panel queued {time.perf_counter() - t0:.2f} s after the arguments "
              "were read (the 3-D scene is sent once a browser has drawn the panel)",
              flush=True)  # fmt: skip
        while not _STOP.wait(1.0):
            pass
        raise KeyboardInterrupt("stop signal")
    except KeyboardInterrupt:
        if not viewer.close(wait=1.0):  # a kernel still compiling (see _end_process_now)
            atexit.register(_end_process_now, 0)
        print("viewer stopped", file=sys.stderr)
    except BaseException:
        viewer.close(wait=1.0)
        raise
    return 0
