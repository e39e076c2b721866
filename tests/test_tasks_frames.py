"""Several frames at once (issue 21): `simulate --velocity FRAME=...`, follow_frames and
FrameTrackTask, and the issue's "Two hands, one step" bar on TIAGo dual through `reach`
and reach_frames (the held hand checked along the whole run, not only at the end)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import redundancy as rd
from redundancy.models.urdf import load_urdf
from redundancy.tasks import (
    PANDA_ACCELERATION_LIMITS,
    FrameTrackTask,
    KinematicState,
    follow_frames,
    reach_frames,
)
from redundancy.tasks.frame import rotation_log
from robot_data import erd_urdf

TIAGO = "tiago_description/robots/tiago_dual.urdf"
HANDS = ("arm_left_tool_link", "arm_right_tool_link")
ARM = [0.2, 0.3, -0.4, 1.5, 0.3, 0.2, 0.1]
Q0 = np.array([0.2, *ARM, *ARM])
PANDA_Q0 = "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4"


@pytest.fixture(scope="module")
def tiago() -> rd.Robot:
    return load_urdf(erd_urdf(TIAGO), tips=list(HANDS), collision=False)


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    from redundancy.cli.main import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _tree_args() -> list[str]:
    return ["--urdf", erd_urdf(TIAGO), "--tips", ",".join(HANDS),
            "--q0", ",".join(f"{v:g}" for v in Q0)]  # fmt: skip


def _exp(phi: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(phi))
    K = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if th == 0.0:
        return np.eye(3)
    return np.eye(3) + math.sin(th) / th * K + (1 - math.cos(th)) / th**2 * K @ K


# --- simulate --velocity FRAME=... ------------------------------------------------------


def test_simulate_moves_both_hands_of_tiago_dual_along_their_lines(
    tiago: rd.Robot, capsys: pytest.CaptureFixture[str]
) -> None:
    v_left = np.array([0.03, 0.0, 0.0])
    v_right = np.array([0.0, -0.03, 0.02, 0.0, 0.0, 0.1])
    code, out, err = _cli(capsys, "simulate", *_tree_args(),
                          "--velocity", f"{HANDS[0]}=0.03,0,0",
                          "--velocity", f"{HANDS[1]}=0,-0.03,0.02,0,0,0.1",
                          "--duration", "2", "--json")  # fmt: skip
    assert code == 0, err
    res = json.loads(out)
    # today's keys are kept, the frames' are added
    assert {"model", "summary", "series", "frames", "within_limits"} <= set(res)
    assert res["model"] == "tiago_dual" and res["summary"]["completed"] is True
    assert res["within_limits"] is True and res["acceleration_limits"] is False
    assert set(res["frames"]) == set(HANDS)
    series = res["series"]
    assert len(series["t"]) == 201 and np.array(series["r"]).shape == (201, 12)
    q_final = np.array(res["summary"]["q_final"])
    assert np.all(q_final >= tiago.lower) and np.all(q_final <= tiago.upper)
    for f, v in zip(HANDS, (v_left, v_right), strict=True):
        fr = res["frames"][f]
        assert fr["position_error"]["max"] < 1e-3 and fr["rotation_error"]["max"] < 1e-3
        # the reported final error is the distance of the final pose to the line's end
        P0 = rd.frame_pose(tiago, Q0, f)
        P = rd.frame_pose(tiago, q_final, f)
        goal = P0[:3, 3] + np.pad(v, (0, 6 - v.size))[:3] * 2.0
        assert np.linalg.norm(P[:3, 3] - goal) == pytest.approx(fr["position_error"]["final"],
                                                                abs=1e-12)  # fmt: skip
        w = np.pad(v, (0, 6 - v.size))[3:] * 2.0
        R_goal = _exp(w) @ P0[:3, :3]
        rot = np.linalg.norm(rotation_log(P[:3, :3] @ R_goal.T))
        assert rot == pytest.approx(fr["rotation_error"]["final"], abs=1e-9)
        # and the hand did move: 6 cm (left) and 7.2 cm (right) along the line
        assert np.linalg.norm(P[:3, 3] - P0[:3, 3]) > 0.05


def test_simulate_refuses_a_bad_frame_and_lists_the_valid_ones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, _, err = _cli(capsys, "simulate", *_tree_args(), "--velocity", "left_hand=0.03,0,0",
                        "--duration", "1")  # fmt: skip
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("redundancy: error: ") and "no frame 'left_hand'" in err
    assert all(f in err for f in HANDS)
    code, _, err = _cli(capsys, "simulate", "panda", "--q0", PANDA_Q0, "--velocity",
                        "hand=0,0.05,0", "--duration", "1")  # fmt: skip
    assert code == 2 and "frames: base, link1" in err and "tool" in err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--velocity", "tool=0,0.05,0", "--velocity", "0,0.05,0,0,0,0"], "every --velocity"),
        (["--velocity", "0,0.05,0,0,0,0", "--velocity", "0,0.05,0,0,0,0"], "need a frame each"),
        (
            ["--velocity", "tool=0,0.05,0", "--velocity", "tool=0,0,0.05"],
            "names frame 'tool' twice",
        ),
        (["--velocity", "tool=0,0.05"], "needs VX,VY,VZ or VX,VY,VZ,WX,WY,WZ, got 2"),
        (["--velocity", "tool=0,0.05,0", "--controller", "rrmc"], "--controller does not apply"),
        (["--velocity", "tool=0,0.05,0", "--method", "rk4"], "--method rk4 does not apply"),
        (["--velocity", "tool=0,0.05,0", "--feedback", "200"], "gain x dt must be <= 1"),
    ],
)
def test_simulate_frame_velocities_refuse_what_they_do_not_read(
    capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    code, _, err = _cli(capsys, "simulate", "panda", "--q0", PANDA_Q0, "--duration", "0.5", *extra)
    assert code == 2 and message in err, err
    assert err.count("\n") == 1


def test_simulate_tool_velocity_keeps_its_law(capsys: pytest.CaptureFixture[str]) -> None:
    """`--velocity VX,...` (no frame) is still the tool's line under a law."""
    code, out, _ = _cli(capsys, "simulate", "panda", "--q0", PANDA_Q0, "--velocity",
                        "0,0.05,0,0,0,0", "--duration", "0.5", "--json")  # fmt: skip
    res = json.loads(out)
    assert code == 0 and "frames" not in res
    assert res["summary"]["controller"] == "manipulability"
    # from rest under the Panda's acceleration limits (on by default) the tool lags its
    # line by micrometres while the joints speed up; without them it is on the line
    assert res["acceleration_limits"] is True
    assert res["summary"]["max_tracking_error"] < 1e-5
    code, out, _ = _cli(capsys, "simulate", "panda", "--q0", PANDA_Q0, "--velocity",
                        "0,0.05,0,0,0,0", "--duration", "0.5", "--json",
                        "--no-acceleration-limits")  # fmt: skip
    res = json.loads(out)
    assert code == 0 and res["acceleration_limits"] is False
    assert res["summary"]["max_tracking_error"] < 1e-6


