"""The peer libraries in the reaching benchmark (issue 23): same model, same servo, CLI.

The peers are optional (the ``peers`` extra); a test of one that is not installed is
skipped, the ones that need none always run.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from redundancy.control.registry import make_controller
from redundancy.errors import InputError, ModelError
from redundancy.kinematics import jacobian, tool_pose
from redundancy.reaching import benchmark_robot, sampling_bounds
from redundancy.reaching.peers import (
    PEERS,
    available,
    body_twist_target,
    check_same_model,
    make_peer,
    se3_exp,
)
from redundancy.transforms import translation

DT = 0.05
Q = np.array([0.1, -0.4, 0.2, -2.0, 0.1, 1.7, 0.5])
NU = np.array([0.05, -0.03, 0.02, 0.1, -0.05, 0.08])
ROBOTS = ["panda", "ur5", "iiwa14"]  # the single-arm protocol's robots with the peers


def q_of(robot_name: str) -> np.ndarray:
    """A configuration inside the sampling bounds far from a singularity (the largest
    smallest singular value of J among 200 draws), where the peers' lm damping is small."""
    if robot_name == "panda":
        return Q.copy()
    robot = benchmark_robot(robot_name)
    a, b = sampling_bounds(robot)
    Qs = np.random.default_rng(4).uniform(a, b, size=(200, robot.n))
    smallest = [np.linalg.svd(np.asarray(jacobian(robot, q)), compute_uv=False)[-1] for q in Qs]
    return np.ascontiguousarray(Qs[int(np.argmax(smallest))])


def needs(name: str) -> None:
    if not available(name):
        pytest.skip(f"{PEERS[name].distribution} is not installed")


def test_unknown_peer_lists_the_known_ones() -> None:
    with pytest.raises(InputError, match="known peers: mink, pink, placo"):
        make_peer("drake", benchmark_robot("panda"), DT)


def test_body_twist_target_is_the_twist_over_dt() -> None:
    Te = tool_pose(benchmark_robot("panda"), Q)
    T = body_twist_target(Te, NU, DT)
    # the world-frame rotation advanced by exp(dt omega), the point by ~dt v
    W = se3_exp(np.concatenate([np.zeros(3), DT * NU[3:]]))[:3, :3]
    np.testing.assert_allclose(T[:3, :3], W @ Te[:3, :3], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3] - Te[:3, 3], DT * NU[:3], atol=DT**2 * 0.2)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("name", list(PEERS))
def test_peer_fk_equals_ours_and_a_wrong_model_is_refused(name: str, robot_name: str) -> None:
    needs(name)
    robot = benchmark_robot(robot_name)
    law = make_peer(name, robot, DT)  # checks the FK itself
    assert check_same_model(law, robot, samples=30, seed=7) <= 1e-9
    moved = robot.with_tool(np.asarray(robot.tool) @ translation(0.0, 0.0, 1e-3))
    with pytest.raises(
        ModelError,
        match=rf"frame '{law.frame}' differs from {robot_name}'s tool frame by "
        r"(0\.000[5-9]|0\.001)",
    ):
        check_same_model(law, moved)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("name", list(PEERS))
def test_frame_task_only_step_is_rrmc(name: str, robot_name: str) -> None:
    """With only its frame task, a peer's step is J+ nu (rrmc's) up to its own
    regularization: the damped least squares of mu = its damping + lm_damping |e|^2."""
    needs(name)
    robot = benchmark_robot(robot_name)
    Q = q_of(robot_name)
    rrmc = make_controller("rrmc", robot)
    ref = np.asarray(rrmc.step(Q, tool_pose(robot, Q), NU.copy())).copy()
    J = np.asarray(jacobian(robot, Q))
    np.testing.assert_allclose(ref, np.linalg.pinv(J) @ NU, atol=1e-12)
    law = make_peer(name, robot, DT)
    if name != "placo":
        law.tasks = [law.task]  # type: ignore[attr-defined]
    v = law.peer_step(Q.copy(), NU)
    mu = {"mink": 1e-3, "pink": 1e-12, "placo": 0.0}[name] + (
        DT**2 * float(NU @ NU) if name != "placo" else 0.0
    )
    damped = J.T @ np.linalg.solve(J @ J.T + mu * np.eye(6), NU)  # = (J^T J + mu I)^-1 J^T nu
    assert np.linalg.norm(v - damped) <= 1e-3 * np.linalg.norm(damped)
    if name != "placo":  # its regularization off (damping, lm_damping): rrmc's step to 1e-3
        law.task.lm_damping = 0.0  # type: ignore[attr-defined]
        if name == "mink":
            law.solve_damping = 1e-12  # type: ignore[attr-defined]
        v = law.peer_step(Q.copy(), NU)
    assert np.linalg.norm(v - ref) <= 1e-3 * np.linalg.norm(ref)


@pytest.mark.parametrize("robot_name", ["ur5", "iiwa14"])
def test_the_peers_urdf_of_our_model_has_our_fk(robot_name: str) -> None:
    """urdf_text (the pink and PlaCo model of an arm example-robot-data lacks) read back
    by the project's own URDF loader is the same chain: FK to 1e-12 at 20 random q."""
    from redundancy.models.urdf import load_urdf
    from redundancy.reaching.peers.arms import TOOL_FRAME, urdf_text

    robot = benchmark_robot(robot_name)
    path = Path(tempfile.mkdtemp()) / "arm.urdf"
    path.write_text(urdf_text(robot))
    back = load_urdf(path, tip=TOOL_FRAME, task="pose", collision=False, inertia=False)
    assert [j.name for j in back.joints] == [j.name for j in robot.joints]
    np.testing.assert_allclose(back.lower, robot.lower, atol=1e-15)
    np.testing.assert_allclose(back.upper, robot.upper, atol=1e-15)
    a, b = np.asarray(robot.lower), np.asarray(robot.upper)
    Qs = np.random.default_rng(2).uniform(a, b, size=(20, robot.n))
    np.testing.assert_allclose(tool_pose(back, Qs), tool_pose(robot, Qs), atol=1e-12)


