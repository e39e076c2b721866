"""The reaching benchmark's protocol on small runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

import redundancy as rd
from redundancy.cli.main import main
from redundancy.control import qp_kernels as QK
from redundancy.control import reach_kernels as RK
from redundancy.errors import InputError
from redundancy.reaching import (
    LAWS,
    PROTOCOL,
    Protocol,
    benchmark_robot,
    reaching_benchmark,
    sample_trials,
)
from redundancy.reaching.protocol import make_law, run_trials, sampling_bounds
from redundancy.reaching.report import paired_stats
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


@pytest.mark.slow
def test_a_seed_gives_the_same_table_twice() -> None:
    a = without_times(reaching_benchmark("panda", trials=30, seed=11).as_json())
    b = without_times(reaching_benchmark("panda", trials=30, seed=11).as_json())
    c = without_times(reaching_benchmark("panda", trials=30, seed=12).as_json())
    assert a == b and a != c
    assert set(a["controllers"]) == {"rrmc", "park", "mmc", "qp-manipulability", a["best"]}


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
    res = reaching_benchmark("ur5", trials=20, seed=1)  # every default law, mmc included
    assert res.controllers["rrmc"].arrived > 0.3
    assert res.controllers["mmc"].arrived > 0.3 and res.paired is not None


def test_cli_json(capsys: pytest.CaptureFixture[str], tmp_path) -> None:  # type: ignore[no-untyped-def]
    code = main(
        ["benchmark", "reaching", "--trials", "25", "--seed", "2", "--json", "--out", str(tmp_path)]
    )
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(data["controllers"]) == {"rrmc", "park", "mmc", "qp-manipulability", "qp-lookahead"}
    assert data["best"] == "qp-lookahead" and data["seeds"] == [2] and data["trials"] == 25
    assert data["limit_check"] == "all"
    for stats in data["controllers"].values():
        assert {"arrived", "failed", "missed", "not_arrived", "mean_w", "final_w", "trials",
                "step_time", "plan_time"} <= set(stats)  # fmt: skip
        assert stats["trials"] == 25
        assert stats["not_arrived"] == pytest.approx(stats["failed"] + stats["missed"])
        assert stats["step_time"] > 0
    assert data["controllers"]["qp-lookahead"]["plan_time"] > 0
    assert data["controllers"]["mmc"]["plan_time"] == 0
    assert set(data["paired"]) == {"best", "reference", "trials_both_arrived", "mean_w_difference",
                                   "standard_error", "only_best_arrived",
                                   "only_reference_arrived"}  # fmt: skip
    rows = (tmp_path / "trials.csv").read_text().splitlines()
    assert len(rows) == 1 + 5 * 25 and rows[0].startswith("controller,seed,trial,outcome")
    code = main(["benchmark", "reaching", "--controllers", "rrmc,nope", "--trials", "2"])
    assert code == 2 and "known controllers" in capsys.readouterr().err
    code = main(["benchmark", "reaching", "--limit-check", "some", "--trials", "2"])
    assert code == 2 and "--limit-check" in capsys.readouterr().err
    assert LAWS["rrmc"].published and LAWS["park"].published and LAWS["mmc"].published


def test_the_two_limit_rules() -> None:
    """published checks joints 1 to n - 2 (the original code's range(n - 2)); all checks every one.

    The independent harness: rrmc fails in 18.5 % of seed 0's 2,000 trials under all,
    15.9 % under published.
    """
    panda = benchmark_robot("panda")
    starts, _, poses = sample_trials(panda, 2000, 0)
    law = make_law("rrmc", panda)
    o_all, s_all, w_all = run_trials(law, starts, poses, PROTOCOL)
    o_pub, s_pub, w_pub = run_trials(law, starts, poses, Protocol(limit_check="published"))
    assert (o_all == RK.FAILED).mean() == pytest.approx(0.185, abs=0.003)
    assert (o_pub == RK.FAILED).mean() == pytest.approx(0.159, abs=0.003)
    # a failure under published is one under all, no later (joint 6 or 7 may stop it first);
    # the two runs are the same motion until all's end
    pub_failed = o_pub == RK.FAILED
    assert np.all(o_all[pub_failed] == RK.FAILED)
    assert np.all(s_all[pub_failed] <= s_pub[pub_failed])
    for i in np.flatnonzero(o_all == RK.FAILED)[:50]:
        np.testing.assert_array_equal(w_all[i, : s_all[i]], w_pub[i, : s_all[i]])
    # a goal reached by passing joint 7's limit: failed under all, not under published
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.7, panda.upper[6] - 0.05])
    goal = q.copy()
    goal[6] = panda.upper[6] + 0.4
    pose = rd.tool_pose(panda, goal)[None].copy()
    o, s, _ = run_trials(law, q[None], pose, PROTOCOL)
    assert o[0] == RK.FAILED
    o, s, _ = run_trials(law, q[None], pose, Protocol(limit_check="published"))
    assert o[0] != RK.FAILED and s[0] > 10
    with pytest.raises(InputError, match="limit check"):
        Protocol(limit_check="joints")


def test_paired_statistics_by_hand() -> None:
    best = np.array([0.10, 0.20, 0.30, 0.40, 0.25])
    ref = np.array([0.10, 0.10, 0.20, 0.50, 0.05])
    arr_b = np.array([True, True, True, False, True])
    arr_r = np.array([True, True, False, True, True])
    p = paired_stats("a", "b", best, ref, arr_b, arr_r)
    d = np.array([0.0, 0.1, 0.2])  # trials 0, 1, 4
    assert p.trials_both_arrived == 3
    assert p.mean_w_difference == pytest.approx(0.1)
    assert p.standard_error == pytest.approx(np.std(d, ddof=1) / np.sqrt(3))
    assert (p.only_best_arrived, p.only_reference_arrived) == (1, 1)


def test_paired_statistics_on_a_small_fixed_run() -> None:
    res = reaching_benchmark("panda", trials=40, seed=5,
                             controllers=["rrmc", "mmc", "qp-manipulability"])  # fmt: skip
    assert res.best == "qp-manipulability"  # the only law of the project in this run
    p = res.paired
    assert p is not None and (p.best, p.reference) == ("qp-manipulability", "mmc")
    w = {k: [np.mean(r.w[i, : r.steps[i] + 1]) for i in range(40)] for k, r in res.records.items()}
    a = {k: r.outcome == RK.ARRIVED for k, r in res.records.items()}
    both = a["qp-manipulability"] & a["mmc"]
    d = (np.array(w["qp-manipulability"]) - np.array(w["mmc"]))[both]
    assert p.trials_both_arrived == both.sum() > 20
    assert p.mean_w_difference == pytest.approx(d.mean(), rel=1e-12)
    assert p.standard_error == pytest.approx(d.std(ddof=1) / np.sqrt(d.size), rel=1e-12)
    assert p.only_best_arrived == (a["qp-manipulability"] & ~a["mmc"]).sum()
    assert p.only_reference_arrived == (a["mmc"] & ~a["qp-manipulability"]).sum()
    assert res.as_json()["paired"] == p.as_dict()
    # without mmc in the run there is no paired comparison
    assert reaching_benchmark("panda", trials=5, seed=5, controllers=["rrmc"]).paired is None


@pytest.mark.slow
def test_best_law_leaves_mmc_behind_on_a_seed_no_gain_was_chosen_on() -> None:
    """Issue 11, point 4, on seed 3 (the gains were chosen on seeds 1 and 2)."""
    res = reaching_benchmark("panda", trials=2000, seed=3)
    assert res.best == "qp-lookahead"
    best, mmc = res.controllers[res.best], res.controllers["mmc"]
    assert best.arrived >= 0.97 and best.failed == 0.0
    assert best.mean_w >= 1.03 * mmc.mean_w
    p = res.paired
    assert p is not None and p.mean_w_difference > 5 * p.standard_error
    assert p.only_best_arrived > 10 * p.only_reference_arrived
    # and the published laws are what they are: they fail where the QP laws do not
    for name in ("rrmc", "park"):
        assert res.controllers[name].failed > 0.1


def without_times(data: dict) -> dict:  # type: ignore[type-arg]
    """A run's JSON without the wall times (which differ from run to run)."""
    out = json.loads(json.dumps(data))
    for stats in out["controllers"].values():
        for key in ("step_time", "plan_time", "plan_time_mean"):
            stats.pop(key)
    return out  # type: ignore[no-any-return]


@pytest.mark.slow
def assert_same_numbers(a: object, b: object, path: str = "") -> None:
    """Equal structure and values, floats to 1e-12 relative."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            assert_same_numbers(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list | tuple) and isinstance(b, list | tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_numbers(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-15), path
    else:
        assert a == b, path


def test_dask_cluster_gives_the_same_table() -> None:
    distributed = pytest.importorskip("dask.distributed")
    local = reaching_benchmark("panda", trials=60, seed=9)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:  # fmt: skip
        remote = reaching_benchmark("panda", trials=60, seed=9, scheduler=cluster.scheduler_address,
                                    chunks=4)  # fmt: skip
    # the same table to rounding: float sums may run in another order in a worker process
    # (a fresh-clone CI run differed in the 16th digit of a paired mean)
    assert_same_numbers(without_times(remote.as_json()), without_times(local.as_json()))
    for name in local.outcomes:
        np.testing.assert_array_equal(remote.outcomes[name], local.outcomes[name])
        np.testing.assert_allclose(remote.w[name], local.w[name], rtol=1e-12, atol=1e-15)
        assert np.all(remote.records[name].seconds > 0)