def test_follow_frames_on_the_panda_respects_its_acceleration_limits() -> None:
    """From rest, the tool's line at 5 cm/s: every step's |dq_dot|/dt is within the
    documented limits, and the tool is on the line to 1 mm after 0.5 s."""
    panda = rd.get_model("panda")
    q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    run = follow_frames(panda, q0, {"tool": [0.0, 0.05, 0.0, 0.0, 0.0, 0.0]}, 2.0, dt=0.01)
    assert run.acceleration_limits is True and run.within_limits is True
    qd = run.result.qdot[:-1]  # the last row is the end instant (no step after it)
    acc = np.abs(np.diff(np.vstack([np.zeros(7), qd]), axis=0)) / 0.01
    assert np.all(acc <= PANDA_ACCELERATION_LIMITS + 1e-9)
    t = run.result.t
    assert run.result.tracking_error[t >= 0.5].max() < 1e-3
    P = rd.frame_pose(panda, run.result.q[-1], "tool")
    start = rd.frame_pose(panda, q0, "tool")
    np.testing.assert_allclose(P[:3, 3] - start[:3, 3], [0, 0.1, 0], atol=1e-3)


def test_frame_track_task_feedforward_is_the_errors_rate(tiago: rd.Robot) -> None:
    """d/dt e(q(t), target(t)) = J q_dot - f, by central differences along a q_dot and a
    target moving at (v*, omega*)."""
    rng = np.random.default_rng(5)
    f = HANDS[1]
    T0 = rd.frame_pose(tiago, Q0, f).copy()
    T0[:3, :3] = _exp(np.array([0.3, -0.2, 0.4])) @ T0[:3, :3]
    T0[:3, 3] += [0.02, -0.01, 0.03]
    vel = np.array([0.05, -0.02, 0.01, 0.3, -0.1, 0.2])
    qdot = rng.normal(scale=0.3, size=tiago.n)

    def target(t: float) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = _exp(vel[3:] * t) @ T0[:3, :3]
        T[:3, 3] = T0[:3, 3] + vel[:3] * t
        return T

    def err(t: float) -> np.ndarray:
        task = FrameTrackTask(f, target(t), vel)
        return task.error(KinematicState(tiago, Q0 + qdot * t, [f]))

    h = 1e-6
    rate = (err(h) - err(-h)) / (2 * h)
    task = FrameTrackTask(f, target(0.0), vel)
    s = KinematicState(tiago, Q0, [f])
    np.testing.assert_allclose(task.jacobian(s) @ qdot - task.feedforward(s), rate, atol=1e-7)
    # the QP terms are the frame task's with c - J^T W f (gain 1, dt 0.01)
    H, c = task.qp_terms(s, 0.01)
    Hb, cb = np.zeros((15, 15)), np.zeros(15)
    task.add_terms(s, 0.01, Hb, cb)
    assert H is not None
    np.testing.assert_allclose(Hb, H, atol=1e-12)
    np.testing.assert_allclose(cb, c, atol=1e-9)
    J, e, ff = task.jacobian(s), task.error(s), task.feedforward(s)
    np.testing.assert_allclose(c, J.T @ (e / 0.01 - ff), atol=1e-9)


