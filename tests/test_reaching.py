"""The reaching benchmark's protocol on small runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

import redundancy as rd
from redundancy.cli.main import main
from redundancy.control import qp_kernels as QK
from redundancy.control import reach_kernels as RK
from redundancy.reaching import LAWS, PROTOCOL, benchmark_robot, reaching_benchmark, sample_trials
from redundancy.reaching.protocol import make_law, run_trials, sampling_bounds
from redundancy.transforms import from_rpy


def test_sampling_intervals() -> None:
    panda = benchmark_robot("panda")
    lo, hi = sampling_bounds(panda)
    r = np.abs(panda.lower) + np.abs(panda.upper)
    np.testing.assert_allclose(lo, panda.lower + 0.27 * r)
    np.testing.assert_allclose(hi, panda.upper - 0.27 * r)
    assert lo[3] == pytest.approx(-3.0718 + 0.27 * (3.0718 + 0.0698))
    starts, goals, poses = sample_trials(panda, 500, 3)
    for Q in (starts, goals):
        assert np.all(lo <= Q) and np.all(hi >= Q)
    np.testing.assert_allclose(poses[7], rd.tool_pose(panda, goals[7]))


def test_end_frame_is_the_rotated_flange() -> None:
    panda = benchmark_robot("panda")
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.7, 0.3])
    flange = rd.tool_pose(rd.get_model("panda"), q)
    np.testing.assert_allclose(
        rd.tool_pose(panda, q), flange @ rd.transforms.rot_z(-np.pi / 4), atol=1e-15
    )
    assert panda.task.name == "pose"


def test_servo_error_is_in_the_end_effector_frame() -> None:
    Te = from_rpy((0.3, -0.2, 0.5), (0.4, 0.1, -0.7))
    offset = from_rpy((0.05, -0.02, 0.01), (0.1, -0.2, 0.3))  # expressed in the e-e frame
    e = np.empty(6)
    QK.servo_error(Te, Te @ offset, e)
    np.testing.assert_allclose(e[:3], (0.05, -0.02, 0.01), atol=1e-14)
    np.testing.assert_allclose(e[3:], (0.1, -0.2, 0.3), atol=1e-14)  # ZYX roll, pitch, yaw


@pytest.mark.slow
def test_arrival_at_start_and_failure_at_a_limit() -> None:
    panda = benchmark_robot("panda")
    law = make_law("rrmc", panda)
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.7, 0.3])
    o, s, W = run_trials(law, q[None], rd.tool_pose(panda, q)[None].copy(), PROTOCOL)
    assert (
        o[0] == RK.ARRIVED and s[0] == 0 and W[0, 0] == pytest.approx(rd.manipulability(panda, q))
    )
    # a goal beyond joint 1's limit, reachable only by passing it: the clamp stops the arm there
    near = q.copy()
    near[0] = panda.upper[0] - 0.01
    goal = near.copy()
    goal[0] = panda.upper[0] + 0.5  # the same arm rotated past the limit
    o, s, W = run_trials(law, near[None], rd.tool_pose(panda, goal)[None].copy(), PROTOCOL)
    assert o[0] == RK.FAILED and 0 < s[0] < 10


def test_averages_are_over_trials_every_controller_arrived() -> None:
    res = reaching_benchmark("panda", trials=40, seed=5, controllers=["rrmc", "park"])
    sel = res.all_arrived
    assert 0 < sel.sum() < 40
    for name in ("rrmc", "park"):
        w, s = res.w[name], res.steps[name]
        means = [np.mean(w[i, : s[i] + 1]) for i in np.flatnonzero(sel)]
        finals = [w[i, s[i]] for i in np.flatnonzero(sel)]
        assert res.controllers[name].mean_w == pytest.approx(np.mean(means))
        assert res.controllers[name].final_w == pytest.approx(np.mean(finals))
        c = res.controllers[name]
        assert c.arrived + c.failed + c.missed == pytest.approx(1.0)


def test_a_seed_gives_the_same_table_twice() -> None:
    a = reaching_benchmark("panda", trials=30, seed=11).as_json()
    b = reaching_benchmark("panda", trials=30, seed=11).as_json()
    c = reaching_benchmark("panda", trials=30, seed=12).as_json()
    assert a == b and a != c
    assert set(a["controllers"]) == {"rrmc", "park", a["best"]}


def test_ur5_has_no_null_space_to_use() -> None:
    """6 joints, 6-D task: the null-space term vanishes, park's step is rrmc's."""
    ur5 = benchmark_robot("ur5")
    rrmc, park = make_law("rrmc", ur5), make_law("park", ur5)
    starts, _, poses = sample_trials(ur5, 20, 1)
    nu = np.array([0.05, -0.02, 0.03, 0.1, 0.0, -0.1])
    for q in starts:
        if rd.singular_values(ur5, q)[-1] < 1e-3:
            continue
        a = rrmc.step(q, poses[0], nu).copy()
        b = park.step(q, poses[0], nu).copy()
        np.testing.assert_allclose(b, a, atol=1e-9 * max(1.0, np.abs(a).max()))
        assert park.info.null_speed < 1e-6
    res = reaching_benchmark("ur5", trials=20, seed=1, controllers=["rrmc", "park"])
    assert res.controllers["rrmc"].arrived > 0.3


def test_cli_json(capsys: pytest.CaptureFixture[str], tmp_path) -> None:  # type: ignore[no-untyped-def]
    code = main(
        ["benchmark", "reaching", "--trials", "25", "--seed", "2", "--json", "--out", str(tmp_path)]
    )
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert {"rrmc", "park", data["best"]} <= set(data["controllers"])
    for stats in data["controllers"].values():
        assert {"arrived", "failed", "missed", "mean_w", "final_w", "trials"} <= set(stats)
        assert stats["trials"] == 25
    assert (tmp_path / "trials.csv").read_text().count("\n") == 1 + 3 * 25
    code = main(["benchmark", "reaching", "--controllers", "rrmc,nope", "--trials", "2"])
    assert code == 2 and "known controllers" in capsys.readouterr().err
    assert LAWS["rrmc"].published and LAWS["park"].published


def test_best_law_beats_the_published_mmc_on_2000_trials() -> None:
    """Haviland & Corke's table: MMC mean w 0.0942 and 8.0 % failures, the best there."""
    res = reaching_benchmark("panda", trials=2000, seed=0)
    best = res.controllers[res.best]
    assert not LAWS[res.best].published
    assert best.mean_w > 0.0942
    assert best.failed < 0.080
    # and the published laws are what they are: worse on both counts here
    for name in ("rrmc", "park"):
        assert res.controllers[name].mean_w < best.mean_w
        assert res.controllers[name].failed > best.failed


@pytest.mark.slow
def test_dask_cluster_gives_the_same_table() -> None:
    distributed = pytest.importorskip("dask.distributed")
    local = reaching_benchmark("panda", trials=60, seed=9)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:  # fmt: skip
        remote = reaching_benchmark("panda", trials=60, seed=9, scheduler=cluster.scheduler_address,
                                    chunks=4)  # fmt: skip
    assert remote.as_json() == local.as_json()
    for name in local.outcomes:
        np.testing.assert_array_equal(remote.outcomes[name], local.outcomes[name])
        np.testing.assert_array_equal(remote.w[name], local.w[name])
