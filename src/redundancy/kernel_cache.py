"""A numba cache that several processes may fill at once.

numba caches each compiled kernel in an index file (``*.nbi``) that names its machine-code
files (``*.nbc``). Two processes that compile different signatures of one kernel at the
same time can each read the old index, pick the same machine-code file name and write
their own code into it: the index then points one signature at the other's code (the
corruption the README warned about). numba also keys a cached kernel on its own source
file only, so code that one module inlines from another goes stale when the other changes.

:func:`process_cache` gives a process its own numba cache directory instead:

* The shared cache lives in ``<root>/<fingerprint>/shared``, ``root`` being
  ``$REDUNDANCY_CACHE_DIR`` or ``~/.cache/redundancy/numba`` and ``fingerprint`` a hash of
  every source file of the package that holds compiled kernels: any edit of any kernel or
  of the buffer layout starts a fresh cache (no stale inlined code).
* On entry the process's private directory is filled from the shared one by hard links (a
  copy where links are not possible), under a shared file lock; numba then reads and writes
  only the private directory. numba replaces files by renaming, so a link never sees a
  write.
* On exit, under an exclusive lock, each kernel whose index this process changed is copied
  back (machine code first, index last, each by an atomic rename), but only if the shared
  index is still the one the process started from; if another process changed it meanwhile,
  this process's additions are dropped (compiled again when next needed), never mixed.
* A private directory left by a killed process (its pid gone, unchanged for a day) is
  removed by the next process that starts (:func:`remove_stale`).

The command line uses it for every command, and every task that a sweep sends to a Dask
cluster runs inside it on its worker (:func:`run_cached`); a ``multiprocessing`` worker can
wrap its work in it too. It is re-entrant and may be entered by several threads of one
process at once (a Dask worker's threads): the first entry sets the process up, the last
exit merges back. Nothing is done when the user set ``NUMBA_CACHE_DIR`` (their
choice stands) or runs numba's pure-Python mode.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import os
import shutil
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numba
from numba.core import config as _numba_config
from numba.core.dispatcher import Dispatcher

__all__ = [
    "cache_root", "fingerprint", "merge_back", "process_cache", "remove_stale", "run_cached",
    "seed",
]  # fmt: skip

_PACKAGE = Path(__file__).resolve().parent
# a module that holds cached kernels says so (written in two parts so that this file does not)
_NEEDLE = b"njit(" + b"cache=True"
# numba sets its configuration attributes at run time (no type hints for them)
config: Any = _numba_config


@functools.cache
def fingerprint() -> str:
    """sha256 (16 hex digits) of every package source that defines cached kernels, and numba's
    version (computed once a process: the kernels it compiled come from the sources it read)."""
    h = hashlib.sha256(numba.__version__.encode())
    for path in sorted(_PACKAGE.rglob("*.py")):
        text = path.read_bytes()
        if _NEEDLE in text or path.name in ("layout.py", "views.py"):
            h.update(str(path.relative_to(_PACKAGE)).encode())
            h.update(text)
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """``$REDUNDANCY_CACHE_DIR``, else ``$XDG_CACHE_HOME/redundancy/numba``."""
    env = os.environ.get("REDUNDANCY_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "redundancy" / "numba"


@contextlib.contextmanager
def _locked(path: Path, exclusive: bool) -> Iterator[None]:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def seed(src: Path, dst: Path) -> dict[str, int]:
    """Hard-link (or copy) every file of the shared cache ``src`` into the private ``dst``;
    returns {relative index path: inode of the shared index at this moment}."""
    seeded: dict[str, int] = {}
    for f in src.rglob("*"):
        if not f.is_file():
            continue
        rel = f.relative_to(src)
        target = dst / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(f, target)
        except OSError:
            shutil.copy2(f, target)
        if f.suffix == ".nbi":
            seeded[str(rel)] = f.stat().st_ino
    return seeded


def _replace(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f"{dst.name}.{uuid.uuid4().hex}.tmp")
    shutil.copy2(src, tmp)
    os.replace(tmp, dst)


def merge_back(private: Path, shared: Path, seeded: dict[str, int]) -> int:
    """Copy back from ``private`` into ``shared`` the kernels whose index this process changed
    (``seeded`` from :func:`seed`), skipping any whose shared index another process changed
    since; returns how many were copied. Call under the exclusive lock."""
    merged = 0
    for index in private.rglob("*.nbi"):
        rel = str(index.relative_to(private))
        start = seeded.get(rel)
        if start is not None and index.stat().st_ino == start:
            continue  # unchanged here (still the linked file)
        target = shared / rel
        now = target.stat().st_ino if target.exists() else None
        if now != start:
            continue  # changed by another process meanwhile: keep theirs
        stem = index.name[: -len(".nbi")]
        for data in index.parent.glob(f"{stem}.*.nbc"):
            _replace(data, target.parent / data.name)
        _replace(index, target)
        merged += 1
    return merged


def _point_kernels_at_cache() -> None:
    """Re-create the cache of every compiled kernel of the package with the current
    ``numba.config.CACHE_DIR`` (kernels pick their cache directory when defined)."""
    for name, mod in list(sys.modules.items()):
        if not (name == "redundancy" or name.startswith("redundancy.")) or mod is None:
            continue
        for obj in list(vars(mod).values()):
            if isinstance(obj, Dispatcher) and obj.py_func.__module__ == name:
                obj.enable_caching()


# the process's state: how many bodies run inside process_cache, and how to undo its set-up
_LOCK = threading.Lock()
_state: dict[str, Any] = {"depth": 0, "undo": None}


@contextlib.contextmanager
def process_cache() -> Iterator[Path | None]:
    """Run the body with this process's own numba cache (see the module docstring); yields
    the private directory, or None when nothing was changed. Nested and concurrent entries
    in one process share the directory set up by the first; the last exit merges back."""
    with _LOCK:
        if _state["depth"] == 0:
            _start()
        _state["depth"] += 1
        undo = _state["undo"]
        private: Path | None = undo[1] if undo is not None else None
    try:
        yield private
    finally:
        with _LOCK:
            _state["depth"] -= 1
            undo = None
            if _state["depth"] == 0:
                undo, _state["undo"] = _state["undo"], None
                if undo is not None:
                    config.CACHE_DIR = undo[0]
                    _point_kernels_at_cache()
        if undo is not None:
            _merge(*undo[1:])


def _after_fork_in_child() -> None:
    """A forked child starts outside process_cache, with numba's cache where it was before
    the parent entered: it must not compile into the parent's private directory (nor wait
    on a lock the parent held at the fork)."""
    global _LOCK
    _LOCK = threading.Lock()
    undo = _state["undo"]
    if undo is not None:
        config.CACHE_DIR = undo[0]
        _point_kernels_at_cache()
    _state.update(depth=0, undo=None)


os.register_at_fork(after_in_child=_after_fork_in_child)


def _start() -> None:
    """Point numba at a private directory seeded from the shared cache, and record how to
    undo that in ``_state["undo"]`` (left None when numba's cache is left alone)."""
    if os.environ.get("NUMBA_CACHE_DIR") or config.DISABLE_JIT:
        return
    base = cache_root() / fingerprint()
    shared = base / "shared"
    private = base / f"p-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    lock = base / "lock"
    try:
        with _locked(lock, exclusive=False):
            shared.mkdir(parents=True, exist_ok=True)
            seeded = seed(shared, private)
        remove_stale(base)
    except OSError:
        return  # no writable cache here: numba's default cache
    _state["undo"] = (config.CACHE_DIR, private, shared, lock, seeded)
    config.CACHE_DIR = str(private)
    _point_kernels_at_cache()


STALE_AGE_S = 86_400.0  # a private directory left this long by a process that is gone


def remove_stale(base: Path, age_s: float = STALE_AGE_S) -> list[Path]:
    """Remove the private directories under ``base`` that a killed process left behind:
    its pid is not running here and the directory has not changed for ``age_s`` seconds
    (the age guards against a process of the same pid in another pid namespace). Returns
    what was removed."""
    removed = []
    now = time.time()
    for d in base.glob("p-*-*"):
        try:
            pid = int(d.name.split("-")[1])
            if pid == os.getpid() or now - d.stat().st_mtime < age_s:
                continue
            os.kill(pid, 0)  # raises if no such process
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
        except (ValueError, OSError):
            continue  # not ours to judge (a live process of another user, a stray name)
    return removed


def _merge(private: Path, shared: Path, lock: Path, seeded: dict[str, int]) -> None:
    try:
        with _locked(lock, exclusive=True):
            merge_back(private, shared, seeded)
    except OSError:
        pass  # the shared cache stays as it was; this run's kernels are recompiled later
    shutil.rmtree(private, ignore_errors=True)


def run_cached(fn: Any, *args: Any) -> Any:
    """``fn(*args)`` inside :func:`process_cache`: how a sweep's task runs on a Dask worker,
    so that workers compiling on a cold cache at once do not corrupt it."""
    with process_cache():
        return fn(*args)
