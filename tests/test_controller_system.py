"""The controller system: one registry, the QP law and its fast path, multi-level priority,
reach, and the command line on any robot (issue 10)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import redundancy as rd
from redundancy.cli.main import main
from redundancy.control import (
    LAWS,
    JointSubset,
    LinkPoint,
    PriorityStack,
    QPLaw,
    QPParameters,
    ReachSettings,
    TaskLevel,
    goal_pose,
    make_controller,
    plan_step,
    reach,
)
from redundancy.control.qp import QPProblem, solve_box_qp
from redundancy.geometry.shapes import Obstacle, Sphere
from robot_data import erd_urdf

Q_PANDA = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
SRC = Path(__file__).resolve().parents[1] / "src" / "redundancy"


def _options(robot: rd.Robot, q: np.ndarray) -> dict[str, object]:
    tool = rd.tool_pose(robot, q)[:3, 3]
    return {
        "q_ref": q,
        "obstacles": (Obstacle("ball", Sphere(tool + np.array([0.0, 0.3, 0.0]), 0.05)),),
    }


@pytest.mark.parametrize("model", ["panda", "yoshikawa-fig3"])
@pytest.mark.parametrize("name", list(LAWS))
def test_every_registry_law_builds_and_steps(model: str, name: str) -> None:
    robot = rd.get_model(model)
    q = Q_PANDA[: robot.n] if model == "panda" else np.array([0.3, 0.6, 0.9])
    opts = _options(robot, q)
    try:
        make_controller(name, robot, **opts)  # type: ignore[arg-type]
    except rd.InputError as exc:  # a law with no clearance limit refuses obstacles
        assert "takes no obstacles" in str(exc)
        del opts["obstacles"]
    except rd.ModelError:
        pass
    try:
        ctrl = make_controller(name, robot, **opts)  # type: ignore[arg-type]
    except rd.ModelError as exc:  # a dynamic law on a catalog model without inertia
        if name == "tasks-manipulability" and model != "panda":  # needs velocity limits
            assert "velocity limits" in str(exc)
            return
        assert "no inertial data" in str(exc)
        if model != "panda":
            return
        robot = rd.models.load_urdf(
            erd_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8"
        )
        ctrl = make_controller(name, robot, **opts)  # type: ignore[arg-type]
    assert ctrl.name == name
    assert LAWS[name].description
    pose = rd.tool_pose(robot, q)
    v = np.zeros(6)
    v[list(robot.task.rows)[:2]] = [0.01, -0.02]
    qdot = ctrl.velocity(q, rd.Reference(pose, v))
    assert qdot.shape == (robot.n,) and np.all(np.isfinite(qdot))
    # the task is met to first order: J q_dot = v on the task rows (QP laws: weighted, near)
    J = rd.jacobian(robot, q)
    tol = 1e-8 if not name.startswith(("qp", "tasks")) else 1e-3  # QP laws: weighted
    assert np.allclose(J @ qdot, v[list(robot.task.rows)], atol=tol)
    if ctrl.plan is not None:  # the compiled plan steps to the same q_dot
        out = np.empty(robot.n)
        p = ctrl.plan
        plan_step(q, pose, v, p.floats, p.ints, p.scratch, p.law, out)
        assert np.allclose(out, qdot, rtol=0, atol=1e-12)


def test_aliases_are_the_registry_entries_with_presets() -> None:
    assert LAWS["rrmc"].compose is LAWS["pseudoinverse"].compose
    assert LAWS["park"].compose is LAWS["manipulability"].compose
    assert LAWS["park"].alias_of == "manipulability" and LAWS["park"].published
    park = make_controller("park", rd.get_model("panda"))
    assert park.k1 == pytest.approx(100.0)  # type: ignore[attr-defined]
    with pytest.raises(rd.InputError, match=r"known controllers: .*qp-manipulability"):
        make_controller("nope", rd.get_model("panda"))


def test_bad_options_of_the_python_api_are_input_errors() -> None:
    panda = rd.get_model("panda")
    with pytest.raises(rd.InputError, match="feedback gains H1 must be numbers"):
        make_controller("manipulability", panda, feedback="abc")  # type: ignore[arg-type]
    with pytest.raises(rd.InputError, match=r"components must be indices 0 \(x\)"):
        LinkPoint(frame=3, components=(5,))
    with pytest.raises(rd.InputError, match="link frame must be a joint index"):
        LinkPoint(frame=-1)
    with pytest.raises(rd.InputError, match="QP solver 'nope' is not installed; installed: "):
        QPLaw(panda, solver="nope", compiled=False)
    assert ReachSettings(max_steps=np.int64(5)).max_steps == 5  # a count from an array
    assert type(ReachSettings(max_steps=np.int64(5)).max_steps) is int
    with pytest.raises(rd.InputError, match="max_steps must be an integer"):
        ReachSettings(max_steps=True)


def test_no_private_name_of_control_is_used_outside_it() -> None:
    offenders = []
    for path in SRC.rglob("*.py"):
        if path.parent.name == "control":
            continue
        text = path.read_text()
        if re.search(r"_FusedLaw|\blaw\._|\._fb\b|\._ib\b|\._sc\b", text):
            offenders.append(str(path.relative_to(SRC)))
    assert offenders == []


# -- the QP law -------------------------------------------------------------------


def _check_box_qp_answer(
    H: np.ndarray, f: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray, ref: np.ndarray
) -> None:
    """x is the box QP's optimum (its KKT conditions hold) and agrees with the library's
    answer ref: the same point to 1e-8, an objective as low to 1e-10 relative (the
    library stops at its own tolerance: at an objective of -474 and a condition of 5e5,
    daqp's was 1.0e-8 above ours)."""
    prob = QPProblem(P=H, c=f, G=None, h=None, A=None, b=None, lb=lo, ub=hi)
    assert np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12)
    g = H @ x + f  # at the optimum: 0 on a free joint, >= 0 at a lower bound, <= 0 at an upper
    tol = 1e-8 * (1.0 + np.abs(H).max() * np.abs(x).max() + np.abs(f).max())
    at_lo, at_hi = x <= lo + 1e-12, x >= hi - 1e-12
    free = ~(at_lo | at_hi)
    assert np.all(np.abs(g[free]) <= tol)
    assert np.all(g[at_lo & ~at_hi] >= -tol) and np.all(g[at_hi & ~at_lo] <= tol)
    assert np.allclose(x, ref, atol=1e-8)
    best = prob.objective(ref)
    assert prob.objective(x) == pytest.approx(best, rel=1e-10, abs=1e-8)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 9))
