"""Workspace maps and design comparison; sweeps on a real Dask cluster; resuming."""

from __future__ import annotations

import json
import multiprocessing
import multiprocessing.synchronize
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import redundancy as rd
from redundancy.analysis.design import compare_designs, parse_grid
from redundancy.analysis.sweep import run_chunks
from redundancy.analysis.workspace import PlanarArm3R, _w_planar, planar_best_w_rows, workspace_map
from redundancy.cli.main import main
from redundancy.outdir import (
    LOCK_NAME,
    STALE_TEMP_AGE_S,
    folder_lock,
    lock_holder,
    remove_stale_temps,
)


def test_closed_form_planar_w_is_the_measure() -> None:
    arm = rd.get_model("yoshikawa-fig3")
    a = PlanarArm3R.from_robot(arm)
    rng = np.random.default_rng(4)
    Q = rng.uniform(-np.pi, np.pi, size=(50, 3))
    np.testing.assert_allclose(
        _w_planar(a, Q[:, 1], Q[:, 2]), rd.manipulability(arm, Q), atol=1e-12
    )


def test_best_w_map_agrees_with_self_motion_tracing() -> None:
    arm = rd.get_model("yoshikawa-fig2")
    a = PlanarArm3R.from_robot(arm)
    for x, y in ((0.2, 0.67), (-0.3, 0.9), (0.5, 0.2)):
        best = planar_best_w_rows(a, np.array([x]), np.array([y]), phis=3600)[0, 0]
        assert best == pytest.approx(rd.self_motion(arm, [x, y]).w_max, abs=2e-5)
    far = planar_best_w_rows(a, np.array([2.0]), np.array([0.67]))
    assert np.isnan(far[0, 0])


def test_spatial_map_counts_every_sample() -> None:
    m = workspace_map(rd.get_model("panda"), 20, samples=20_000, chunks=4)
    assert m.kind == "spatial-sampled" and m.count.sum() == 20_000
    assert np.nanmax(m.values) >= np.nanmax(m.mean)


@pytest.mark.slow
def test_dask_cluster_gives_the_same_map() -> None:
    distributed = pytest.importorskip("dask.distributed")
    arm = rd.get_model("yoshikawa-fig3")
    local = workspace_map(arm, 30, phis=180, chunks=6)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:  # fmt: skip
        remote = workspace_map(arm, 30, phis=180, chunks=6, scheduler=cluster.scheduler_address)
        spatial_local = workspace_map(rd.get_model("panda"), 16, samples=8000, chunks=4)
        spatial_remote = workspace_map(rd.get_model("panda"), 16, samples=8000, chunks=4,
                                       scheduler=cluster.scheduler_address)  # fmt: skip
    np.testing.assert_allclose(remote.values, local.values, atol=1e-12, rtol=0)
    np.testing.assert_array_equal(np.isnan(remote.values), np.isnan(local.values))
    np.testing.assert_allclose(spatial_remote.mean, spatial_local.mean, atol=1e-12, equal_nan=True)


_calls: list[int] = []
_interrupt = [True]


class LostWorkerError(Exception):
    """Stands in for Ctrl-C or a lost worker (pytest itself reacts to KeyboardInterrupt)."""


def _square(i: int) -> np.ndarray:
    _calls.append(i)
    if i == 3 and _interrupt[0]:
        _interrupt[0] = False
        raise LostWorkerError  # the sweep is interrupted at its fourth chunk
    return np.array([float(i * i)])


def test_interrupted_sweep_resumes_from_finished_chunks(tmp_path: Path) -> None:
    _calls.clear()
    _interrupt[0] = True
    args = [(i,) for i in range(6)]
    with pytest.raises(LostWorkerError):
        run_chunks(_square, args, key="k", out=tmp_path)
    assert sorted(p.name for p in (tmp_path / "chunks").glob("*.npy")) == [
        f"k-0000{i}.npy" for i in range(3)
    ]
    _calls.clear()
    out = run_chunks(_square, args, key="k", out=tmp_path)
    assert _calls == [3, 4, 5]  # the finished chunks were not computed again
    np.testing.assert_array_equal(np.concatenate(out), [0, 1, 4, 9, 16, 25])


def test_design_ranking_and_grid_parsing() -> None:
    variants = parse_grid("l0=0.7;l1=0.4:0.8:2;l2=0.85;l3=0.2")
    assert len(variants) == 2
    d = compare_designs(variants, resolution=24, phis=120)
    assert d.ranking[0] == 1  # the longer first link reaches more, with more w
    assert "average best w" in d.table()
    with pytest.raises(rd.InputError, match="unknown design parameter"):
        parse_grid("l9=1")
    with pytest.raises(rd.InputError, match="lacks"):
        parse_grid("l1=0.5")


