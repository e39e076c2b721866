"""Hostile dynamics (issue 26, items 2, 7 and 8): every dynamic quantity is finite or a
NumericalError, non-physical inertia is refused naming the link, an ill-conditioned but
physical arm is accepted, kinematic analysis never needs inertia, and the laws and reach
stay within physical speeds and distances. Each test reruns the case as the issue states it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import redundancy as rd
from hostile_urdf import chain_urdf
from redundancy.cli.main import main
from redundancy.control import ReachSettings, goal_pose, reach
from redundancy.control.base import Damping
from redundancy.control.registry import make_controller
from redundancy.dynamics import (
    Inertia,
    RigidBody,
    analyze_dynamics,
    dynamic_ellipsoid,
    dynamic_manipulability,
    dynamic_manipulability_and_gradient,
    generalized_inertia_ellipsoid,
    gravity_torque,
    mass_matrix,
    massless_joints,
)
from redundancy.errors import InputError, ModelError, NumericalError
from redundancy.models import load_urdf
from robot_data import erd_urdf

Q6 = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
QARG = ",".join(str(v) for v in Q6)


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("redundancy: error: "), err
    return lines[0]


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict[str, object]:
    assert main([*argv, "--json"]) == 0
    out: dict[str, object] = json.loads(capsys.readouterr().out)
    return out


# -- non-physical inertia -------------------------------------------------------------


BAD_TENSORS = {  # link l1's (ixx, iyy, izz[, ixy, ixz, iyz]) and what is wrong with it
    "negative ixx": ((-0.01, 0.01, 0.01), "not positive semi-definite"),
    "triangle": ((0.001, 0.001, 0.1), "triangle inequality"),
    # positive diagonal, but the products of inertia make it indefinite
    "indefinite": ((0.01, 0.01, 0.01, 0.02, 0, 0), "not positive semi-definite"),
}


@pytest.mark.parametrize("case", sorted(BAD_TENSORS))
def test_non_physical_inertia_is_refused_naming_the_link(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tensor, message = BAD_TENSORS[case]
    path = chain_urdf(tmp_path / "bad.urdf", [1.0] * 6, [tensor] + [(0.01, 0.01, 0.01)] * 5)
    # before: ixx = -0.01 gave w_dynamic 5930.66, the triangle-breaking tensor 136.9
    with pytest.raises(ModelError, match=f"link 'l1' inertial: body inertia .*{message}"):
        load_urdf(path)
    line = _one_line_error(capsys, ["analyze", "--urdf", str(path), "--q", QARG])
    assert "link 'l1'" in line and message in line and "--no-inertia" in line
    # the kinematics of the same file, without its inertial data
    out = _json(capsys, ["analyze", "--urdf", str(path), "--q", QARG, "--no-inertia"])
    robot = load_urdf(path, inertia=False)
    assert robot.inertia is None
    assert out["w"] == pytest.approx(rd.manipulability(robot, Q6), rel=1e-12)
    assert out["w_dynamic"] is None


def test_negative_mass_is_refused_naming_the_link(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = chain_urdf(tmp_path / "neg.urdf", [1, -1, 1, 1, 1, 1])
    line = _one_line_error(capsys, ["analyze", "--urdf", str(path), "--q", QARG, "--dynamic"])
    assert "link 'l2' inertial: body mass must be" in line and "got -1.0" in line


def test_rigid_bodies_are_checked_for_physics() -> None:
    with pytest.raises(ModelError, match="not positive semi-definite"):
        RigidBody(1.0, np.zeros(3), np.diag([-0.01, 0.01, 0.01]))
    with pytest.raises(ModelError, match="triangle inequality"):
        RigidBody(1.0, np.zeros(3), np.diag([0.001, 0.001, 0.1]))
    with pytest.raises(ModelError, match="mass"):
        RigidBody(-0.5)
    # the limit cases are bodies: a thin rod (no inertia about its axis), a flat plate
    # (izz = ixx + iyy), a point mass; and so is any rotation of one
    for diag in ((0.0, 0.2, 0.2), (0.01, 0.03, 0.04), (0.0, 0.0, 0.0)):
        body = RigidBody(2.0, (0.1, 0.0, 0.0), np.diag(diag))
        T = rd.transforms.from_rpy((0.3, -1.1, 0.7), (0.0, 0.2, 0.0))
        assert body.transformed(T).mass == 2.0
    # the arrays of a whole chain: the body is named
    good = np.tile(np.diag([0.01, 0.01, 0.01]), (3, 1, 1))
    bad = good.copy()
    bad[1] = np.diag([0.001, 0.001, 0.1])
    Inertia(np.ones(3), np.zeros((3, 3)), good)
    with pytest.raises(ModelError, match="body 1 \\(joint 2\\): body inertia breaks"):
        Inertia(np.ones(3), np.zeros((3, 3)), bad)
    with pytest.raises(ModelError, match="at most 1e\\+06 kg"):
        Inertia(np.array([1.0, 1e308, 1.0]), np.zeros((3, 3)), good)


# -- singular and ill-conditioned M(q) ---------------------------------------------------


def test_a_heavy_arm_with_a_light_flange_is_accepted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pin = pytest.importorskip("pinocchio")
    path = chain_urdf(tmp_path / "heavy.urdf", [200.0] * 5 + [0.1])
    robot = load_urdf(path)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    rng = np.random.default_rng(3)
    for q in [np.array(Q6), *rng.uniform(-3, 3, size=(5, 6))]:
        Mp = pin.crba(model, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert np.linalg.cond(Mp) > 1e8  # ill-conditioned, yet positive definite
        np.testing.assert_allclose(mass_matrix(robot, q), Mp, rtol=1e-12, atol=1e-12)
        # w_d from Pinocchio's M(q): |det J| / det M when m = n (sqrt(det(A A^T)) would
        # square cond(M) ~ 1e9 and lose every digit)
        w_pin = float(np.exp(np.linalg.slogdet(rd.jacobian(robot, q))[1]
                             - np.linalg.slogdet(Mp)[1]))  # fmt: skip
        wd, grad = dynamic_manipulability_and_gradient(robot, q)
        assert wd == pytest.approx(w_pin, rel=1e-6)
        assert np.all(np.isfinite(grad))
    # before: "M(q) is not positive definite ... some joint moves no mass", even for
    # plain kinematic analyze
    out = _json(capsys, ["analyze", "--urdf", str(path), "--q", QARG, "--dynamic"])
    assert out["w_dynamic"] == pytest.approx(dynamic_manipulability(robot, Q6), rel=1e-12)
    assert np.all(np.isfinite(np.asarray(out["dynamic_gradient"], dtype=float)))


def test_massless_links_leave_kinematics_alone_and_name_the_joint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pin = pytest.importorskip("pinocchio")
    path = chain_urdf(tmp_path / "massless.urdf", [2.0, 1.5, 0, 0, 0, 0])
    robot = load_urdf(path)
    assert massless_joints(robot) == ["j3", "j4", "j5", "j6"]
    # M(q) is Pinocchio's, and singular: joints 3 to 6 move nothing
    model = pin.buildModelFromUrdf(str(path))
    Mp = pin.crba(model, model.createData(), np.array(Q6))
    np.testing.assert_allclose(mass_matrix(robot, Q6), np.triu(Mp) + np.triu(Mp, 1).T,
                               atol=1e-12)  # fmt: skip
    # plain kinematic analyze is never refused: w as always, w_dynamic null with the reason
    out = _json(capsys, ["analyze", "--urdf", str(path), "--q", QARG])
    assert out["w"] == pytest.approx(rd.manipulability(robot, Q6), rel=1e-12)
    assert out["w_dynamic"] is None and "joint 'j3' moves no mass" in str(out["w_dynamic_note"])
    line = _one_line_error(capsys, ["analyze", "--urdf", str(path), "--q", QARG, "--dynamic"])
    assert "M(q) is singular" in line and "joint 'j3' moves no mass" in line
    with pytest.raises(NumericalError, match="joint 'j3'"):
        dynamic_manipulability(robot, Q6)
    assert np.all(np.isnan(dynamic_manipulability(robot, np.tile(Q6, (4, 1)))))


def test_a_singular_mass_matrix_in_a_sweep_marks_cells_undefined(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = chain_urdf(tmp_path / "massless.urdf", [2.0, 1.5, 0, 0, 0, 0])
    args = ["workspace", "--urdf", str(path), "--resolution", "20", "--samples", "4000",
            "--chunks", "2"]  # fmt: skip
    w = _json(capsys, [*args, "--out", str(tmp_path / "w")])
    wd = _json(capsys, [*args, "--measure", "w_dynamic", "--out", str(tmp_path / "wd")])
    # before: an all-NaN map and "0.0% of the grid reached"; the arm reaches the same cells
    # whatever the measure, and every one of them is undefined (with a count)
    assert wd["reachable_fraction"] == w["reachable_fraction"] > 0.2
    assert wd["undefined_cells"] == round(float(w["reachable_fraction"]) * 400)  # type: ignore[arg-type]
    assert wd["undefined_samples"] == 4000 and wd["average_w_dynamic"] is None
    assert w["undefined_cells"] == 0 and w["undefined_samples"] == 0
    assert main([*args, "--measure", "w_dynamic", "--out", str(tmp_path / "wd")]) == 0
    text = capsys.readouterr().out
    assert "undefined at 4000 of 4000 samples" in text and "j3, j4, j5, j6 move no mass" in text
    saved = np.load(tmp_path / "wd" / "workspace.npz")
    assert saved["undefined"].sum() == 4000 and saved["count"].sum() == 4000


def test_undefined_samples_do_not_poison_the_rest_of_the_map(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import redundancy.dynamics as dyn
    from redundancy.analysis.workspace import workspace_map

    robot = load_urdf(chain_urdf(tmp_path / "arm.urdf", [2.0, 1.5, 1.0, 0.5, 0.3, 0.2]))
    full = workspace_map(robot, 16, samples=3000, chunks=2, measure="w_dynamic")
    assert full.undefined_samples == 0 and full.undefined_cells == 0
    real = dyn.dynamic_manipulability

    def half_undefined(r: rd.Robot, Q: np.ndarray) -> np.ndarray:
        w = np.array(real(r, Q))
        w[Q[:, 0] > 0] = np.nan  # as a singular M(q) there would give
        return w

    monkeypatch.setattr(dyn, "dynamic_manipulability", half_undefined)
    part = workspace_map(robot, 16, samples=3000, chunks=2, measure="w_dynamic", seed=0)
    assert part.undefined is not None
    np.testing.assert_array_equal(part.count, full.count)  # every sample reached its cell
    assert 0.4 * 3000 < part.undefined_samples < 0.6 * 3000
    clean = part.undefined == 0
    dirty = part.undefined == part.count
    # cells with no undefined sample are computed as before; all-undefined cells are blank
    np.testing.assert_array_equal(part.values[clean], full.values[clean])
    assert np.all(np.isnan(part.values[dirty & (part.count > 0)]))
    assert part.undefined_cells == int((dirty & (part.count > 0)).sum()) > 0
    assert np.isfinite(part.average) and part.reachable_fraction == full.reachable_fraction


@pytest.mark.parametrize("exponent", [-300, -200, -150, -100, -60, -30, -10, 0, 6])
def test_every_dynamic_quantity_is_finite_or_an_error(exponent: int, tmp_path: Path) -> None:
    mass = 10.0**exponent
    robot = load_urdf(chain_urdf(tmp_path / "m.urdf", [mass] * 6))
    rng = np.random.default_rng(exponent + 400)
    Q = rng.uniform(-3, 3, size=(8, 6))
    calls = [
        lambda q: mass_matrix(robot, q),
        lambda q: gravity_torque(robot, q),
        lambda q: dynamic_manipulability_and_gradient(robot, q)[1],
        lambda q: dynamic_manipulability(robot, q),
        lambda q: dynamic_ellipsoid(robot, q)[1],
        lambda q: generalized_inertia_ellipsoid(robot, q).task_inertia,
        lambda q: analyze_dynamics(robot, q).volume,
        lambda q: analyze_dynamics(robot, q).gravity_offset,
    ]
    for q in Q:
        for call in calls:
            try:
                value = call(q)
            except NumericalError:
                continue
            assert np.all(np.isfinite(value)), (exponent, value)
    # a batch has no exceptions: a number or NaN, never inf
    W, G = dynamic_manipulability_and_gradient(robot, Q)
    assert not np.any(np.isinf(W)) and not np.any(np.isinf(G))
    assert np.array_equal(np.isnan(W), np.any(np.isnan(G), axis=1))
    if exponent >= -10:  # physical sizes: defined everywhere
        assert np.all(np.isfinite(W))


def test_tiny_masses_give_an_error_not_inf(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = chain_urdf(tmp_path / "tiny.urdf", [1e-300] * 6)
    # before: exit 0 with "w_dynamic inf" and dw_d/dq all NaN (null in JSON)
    line = _one_line_error(capsys, ["analyze", "--urdf", str(path), "--q", QARG, "--dynamic"])
    assert "w_dynamic is not finite" in line and "1e-300" in line
    out = _json(capsys, ["analyze", "--urdf", str(path), "--q", QARG])
    assert out["w_dynamic"] is None and "not finite" in str(out["w_dynamic_note"])
    robot = load_urdf(path)
    with pytest.raises(NumericalError, match="not finite"):
        dynamic_manipulability_and_gradient(robot, Q6)
    assert np.all(np.isnan(dynamic_manipulability(robot, np.tile(Q6, (3, 1)))))


# -- kinematic analysis never needs the dynamics -----------------------------------------


def test_plain_analyze_of_a_long_chain_leaves_w_dynamic_out(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import redundancy.cli.analyze as cli_analyze
    import redundancy.memory as memory

    short = chain_urdf(tmp_path / "short.urdf", [1.0] * 100, length=0.01)
    q_short = ",".join(["0.01"] * 100)
    out = _json(capsys, ["analyze", "--urdf", str(short), "--q", q_short])
    robot = load_urdf(short)
    assert out["w_dynamic"] == pytest.approx(dynamic_manipulability(robot, np.full(100, 0.01)),
                                             rel=1e-12)  # fmt: skip
    assert out["w_dynamic_note"] is None
    long = chain_urdf(tmp_path / "long.urdf", [1.0] * 101, length=0.01)
    q_long = ",".join(["0.01"] * 101)

    def refuse(*args: object, **kwargs: object) -> float:
        raise AssertionError("plain analyze computed w_dynamic")

    monkeypatch.setattr(cli_analyze, "dynamic_manipulability", refuse)
    out = _json(capsys, ["analyze", "--urdf", str(long), "--q", q_long])
    assert out["w_dynamic"] is None and "--dynamic" in str(out["w_dynamic_note"])
    assert out["w"] == pytest.approx(rd.manipulability(load_urdf(long), np.full(101, 0.01)))
    monkeypatch.undo()
    # --dynamic computes it, after a memory estimate that speaks of analyze
    out = _json(capsys, ["analyze", "--urdf", str(long), "--q", q_long, "--dynamic"])
    assert np.isfinite(float(out["w_dynamic"]))  # type: ignore[arg-type]
    monkeypatch.setattr(memory, "MEMORY_LIMIT", 10 * 8 * 101**2 - 1)
    line = _one_line_error(capsys, ["analyze", "--urdf", str(long), "--q", q_long, "--dynamic"])
    assert "101 joints" in line and "leave out --dynamic" in line


def test_out_of_memory_advice_fits_the_command(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import redundancy.cli.analyze as cli_analyze

    def no_memory(*args: object, **kwargs: object) -> None:
        raise MemoryError

    monkeypatch.setattr(cli_analyze, "analyze", no_memory)
    line = _one_line_error(capsys, ["analyze", "panda", "--q", "0,0,0,-1,0,1,0"])
    # before: "a coarser grid, fewer samples or steps", which analyze has none of
    assert "out of memory" in line and "shorter" in line and "coarser grid" not in line


# -- laws and reach ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def ur5() -> rd.Robot:
    return load_urdf(erd_urdf("ur_description/urdf/ur5_robot.urdf"), tip="tool0",
                     collision=False)  # fmt: skip


@pytest.mark.parametrize("q5", [0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_dynamic_law_at_the_wrist_singularity_stays_physical(ur5: rd.Robot, q5: float) -> None:
    q = np.array([0.3, -1.2, 1.5, -0.8, q5, 0.4])
    T = rd.tool_pose(ur5, q)
    law = make_controller("dynamic-manipulability", ur5)
    vmax = float(ur5.velocity_limits.max())
    # before: 2e7 rad/s at q5 = 1e-9 (3.6e12 in the posture)
    qd = law.velocity(q, rd.Reference(T, np.array([0.05, 0, 0, 0, 0, 0])))
    assert np.linalg.norm(qd) < vmax
    assert law.info.damping > 0  # damped least squares is on near the singularity
    # reach from there: no joint driven to its limit in one step, nor faster than allowed
    goal = goal_pose(ur5, q, T[:3, 3] + [0.1, 0.1, 0.0])
    res = reach(law, q, goal, ReachSettings(threshold=0.01))
    speeds = np.abs(np.diff(res.path, axis=0)) / ReachSettings().dt
    assert res.within_limits and res.outcome != "failed"
    assert speeds.max() <= vmax
    if q5 > 0:
        assert res.arrived


def test_dynamic_law_takes_the_callers_damping(ur5: rd.Robot) -> None:
    q = np.array([0.3, -1.2, 1.5, -0.8, 1e-3, 0.4])
    T = rd.tool_pose(ur5, q)
    ref = rd.Reference(T, np.array([0.05, 0, 0, 0, 0, 0]))
    default = make_controller("dynamic-manipulability", ur5)
    strong = make_controller("dynamic-manipulability", ur5, damping=Damping(0.2, 0.3))
    default.velocity(q, ref)
    strong.velocity(q, ref)
    assert strong.info.damping == pytest.approx(0.09 * (1 - (strong.info.sigma_min / 0.2) ** 2))
    assert default.info.damping < strong.info.damping


def test_reach_refuses_goals_beyond_the_offset_cap(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["reach", "panda", "--q0", "0,0,0,-1.5,0,1.5,0", "--goal"]
    # before: "position error inf m" with exit 0
    line = _one_line_error(capsys, [*argv, "1e300,0,0"])
    assert "1e+300 m from the base" in line and "1e+06 m" in line
    assert "2e+06 m" in _one_line_error(capsys, [*argv, "2e6,0,0"])
    panda = rd.get_model("panda")
    q0 = np.array([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    with pytest.raises(InputError, match="goals up to 1e\\+06 m"):
        goal_pose(panda, q0, [0.0, 1e7, 0.0])
    far = np.eye(4)
    far[:3, 3] = (1e300, 1e300, 0.0)
    with pytest.raises(InputError, match="goals up to 1e\\+06 m"):
        reach(make_controller("pseudoinverse", panda), q0, far)
    # a far goal within the cap is not reached, with a finite error, as before
    res = reach(make_controller("qp-manipulability", panda), q0,
                goal_pose(panda, q0, [1e5, 0, 0]), ReachSettings(max_steps=5))  # fmt: skip
    assert not res.arrived and res.position_error == pytest.approx(1e5, rel=1e-3)