def test_box_qp_matches_the_qp_library(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    H = A @ A.T + 0.05 * np.eye(n)
    f = rng.normal(size=n) * 3
    lo = -rng.uniform(0.0, 1.0, n)
    hi = rng.uniform(0.0, 1.0, n)
    lo[rng.random(n) < 0.2] = -np.inf  # some unbounded sides
    x = solve_box_qp(H, f, lo, hi)
    prob = QPProblem(P=H, c=f, G=None, h=None, A=None, b=None, lb=lo, ub=hi)
    ref = prob.solve("daqp")
    assert ref is not None
    _check_box_qp_answer(H, f, lo, hi, x, ref)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(7, 3), (9, 3), (7, 6), (3, 2)]))
@example(3272, (9, 3))  # daqp's objective 1.0e-8 above ours (-474.05, condition 5e5)
def test_box_qp_matches_the_library_on_the_qp_laws_ill_conditioned_problems(
    seed: int, shape: tuple[int, int]
) -> None:
    # the QP law's H = beta J'J + lambda I: rank m < n plus a small damping, condition up to
    # 1e5; the add-one/release-one loop alone cycles on ~7% of these for n = 7, m = 3
    n, m = shape
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(m, n))
    H = 10 ** rng.uniform(-1, 3) * J.T @ J + 0.01 * np.eye(n)
    f = rng.normal(size=n) * 10 ** rng.uniform(-1, 2)
    b = rng.uniform(0.1, 2.0, n)
    x = solve_box_qp(H, f, -b, b)
    prob = QPProblem(P=H, c=f, G=None, h=None, A=None, b=None, lb=-b, ub=b)
    ref = prob.solve("daqp")
    assert ref is not None
    _check_box_qp_answer(H, f, -b, b, x, ref)


