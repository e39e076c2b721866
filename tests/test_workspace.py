"""Workspace maps and design comparison; sweeps on a real Dask cluster; resuming."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redundancy as rd
from redundancy.analysis.design import compare_designs, parse_grid
from redundancy.analysis.sweep import run_chunks
from redundancy.analysis.workspace import PlanarArm3R, _w_planar, planar_best_w_rows, workspace_map
from redundancy.cli.main import main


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