def test_cli_workspace_and_design(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        [
            "workspace",
            "yoshikawa-fig3",
            "--resolution",
            "20",
            "--out",
            str(tmp_path / "w"),
            "--json",
        ]
    )
    assert code == 0 and (tmp_path / "w" / "workspace.png").stat().st_size > 0
    capsys.readouterr()
    code = main(["design", "--grid", "l0=0.7;l1=0.5,0.6;l2=0.85;l3=0.2".replace(",", ":") + ":2",
                 "--resolution", "16", "--out", str(tmp_path / "d")])  # fmt: skip
    assert code in (0, 2)
    code = main(["design", "--grid", "l0=0.7;l1=0.5:0.6:2;l2=0.85;l3=0.2", "--resolution", "16",
                 "--out", str(tmp_path / "d")])  # fmt: skip
    assert code == 0 and (tmp_path / "d" / "ranking.csv").read_text().count("\n") == 3
    code = main(["workspace", "yoshikawa-fig3", "--resolution", "1"])
    assert code == 2 and "resolution" in capsys.readouterr().err


def test_planar_rows_in_blocks_give_the_same_map(monkeypatch: pytest.MonkeyPatch) -> None:
    from redundancy.analysis import workspace as ws

    arm = PlanarArm3R.from_robot(rd.get_model("yoshikawa-fig3"))
    xs, ys = ws.planar_grid(arm, 9)
    whole = planar_best_w_rows(arm, xs, ys, phis=90)
    monkeypatch.setattr(ws, "PLANAR_BLOCK_ELEMENTS", 2 * 9 * 90)  # two rows a block
    np.testing.assert_array_equal(planar_best_w_rows(arm, xs, ys, phis=90), whole)
    assert np.isfinite(whole).any() and np.isnan(whole).any()


@pytest.mark.parametrize("model", ["yoshikawa-fig3", "panda"])
@pytest.mark.parametrize("resolution", [1, 4001])
def test_resolution_out_of_range_is_refused(model: str, resolution: int) -> None:
    with pytest.raises(rd.InputError, match="resolution must be between 2 and 4000"):
        workspace_map(rd.get_model(model), resolution)


# -- several processes into one --out folder (issue 26, item 6) --------------------------

ROOT = Path(__file__).resolve().parents[1]
# a sweep of many chunks of almost no work: the processes write chunk files in step,
# which is when two runs that shared temporary names failed (1 try in 5 at 1000 chunks,
# 2 in 5 at 2000; test_two_processes_saving_one_chunk_never_collide fails every time)
RACE = ["workspace", "panda", "--resolution", "12", "--samples", "1000", "--chunks", "1000"]


def _cli(argv: list[str]) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.Popen([sys.executable, "-m", "redundancy", *argv], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip


def _save_many(path: str, start: multiprocessing.synchronize.Event, times: int) -> None:
    from redundancy.analysis.sweep import _save

    start.wait()
    for _ in range(times):
        _save(Path(path), np.arange(2000.0))


def test_two_processes_saving_one_chunk_never_collide(tmp_path: Path) -> None:
    """Two processes writing the same chunk 300 times each at once: no error, and the chunk
    and its record agree (with one temporary name per chunk this failed within a few tries)."""
    from redundancy.analysis.sweep import _load

    ctx = multiprocessing.get_context("spawn")
    start = ctx.Event()
    path = tmp_path / "k-00000.npy"
    procs = [ctx.Process(target=_save_many, args=(str(path), start, 300)) for _ in range(2)]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(timeout=300)
    assert [p.exitcode for p in procs] == [0, 0]
    loaded = _load(path)
    assert loaded is not None
    np.testing.assert_array_equal(loaded, np.arange(2000.0))
    assert sorted(f.name for f in tmp_path.iterdir()) == ["k-00000.json", "k-00000.npy"]


@pytest.mark.slow
def test_two_identical_workspace_runs_into_one_out_both_succeed(tmp_path: Path) -> None:
    """The issue's race, rerun: two identical runs at once into one --out, three times. Both
    exit 0 with the same summary, and the map on disk is that summary's map."""
    for attempt in range(3):
        out = tmp_path / f"w{attempt}"
        procs = [_cli([*RACE, "--out", str(out), "--json"]) for _ in range(2)]
        results = [p.communicate(timeout=600) for p in procs]
        for p, (_, stderr) in zip(procs, results, strict=True):
            assert p.returncode == 0, stderr
            assert "error" not in stderr
        first, second = (json.loads(r[0]) for r in results)
        assert first == second
        with np.load(out / "workspace.npz") as m:
            values = m["values"]
        assert np.nanmean(values) == pytest.approx(first["average_w"], rel=1e-12)
        assert not list((out / "chunks").glob("*.tmp"))  # every temporary renamed or removed
        assert not (out / LOCK_NAME).exists()


def test_a_second_run_into_a_held_out_folder_says_so_and_waits(tmp_path: Path) -> None:
    """While a run holds the folder, another run into it writes nothing and says that it
    waits (naming the holder); once the holder is done it runs and exits 0."""
    out = tmp_path / "w"
    with folder_lock(out):
        proc = _cli(["workspace", "yoshikawa-fig2", "--resolution", "8", "--out", str(out)])
        assert proc.stderr is not None
        line = proc.stderr.readline()  # blocks until the run has found the folder held
        assert f"another run (pid {os.getpid()}) is writing into {out}; waiting" in line
        time.sleep(1.0)
        assert proc.poll() is None  # still waiting
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]  # nothing written
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    assert (out / "workspace.npz").is_file() and "wrote" in stdout
    assert not (out / LOCK_NAME).exists()