def test_box_qp_a_problem_where_active_sets_cycle() -> None:
    # from QPLaw(yoshikawa-fig3, JointLimits(), feedback=1.0): the fast path returned
    # [2, -2, 2] (objective -2.434) where the optimum is [2, -2, -0.807] (-2.983)
    H = np.array([[8.514268205922699, 5.450100386017841, 1.0483063641759434],
                  [5.450100386017841, 3.5712382248624883, 0.6760064567416073],
                  [1.0483063641759434, 0.6760064567416073, 0.13947840652772295]])  # fmt: skip
    f = np.array([-5.4693411708452935, -2.815172447088537, -0.6320439763108731])
    x = solve_box_qp(H, f, -2 * np.ones(3), 2 * np.ones(3))
    assert np.allclose(x, [2.0, -2.0, -0.8069768027886716], atol=1e-9)


def test_qp_law_fast_path_matches_the_library_on_the_panda() -> None:
    robot = rd.get_model("panda")
    rng = np.random.default_rng(3)
    fast, lib = QPLaw(robot), QPLaw(robot, compiled=False)
    assert fast.plan is not None and lib.plan is None
    lo, hi = np.asarray(robot.lower), np.asarray(robot.upper)
    for _ in range(25):
        q = rng.uniform(lo + 0.05, hi - 0.05)  # some joints within the dampers' reach
        goal = rd.tool_pose(robot, rng.uniform(lo + 0.3, hi - 0.3))
        nu = rng.normal(size=6) * 0.2
        a = fast.velocity(q, rd.Reference(goal, nu))
        b = lib.velocity(q, rd.Reference(goal, nu))
        assert np.allclose(a, b, atol=1e-8), (a, b)  # measured: 4e-14
        prob = lib.problem(q, goal, nu)
        assert prob.objective(a) == pytest.approx(prob.objective(b), abs=1e-8)
        assert fast.info.null_speed == pytest.approx(lib.info.null_speed, abs=1e-8)


def test_qp_equality_task_is_exact_and_the_dampers_hold() -> None:
    robot = rd.get_model("panda")
    ctrl = QPLaw(robot, params=QPParameters(task="equality", task_weight=0.0))
    assert ctrl.plan is None
    v = np.array([0.05, -0.02, 0.01, 0.0, 0.0, 0.0])
    qdot = ctrl.velocity(Q_PANDA, rd.Reference(rd.tool_pose(robot, Q_PANDA), v))
    assert np.allclose(rd.jacobian(robot, Q_PANDA) @ qdot, v, atol=1e-9)
    # a joint 0.05 rad from its upper limit may move towards it at most
    # xi_d (d - rho_s) / (rho_i - rho_s)
    p = QPParameters()
    q = Q_PANDA.copy()
    q[3] = robot.upper[3] - 0.05
    law = QPLaw(robot)
    qd = law.velocity(q, rd.Reference(rd.tool_pose(robot, q), np.zeros(6)))
    assert qd[3] <= p.damper_gain * (0.05 - p.stop) / (p.influence - p.stop) + 1e-12


@pytest.mark.slow
def test_qp_law_keeps_the_obstacle_clearance_in_figure_8() -> None:
    sc = rd.simulation.get_scenario("yoshikawa-fig8")
    result = sc.run("qp-manipulability")
    s = result.summary()
    assert s["min_clearance"] >= QPParameters().obstacle_stop - 1e-4  # pinv: -0.115 m
    assert s["max_tracking_error"] < 1e-5


# -- multi-level priority -----------------------------------------------------------


def _three_levels(robot: rd.Robot, v2: np.ndarray, v3: np.ndarray, method: str) -> PriorityStack:
    elbow = LinkPoint(frame=4, components=(0, 1))  # the wrist centre's x, y
    return PriorityStack(
        robot,
        [
            TaskLevel(elbow, lambda t: (np.zeros(2), v2)),
            TaskLevel(JointSubset([6]), lambda t: ([0.0], v3)),
        ],
        method=method,
    )