# --- Two hands, one step (reach) --------------------------------------------------------


def _offset(tiago: rd.Robot, f: str, d: list[float]) -> np.ndarray:
    p = rd.frame_pose(tiago, Q0, f)[:3, 3] + np.array(d) * 0.15 / np.linalg.norm(d)
    return p


def test_reach_both_hands_15_cm_arrive_within_limits(
    tiago: rd.Robot, capsys: pytest.CaptureFixture[str]
) -> None:
    goals = []
    for f, d in zip(HANDS, ([0.05, 0.1, 0.1], [0.1, -0.05, 0.1]), strict=True):
        p = _offset(tiago, f, d)
        assert np.linalg.norm(p - rd.frame_pose(tiago, Q0, f)[:3, 3]) == pytest.approx(0.15)
        goals += ["--goal", f"{f}=" + ",".join(f"{v:.17g}" for v in p)]
    code, out, err = _cli(capsys, "reach", *_tree_args(), *goals, "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["arrived"] is True and res["within_limits"] is True
    for f in HANDS:
        fr = res["frames"][f]
        assert fr["arrived"] is True and fr["position_error"] + fr["rotation_error"] < 1e-3
    q = np.array(res["q_final"])
    assert np.all(q >= tiago.lower) and np.all(q <= tiago.upper)


@pytest.mark.parametrize("d", [[0.1, -0.1, 0.05], [0.0, -0.15, 0.0], [0.0, 0.0, 0.15]])
def test_holding_the_left_hand_while_the_right_moves_keeps_it_within_1_mm(
    tiago: rd.Robot, d: list[float]
) -> None:
    left = rd.frame_pose(tiago, Q0, HANDS[0])
    right = rd.frame_pose(tiago, Q0, HANDS[1]).copy()
    right[:3, 3] = _offset(tiago, HANDS[1], d)
    res = reach_frames(tiago, Q0, {HANDS[0]: left, HANDS[1]: right})
    assert res.arrived and res.within_limits
    held = res.position_errors[HANDS[0]]
    assert held.shape == (res.steps + 1,) and held[0] == 0.0
    assert held.max() < 1e-3, held.max()  # along the whole run, not only at its end
    assert res.rotation_errors[HANDS[0]].max() < 1e-3
    # the series is the run's: its last entries are the final errors reported
    assert held[-1] == res.frames[HANDS[0]]["position_error"]
    assert res.position_errors[HANDS[1]][0] == pytest.approx(0.15)


def test_holding_the_left_hand_through_the_command_line(
    tiago: rd.Robot, capsys: pytest.CaptureFixture[str]
) -> None:
    """`reach` with the left hand's goal at its start pose: it ends within 1 mm (the
    JSON has no series; the test above follows the run through reach_frames)."""
    left = rd.frame_pose(tiago, Q0, HANDS[0])[:3, 3]
    right = _offset(tiago, HANDS[1], [0.1, -0.1, 0.05])
    code, out, err = _cli(capsys, "reach", *_tree_args(),
                          "--goal", f"{HANDS[0]}=" + ",".join(f"{v:.17g}" for v in left),
                          "--goal", f"{HANDS[1]}=" + ",".join(f"{v:.17g}" for v in right),
                          "--json")  # fmt: skip
    assert code == 0, err
    res = json.loads(out)
    assert res["arrived"] is True and res["within_limits"] is True
    P = rd.frame_pose(tiago, np.array(res["q_final"]), HANDS[0])
    assert np.linalg.norm(P[:3, 3] - left) < 1e-3


def test_simulate_frame_velocities_write_a_result_that_loads(
    capsys: pytest.CaptureFixture[str], tmp_path: object
) -> None:
    from pathlib import Path

    out = Path(str(tmp_path)) / "run"
    code, text, err = _cli(capsys, "simulate", "panda", "--q0", PANDA_Q0, "--velocity",
                           "tool=0,0.05,0", "--duration", "0.5", "--out", str(out))  # fmt: skip
    assert code == 0, err
    assert "tool: position error max" in text and "within limits True" in text
    run = rd.Result.load(out / "result.npz")
    assert len(run) == 51 and run.r.shape == (51, 6) and run.meta["controller"] == "tasks"
    assert rd.Result.load(out / "result.csv").equals(run, 1e-12)
    # r_ref is the line: 5 cm/s along y from the start
    np.testing.assert_allclose(run.r_ref[-1, :3] - run.r_ref[0, :3], [0, 0.025, 0], atol=1e-12)


def test_simulate_the_panda_tool_line_from_rest_within_its_acceleration_limits(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The issue's acceleration bar, with the frame form: `simulate panda --velocity
    tool=0,0.05,0,0,0,0 --duration 4 --json` starts from rest; along the series (100 Hz,
    every step at dt = 0.01) every joint's |dq_dot|/dt is within its limit and the tool
    is on its line to 1 mm after the first 0.5 s."""
    code, out, err = _cli(capsys, "simulate", "panda", "--q0", PANDA_Q0, "--velocity",
                          "tool=0,0.05,0,0,0,0", "--duration", "4", "--json")  # fmt: skip
    assert code == 0, err
    res = json.loads(out)
    assert res["acceleration_limits"] is True and res["within_limits"] is True
    s = res["series"]
    t, q = np.array(s["t"]), np.array(s["q"])
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-12)
    qdot = np.vstack([np.zeros((1, 7)), np.diff(q, axis=0) / 0.01])  # rest before t = 0
    acc = np.abs(np.diff(qdot, axis=0)) / 0.01
    assert np.all(acc <= PANDA_ACCELERATION_LIMITS + 1e-9)  # joint 2 runs at its 7.5
    assert acc.max() > 5.0  # it does accelerate
    err_t = np.array(s["tracking_error"])
    assert err_t[t >= 0.5].max() < 1e-3
    assert res["frames"]["tool"]["position_error"]["max"] < 1e-3


_TOKENS = ["0", "0.05", "-1", "1e308", "-1e308", "nan", "inf", "x", "", "1e-300", "100"]


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    names=st.lists(st.sampled_from(["tool", "link7", "hand", "", " tool", "tool="]), min_size=1,
                   max_size=3),
    numbers=st.lists(st.lists(st.sampled_from(_TOKENS), min_size=0, max_size=7), min_size=3,
                     max_size=3),
    duration=st.sampled_from(["0.05", "0", "-1", "1e308", "nan"]),
)  # fmt: skip
def test_simulate_frame_velocities_succeed_or_fail_in_one_line(
    capsys: pytest.CaptureFixture[str], names: list[str], numbers: list[list[str]],
    duration: str,
) -> None:  # fmt: skip
    argv = ["simulate", "panda", "--q0", PANDA_Q0, "--duration", duration, "--json"]
    for name, nums in zip(names, numbers, strict=False):
        argv += ["--velocity", f"{name}=" + ",".join(nums)]
    code, out, err = _cli(capsys, *argv)
    if code == 0:
        res = json.loads(out)
        assert set(res["frames"]) == {n.strip() for n in names}
    else:
        assert code == 2 and err.startswith("redundancy: error: ") and err.count("\n") == 1, err