def test_a_lock_of_a_killed_run_does_not_block(tmp_path: Path) -> None:
    """A run killed with SIGKILL while it holds the folder leaves its lock file behind; the
    next run goes ahead at once (the kernel released the lock) without waiting."""
    out = tmp_path / "w"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\n"
         "from redundancy.outdir import folder_lock\n"
         f"with folder_lock({str(out)!r}):\n"
         "    print('held', flush=True)\n"
         "    time.sleep(600)\n"],
        env=dict(os.environ, PYTHONPATH=str(ROOT / "src")), stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert holder.stdout is not None and holder.stdout.readline() == "held\n"
    holder.send_signal(signal.SIGKILL)
    holder.wait(timeout=60)
    assert lock_holder(out) == holder.pid  # its lock file is still there
    proc = _cli(["workspace", "yoshikawa-fig2", "--resolution", "8", "--out", str(out)])
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0 and "waiting" not in stderr, stderr
    assert (out / "workspace.npz").is_file() and "wrote" in stdout


@pytest.mark.slow
def test_workspace_resumes_after_sigkill(tmp_path: Path) -> None:
    """A sweep killed with SIGKILL halfway is resumed by the same command: the chunks it
    finished are reused (not rewritten), and the map equals an uninterrupted run's."""
    argv = ["workspace", "panda", "--resolution", "12", "--samples", "4000", "--chunks", "400",
            "--json"]  # fmt: skip
    out = tmp_path / "killed"
    proc = _cli([*argv, "--out", str(out)])
    chunks = out / "chunks"
    deadline = time.monotonic() + 300
    while len(list(chunks.glob("*.json"))) < 40 and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    # the chunks finished with their records (one may lack its record: killed between)
    done = {
        f: f.stat().st_mtime_ns for f in chunks.glob("*.npy") if f.with_suffix(".json").exists()
    }
    assert 40 <= len(done) < 400  # killed halfway
    resumed = _cli([*argv, "--out", str(out)])
    stdout, stderr = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, stderr
    assert all(
        f.stat().st_mtime_ns == t for f, t in done.items() if f.with_suffix(".json").exists()
    )
    clean = _cli([*argv, "--out", str(tmp_path / "clean")])
    clean_out, _ = clean.communicate(timeout=600)
    assert clean.returncode == 0
    with np.load(out / "workspace.npz") as a, np.load(tmp_path / "clean" / "workspace.npz") as b:
        np.testing.assert_array_equal(a["values"], b["values"])
        np.testing.assert_array_equal(a["count"], b["count"])
    assert json.loads(stdout)["average_w"] == json.loads(clean_out)["average_w"]


def test_folder_lock_is_reentrant_and_leaves_no_empty_folders(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b"
    with folder_lock(out), folder_lock(out):  # a library call inside the command's lock
        assert lock_holder(out) == os.getpid()
    assert not (tmp_path / "a").exists()  # made here, left empty: removed again
    with folder_lock(out):
        (out / "kept.txt").write_text("x")
    assert sorted(p.name for p in out.iterdir()) == ["kept.txt"]


def test_temporaries_of_dead_writers_are_removed_and_others_kept(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    dead = int(proc.stdout)
    old = time.time() - STALE_TEMP_AGE_S - 60
    files = {
        "dead-old": tmp_path / f"k-00001.npy.{dead}-0123abcd.tmp",
        "dead-young": tmp_path / f"k-00002.npy.{dead}-0123abcd.tmp",
        "alive-old": tmp_path / f"k-00003.npy.{os.getppid()}-0123abcd.tmp",
        "chunk": tmp_path / "k-00004.npy",
    }
    for name, f in files.items():
        f.write_bytes(b"x")
        if name != "dead-young":
            os.utime(f, (old, old))
    assert remove_stale_temps(tmp_path) == [files["dead-old"]]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        files[k].name for k in ("dead-young", "alive-old", "chunk")
    )