def test_three_levels_recursive_priority() -> None:
    robot = rd.get_model("panda", task="position")
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(np.asarray(robot.lower) + 0.3, np.asarray(robot.upper) - 0.3)
        v1 = rng.normal(size=3) * 0.1
        v2 = rng.normal(size=2) * 0.1
        v3 = np.array([0.4])
        ctrl = _three_levels(robot, v2, v3, "recursive")
        qdot = ctrl.velocity(q, rd.Reference(rd.tool_pose(robot, q), np.r_[v1, 0, 0, 0]))
        J1, J2, J3 = ctrl.level_jacobians(q)
        assert np.allclose(J1 @ qdot, v1, atol=1e-9)  # level 1 exact
        # level 2 is compatible here (3 + 2 independent rows on 7 joints): exact too
        assert np.linalg.matrix_rank(np.vstack([J1, J2])) == 5
        assert np.allclose(J2 @ qdot, v2, atol=1e-8)
        # level 3 gets only what is left: its share lies in the null space of 1 and 2
        without3 = _three_levels(robot, v2, np.zeros(1), "recursive")
        d3 = qdot - without3.velocity(q, rd.Reference(rd.tool_pose(robot, q), np.r_[v1, 0, 0, 0]))
        assert np.allclose(J1 @ d3, 0, atol=1e-9) and np.allclose(J2 @ d3, 0, atol=1e-9)
        P = ctrl.null_projector
        assert np.allclose(P @ P, P, atol=1e-9) and np.allclose(
            np.vstack([J1, J2, J3]) @ P, 0, atol=1e-9
        )
        # ... and is the best it can do there: J3 d3 is v3 projected on what is reachable
        N12 = np.eye(7) - np.linalg.pinv(np.vstack([J1, J2])) @ np.vstack([J1, J2])
        best = np.linalg.lstsq(J3 @ N12, v3 - J3 @ (qdot - d3), rcond=None)[0]
        assert np.allclose(J3 @ d3, J3 @ N12 @ best, atol=1e-8)


def test_priority_at_a_singularity_of_level_2() -> None:
    # level 2 asks for the elbow's z twice (rank 1 of 2 rows): level 1 still exact, the
    # projections still hold, and nothing blows up in either method
    robot = rd.get_model("panda", task="position")
    q = Q_PANDA
    v1 = np.array([0.05, -0.02, 0.03])
    for method in ("recursive", "robust"):
        lv = TaskLevel(
            LinkPoint(frame=3, components=(2, 2)), lambda t: (np.zeros(2), np.array([0.1, 0.1]))
        )
        ctrl = PriorityStack(robot, [lv], method=method)
        qdot = ctrl.velocity(q, rd.Reference(rd.tool_pose(robot, q), np.r_[v1, 0, 0, 0]))
        J1, J2 = ctrl.level_jacobians(q)
        assert np.allclose(J1 @ qdot, v1, atol=1e-9)
        assert np.linalg.norm(qdot) < 10
        P = ctrl.null_projector
        assert np.allclose(P @ P, P, atol=1e-8)
        assert np.allclose(J1 @ P, 0, atol=1e-8) and np.allclose(J2 @ P, 0, atol=1e-8)
    # the robust method: level 1 exact, lower levels only projected (never amplified)
    robust = _three_levels(robot, np.array([0.1, 0.0]), np.array([0.3]), "robust")
    qd = robust.velocity(q, rd.Reference(rd.tool_pose(robot, q), np.r_[v1, 0, 0, 0]))
    assert np.allclose(robust.level_jacobians(q)[0] @ qd, v1, atol=1e-9)


# -- reach ---------------------------------------------------------------------------


def test_reach_compiled_and_python_paths_agree() -> None:
    robot = rd.get_model("panda")
    goal = goal_pose(robot, Q_PANDA, [0.45, 0.25, 0.45])
    a = reach(QPLaw(robot), Q_PANDA, goal)
    b = reach(QPLaw(robot, compiled=False), Q_PANDA, goal)
    assert a.arrived and b.arrived and a.steps == b.steps
    assert np.allclose(a.q_final, b.q_final, atol=1e-6)
    assert a.within_limits and abs(a.w_final - rd.manipulability(robot, a.q_final)) < 1e-12


def test_reach_beyond_the_workspace_misses_without_an_exception() -> None:
    robot = rd.get_model("panda")
    goal = goal_pose(robot, Q_PANDA, [1.5, 0.25, 0.45])
    res = reach(make_controller("qp-manipulability", robot), Q_PANDA, goal)
    assert not res.arrived and res.outcome == "missed" and res.within_limits
    assert 0.5 < res.position_error < 1.0  # the closest it got, 1.5 m is 0.64 m past its reach


