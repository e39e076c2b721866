"""The simulator, the Figure 3/4 runs, results on disk, and runs that stop early."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import redundancy as rd
from redundancy.cli.main import main
from redundancy.control import CustomCriterion, GradientProjection, Manipulability, RateLimit
from redundancy.simulation import (
    Circle,
    FunctionTrajectory,
    Hold,
    Line,
    Result,
    Waypoints,
    get_scenario,
    simulate,
)


@pytest.fixture(scope="module")
def fig3_runs() -> dict[str, Result]:
    sc = get_scenario("yoshikawa-fig3")
    return {name: sc.run(name) for name in ("pseudoinverse", "manipulability")}


def test_figure3_pseudoinverse_falls_into_the_singularity(fig3_runs: dict[str, Result]) -> None:
    r = fig3_runs["pseudoinverse"]
    assert r.w[0] == pytest.approx(0.056, abs=5e-4)
    assert r.w.min() < 0.012
    after4 = r.t >= 4.0
    assert np.all(np.abs(np.degrees(r.q[after4, 1]) - 180.0) < 2.0)  # the elbow stays folded
    assert r.tracking_error.max() < 1e-4


def test_figure3_gradient_projection_reaches_the_best_posture(fig3_runs: dict[str, Result]) -> None:
    r = fig3_runs["manipulability"]
    arm = rd.get_model("yoshikawa-fig3")
    for t in np.arange(4.0, 10.01, 1.0):
        k = int(np.argmin(np.abs(r.t - t)))
        best = rd.self_motion(arm, r.r[k], step=0.02, seeds=40).w_max
        assert r.w[k] >= 0.95 * best, f"t = {t}: w = {r.w[k]:.4f} < 0.95 x {best:.4f}"
    assert r.tracking_error.max() < 1e-4
    np.testing.assert_allclose(r.r_ref[-1], r.r_ref[0] + [0.0, -0.1], atol=1e-12)


@pytest.mark.parametrize("law", ["manipulability", "reference-posture"])
def test_self_motion_keeps_the_task(law: str) -> None:
    """r* held fixed: the joints move, the end point stays (feedback 6.4 on)."""
    arm = rd.get_model("yoshikawa-fig3")
    q0 = np.radians([-90.0, 175.0, 0.0])
    ctrl = rd.control.make_controller(law, arm, k1=5.0, feedback=3.0, q_ref=np.radians([-20, 120, 60]),
                                      h2=0.3)  # fmt: skip
    r = simulate(ctrl, Hold(), q0, duration=10.0, dt=0.01)
    assert np.linalg.norm(r.q[-1] - r.q[0]) > 0.3
    drift = np.linalg.norm(r.r - r.r[0], axis=1).max()
    assert drift < 1e-6


def test_self_motion_on_the_panda_pose_task() -> None:
    panda = rd.get_model("panda")
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    null = np.linalg.svd(rd.jacobian(panda, q0))[2][-1]  # the one self-motion direction
    ctrl = rd.control.make_controller("reference-posture", panda, k1=1.0, feedback=3.0,
                                      q_ref=q0 + 0.5 * null, h2=0.3)  # fmt: skip
    r = simulate(ctrl, Hold(), q0, duration=10.0, dt=0.01)
    assert np.linalg.norm(r.q[-1] - r.q[0]) > 0.1
    assert r.tracking_error.max() < 1e-6
    assert r.criterion[-1] > r.criterion[0]


def test_rate_limit_holds_at_every_step() -> None:
    sc = get_scenario("yoshikawa-fig3")
    arm = sc.robot()
    free = simulate(GradientProjection(arm, Manipulability(), k1=50.0), sc.trajectory, sc.q0,
                    duration=3.0, dt=0.005)  # fmt: skip
    capped = simulate(
        GradientProjection(arm, Manipulability(), k1=50.0, rate_limit=RateLimit(k3=0.4, qdot_h=1.0)),
        sc.trajectory, sc.q0, duration=3.0, dt=0.005,
    )  # fmt: skip
    assert free.null_speed.max() > 0.4  # k1 alone would exceed the limit
    assert np.all(capped.null_speed <= 0.4 + 1e-12)
    assert capped.tracking_error.max() < 1e-4
    assert np.any(capped.k1 < 50.0)


def test_result_round_trips(tmp_path: Path, fig3_runs: dict[str, Result]) -> None:
    r = fig3_runs["manipulability"]
    for name in ("run.npz", "run.csv"):
        back = Result.load(
            r.save_npz(tmp_path / name) if name.endswith("npz") else r.save_csv(tmp_path / name)
        )
        assert back.equals(r)
        assert back.meta["scenario"] == "yoshikawa-fig3"
    with pytest.raises(rd.InputError, match="unknown result format"):
        Result.load(r.save_npz(tmp_path / "x.npz").rename(tmp_path / "x.txt"))


def test_sampling_at_100_hz(fig3_runs: dict[str, Result]) -> None:
    r = fig3_runs["pseudoinverse"]
    s = r.sample(100.0)
    assert len(s) == 1001 and s.t[1] == pytest.approx(0.01)
    s10 = r.sample(10.0)
    np.testing.assert_allclose(np.diff(s10.t), 0.1, atol=1e-9)


def test_trajectories_velocity_is_the_derivative() -> None:
    trajs = [
        Line(velocity=(0.1, -0.2, 0.05), start=(0.3, 0.1, 0.2)),
        Waypoints(points=[(0, 0, 0), (0.1, 0, 0), (0.1, 0.2, 0.1)], times=[0, 1, 3]),
        Circle(center=(0.4, 0.0, 0.3), radius=0.1, period=4.0, normal=(0, 1, 1)),
        FunctionTrajectory(lambda t: (np.sin(t), t**2, 0.0)),
    ]
    h = 1e-6
    for tr in trajs:
        for t in (0.3, 1.7, 2.5):
            _, v = tr.at(t)
            fd = (tr.at(t + h)[0] - tr.at(t - h)[0]) / (2 * h)
            np.testing.assert_allclose(v, fd, atol=1e-6)
    c = trajs[2]
    assert np.linalg.norm(c.at(1.1)[0] - np.array([0.4, 0.0, 0.3])) == pytest.approx(0.1)


def test_trajectory_leaving_the_workspace_stops_with_the_run_kept() -> None:
    sc = get_scenario("yoshikawa-fig3")
    with pytest.raises(rd.SimulationError, match=r"stopped at t = .* s") as exc:
        simulate(
            sc.controller("manipulability"), Line(velocity=(0.5, 0.0, 0.0)), sc.q0, duration=10.0
        )
    err = exc.value
    assert 0.5 < err.t < 5.0
    assert len(err.result) > 10 and not err.result.completed
    assert err.result.t[-1] == pytest.approx(err.t)
    assert "tracking error" in str(err) or "diverged" in str(err)


def test_nan_criterion_and_divergence_are_named() -> None:
    sc = get_scenario("yoshikawa-fig3")
    arm = sc.robot()
    nan_after = CustomCriterion(lambda q: float("nan") if q[2] > 0.05 else float(q[2]), name="bad")
    with pytest.raises(rd.SimulationError, match="criterion 'bad' returned nan") as exc:
        simulate(GradientProjection(arm, nan_after, k1=1.0), sc.trajectory, sc.q0, duration=5.0)
    assert exc.value.t > 0 and len(exc.value.result) > 0
    huge = CustomCriterion(lambda q: 0.0, lambda q: np.full(3, 1e9), name="huge")
    with pytest.raises(rd.SimulationError, match="diverged"):
        simulate(GradientProjection(arm, huge, k1=1.0), sc.trajectory, sc.q0, duration=1.0)


def test_bad_simulation_input() -> None:
    sc = get_scenario("yoshikawa-fig3")
    ctrl = sc.controller()
    with pytest.raises(rd.InputError, match="dt"):
        simulate(ctrl, sc.trajectory, sc.q0, duration=1.0, dt=0.0)
    with pytest.raises(rd.InputError, match="method"):
        simulate(ctrl, sc.trajectory, sc.q0, duration=1.0, method="leapfrog")
    with pytest.raises(rd.InputError, match="duration"):
        simulate(ctrl, sc.trajectory, sc.q0)
    with pytest.raises(rd.InputError, match="known scenarios"):
        get_scenario("fig99")


def test_simulate_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["simulate", "yoshikawa-fig3", "--controller", "pseudoinverse", "--json"])
    out = capsys.readouterr().out
    data = json.loads(out)
    assert code == 0
    assert {"w_min", "w_final", "max_tracking_error", "q_final"} <= data["summary"].keys()
    assert {"t", "w", "q", "r", "r_ref"} <= data["series"].keys()
    assert len(data["series"]["t"]) == 1001
    assert data["summary"]["w_min"] < 0.012


def test_simulate_cli_writes_files_and_keeps_partial_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["simulate", "yoshikawa-fig3", "--k1", "5", "--out", str(tmp_path / "ok")])
    assert code == 0
    for f in ("result.npz", "result.csv", "arm.png", "w.png"):
        assert (tmp_path / "ok" / f).stat().st_size > 0
    capsys.readouterr()
    code = main(["simulate", "yoshikawa-fig3", "--duration", "-1"])
    assert code == 2 and "duration" in capsys.readouterr().err


def test_compiled_loop_equals_the_python_loop() -> None:
    """A Line takes the compiled loop; the same line as a callable takes the Python loop."""
    sc = get_scenario("yoshikawa-fig3")
    p0 = rd.tool_pose(sc.robot(), sc.q0)[:3, 3]
    as_function = FunctionTrajectory(lambda t: (p0 + np.array([0.0, -0.01, 0.0]) * t,
                                                np.array([0.0, -0.01, 0.0])))  # fmt: skip
    for law in ("pseudoinverse", "manipulability"):
        for method in ("rk4", "euler"):
            fast = simulate(sc.controller(law), sc.trajectory, sc.q0, duration=4.0, method=method)
            slow = simulate(sc.controller(law), as_function, sc.q0, duration=4.0, method=method)
            assert fast.equals(slow, tol=1e-12)
    with pytest.raises(rd.SimulationError, match="tracking error") as exc:
        simulate(
            sc.controller("manipulability"), Line(velocity=(0.5, 0.0, 0.0)), sc.q0, duration=10.0
        )
    with pytest.raises(rd.SimulationError, match="tracking error") as exc2:
        simulate(sc.controller("manipulability"),
                 FunctionTrajectory(lambda t: (p0 + np.array([0.5, 0.0, 0.0]) * t, np.array([0.5, 0.0, 0.0]))),
                 sc.q0, duration=10.0)  # fmt: skip
    assert exc.value.t == pytest.approx(exc2.value.t)
    assert exc.value.result.equals(exc2.value.result, tol=1e-9)


@pytest.mark.slow
def test_animation_gif(tmp_path: Path) -> None:
    from PIL import Image

    from redundancy.plotting.animation import animate

    sc = get_scenario("yoshikawa-fig3")
    run = sc.run("manipulability", duration=1.0)
    gif = animate(sc.robot(), run, tmp_path / "run.gif", fps=10)
    with Image.open(gif) as im:
        assert im.n_frames == 11
    with pytest.raises(rd.InputError, match=r"\.gif or \.mp4"):
        animate(sc.robot(), run, tmp_path / "run.avi")
    assert main(["simulate", "yoshikawa-fig3", "--animate", str(tmp_path / "x.avi")]) == 2


@pytest.mark.slow
def test_two_different_runs_into_one_out_leave_one_whole_result(tmp_path: Path) -> None:
    """Two different simulations at once into one --out (issue 26, item 6): both exit 0,
    one says it waited, and result.npz and result.csv are both whole and of the same run,
    the one that finished last. Before the folder lock, result.npz was a mix of the two
    writers' bytes (Bad CRC-32) in 3 tries of 4."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"))
    for attempt in range(2):
        out = tmp_path / f"run{attempt}"
        argv = ["--q0", "0.3,0.6,0.9", "--velocity", "0.05,0", "--duration", "3",
                "--dt", "0.0005", "--out", str(out)]  # fmt: skip
        cmd = [sys.executable, "-m", "redundancy", "simulate"]
        procs = {
            model: subprocess.Popen([*cmd, model, *argv], env=env, text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            for model in ("yoshikawa-fig2", "yoshikawa-fig3")
        }  # fmt: skip
        errs = {m: p.communicate(timeout=600)[1] for m, p in procs.items()}
        assert all(p.returncode == 0 for p in procs.values()), errs
        waited = [m for m, e in errs.items() if "waiting for it to finish" in e]
        a, b = Result.load(out / "result.npz"), Result.load(out / "result.csv")
        assert a.meta == b.meta and a.equals(b, tol=1e-12)
        assert len(a) == 6001
        if waited:  # the runs overlapped: the one that waited wrote last
            assert waited == [a.meta["robot"]]
