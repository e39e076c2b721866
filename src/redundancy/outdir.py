"""Output folders that several processes may write at once.

Two runs of a command into one ``--out`` folder used to share temporary file names (one
removed the other's file halfway: ``No such file or directory``) and to overwrite each
other's results in any order. This module gives them:

* :func:`temp_name`: a temporary name unique to the process and the call
  (``<name>.<pid>-<random>.tmp``, in the target's folder so that the rename is atomic);
* :func:`atomic_write`: write a file under such a name, then rename it over the target,
  so that a reader (or a process killed halfway) never sees a part of it;
* :func:`remove_stale_temps`: remove the temporary files that a killed process left;
* :func:`folder_lock`: an exclusive lock on the folder (``flock`` of
  ``<folder>/.redundancy.lock``) that the command line holds for the whole of every
  command writing an ``--out`` folder, so that a second run waits for the first and then
  runs (a sweep then reuses the first run's chunks). The kernel drops the lock when its
  process ends, however it ends: a run killed with SIGKILL never blocks the next one.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import logging
import os
import re
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

__all__ = [
    "LOCK_NAME",
    "STALE_TEMP_AGE_S",
    "atomic_write",
    "folder_lock",
    "lock_holder",
    "remove_stale_temps",
    "temp_name",
]

log = logging.getLogger(__name__)

#: the lock file in a locked folder (removed when the lock is released)
LOCK_NAME = ".redundancy.lock"
# a temporary file of :func:`temp_name`: <name>.<pid>-<8 hex digits>.tmp
_TEMP = re.compile(r"^(?P<name>.+)\.(?P<pid>\d+)-[0-9a-f]{8}\.tmp$")
# a temporary file this old whose process is gone is stale [s]: a write takes well under a
# second, and the age guards against a live writer whose pid this process cannot see (a
# container sharing the folder)
STALE_TEMP_AGE_S = 600.0


def temp_name(path: str | os.PathLike[str]) -> Path:
    """A temporary name beside ``path``, unique to this process and this call."""
    p = Path(path)
    return p.with_name(f"{p.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp")


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path to write; on success it is renamed over ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was. The
    rename is atomic (same folder), so ``path`` is always either the old file or the new
    one, whole.
    """
    target = Path(path)
    tmp = temp_name(target)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # it exists (another user's process)
    return True


def remove_stale_temps(
    folder: str | os.PathLike[str], age_s: float = STALE_TEMP_AGE_S
) -> list[Path]:
    """Remove the temporary files of :func:`temp_name` in ``folder`` whose process is not
    running and that have not changed for ``age_s`` seconds; returns what was removed."""
    removed: list[Path] = []
    now = time.time()
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for f in entries:
        m = _TEMP.match(f.name)
        if m is None:
            continue
        pid = int(m.group("pid"))
        try:
            if pid == os.getpid() or _running(pid) or now - f.stat().st_mtime < age_s:
                continue
            f.unlink()
        except OSError:
            continue  # gone meanwhile, or not ours to remove
        removed.append(f)
    return removed


def lock_holder(folder: str | os.PathLike[str]) -> int | None:
    """The pid written in ``folder``'s lock file, or None (no lock file, or unreadable)."""
    try:
        text = (Path(folder) / LOCK_NAME).read_text().strip()
        return int(text) if text else None
    except (OSError, ValueError):
        return None


# folders this process holds locked (real path -> depth): entering again is free, so that a
# library call inside a command that holds the lock does not wait for itself
_held: dict[str, int] = {}
_held_lock = threading.Lock()


def _acquire(path: Path, on_wait: Callable[[int | None], None] | None) -> int | None:
    """Open and flock ``path`` exclusively; the fd, or None where the file system has no
    locks. Waits for a holder (calling ``on_wait`` once with its pid)."""
    told = False
    while True:
        path.parent.mkdir(parents=True, exist_ok=True)  # a holder may have removed it empty
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if on_wait is not None and not told:
                    told = True
                    holder = lock_holder(path.parent)
                    if holder is None:  # it has the lock and is about to write its pid
                        time.sleep(0.05)
                        holder = lock_holder(path.parent)
                    on_wait(holder)
                fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS):
                log.debug("no file locks in %s (%s): not locked", path.parent, exc)
                return None
            raise
        except BaseException:
            os.close(fd)
            raise
        # the holder removes the file before it lets go: a lock on a removed file is no lock
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


@contextlib.contextmanager
def folder_lock(
    folder: str | os.PathLike[str], *, on_wait: Callable[[int | None], None] | None = None
) -> Iterator[Path]:
    """Hold ``folder`` (made if missing) exclusively for the body; yields the folder.

    Another process holding it is waited for; ``on_wait(pid)`` is called once first, with
    the holder's pid (None if unknown). The lock is an ``flock`` that the kernel releases
    when its process ends in any way, so a killed holder never blocks. Re-entrant within a
    process. Folders made here (the folder and missing parents) that the body left empty
    are removed again.
    """
    p = Path(folder)
    made = [d for d in (p, *p.parents) if not d.exists()]  # innermost first
    p.mkdir(parents=True, exist_ok=True)
    key = os.path.realpath(p)
    with _held_lock:
        if key in _held:
            _held[key] += 1
            nested = True
        else:
            nested = False
    if nested:
        try:
            yield p
        finally:
            with _held_lock:
                _held[key] -= 1
        return
    lock = p / LOCK_NAME
    fd = _acquire(lock, on_wait)
    with _held_lock:
        _held[key] = 1
    try:
        if fd is not None:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        yield p
    finally:
        with _held_lock:
            del _held[key]
        if fd is not None:
            with contextlib.suppress(OSError):
                lock.unlink()  # before the lock goes: see _acquire
            os.close(fd)
        for d in made:  # only while empty: the run failed before writing anything
            try:
                d.rmdir()
            except OSError:
                break