def test_reach_that_fails_at_a_limit_reports_w_at_its_last_configuration() -> None:
    # the UR5 under (4.8) drives joint 4 to its limit 2 pi in 13 steps: the run fails, and
    # w_final is still w at q_final (the w series keeps NaN for the step that failed)
    robot = rd.get_model("ur5")
    q0 = np.array([0.1, 0.5, -0.8, 0.2, 0.6, 0.3])
    res = reach(make_controller("manipulability", robot), q0, goal_pose(robot, q0, [0.3, 0.2, 0.4]))
    assert res.outcome == "failed" and not res.within_limits and np.isnan(res.w[-1])
    assert res.w_final == pytest.approx(rd.manipulability(robot, res.q_final), abs=1e-12)
    assert res.w_final > 0


def test_simulate_after_a_planned_reach_runs_the_reactive_law() -> None:
    # qp-lookahead's plan is for the goal of its last reach; a simulation along a line
    # must not run that plan (it drew the arm to the old goal's posture: 5.5 cm off the line)
    from redundancy.reaching.protocol import PROTOCOL, benchmark_robot, sample_trials

    robot = benchmark_robot("panda")
    starts, _, poses = sample_trials(robot, 2, 0)
    used = make_controller("qp-lookahead", robot)
    reach(used, starts[1], poses[1], PROTOCOL.settings())
    assert used.planned == "posture"  # type: ignore[attr-defined]
    line = rd.simulation.task_line(robot.task, [0, 0.05, 0, 0, 0, 0], 1.0)
    a = rd.simulate(used, line, Q_PANDA)
    b = rd.simulate(make_controller("qp-lookahead", robot), line, Q_PANDA)
    assert np.array_equal(a.q, b.q) and a.summary()["max_tracking_error"] < 1e-3


def test_reach_limit_rules() -> None:
    s_all, s_pub = ReachSettings(), ReachSettings(limit_check="published")
    assert s_all.checked(7).all() and s_pub.checked(7).tolist() == [True] * 5 + [False] * 2
    with pytest.raises(rd.InputError, match="published"):
        ReachSettings(limit_check="some")


# -- the command line on any robot -----------------------------------------------------


@pytest.fixture(scope="module")
def panda_urdf() -> str:
    return erd_urdf("panda_description/urdf/panda.urdf")


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:  # type: ignore[type-arg]
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_a_urdf_arm_under_the_qp_law(
    capsys: pytest.CaptureFixture[str], panda_urdf: str
) -> None:
    base = ["simulate", "--urdf", panda_urdf, "--tip", "panda_link8", "--q0",
            "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4", "--velocity", "0,0.05,0,0,0,0", "--duration", "4",
            "--json"]  # fmt: skip
    qp = _json(capsys, [*base, "--controller", "qp-manipulability"])
    s = qp["summary"]
    assert s["max_tracking_error"] < 1e-3 and not s["limit_hit"]
    q = np.array(qp["series"]["q"])
    robot = rd.models.load_urdf(panda_urdf, tip="panda_link8")
    assert np.all((q > robot.lower) & (q < robot.upper))
    w_grad = _json(capsys, [*base, "--controller", "manipulability"])["summary"]["w_final"]
    w_pinv = _json(capsys, [*base, "--controller", "pseudoinverse"])["summary"]["w_final"]
    assert w_grad > w_pinv


def test_reach_a_urdf_arm(capsys: pytest.CaptureFixture[str], panda_urdf: str) -> None:
    out = _json(capsys, ["reach", "--urdf", panda_urdf, "--tip", "panda_link8", "--q0",
                         "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4", "--goal", "0.45,0.25,0.45",
                         "--controller", "qp-manipulability", "--json"])  # fmt: skip
    assert out["arrived"] and out["within_limits"]
    for key in ("steps", "position_error", "rotation_error", "q_final", "w_final"):
        assert key in out
    far = _json(capsys, ["reach", "panda", "--q0", "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4", "--goal",
                         "1.5,0.25,0.45", "--json"])  # fmt: skip
    assert far["arrived"] is False and far["position_error"] > 0.5
    # the reference-posture law takes the start as its taught posture, as in simulate
    held = _json(capsys, ["reach", "panda", "--q0", "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4", "--goal",
                          "0.45,0.25,0.45", "--controller", "reference-posture", "--json"])  # fmt: skip
    assert held["controller"] == "reference-posture" and held["arrived"]