def test_peer_arm_of_ur5_is_example_robot_data_in_ur_base_coordinates() -> None:
    """The UR5 is read from example-robot-data (an independent model), in its base frame."""
    from redundancy.reaching.peers.arms import peer_arm

    arm = peer_arm(benchmark_robot("ur5"))
    assert arm.urdf.endswith("ur_description/urdf/ur5_robot.urdf")
    assert (arm.frame, arm.base_frame, arm.locked) == ("tool0", "base", ())


def test_default_run_has_no_peers_key() -> None:
    from redundancy.reaching import reaching_benchmark

    res = reaching_benchmark("panda", trials=2, seed=0, controllers=["rrmc"])
    assert "peers" not in res.as_json() and "paired_peers" not in res.as_json()


def test_cli_skips_a_peer_not_installed(capsys: pytest.CaptureFixture[str]) -> None:
    from redundancy.cli.main import main

    missing = [p for p in PEERS if not available(p)]
    if not missing:
        pytest.skip("every peer is installed")
    code = main(["benchmark", "reaching", "--trials", "2", "--controllers", "rrmc",
                 "--peers", missing[0], "--json"])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0
    assert f"peer {missing[0]} skipped" in out.err
    assert missing[0] not in out.out.split('"controllers"')[1].split('"best"')[0]


@pytest.mark.parametrize("name", ["mink", "pink"])
def test_peer_runs_in_the_benchmark(name: str) -> None:
    needs(name)
    from redundancy.reaching import reaching_benchmark

    res = reaching_benchmark("panda", trials=3, seed=1, controllers=["qp-manipulability"],
                             peers=[name])  # fmt: skip
    js = res.as_json()
    assert set(js["controllers"]) == {"qp-manipulability", name}
    assert js["peers"][name]["frame"] == res_frame(name)
    assert js["paired_peers"][name]["reference"] == name
    s = res.controllers[name]
    assert abs(s.arrived + s.failed + s.missed - 1.0) < 1e-12 and s.step_time > 0


def res_frame(name: str) -> str:
    return {"mink": "redundancy_tool", "pink": "panda_hand", "placo": "panda_hand"}[name]


def test_docs_page_is_written_from_the_committed_results() -> None:
    import json
    from pathlib import Path

    from redundancy.reaching.peers.page import render

    root = Path(__file__).resolve().parents[1]
    data = sorted((root / "docs" / "guide" / "data").glob("peers-*.json"))
    assert data, "no committed peer results"
    results = [json.loads(p.read_text()) for p in data]
    assert (root / "docs" / "guide" / "peers.md").read_text() == render(results)
    for res in results:  # each names its peers' setups and compares them with the best law
        assert set(res["peers"]) <= set(res["controllers"]) and res["paired_peers"]


def test_docs_page_marks_a_count_the_best_law_loses() -> None:
    """The page's line of the four counts says "no" where the best law does not lead."""
    from redundancy.reaching.peers.page import _claims

    def stats(arrived: float, failed: float, w: float, t: float) -> dict[str, float]:
        return {"arrived": arrived, "failed": failed, "missed": 1 - arrived - failed,
                "mean_w": w, "step_time": t}  # fmt: skip

    res = {"best": "qp-lookahead", "peers": {"mink": {}, "placo": {}},
           "controllers": {"qp-lookahead": stats(0.9, 0.0, 0.10, 1e-5),
                           "mink": stats(0.95, 0.05, 0.07, 1e-3),
                           "placo": stats(0.8, 0.2, 0.07, 1e-4)}}  # fmt: skip
    line = _claims(res)
    assert "more trials than every peer: **no**" in line
    assert "no joint-limit failures: yes" in line and "higher mean w than every peer: yes" in line
    assert "20× faster than mink: yes" in line
    res["controllers"]["qp-lookahead"] = stats(0.99, 0.0, 0.10, 1e-4)  # 10x faster only
    line = _claims(res)
    assert "more trials than every peer: yes" in line and "20× faster than mink: **no**" in line


def test_docs_page_gives_every_project_law_its_line_of_the_four_counts() -> None:
    """A law that is not the best gets its own line: the one that leads on all four counts
    is seen even where the best law (by failures, then arrivals) loses one."""
    from redundancy.reaching.peers.page import _claims

    def stats(arrived: float, w: float, t: float) -> dict[str, float]:
        return {"arrived": arrived, "failed": 0.0, "missed": 1 - arrived, "mean_w": w,
                "step_time": t}  # fmt: skip

    res = {"best": "tasks-two-hands", "peers": {"mink": {}, "placo": {}},
           "controllers": {"tasks-two-hands": stats(0.984, 0.0081, 5e-6),
                           "tasks-two-hands-manipulability": stats(0.982, 0.0116, 6e-6),
                           "mink": stats(0.77, 0.0074, 1.5e-4),
                           "placo": stats(0.62, 0.0085, 2.5e-5)}}  # fmt: skip
    best, other = _claims(res).splitlines()
    assert best.startswith("- The best law (tasks-two-hands)")
    assert "higher mean w than every peer: **no**" in best
    assert other.startswith("- tasks-two-hands-manipulability against the peers")
    assert "**no**" not in other
