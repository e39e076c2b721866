"""Chunked sweeps that run locally or on a Dask cluster and resume after an interruption.

A sweep is a list of independent chunks, each one call of a top-level
function (so Dask can ship it by reference). Finished chunks are written to
``<out>/chunks/`` as they complete, under a key derived from the sweep's
parameters; a rerun with the same parameters loads them instead of computing
them again. The caller assembles the whole only when every chunk is there,
so an interrupted sweep never leaves a partial map that looks whole.

Each chunk file ``<key>-<i>.npy`` has a record ``<key>-<i>.json`` beside it
holding the SHA-256 of the file's bytes, its shape and dtype. A chunk is
reused only when its record is there and agrees with the file; a chunk that
is truncated, emptied, overwritten (zeros, NaN of the right shape) or has no
record is computed again, and the sweep reports which (``recomputed``). The
hash guards against damage, not against someone who rewrites both files.

Each file is written under a temporary name unique to its process and renamed into
place, so sweeps of several processes into one folder never see each other's partial
files; temporary files left by a killed process are removed by the next sweep there. The
command line also holds a lock on its ``--out`` folder for the whole run
(:func:`redundancy.outdir.folder_lock`), so two runs into one folder take turns.
"""

from __future__ import annotations

import hashlib
import io
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, RedundancyError
from ..kernel_cache import run_cached
from ..outdir import atomic_write, remove_stale_temps

__all__ = ["Sweep", "run_chunks", "run_sweep", "sweep_key"]


def sweep_key(params: dict[str, Any]) -> str:
    """A short hash of the sweep's parameters (JSON-serializable)."""
    text = json.dumps(params, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class Sweep:
    """The chunks' results in order, and what happened to the chunks on disk.

    Attributes:
        values: one array per chunk, in the order of the arguments.
        reused: indices of chunks loaded from disk (their records agreed).
        recomputed: indices of chunks found on disk but damaged or without a
            record, and computed again.
    """

    values: list[np.ndarray]
    reused: tuple[int, ...] = ()
    recomputed: tuple[int, ...] = ()


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _save(path: Path, arr: np.ndarray) -> None:
    """Write the chunk, then its record, each atomically (whole or absent).

    The temporary files are named by process and call (:func:`~redundancy.outdir.temp_name`):
    two sweeps writing the same chunk at once each rename their own whole file, and since
    a chunk's content follows from its key, either one is the right one.
    """
    buf = io.BytesIO()
    np.save(buf, arr)
    data = buf.getvalue()
    record = {"sha256": _digest(data), "shape": list(arr.shape), "dtype": arr.dtype.str}
    with atomic_write(path) as tmp:
        tmp.write_bytes(data)
    with atomic_write(path.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps(record))


def _load(path: Path) -> np.ndarray | None:
    """The chunk at ``path`` if its record is there and agrees with it, else None."""
    try:
        record = json.loads(path.with_suffix(".json").read_text())
        data = path.read_bytes()
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("sha256") != _digest(data):
        return None
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    if list(arr.shape) != record.get("shape") or arr.dtype.str != record.get("dtype"):
        return None
    return np.asarray(arr)


def run_sweep(
    fn: Callable[..., np.ndarray],
    args: Sequence[tuple[Any, ...]],
    *,
    key: str,
    out: str | Path | None = None,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
) -> Sweep:
    """Run ``fn(*a)`` for every ``a`` in ``args``, reusing verified chunks in ``out``.

    Args:
        key: names this sweep's chunk files (see :func:`sweep_key`).
        out: folder for the chunk files; None keeps nothing on disk (no resume).
        scheduler: address of a running Dask distributed scheduler, or None to
            run here.
    """
    results: list[np.ndarray | None] = [None] * len(args)
    chunk_dir = Path(out) / "chunks" if out is not None else None
    if chunk_dir is not None:
        chunk_dir.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(chunk_dir)  # left by a sweep that was killed while writing

    def path(i: int) -> Path | None:
        return None if chunk_dir is None else chunk_dir / f"{key}-{i:05d}.npy"

    todo = []
    reused = []
    recomputed = []
    for i in range(len(args)):
        p = path(i)
        if p is not None and (p.exists() or p.with_suffix(".json").exists()):
            arr = _load(p)
            if arr is not None:
                results[i] = arr
                reused.append(i)
                continue
            recomputed.append(i)
        todo.append(i)
    done = len(args) - len(todo)

    def finish(i: int, arr: np.ndarray) -> None:
        nonlocal done
        results[i] = arr
        p = path(i)
        if p is not None:
            _save(p, arr)
        done += 1
        if progress is not None:
            progress(done / len(args))

    if scheduler:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:
            raise InputError(
                "--scheduler needs dask.distributed: pip install 'dask[distributed]'"
            ) from None
        try:
            client = Client(scheduler, timeout=10)  # type: ignore[no-untyped-call]
        except (OSError, ValueError, TypeError) as exc:
            raise RedundancyError(
                f"cannot reach the Dask scheduler at {scheduler}: {exc}"
            ) from None
        try:
            # each task runs in its worker's own numba cache: cold workers compile at once
            futures = {client.submit(run_cached, fn, *args[i], pure=False): i for i in todo}
            for fut in as_completed(futures):  # type: ignore[no-untyped-call]
                finish(futures[fut], np.asarray(fut.result()))
        finally:
            client.close()  # type: ignore[no-untyped-call]
    else:
        for i in todo:
            finish(i, np.asarray(fn(*args[i])))
    if progress is not None:
        progress(1.0)
    return Sweep([r for r in results if r is not None], tuple(reused), tuple(recomputed))


def run_chunks(
    fn: Callable[..., np.ndarray],
    args: Sequence[tuple[Any, ...]],
    *,
    key: str,
    out: str | Path | None = None,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
) -> list[np.ndarray]:
    """:func:`run_sweep`'s values alone: ``fn(*a)`` for every ``a`` in ``args``, in order."""
    return run_sweep(fn, args, key=key, out=out, scheduler=scheduler, progress=progress).values