def test_a_name_that_is_both_a_scenario_and_a_model(capsys: pytest.CaptureFixture[str]) -> None:
    sc = _json(capsys, ["simulate", "yoshikawa-fig3", "--duration", "0.5", "--json"])
    assert sc["scenario"] == "yoshikawa-fig3"
    model = _json(capsys, ["simulate", "yoshikawa-fig3", "--q0", "0.3,0.6,0.9", "--velocity",
                           "0,-0.01", "--duration", "0.5", "--json"])  # fmt: skip
    assert model["model"] == "yoshikawa-fig3" and "q" in model["series"]
    assert main(["simulate", "panda", "--duration", "1"]) == 2
    assert "is a model" in capsys.readouterr().err
    # the model's options without its line: the message says how to get the model
    assert main(["simulate", "yoshikawa-fig3", "--q0", "0.3,0.6,0.9", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "also a model: give --velocity or --waypoints" in err


def test_simulate_waypoints_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    robot = rd.get_model("yoshikawa-fig3")
    q0 = np.array([0.3, 0.6, 0.9])
    p = rd.tool_pose(robot, q0)[:3, 3]
    f = tmp_path / "w.csv"
    f.write_text(f"t,x,y\n0,{p[0]},{p[1]}\n1,{p[0] + 0.02},{p[1]}\n2,{p[0] + 0.02},{p[1] - 0.02}\n")
    out = _json(capsys, ["simulate", "yoshikawa-fig3", "--q0", "0.3,0.6,0.9", "--waypoints",
                         str(f), "--controller", "pseudoinverse", "--json"])  # fmt: skip
    r = np.array(out["series"]["r"])
    # the corners of the path are steps in velocity: RK4 drifts by 1e-4 m without feedback
    assert np.allclose(r[-1], [p[0] + 0.02, p[1] - 0.02], atol=3e-4)
    f.write_text("t,x,z\n0,0,0\n1,0,0\n")
    assert main(["simulate", "yoshikawa-fig3", "--q0", "0.3,0.6,0.9", "--waypoints", str(f)]) == 2
    assert "needs the header t,x,y" in capsys.readouterr().err


def test_an_option_a_law_does_not_read_is_refused() -> None:
    panda = rd.get_model("panda")
    with pytest.raises(rd.InputError, match=r"'qp-manipulability' does not take k1"):
        make_controller("qp-manipulability", panda, k1=3.0)
    with pytest.raises(rd.InputError, match=r"'mmc' does not take damping"):
        make_controller("mmc", panda, damping=rd.Damping())
    # the situation (a taught posture, obstacles) may go to any law
    make_controller("qp-manipulability", panda, q_ref=Q_PANDA, obstacles=())
    assert LAWS["park"].takes("k1") and not LAWS["rrmc"].takes("k1")
    # a scenario's own defaults go only to the laws that read them
    sc = rd.simulation.get_scenario("yoshikawa-fig3")
    assert sc.controller("qp-manipulability").name == "qp-manipulability"


# every law that runs on the catalog Panda without a scenario (no obstacles, no inertia)
_PICKLED = sorted(set(LAWS) - {"clearance", "dynamic-manipulability", "qp-dynamic-manipulability"})


@pytest.mark.parametrize("name", _PICKLED)
def test_a_pickled_controller_steps_and_reports_like_the_original(name: str) -> None:
    """Views kept by a law (info, q_dot, xi_extra) must come back as views of the unpickled
    buffers, not as stale copies."""
    import pickle

    robot = rd.get_model("panda")
    q = np.array([0.1, -0.4, 0.2, -1.9, 0.1, 1.5, 0.3])
    options = {"q_ref": q + 0.1} if name == "reference-posture" else {}
    law = make_controller(name, robot, **options)
    copy = pickle.loads(pickle.dumps(law))
    pose, v = rd.tool_pose(robot, q), np.zeros(6)
    v[0] = 0.02
    for dq in (0.0, 0.2):
        a = law.step(q + dq, pose, v).copy()
        b = copy.step(q + dq, pose, v).copy()
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-14)
        assert copy.info.w == pytest.approx(float(rd.manipulability(robot, q + dq)), rel=1e-12)


def test_scratch_view_names_the_fields_for_an_unknown_one() -> None:
    law = rd.GradientProjection(rd.get_model("panda"), rd.Manipulability(), 1.0)
    assert law.scratch_view("J").shape == (6, 7)
    with pytest.raises(rd.InputError, match=r"no field 'nope'; fields: frames, J, G"):
        law.scratch_view("nope")
