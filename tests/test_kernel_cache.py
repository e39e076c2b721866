"""The per-process numba cache: seeding by links, merging back without mixing processes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from redundancy import kernel_cache as KC


def _kernel(root: Path, stem: str, code: str) -> None:
    """A fake cached kernel: an index and one machine-code file (renamed into place, as
    numba writes them)."""
    root.mkdir(parents=True, exist_ok=True)
    for name, text in ((f"{stem}.1.nbc", code), (f"{stem}.nbi", f"index of {code}")):
        tmp = root / (name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, root / name)


def test_seed_links_and_merge_copies_only_what_changed_here(tmp_path: Path) -> None:
    shared, private = tmp_path / "shared", tmp_path / "private"
    _kernel(shared / "mod", "k.f-1.py311", "old f")
    _kernel(shared / "mod", "k.g-2.py311", "old g")
    seeded = KC.seed(shared, private)
    assert set(seeded) == {"mod/k.f-1.py311.nbi", "mod/k.g-2.py311.nbi"}
    assert (private / "mod" / "k.f-1.py311.nbi").read_text() == "index of old f"
    # this process compiles a new f and a new kernel h
    _kernel(private / "mod", "k.f-1.py311", "new f")
    _kernel(private / "mod", "k.h-3.py311", "new h")
    assert KC.merge_back(private, shared, seeded) == 2
    assert (shared / "mod" / "k.f-1.py311.1.nbc").read_text() == "new f"
    assert (shared / "mod" / "k.h-3.py311.nbi").read_text() == "index of new h"
    assert (shared / "mod" / "k.g-2.py311.1.nbc").read_text() == "old g"


def test_merge_keeps_another_process_s_kernel_whole(tmp_path: Path) -> None:
    shared, a, b = tmp_path / "shared", tmp_path / "a", tmp_path / "b"
    _kernel(shared / "mod", "k.f-1.py311", "f0")
    seen_a = KC.seed(shared, a)
    seen_b = KC.seed(shared, b)
    _kernel(a / "mod", "k.f-1.py311", "f from a")
    _kernel(b / "mod", "k.f-1.py311", "f from b")
    assert KC.merge_back(a, shared, seen_a) == 1
    assert KC.merge_back(b, shared, seen_b) == 0  # a changed it first: b's version dropped
    assert (shared / "mod" / "k.f-1.py311.nbi").read_text() == "index of f from a"
    assert (shared / "mod" / "k.f-1.py311.1.nbc").read_text() == "f from a"


def test_user_cache_dir_is_left_alone(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    with KC.process_cache() as private:
        assert private is None


def test_nested_and_threaded_entries_share_one_directory(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A Dask worker runs several tasks at once, each inside process_cache: they share the
    first entry's directory, and numba's cache directory comes back only after the last."""
    import threading

    from numba.core import config

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("REDUNDANCY_CACHE_DIR", str(tmp_path))
    before = config.CACHE_DIR
    seen: list[Path | None] = []
    go = threading.Barrier(3)

    def task() -> None:
        with KC.process_cache() as p:
            go.wait(timeout=30)  # all three inside at once
            seen.append(p)
            seen.append(Path(config.CACHE_DIR))
            go.wait(timeout=30)

    with KC.process_cache() as outer:
        assert outer is not None and outer.is_dir()
        assert KC.run_cached(lambda x: Path(config.CACHE_DIR) / x, "k") == outer / "k"
        threads = [threading.Thread(target=task) for _ in range(2)]
        for t in threads:
            t.start()
        go.wait(timeout=30)
        go.wait(timeout=30)
        for t in threads:
            t.join()
        assert seen == [outer] * 4
        now = config.CACHE_DIR
        assert now == str(outer)
    after = config.CACHE_DIR
    assert after == before
    assert not outer.exists()  # merged back and removed
    assert (tmp_path / KC.fingerprint() / "shared").is_dir()


def test_a_forked_child_does_not_inherit_the_parent_s_directory(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import multiprocessing

    from numba.core import config

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("REDUNDANCY_CACHE_DIR", str(tmp_path))
    before = config.CACHE_DIR
    with KC.process_cache() as outer:
        assert outer is not None
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(1) as pool:
            child_dir, child_private = pool.apply(_child_dirs)
    assert child_dir == before  # the child's numba cache is not the parent's private one
    assert child_private is not None and child_private != outer


def _child_dirs() -> tuple[object, Path | None]:
    from numba.core import config

    outside = config.CACHE_DIR
    with KC.process_cache() as private:
        return outside, private


def test_fingerprint_is_stable() -> None:
    assert KC.fingerprint() == KC.fingerprint()
    assert len(KC.fingerprint()) == 16


@pytest.mark.slow
def test_two_cold_processes_fill_one_cache(tmp_path: Path) -> None:
    """Two commands compiling at once on an empty cache both succeed with the same output,
    and a third finds their kernels (it compiles nothing, so it is fast)."""
    env = dict(os.environ, REDUNDANCY_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR", None)
    cmd = [sys.executable, "-m", "redundancy", "simulate", "yoshikawa-fig3",
           "--controller", "manipulability", "--duration", "1", "--json"]  # fmt: skip
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert outs[0] == outs[1]
    shared = next((tmp_path / "cache").glob("*/shared"))
    assert any(shared.rglob("*.nbi"))
    third = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert third.returncode == 0 and third.stdout == outs[0]
    assert not list((tmp_path / "cache").glob("*/p-*"))  # private directories removed


def test_stale_private_directories_of_dead_processes_are_removed(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    dead = int(proc.stdout)  # a pid that has ended
    old, young, alive = (tmp_path / f"p-{dead}-aaaa", tmp_path / f"p-{dead}-bbbb",
                         tmp_path / f"p-{os.getppid()}-cccc")  # fmt: skip
    for d in (old, young, alive):
        (d / "mod").mkdir(parents=True)
    day_ago = KC.STALE_AGE_S + 60
    for d in (old, alive):
        t = os.stat(d).st_mtime - day_ago
        os.utime(d, (t, t))
    assert KC.remove_stale(tmp_path) == [old]
    assert not old.exists() and young.exists() and alive.exists()
