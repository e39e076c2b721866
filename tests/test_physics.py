"""Physics in the loop (issue 24): the project's robots in MuJoCo, driven by its laws."""

from __future__ import annotations

import json
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import redundancy as rd
from redundancy.cli.main import main
from redundancy.dynamics.measures import gravity_torque, mass_matrix
from redundancy.models import load_urdf
from robot_data import erd_urdf

mujoco = pytest.importorskip("mujoco")

from redundancy.physics import mujoco_model, mujoco_xml, simulate_physics  # noqa: E402

ARMS = {  # URDF of example-robot-data, tip
    "panda": ("panda_description/urdf/panda.urdf", "panda_link8"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", None),
}
Q_PANDA = "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4"


def _random_q(robot: rd.Robot, k: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.lower, -np.pi)
    hi = np.minimum(robot.upper, np.pi)
    return rng.uniform(lo, hi, size=(k, robot.n))


def _mujoco_dynamics(model: object, qpos_adr: list[int], dof: list[int], q: np.ndarray) -> tuple:
    d = mujoco.MjData(model)
    d.qpos[:] = 0.0
    d.qpos[qpos_adr] = q
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    return M[np.ix_(dof, dof)], d.qfrc_bias[dof].copy(), d


def _urdf_import(path: str, keep: set[str]) -> object:
    """MuJoCo's own URDF import of ``path``: an independent parse of the same file (geometry
    dropped, joints that the project's model does not move made fixed)."""
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for j in root.iter("joint"):
        if j.get("type") != "fixed" and j.get("name") not in keep:
            j.set("type", "fixed")
        for e in j.findall("mimic"):
            j.remove(e)
    extra = ET.SubElement(root, "mujoco")
    ET.SubElement(extra, "compiler", inertiafromgeom="false", balanceinertia="false",
                  fusestatic="false", discardvisual="true")  # fmt: skip
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_mujoco_model_has_the_projects_dynamics(arm: str) -> None:
    path, tip = ARMS[arm]
    robot = load_urdf(erd_urdf(path), tip=tip)
    built = mujoco_model(robot).model
    imported = _urdf_import(erd_urdf(path), set(robot.joint_names))
    for model in (built, imported):
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
        adr = [int(model.jnt_qposadr[i]) for i in ids]
        dof = [int(model.jnt_dofadr[i]) for i in ids]
        for q in _random_q(robot, 20, seed=len(arm)):
            M, bias, d = _mujoco_dynamics(model, adr, dof, q)
            np.testing.assert_allclose(M, mass_matrix(robot, q), rtol=0, atol=1e-10)
            np.testing.assert_allclose(bias, gravity_torque(robot, q), rtol=0, atol=1e-10)
            if model is built:  # the last body is the last joint's frame
                frames = rd.forward_kinematics(robot, q)
                np.testing.assert_allclose(d.xpos[-1], frames[-2][:3, 3], atol=1e-12)
                np.testing.assert_allclose(d.xmat[-1].reshape(3, 3), frames[-2][:3, :3], atol=1e-12)


def test_catalog_panda_has_the_urdf_inertia() -> None:
    catalog = rd.get_model("panda")
    urdf = load_urdf(erd_urdf(ARMS["panda"][0]), tip="panda_link8")
    assert catalog.inertia is not None and "panda.urdf" in catalog.inertia.source
    for q in _random_q(catalog, 10, seed=5):
        np.testing.assert_allclose(mass_matrix(catalog, q), mass_matrix(urdf, q), atol=1e-12)
        np.testing.assert_allclose(gravity_torque(catalog, q), gravity_torque(urdf, q), atol=1e-12)
    assert [j.effort_limit for j in catalog.joints] == [87.0] * 4 + [12.0] * 3


def test_model_text_states_no_added_physics() -> None:
    xml = mujoco_xml(rd.get_model("panda"))
    for option in ('inertiafromgeom="false"', 'balanceinertia="false"', 'armature="0"',
                   'damping="0"', 'frictionloss="0"'):  # fmt: skip
        assert option in xml
    with pytest.raises(rd.ModelError, match="no inertial data"):
        mujoco_xml(rd.get_model("ur5"))


def _simulate_json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


README_LINE = ["simulate", "panda", "--physics", "mujoco", "--q0", Q_PANDA, "--controller",
               "qp-manipulability", "--velocity", "0,0.05,0,0,0,0", "--duration", "4",
               "--feedback", "3", "--json"]  # fmt: skip


def test_readme_line_in_physics_tracks_within_a_millimetre(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The issue's command: the true tool error < 1 mm after 0.5 s, the joints inside their
    limits, no torque clipped, and under the catalog Panda's acceleration limits (on by
    default) the true joint velocity overshoots its limit by less than 2 % at every MuJoCo
    step, while the law does command joint 1 at its limit."""
    out = _simulate_json(capsys, README_LINE)
    s, ph = out["series"], out["physics"]
    assert out["acceleration_limits"] is True
    t, err = np.array(s["t"]), np.array(s["true_tool_error"])
    assert t[-1] == pytest.approx(4.0)
    assert err[t >= 0.5].max() < 1e-3
    panda = rd.get_model("panda")
    q = np.array(s["true_q"])
    assert np.all((q >= panda.lower) & (q <= panda.upper))
    assert ph["torque_clipped"] is False and 0 < ph["peak_torque_ratio"] < 1
    assert ph["first_contact"] is None and ph["min_distance"] == {}
    assert ph["reference"] == "ramp" and ph["coriolis"] is True
    assert ph["commanded_velocity_peak"] == pytest.approx(1.0)  # the law is at a limit
    assert ph["velocity_overshoot"] < 0.02
    assert ph["velocity_overshoot"] == pytest.approx(max(ph["velocity_peak"] - 1.0, 0.0))
    # the held reference of --reference hold: the same law, the true joint past its limit
    held = _simulate_json(capsys, [*README_LINE, "--reference", "hold"])["physics"]
    assert held["reference"] == "hold" and held["commanded_velocity_peak"] == pytest.approx(1.0)
    assert held["velocity_overshoot"] > 0.02


def test_ramped_reference_keeps_the_laws_bounds_the_held_one_overshoots() -> None:
    """The same run with the plant's two references, side by side: the zero-order hold
    without the Coriolis term (the plant as first built) overshoots joint 1's velocity limit
    by over 5 % and its acceleration limit by over 10 %; the ramp keeps both (the true
    velocity below the commanded peak, the true change per tick within a_max dt), at a
    tool error still under 1 mm after 0.5 s."""
    from redundancy.simulation import task_line

    panda = rd.get_model("panda")
    q0 = np.array([float(x) for x in Q_PANDA.split(",")])
    a_max = panda.acceleration_limits
    runs = {}
    for ref, cor in (("hold", False), ("ramp", True)):
        law = rd.make_controller("qp-manipulability", panda, feedback=np.full(6, 3.0), q_ref=q0)
        run = simulate_physics(law, task_line(panda.task, [0, 0.05, 0, 0, 0, 0], 2.0), q0,
                               duration=2.0, dt=0.01, acceleration_limits=a_max,
                               reference=ref, coriolis=cor)  # fmt: skip
        qd = run.series()["qdot"]  # the true velocity at every tick
        t, err = run.result.t, run.result.tracking_error
        runs[ref] = (run.physics, float(np.max(np.abs(np.diff(qd, axis=0)) / (0.01 * a_max))),
                     float(err[t >= 0.5].max()))  # fmt: skip
    held, held_acc, held_err = runs["hold"]
    ramp, ramp_acc, ramp_err = runs["ramp"]
    assert held["commanded_velocity_peak"] == pytest.approx(1.0)
    assert ramp["commanded_velocity_peak"] == pytest.approx(1.0)
    assert held["velocity_overshoot"] > 0.05 and held_acc > 1.1
    assert ramp["velocity_overshoot"] < 0.02 and ramp["velocity_peak"] <= 1.0
    assert ramp_acc <= 1.01
    assert ramp_err < 1e-3 and held_err < 1e-3


def test_figure8_in_physics_pseudoinverse_hits_the_ball_posture_law_clears_it() -> None:
    sc = rd.get_scenario("yoshikawa-fig8")
    runs = {}
    for law in ("pseudoinverse", "reference-posture"):
        runs[law] = simulate_physics(
            sc.controller(law), sc.trajectory, np.array(sc.q0), duration=sc.duration,
            dt=sc.dt, obstacles=sc.obstacles,
        ).physics  # fmt: skip
    assert runs["pseudoinverse"]["min_distance"]["ball"] < 0
    assert runs["pseudoinverse"]["first_contact"] is not None
    assert runs["reference-posture"]["min_distance"]["ball"] >= 0.03
    assert runs["reference-posture"]["first_contact"] is None


def test_physics_refusals_are_one_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    base = ["simulate", "panda", "--q0", Q_PANDA, "--velocity", "0,0.05,0,0,0,0",
            "--duration", "0.1"]  # fmt: skip
    cases = {
        "go with --physics": [*base, "--kp", "100"],
        "--reference go with --physics": [*base, "--reference", "hold"],
        "--method does not apply": [*base, "--physics", "mujoco", "--method", "euler"],
        "kp needs": [*base, "--physics", "mujoco", "--kp", "-1"],
        "no inertial data": ["simulate", "ur5", "--q0", "0,-1,1,0,1,0", "--velocity",
                             "0,0.01,0,0,0,0", "--duration", "0.1", "--physics", "mujoco"],
    }  # fmt: skip
    for expected, argv in cases.items():
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("redundancy: error: ") and expected in err[0]
    monkeypatch.setitem(sys.modules, "mujoco", None)  # as if it were not installed
    assert main([*base, "--physics", "mujoco"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'redundancy[physics]'" in err[0]


def test_reproduce_physics_adds_figure8_in_mujoco(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from redundancy.reproduction import figure8_physics

    rows, files, notes = figure8_physics.run(tmp_path)
    assert [r.agrees for r in rows] == [True, True]  # pinv touches the ball; (6.3) does not
    assert files[0].exists() and files[0].stat().st_size > 10_000
    assert any("first contact" in n for n in notes)


def test_benchmark_times_a_tick_against_mj_step() -> None:
    import pathlib

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    from benchmarks.physics import bench_physics

    rows: list[tuple[object, ...]] = []
    ratios = bench_physics(lambda *a, **k: rows.append(a), 0.01)
    assert {r[1] for r in rows} == {"redundancy", "mujoco-mj_step"}
    assert ratios["tick_vs_mj_step"] > 0  # the figure itself is the benchmark's, not a test's


def test_plant_torque_is_the_computed_torque_clipped_to_the_effort_limits() -> None:
    """The plant's one compiled call (Newton-Euler) equals M(q) (q_ddot_ref + Kp e + Kd
    e_dot) + C(q, q_dot) q_dot + g(q), with M from the dynamics API and C q_dot + g from
    MuJoCo's own bias forces, clipped per joint, with the ratio before the clip; without
    the Coriolis term it is M(q) (...) + g(q); wrong sizes are refused."""
    from redundancy.physics import MujocoPlant

    panda = rd.get_model("panda")
    physics = mujoco_model(panda)
    kp = [400, 900, 1600, 400, 900, 1600, 400]
    plant = MujocoPlant(physics, kp=kp, kd=40.0)
    plain = MujocoPlant(physics, kp=kp, kd=40.0, coriolis=False)
    rng = np.random.default_rng(7)
    effort = np.array([j.effort_limit for j in panda.joints])
    for q in _random_q(panda, 5, seed=3):
        qd = rng.normal(0.0, 1.0, panda.n)
        for p in (plant, plain):
            p.start(q)
            p.data.qvel[:] = qd
        mujoco.mj_forward(physics.model, plant.data)
        bias = plant.data.qfrc_bias.copy()  # C(q, q_dot) q_dot + g(q), MuJoCo's
        M, g = mass_matrix(panda, q), gravity_torque(panda, q)
        for scale in (0.01, 1.0):  # inside the limits, and far beyond them
            q_ref = q + scale * rng.normal(size=panda.n)
            qd_ref = scale * rng.normal(size=panda.n)
            qdd_ref = scale * rng.normal(size=panda.n)
            a = qdd_ref + plant.kp * (q_ref - q) + plant.kd * (qd_ref - qd)
            for p, raw in ((plant, M @ a + bias), (plain, M @ a + g)):
                tau = p.torque(q_ref, qd_ref, qdd_ref)
                np.testing.assert_allclose(tau, np.clip(raw, -effort, effort), rtol=1e-11,
                                           atol=1e-9)  # fmt: skip
                assert p.torque_ratio == pytest.approx(np.max(np.abs(raw) / effort), rel=1e-11)
        # without q_ddot_ref, and from lists: the same law with q_ddot_ref = 0
        raw = M @ (plant.kp * (q_ref - q) + plant.kd * (qd_ref - qd)) + bias
        tau = plant.torque(q_ref.tolist(), qd_ref.tolist())
        np.testing.assert_allclose(tau, np.clip(raw, -effort, effort), rtol=1e-11, atol=1e-9)
    assert plant.torque_ratio > 1.0  # the far references were clipped
    with pytest.raises(rd.ShapeError, match="need 7 values"):
        plant.torque(np.zeros(6), np.zeros(7))
    with pytest.raises(rd.ShapeError, match="need 7 values"):
        plant.torque(np.zeros(7), np.zeros(7), [0.0])
    with pytest.raises(rd.InputError, match="known: ramp, hold"):
        MujocoPlant(physics, reference="linear")


def test_plant_reference_is_the_hold_of_the_laws_commands() -> None:
    """After each tick the reference posture is the integral of the law's commands: the
    trapezoid of the first-order hold (ramp, from rest) or the sum of the zero-order hold;
    inside a tick with an unchanged command, the applied torque is the computed torque of
    that reference and the command, with no feed-forward."""
    from redundancy.physics import MujocoPlant

    panda = rd.get_model("panda")
    q0 = np.array([float(x) for x in Q_PANDA.split(",")])
    rng = np.random.default_rng(11)
    commands = rng.normal(0.0, 0.3, (4, panda.n))
    physics = mujoco_model(panda)
    for reference in ("ramp", "hold"):
        plant = MujocoPlant(physics, reference=reference)
        plant.start(q0)
        expected, prev = q0.copy(), np.zeros(panda.n)
        for c in [*commands, commands[-1]]:
            plant.advance(c, 0.01)
            expected += 0.01 * ((prev + c) / 2 if reference == "ramp" else c)
            prev = c
            np.testing.assert_allclose(plant.q_ref, expected, rtol=0, atol=1e-14)
        plant.apply_torque(0.004)  # the last tick's command equals the one before it
        applied = plant.data.qfrc_applied.copy()
        np.testing.assert_allclose(applied, plant.torque(expected + 0.004 * prev, prev),
                                   rtol=1e-12, atol=1e-12)  # fmt: skip
        assert plant.commanded_velocity_peak == pytest.approx(
            np.max(np.abs(commands) / panda.velocity_limits), rel=1e-15
        )
    with pytest.raises(rd.ShapeError, match="needs 7 values"):
        plant.advance(np.zeros(6), 0.01)
    with pytest.raises(rd.NumericalError, match="not finite"):
        plant.advance(np.full(7, np.nan), 0.01)


def test_view_result_replays_a_physics_run_as_the_true_motion() -> None:
    """``view --result`` of a physics run shows MuJoCo's true q and says it is physics."""
    from redundancy.simulation import Line
    from redundancy.viewer import RobotViewer, free_port

    panda = rd.get_model("panda")
    q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    law = rd.make_controller("qp-manipulability", panda)
    run = simulate_physics(law, Line(velocity=[0, 0.05, 0]), q0, duration=0.3, dt=0.01)
    true_q = run.series()["q"]  # what MuJoCo integrated, per control tick
    viewer = RobotViewer(panda, port=free_port(), q0=q0)
    try:
        viewer.replay(run.result)
        viewer.show_time(0.2)
        k = int(np.searchsorted(run.result.t, 0.2))
        np.testing.assert_allclose(viewer.q, run.result.q[k])
        np.testing.assert_allclose(viewer.q, true_q[k], atol=1e-12)
        assert not np.allclose(true_q[k], q0)  # the arm moved
        assert "MuJoCo physics: the true joint values" in viewer.replay_info.content
    finally:
        viewer.close()
