"""Chunked sweeps that run locally or on a Dask cluster and resume after an interruption.

A sweep is a list of independent chunks, each one call of a top-level
function (so Dask can ship it by reference). Finished chunks are written to
``<out>/chunks/`` as they complete, under a key derived from the sweep's
parameters; a rerun with the same parameters loads them instead of computing
them again. The caller assembles the whole only when every chunk is there,
so an interrupted sweep never leaves a partial map that looks whole.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, RedundancyError

__all__ = ["run_chunks", "sweep_key"]


def sweep_key(params: dict[str, Any]) -> str:
    """A short hash of the sweep's parameters (JSON-serializable)."""
    text = json.dumps(params, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _save(path: Path, arr: np.ndarray) -> None:
    tmp = path.with_suffix(".tmp.npy")
    np.save(tmp, arr)
    os.replace(tmp, path)  # atomic: a chunk file is either whole or absent


def run_chunks(
    fn: Callable[..., np.ndarray],
    args: Sequence[tuple[Any, ...]],
    *,
    key: str,
    out: str | Path | None = None,
    scheduler: str | None = None,
    progress: Callable[[float], None] | None = None,
) -> list[np.ndarray]:
    """Run ``fn(*a)`` for every ``a`` in ``args``; results in order.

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

    def path(i: int) -> Path | None:
        return None if chunk_dir is None else chunk_dir / f"{key}-{i:05d}.npy"

    todo = []
    for i in range(len(args)):
        p = path(i)
        if p is not None and p.exists():
            results[i] = np.load(p)
        else:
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
        except OSError as exc:
            raise RedundancyError(
                f"cannot reach the Dask scheduler at {scheduler}: {exc}"
            ) from None
        try:
            futures = {client.submit(fn, *args[i], pure=False): i for i in todo}
            for fut in as_completed(futures):  # type: ignore[no-untyped-call]
                finish(futures[fut], np.asarray(fut.result()))
        finally:
            client.close()  # type: ignore[no-untyped-call]
    else:
        for i in todo:
            finish(i, np.asarray(fn(*args[i])))
    if progress is not None:
        progress(1.0)
    return [r for r in results if r is not None]
