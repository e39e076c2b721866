"""The two-hand reaching protocol on TIAGo dual (issue 23 item 2)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import redundancy as rd
from redundancy.cli.main import main
from redundancy.control.reach_kernels import ARRIVED, FAILED, MISSED
from redundancy.kinematics.tree import frame_jacobians, frame_poses
from redundancy.reaching import Protocol, sampling_bounds
from redundancy.reaching.two_hands import (
    TWO_HAND_LAWS,
    TwoHandLaw,
    hands_w,
    make_two_hand_law,
    sample_two_hand_trials,
    two_hand_errors,
    two_hand_robot,
    two_hand_trial,
    world_twist_target,
)

try:
    rd.get_model("tiago_dual")
except rd.ModelError as _exc:  # example-robot-data not installed
    pytest.skip(str(_exc), allow_module_level=True)

HANDS = ("arm_left_tool_link", "arm_right_tool_link")


@pytest.fixture(scope="module")
def tiago() -> rd.Robot:
    return two_hand_robot("tiago_dual")


class Still(TwoHandLaw):
    """Commands nothing."""

    name = "still"

    def step(self, q: np.ndarray, poses: np.ndarray, nus: np.ndarray) -> np.ndarray:
        return np.zeros(self.robot.n)


class Push(TwoHandLaw):
    """Drives the torso lift up at 1 m/s: it reaches its limit."""

    name = "push"

    def step(self, q: np.ndarray, poses: np.ndarray, nus: np.ndarray) -> np.ndarray:
        out = np.zeros(self.robot.n)
        out[0] = 1.0
        return out


def test_tiago_dual_is_a_whole_robot_with_two_hands(tiago: rd.Robot) -> None:
    assert tiago.n == 15 and not tiago.is_serial and tiago.tips == HANDS
    assert tiago.joint_names[0] == "torso_lift_joint"
    assert "example-robot-data" in tiago.source and "tiago_dual.urdf" in tiago.source
    assert rd.get_model("tiago_dual") is tiago


def test_draws_are_over_every_joint_within_the_protocol_bounds(tiago: rd.Robot) -> None:
    starts, goals, poses = sample_two_hand_trials(tiago, 200, 3)
    a, b = sampling_bounds(tiago)
    for X in (starts, goals):
        assert X.shape == (200, 15)
        assert np.all(a <= X) and np.all(b >= X)
        assert np.all(X.std(axis=0) > 0.1 * (b - a) / np.sqrt(12))  # torso included
    assert 0.0 < a[0] < b[0] < 0.35  # the torso lift's range, shrunk by k
    assert poses.shape == (200, 2, 4, 4)
    for i in (0, 57, 199):
        for h, f in enumerate(HANDS):
            np.testing.assert_allclose(poses[i, h], rd.frame_pose(tiago, goals[i], f), atol=1e-12)
    again = sample_two_hand_trials(tiago, 200, 3)
    np.testing.assert_array_equal(again[0], starts)
    assert not np.allclose(sample_two_hand_trials(tiago, 200, 4)[0], starts)


def test_arrival_needs_both_hands(tiago: rd.Robot) -> None:
    starts, goals, _ = sample_two_hand_trials(tiago, 1, 0)
    q0 = starts[0]
    at_goal = frame_poses(tiago, q0, list(HANDS))
    proto = Protocol(max_steps=3)
    assert two_hand_trial(Still(tiago, 0.05), q0, at_goal, proto).outcome == ARRIVED
    # the left hand's goal is where it is, the right hand's is the goal configuration's
    q1 = q0.copy()
    q1[8:] = goals[0, 8:]
    other = frame_poses(tiago, q1, list(HANDS))
    np.testing.assert_allclose(other[0], at_goal[0], atol=1e-12)  # left hand already there
    r = two_hand_trial(Still(tiago, 0.05), q0, other, proto)
    assert r.outcome == MISSED and r.steps == 3
    assert np.isfinite(r.w[:4]).all() and np.isnan(r.w[4:]).all()


def test_a_joint_at_its_limit_fails_the_trial(tiago: rd.Robot) -> None:
    starts, _, poses = sample_two_hand_trials(tiago, 1, 0)
    r = two_hand_trial(Push(tiago, 0.05), starts[0], poses[0])
    # the torso starts at most 0.2555 from 0.35: 1 m/s x 0.05 s a step reaches it in 2..4
    assert r.outcome == FAILED and 1 <= r.steps <= 5


def test_w_is_the_stack_manipulability_of_both_hands(tiago: rd.Robot) -> None:
    q = sample_two_hand_trials(tiago, 1, 1)[0][0]
    _, J = frame_jacobians(tiago, q, list(HANDS))
    assert hands_w(J) == pytest.approx(rd.stack_manipulability(tiago, q, list(HANDS)), rel=1e-9)


@pytest.mark.parametrize("name", list(TWO_HAND_LAWS))
def test_the_laws_step_commands_each_hands_twist(tiago: rd.Robot, name: str) -> None:
    q = sample_two_hand_trials(tiago, 1, 2)[0][0]
    law = make_two_hand_law(name, tiago, 0.05)
    assert law.ik.compiled
    T, J = frame_jacobians(tiago, q, list(HANDS))
    nus = np.array([[0.05, -0.02, 0.03, 0.1, -0.2, 0.05], [-0.03, 0.04, 0.02, -0.1, 0.1, 0.2]])
    qd = law.step(q, T, nus)
    twist = np.einsum("hij,j->hi", J, qd)
    # damping 1e-3 (and the manipulability task) move it off nu by a little
    assert np.abs(twist - nus).max() < 0.05 * np.abs(nus).max()


@pytest.mark.parametrize("name", list(TWO_HAND_LAWS))
def test_the_laws_one_call_step_is_set_target_then_solve(tiago: rd.Robot, name: str) -> None:
    # the compiled step (targets, checks, QP in one call) gives the bits of the two
    # set_target calls and the solve it replaces, so the benchmark's outcomes stay
    law = make_two_hand_law(name, tiago, 0.01)
    ref = make_two_hand_law(name, tiago, 0.01)
    starts, _, goals = sample_two_hand_trials(tiago, 3, 5)
    nus = np.empty((2, 6))
    for i in range(3):
        q = starts[i]
        T, _ = frame_jacobians(tiago, q, list(HANDS))
        two_hand_errors(T, goals[i], 1.0, nus)
        for task, h in zip(ref.frame_tasks, range(2), strict=True):
            task.set_target(world_twist_target(T[h], nus[h], 0.01))
        np.testing.assert_array_equal(law.step(q, T, nus), ref.ik.solve(q))
        for a, b in zip(law.frame_tasks, ref.frame_tasks, strict=True):
            np.testing.assert_array_equal(a.target, b.target)


def test_our_law_arrives_on_a_few_trials(tiago: rd.Robot) -> None:
    starts, _, poses = sample_two_hand_trials(tiago, 4, 0)
    law = make_two_hand_law("tasks-two-hands-manipulability", tiago, 0.05)
    outs = [two_hand_trial(law, starts[i], poses[i]).outcome for i in range(4)]
    assert outs.count(ARRIVED) >= 3 and FAILED not in outs


def test_unknown_two_hand_controller_lists_the_known_ones(tiago: rd.Robot) -> None:
    with pytest.raises(rd.InputError) as exc:
        make_two_hand_law("rrmc", tiago, 0.05)
    for n in TWO_HAND_LAWS:
        assert n in str(exc.value)
    with pytest.raises(rd.InputError, match="tiago_dual"):
        two_hand_robot("panda")


def test_bad_robot_name_lists_the_known_ones(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["benchmark", "reaching", "--robot", "tiago", "--trials", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("redundancy: error: unknown model 'tiago'")
    assert "tiago_dual" in err[0] and "panda" in err[0]


def test_the_mujoco_tree_writer_matches_our_fk(tiago: rd.Robot) -> None:
    mujoco = pytest.importorskip("mujoco")
    from redundancy.physics.model import mujoco_xml

    with pytest.raises(rd.ModelError, match="tree"):
        mujoco_xml(tiago)
    model = mujoco.MjModel.from_xml_string(mujoco_xml(tiago, sites=HANDS, kinematic=True))
    assert model.nq == tiago.n
    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
           for j in tiago.joint_names]  # fmt: skip
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(tiago.lower, tiago.upper)
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        for f in HANDS:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f)
            T = rd.frame_pose(tiago, q, f)
            np.testing.assert_allclose(data.site_xpos[i], T[:3, 3], atol=1e-12)
            np.testing.assert_allclose(data.site_xmat[i].reshape(3, 3), T[:3, :3], atol=1e-12)
    with pytest.raises(rd.ModelError, match="no frame"):
        mujoco_xml(tiago, sites=["no_such_link"], kinematic=True)


@pytest.mark.parametrize("peer", ["mink", "pink", "placo"])
def test_peer_fk_of_both_hands_is_ours(tiago: rd.Robot, peer: str) -> None:
    if importlib.util.find_spec(peer) is None:
        pytest.skip(f"{peer} not installed")
    from redundancy.reaching.peers.two_hands import check_same_model_hands, make_two_hand_peer

    law = make_two_hand_peer(peer, tiago, 0.05)
    assert check_same_model_hands(law, tiago) < 1e-9
    assert law.describe()["frame"] == ", ".join(HANDS)
    good = law.hand_poses

    def shifted(q: np.ndarray) -> np.ndarray:
        P = good(q).copy()
        P[1, 0, 3] += 1e-6  # the right hand off by 1 um
        return P

    law.hand_poses = shifted  # type: ignore[method-assign]
    with pytest.raises(rd.ModelError) as exc:
        check_same_model_hands(law, tiago)
    assert "arm_right_tool_link" in str(exc.value) and "1e-06" in str(exc.value)


@pytest.mark.parametrize("peer", ["mink", "pink", "placo"])
def test_a_frame_task_only_peer_step_commands_each_hands_twist(tiago: rd.Robot, peer: str) -> None:
    if importlib.util.find_spec(peer) is None:
        pytest.skip(f"{peer} not installed")
    from redundancy.reaching.peers.two_hands import make_two_hand_peer

    law = make_two_hand_peer(peer, tiago, 0.05)
    law.tasks = list(law.tasks_hands)  # type: ignore[attr-defined]
    q = sample_two_hand_trials(tiago, 1, 2)[0][0]
    T, J = frame_jacobians(tiago, q, list(HANDS))
    nus = np.array([[0.05, -0.02, 0.03, 0.1, -0.2, 0.05], [-0.03, 0.04, 0.02, -0.1, 0.1, 0.2]])
    law.prepare(q)
    twist = np.einsum("hij,j->hi", J, law.step(q, T, nus))
    # moved off nu by the peers' own regularization only (mink's damping=1e-3 and both
    # peers' lm_damping=1.0 times the error norm, here ~dt |nu|)
    assert np.abs(twist - nus).max() < 0.05 * np.abs(nus).max()


def test_benchmark_reaching_on_tiago_dual_json(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    assert main(["benchmark", "reaching", "--robot", "tiago_dual", "--trials", "3",
                 "--json"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert out["robot"] == "tiago_dual" and out["trials"] == 3
    assert list(out["controllers"]) == list(TWO_HAND_LAWS)
    assert out["best"] in TWO_HAND_LAWS
    for s in out["controllers"].values():
        assert s["arrived"] + s["failed"] + s["missed"] == pytest.approx(1.0)


def test_the_step_benchmark_steps_through_our_laws_trials(tiago: rd.Robot) -> None:
    # benchmarks/two_hands_step.py times every law on the states tasks-two-hands passes
    # through: those of the protocol's own trials (same starts, same steps)
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.two_hands_step import trial_states

    law = make_two_hand_law("tasks-two-hands", tiago, 0.05)
    states = trial_states(law, tiago, 2)
    starts, _, goals = sample_two_hand_trials(tiago, 2, 0)
    runs = [two_hand_trial(law, starts[i], goals[i]) for i in range(2)]
    assert len(states) == sum(r.steps for r in runs)
    np.testing.assert_array_equal(states[0][0], starts[0])
    np.testing.assert_array_equal(states[runs[0].steps][0], starts[1])
    for q, T, nus in states[:3]:
        np.testing.assert_allclose(T, frame_poses(tiago, q, list(HANDS)), atol=1e-12)
        assert nus.shape == (2, 6) and np.abs(nus).max() > 0
