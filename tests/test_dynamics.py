"""Rigid-body dynamics and dynamic manipulability.

Checked three ways: against Pinocchio (crba, computeGeneralizedGravity) on the
URDFs of example-robot-data, which neither were written here; against the
closed form of a planar two-link arm with point masses; and the analytic
gradient against central finite differences.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

import redundancy as rd
from conftest import central_difference, random_robot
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
)
from redundancy.models.urdf import load_urdf
from robot_data import erd_urdf

pin = pytest.importorskip("pinocchio")

# (URDF, tip): six arms; tiago's torso lift is a prismatic joint
ARMS = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_link8"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", None),
    "z1": ("z1_description/urdf/z1.urdf", None),
    # the jaw as tip: Pinocchio cannot lock the "gripper" joint (a link has its name too)
    "so100": ("so_arm_description/urdf/so100.urdf", "jaw"),
    "tiago": ("tiago_description/robots/tiago_no_hand.urdf", "arm_tool_link"),
}


def pin_model(urdf: str, robot: rd.Robot) -> object:
    """Pinocchio's model with every joint off the chain locked at zero (buildReducedModel)."""
    full = pin.buildModelFromUrdf(urdf)
    lock = [full.getJointId(name) for name in full.names[1:] if name not in robot.joint_names]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    assert tuple(model.names[1:]) == robot.joint_names
    return model


def configurations(robot: rd.Robot, count: int, seed: int = 11) -> np.ndarray:
    lo = np.maximum(robot.lower, -np.pi)
    hi = np.minimum(robot.upper, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, size=(count, robot.n))


def pin_crba(model: object, data: object, q: np.ndarray) -> np.ndarray:
    M = np.array(pin.crba(model, data, q))
    return np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle


@pytest.fixture(scope="module")
def panda() -> rd.Robot:
    return load_urdf(erd_urdf(ARMS["panda"][0]), tip="panda_link8")


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mass_matrix_and_gravity_agree_with_pinocchio(name: str) -> None:
    urdf, tip = ARMS[name]
    robot = load_urdf(erd_urdf(urdf), tip=tip)
    assert robot.inertia is not None
    model = pin_model(erd_urdf(urdf), robot)
    data = model.createData()
    Q = configurations(robot, 12)
    M_batch = mass_matrix(robot, Q)
    g_batch = gravity_torque(robot, Q)
    for k, q in enumerate(Q):
        Mp = pin_crba(model, data, q)
        gp = np.array(pin.computeGeneralizedGravity(model, data, q))
        np.testing.assert_allclose(mass_matrix(robot, q), Mp, rtol=0, atol=1e-9)
        np.testing.assert_allclose(gravity_torque(robot, q), gp, rtol=0, atol=1e-9)
        np.testing.assert_allclose(M_batch[k], Mp, rtol=0, atol=1e-9)
        np.testing.assert_allclose(g_batch[k], gp, rtol=0, atol=1e-9)
    if name == "tiago":
        assert robot.joints[0].type is rd.JointType.PRISMATIC


def pin_w_dynamic(model: object, data: object, frame: int, q: np.ndarray) -> float:
    M = pin_crba(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = np.array(pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED))
    return float(math.sqrt(np.linalg.det(J @ np.linalg.inv(M.T @ M) @ J.T)))


@pytest.mark.slow
def test_panda_w_dynamic_agrees_with_pinocchio(panda: rd.Robot) -> None:
    model = pin_model(erd_urdf(ARMS["panda"][0]), panda)
    data = model.createData()
    frame = model.getFrameId("panda_link8")
    Q = configurations(panda, 25, seed=3)
    batch = dynamic_manipulability(panda, Q)
    for k, q in enumerate(Q):
        ref = pin_w_dynamic(model, data, frame, q)
        assert dynamic_manipulability(panda, q) == pytest.approx(ref, rel=1e-8)
        assert batch[k] == pytest.approx(ref, rel=1e-8)


def test_cli_w_dynamic_agrees_with_pinocchio(
    panda: rd.Robot, capsys: pytest.CaptureFixture[str]
) -> None:
    from redundancy.cli.main import main

    urdf = erd_urdf(ARMS["panda"][0])
    model = pin_model(urdf, panda)
    data = model.createData()
    frame = model.getFrameId("panda_link8")
    for q in configurations(panda, 3, seed=5):
        text = ",".join(repr(float(v)) for v in q)
        assert main(["analyze", "--urdf", urdf, "--tip", "panda_link8", "--q", text, "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["w_dynamic"] == pytest.approx(pin_w_dynamic(model, data, frame, q), rel=1e-8)
        assert "dynamic_ellipsoid_axes" not in out


def test_cli_dynamic_ellipsoid(panda: rd.Robot, capsys: pytest.CaptureFixture[str]) -> None:
    from redundancy.cli.main import main

    urdf = erd_urdf(ARMS["panda"][0])
    q = "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4"
    assert main(["analyze", "--urdf", urdf, "--tip", "panda_link8", "--q", q, "--json",
                 "--dynamic"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    axes = np.array(out["dynamic_ellipsoid_axes"])
    radii = np.linalg.norm(axes, axis=1)
    np.testing.assert_allclose(radii, out["dynamic_ellipsoid_radii"], rtol=1e-12)
    assert np.prod(radii) == pytest.approx(out["w_dynamic"], rel=1e-9)
    assert out["dynamic_ellipsoid_volume"] == pytest.approx(
        rd.unit_ball_volume(6) * out["w_dynamic"], rel=1e-12
    )
    assert len(out["gravity_offset"]) == 6
    assert main(["analyze", "--urdf", urdf, "--tip", "panda_link8", "--q", q, "--dynamic"]) == 0
    text = capsys.readouterr().out
    assert "w_dynamic" in text and "dyn axis 6" in text


def test_catalog_model_without_inertia(capsys: pytest.CaptureFixture[str]) -> None:
    from redundancy.cli.main import main

    robot = rd.get_model("iiwa14")
    assert robot.inertia is None
    with pytest.raises(rd.ModelError, match="no inertial data"):
        mass_matrix(robot, np.zeros(7))
    with pytest.raises(rd.ModelError, match="no inertial data"):
        dynamic_manipulability(robot, np.zeros(7))
    assert main(["analyze", "iiwa14", "--q", "0,0,0,-1,0,1,0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["w_dynamic"] is None
    assert main(["analyze", "iiwa14", "--q", "0,0,0,-1,0,1,0", "--dynamic"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("redundancy: error: robot 'iiwa14' has no inertial")


def test_cli_dynamic_errors(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    from redundancy.cli.main import main

    path = tmp_path / "lump.urdf"
    path.write_text(LUMP_URDF.replace(' effort="30"', ""))  # j2 without an effort limit
    args = ["analyze", "--urdf", str(path), "--tip", "tip", "--q", "0.1,0.2,0.05", "--dynamic"]
    assert main(args) == 0
    capsys.readouterr()
    for extra, message in ((["--torque-limits"], "joints j2 have no effort limit"),):
        assert main(args + extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert main(["analyze", "--urdf", str(path), "--tip", "tip", "--q", "0,0,0",
                 "--torque-limits"]) == 2  # fmt: skip
    assert "--torque-limits goes with --dynamic" in capsys.readouterr().err


# -- closed form ---------------------------------------------------------------


def two_link(l1: float, l2: float, m1: float, m2: float) -> rd.Robot:
    """A planar 2R arm with point masses m1, m2 at the ends of its links."""
    from redundancy.models.planar import planar_arm

    arm = planar_arm((l1, l2))
    bodies = [RigidBody(m1, (0.0, l1, 0.0)), RigidBody(m2, (0.0, l2, 0.0))]
    return arm.with_inertia(Inertia.from_bodies(bodies, gravity=(0.0, -9.81, 0.0)))


def test_two_link_point_masses_closed_form() -> None:
    l1, l2, m1, m2 = 0.7, 0.4, 1.5, 2.5
    arm = two_link(l1, l2, m1, m2)
    for t1, t2 in np.random.default_rng(2).uniform(-np.pi, np.pi, (20, 2)):
        c2, s2 = math.cos(t2), math.sin(t2)
        M = np.array([[m1 * l1**2 + m2 * (l1**2 + l2**2 + 2 * l1 * l2 * c2),
                       m2 * (l2**2 + l1 * l2 * c2)],
                      [m2 * (l2**2 + l1 * l2 * c2), m2 * l2**2]])  # fmt: skip
        q = np.array([t1, t2])
        np.testing.assert_allclose(mass_matrix(arm, q), M, atol=1e-12)
        # w_d = |det J| / det M = l1 l2 |sin t2| / det M
        wd = l1 * l2 * abs(s2) / np.linalg.det(M)
        assert dynamic_manipulability(arm, q) == pytest.approx(wd, rel=1e-10, abs=1e-14)
        # gravity along -y: the potential is g (m1 y1 + m2 y2), y the heights
        g = 9.81
        tau = np.array([-g * (m1 * l1 * math.sin(t1) + m2 * (l1 * math.sin(t1)
                        + l2 * math.sin(t1 + t2))), -g * m2 * l2 * math.sin(t1 + t2)])  # fmt: skip
        np.testing.assert_allclose(gravity_torque(arm, q), tau, atol=1e-12)


@pytest.mark.slow
def test_two_link_best_posture() -> None:
    """w is best at sin t2 = 1; w_d at sin t2 = sqrt(m1 / m2) when m1 < m2."""
    arm = two_link(0.7, 0.4, 1.0, 2.0)
    t2 = np.linspace(0.01, np.pi - 0.01, 2001)
    Q = np.column_stack([np.zeros_like(t2), t2])
    best_w = t2[np.argmax(rd.manipulability(arm, Q))]
    best_wd = t2[np.argmax(dynamic_manipulability(arm, Q))]
    assert best_w == pytest.approx(np.pi / 2, abs=2e-3)
    assert math.sin(best_wd) == pytest.approx(math.sqrt(0.5), abs=2e-3)


# -- gradient ------------------------------------------------------------------


def assert_gradient(g: np.ndarray, fd: np.ndarray, w: float, rel: float = 1e-5) -> None:
    """Analytic against finite differences, relative to the gradient's size (w_d's own
    rounding grows with cond M, so single near-zero components are FD noise), or to
    w_d itself when the gradient vanishes."""
    assert np.linalg.norm(g - fd) <= rel * np.linalg.norm(fd) + 1e-9 * w, (g, fd)


def random_inertia(n: int, rng: np.random.Generator) -> Inertia:
    bodies = []
    for _ in range(n):
        A = rng.normal(size=(3, 3))
        # the inertia of a mass spread with second moments S: tr(S) E - S, which is
        # positive definite and meets the triangle inequality (A A^T alone need not)
        S = 0.05 * A @ A.T + 0.005 * np.eye(3)
        bodies.append(RigidBody(rng.uniform(0.5, 3.0), rng.uniform(-0.3, 0.3, 3),
                                np.trace(S) * np.eye(3) - S))  # fmt: skip
    return Inertia.from_bodies(bodies)


def with_efforts(robot: rd.Robot, rng: np.random.Generator) -> rd.Robot:
    joints = tuple(replace(j, effort_limit=float(rng.uniform(5, 80))) for j in robot.joints)
    return replace(robot, joints=joints)


@pytest.mark.parametrize("seed", range(30))
def test_gradient_against_finite_differences(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    robot = random_robot(seed, prismatic=True)
    robot = with_efforts(robot.with_inertia(random_inertia(robot.n, rng)), rng)
    q = rng.uniform(-2, 2, robot.n)
    for limits in (False, True):
        w, g = dynamic_manipulability_and_gradient(robot, q, torque_limits=limits)
        fd = central_difference(
            lambda x, lim=limits: dynamic_manipulability(robot, x, torque_limits=lim), q, 1e-5
        )
        assert_gradient(g, fd, w)


@pytest.mark.parametrize("seed", range(5))
def test_gradient_with_prismatic_joints_mid_chain(seed: int) -> None:
    rng = np.random.default_rng(seed)
    robot = random_robot(500 + seed, n=7, task="pose", prismatic=False)
    joints = list(robot.joints)
    for i in (1, 4):
        joints[i] = replace(joints[i], type=rd.JointType.PRISMATIC)
    robot = with_efforts(replace(robot, joints=tuple(joints)), rng)
    robot = robot.with_inertia(random_inertia(7, rng))
    q = rng.uniform(-1.5, 1.5, 7)
    for limits in (False, True):
        w, g = dynamic_manipulability_and_gradient(robot, q, torque_limits=limits)
        fd = central_difference(
            lambda x, lim=limits: dynamic_manipulability(robot, x, torque_limits=lim), q, 1e-5
        )
        assert_gradient(g, fd, w)
        assert abs(g[1]) > 1e-6 * np.abs(g).max()  # the prismatic joints move w_d


@pytest.mark.slow
def test_gradient_on_tiago_with_prismatic_joint() -> None:
    urdf, tip = ARMS["tiago"]
    robot = load_urdf(erd_urdf(urdf), tip=tip)
    for q in configurations(robot, 5, seed=9):
        w, g = dynamic_manipulability_and_gradient(robot, q)
        # cond M is about 5e6 here (a 4e-6 kg m^2 wrist): a wider step
        fd = central_difference(lambda x: dynamic_manipulability(robot, x), q, 1e-4)
        assert_gradient(g, fd, w)
    Q = configurations(robot, 5, seed=9)
    W, G = dynamic_manipulability_and_gradient(robot, Q)
    np.testing.assert_allclose(W, dynamic_manipulability(robot, Q), rtol=1e-12)
    np.testing.assert_allclose(G[2], dynamic_manipulability_and_gradient(robot, Q[2])[1])


def test_gradient_is_finite_at_a_kinematic_singularity(panda: rd.Robot) -> None:
    q = np.zeros(7)  # the Panda stretched upright: a singular Jacobian
    w, g = dynamic_manipulability_and_gradient(panda, q)
    assert w == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.isfinite(g))


# -- ellipsoids ----------------------------------------------------------------


def test_ellipsoid_holds_the_unit_torques(panda: rd.Robot) -> None:
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    axes, radii = dynamic_ellipsoid(panda, q)
    assert np.prod(radii) == pytest.approx(dynamic_manipulability(panda, q), rel=1e-9)
    np.testing.assert_allclose(axes.T @ axes, np.eye(6), atol=1e-12)
    A = rd.jacobian(panda, q) @ np.linalg.inv(mass_matrix(panda, q))
    tau = np.random.default_rng(0).normal(size=(200, 7))
    tau /= np.linalg.norm(tau, axis=1, keepdims=True)
    x = (A @ tau.T).T @ axes / radii  # ellipsoid coordinates
    assert np.all(np.sum(x**2, axis=1) <= 1 + 1e-9)
    # the semi-axes are reached: the torque of axis i is A^+ radii_i u_i, of norm 1
    t1 = np.linalg.pinv(A) @ (radii[0] * axes[:, 0])
    assert np.linalg.norm(t1) == pytest.approx(1.0, rel=1e-9)


def test_torque_limited_square_arm() -> None:
    """For m = n, w_d with torques over limits T is |det J| |det T| / det M."""
    urdf, tip = ARMS["ur5"]
    robot = load_urdf(erd_urdf(urdf), tip=tip)
    T = robot.effort_limits
    for q in configurations(robot, 5):
        J = rd.jacobian(robot, q)
        M = mass_matrix(robot, q)
        ref = abs(np.linalg.det(J)) * np.prod(T) / np.linalg.det(M)
        assert dynamic_manipulability(robot, q, torque_limits=True) == pytest.approx(ref, rel=1e-8)
        d = analyze_dynamics(robot, q, torque_limits=True)
        assert d.w_dynamic == pytest.approx(ref, rel=1e-8)
        np.testing.assert_allclose(
            d.gravity_offset, -J @ np.linalg.solve(M, gravity_torque(robot, q)), atol=1e-10
        )


def test_torque_limits_need_efforts() -> None:
    robot = two_link(1.0, 1.0, 1.0, 1.0)
    with pytest.raises(rd.ModelError, match="no effort limit"):
        dynamic_manipulability(robot, np.array([0.1, 1.0]), torque_limits=True)


def test_generalized_inertia_ellipsoid() -> None:
    urdf, tip = ARMS["ur5"]
    robot = load_urdf(erd_urdf(urdf), tip=tip)
    q = configurations(robot, 1)[0]
    J = rd.jacobian(robot, q)
    M = mass_matrix(robot, q)
    Ji = np.linalg.inv(J)
    Lam = Ji.T @ M @ Ji  # Asada's J^-T M J^-1 for m = n
    gie = generalized_inertia_ellipsoid(robot, q)
    np.testing.assert_allclose(gie.task_inertia, Lam, rtol=1e-8, atol=1e-8 * np.abs(Lam).max())
    ev = np.linalg.eigvalsh(Lam)
    assert gie.isotropy == pytest.approx(ev.min() / ev.max(), rel=1e-8)  # roboticstoolbox "asada"
    for r, u in zip(gie.radii, gie.directions.T, strict=True):
        assert (r * u) @ Lam @ (r * u) == pytest.approx(1.0, rel=1e-8)


# -- the inertia model ---------------------------------------------------------


def test_rigid_body_lumping_is_the_parallel_axis_theorem() -> None:
    a = RigidBody(2.0, (0.1, 0.0, 0.0), np.diag([0.01, 0.02, 0.03]))
    b = RigidBody(1.0, (-0.2, 0.0, 0.0), np.diag([0.02, 0.02, 0.02]))
    c = a + b
    assert c.mass == 3.0
    np.testing.assert_allclose(c.com, [0.0, 0.0, 0.0], atol=1e-15)
    # about the common centre: 2 * 0.1^2 + 1 * 0.2^2 = 0.06 added about y and z
    np.testing.assert_allclose(c.inertia, np.diag([0.03, 0.04 + 0.06, 0.05 + 0.06]), atol=1e-15)
    T = rd.transforms.from_rpy((0.3, -0.1, 0.2), (0.4, 0.5, -0.6))
    moved = (a.transformed(T) + b.transformed(T)).inertia
    np.testing.assert_allclose(moved, T[:3, :3] @ c.inertia @ T[:3, :3].T, atol=1e-14)
    with pytest.raises(rd.ModelError, match="mass"):
        RigidBody(-1.0)


def test_robot_checks_its_inertia(panda: rd.Robot) -> None:
    assert panda.inertia is not None
    with pytest.raises(rd.ModelError, match="7 joints but its inertia model has 2 bodies"):
        rd.get_model("panda").with_inertia(Inertia.from_bodies([RigidBody(1.0)] * 2))
    # variants keep the bodies
    assert panda.with_task("position").inertia is panda.inertia
    np.testing.assert_allclose(panda.effort_limits, [87, 87, 87, 87, 12, 12, 12])


LUMP_URDF = """<?xml version="1.0"?>
<robot name="lump">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial></link>
  <link name="a_plate"><inertial><origin xyz="0.05 0 0" rpy="0.3 0.2 0.1"/><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0.0001" ixz="0" iyy="0.002" iyz="0" izz="0.003"/></inertial></link>
  <link name="side"><inertial><origin xyz="0 0.1 0" rpy="0 0 0"/><mass value="0.7"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.2 0 0" rpy="0 0.4 0"/><mass value="1.5"/>
    <inertia ixx="0.01" ixy="0" ixz="0.001" iyy="0.03" iyz="0" izz="0.03"/></inertial></link>
  <link name="slider"><inertial><origin xyz="0 0 0.02" rpy="0 0 0"/><mass value="0.4"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="tip"/>
  <link name="beyond"><inertial><origin xyz="0.03 0 0" rpy="0 0 0"/><mass value="0.3"/>
    <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/></inertial></link>
  <link name="stand"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="9"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <joint name="plate" type="fixed"><parent link="a"/><child link="a_plate"/>
    <origin xyz="0 0.02 0.2" rpy="0.1 0 0.5"/></joint>
  <joint name="side_joint" type="revolute"><parent link="a"/><child link="side"/>
    <origin xyz="0.1 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="a_plate"/><child link="b"/>
    <origin xyz="0 0 0.1" rpy="0 0.3 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="30" velocity="2"/></joint>
  <joint name="j3" type="prismatic"><parent link="b"/><child link="slider"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.2" effort="100" velocity="1"/></joint>
  <joint name="to_tip" type="fixed"><parent link="slider"/><child link="tip"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/></joint>
  <joint name="j_beyond" type="revolute"><parent link="tip"/><child link="beyond"/>
    <origin xyz="0.02 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="stand_joint" type="fixed"><parent link="base"/><child link="stand"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/></joint>
</robot>
"""


def test_lumping_of_fixed_side_and_distal_links_agrees_with_pinocchio(tmp_path) -> None:
    path = tmp_path / "lump.urdf"
    path.write_text(LUMP_URDF)
    robot = load_urdf(path, tip="tip", collision=False)
    assert robot.joint_names == ("j1", "j2", "j3")
    assert robot.inertia is not None
    # the stand is fixed to the base: not part of the moving bodies
    np.testing.assert_allclose(robot.inertia.mass, [2.0 + 0.5 + 0.7, 1.5, 0.4 + 0.3])
    model = pin_model(str(path), robot)
    data = model.createData()
    for q in configurations(robot, 10):
        np.testing.assert_allclose(mass_matrix(robot, q), pin_crba(model, data, q), atol=1e-12)
        np.testing.assert_allclose(
            gravity_torque(robot, q), pin.computeGeneralizedGravity(model, data, q), atol=1e-12
        )


def test_urdf_without_inertial_elements(tmp_path) -> None:
    import re

    path = tmp_path / "bare.urdf"
    path.write_text(re.sub(r"<inertial>.*?</inertial>", "", LUMP_URDF, flags=re.S))
    robot = load_urdf(path, tip="tip", collision=False)
    assert robot.inertia is None
    with pytest.raises(rd.ModelError, match="no inertial data"):
        gravity_torque(robot, np.zeros(3))


# -- control -------------------------------------------------------------------


def test_dynamic_criterion_value_and_gradient(panda: rd.Robot) -> None:
    from redundancy.control import DynamicManipulability

    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    wd, grad = dynamic_manipulability_and_gradient(panda, q)
    plain = DynamicManipulability()
    assert plain.value(panda, q) == wd
    np.testing.assert_array_equal(plain.gradient(panda, q), grad)
    logged = DynamicManipulability(log=True)
    assert logged.value(panda, q) == pytest.approx(math.log(wd))
    np.testing.assert_allclose(logged.gradient(panda, q), grad / wd)
    limited = DynamicManipulability(torque_limits=True)
    assert limited.value(panda, q) == dynamic_manipulability(panda, q, torque_limits=True)


def test_gradient_projection_with_w_dynamic_raises_it(panda: rd.Robot) -> None:
    from redundancy.control import DynamicManipulability, GradientProjection, PseudoInverse
    from redundancy.simulation.trajectory import Line

    q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    line = Line(velocity=(0.0, 0.05, 0.0))
    law = GradientProjection(panda, DynamicManipulability(log=True), 1.0, feedback=5.0)
    ours = rd.simulate(law, line, q0, duration=4.0)
    plain = rd.simulate(PseudoInverse(panda, feedback=5.0), line, q0, duration=4.0)
    assert np.max(ours.tracking_error) < 1e-3
    w_end = dynamic_manipulability(panda, ours.q[-1])
    assert w_end > 2 * dynamic_manipulability(panda, plain.q[-1])
    assert w_end > dynamic_manipulability(panda, q0)
    # the criterion's value is what the controller reports as p
    assert ours.criterion[-1] == pytest.approx(math.log(w_end), rel=1e-9)


def test_dynamic_criterion_on_a_model_without_inertia() -> None:
    from redundancy.control import DynamicManipulability, GradientProjection

    robot = rd.get_model("iiwa14")
    with pytest.raises(rd.ModelError, match="no inertial data"):
        DynamicManipulability().check(robot)
    law = GradientProjection(robot, DynamicManipulability(), 1.0)
    with pytest.raises(rd.ModelError, match="no inertial data"):
        law.velocity(np.zeros(7), rd.Reference.hold(np.eye(4)))


# -- workspace maps ------------------------------------------------------------


def test_workspace_map_of_w_dynamic(panda: rd.Robot, tmp_path, capsys) -> None:
    from redundancy.analysis.workspace import spatial_robot_chunk, workspace_map
    from redundancy.cli.main import main

    m = workspace_map(panda, 12, samples=4000, chunks=2, measure="w_dynamic")
    assert m.measure == "w_dynamic" and m.kind == "spatial-sampled"
    assert m.count.sum() == 4000
    # the chunk's sum of w_d is that of the same random configurations
    xs = m.xs
    part = spatial_robot_chunk(panda, "w_dynamic", 0, 1, 2000, xs, xs)
    lo = np.where(np.isfinite(panda.lower), panda.lower, -np.pi)
    hi = np.where(np.isfinite(panda.upper), panda.upper, np.pi)
    Q = np.random.default_rng([0, 1]).uniform(lo, hi, size=(2000, 7))
    assert part[1].sum() == pytest.approx(np.sum(dynamic_manipulability(panda, Q)), rel=1e-12)
    assert np.nanmax(m.values) <= np.max(dynamic_manipulability(panda, np.vstack([
        np.random.default_rng([0, c]).uniform(lo, hi, size=(2000, 7)) for c in range(2)
    ]))) * (1 + 1e-12)  # fmt: skip
    with pytest.raises(rd.ModelError, match="no inertial data"):
        workspace_map(rd.get_model("iiwa14"), 10, samples=100, chunks=1, measure="w_dynamic")
    with pytest.raises(rd.InputError, match="unknown measure"):
        workspace_map(panda, 10, samples=100, chunks=1, measure="speed")
    urdf = erd_urdf(ARMS["panda"][0])
    code = main(["workspace", "--urdf", urdf, "--tip", "panda_link8", "--measure", "w_dynamic",
                 "--resolution", "10", "--samples", "2000", "--chunks", "2", "--out",
                 str(tmp_path), "--json"])  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["measure"] == "w_dynamic" and out["average_w_dynamic"] > 0
    assert (tmp_path / "workspace.png").stat().st_size > 0


@pytest.mark.parametrize("name", ["dynamic-manipulability", "qp-dynamic-manipulability"])
def test_registry_laws_with_w_dynamic(name: str, panda: rd.Robot) -> None:
    from redundancy.control.reach import reach
    from redundancy.control.registry import CONTROLLERS, make_controller

    assert "dynamic manipulability" in CONTROLLERS[name]
    q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    goal = rd.tool_pose(panda, q0).copy()
    goal[:3, 3] = (0.45, 0.25, 0.45)
    ctrl = make_controller(name, panda)
    assert ctrl.name == name
    res = reach(ctrl, q0, goal)
    assert res.outcome == "arrived" and res.within_limits
    plain = reach(make_controller(name.replace("dynamic-", ""), panda), q0, goal)
    assert dynamic_manipulability(panda, res.q_final) > dynamic_manipulability(panda, plain.q_final)
    with pytest.raises(rd.ModelError, match="no inertial data"):
        make_controller(name, rd.get_model("iiwa14"))


def test_cli_simulate_with_w_dynamic(panda: rd.Robot, capsys: pytest.CaptureFixture[str]) -> None:
    from redundancy.cli.main import main

    urdf = erd_urdf(ARMS["panda"][0])
    q0 = "0.2,-0.5,0.3,-2.0,0.1,1.6,0.4"
    args = ["simulate", "--controller", "dynamic-manipulability", "--q0", q0,
            "--velocity", "0,0.05,0,0,0,0", "--duration", "2"]  # fmt: skip
    # the URDF Panda's joint names carry libfranka's acceleration limits, on by default:
    # from rest the closed-form law's change is scaled to them and the tool lags its line
    # (no feedback here, so the lag stays); without them the line is followed exactly
    assert main([*args, "--urdf", urdf, "--tip", "panda_link8", "--json"]) == 0
    limited = json.loads(capsys.readouterr().out)
    assert limited["acceleration_limits"] is True
    assert limited["summary"]["completed"] and limited["summary"]["max_tracking_error"] < 1e-3
    assert main([*args, "--urdf", urdf, "--tip", "panda_link8", "--json",
                 "--no-acceleration-limits"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)["summary"]
    assert out["completed"] and out["max_tracking_error"] < 1e-6
    q_end = np.array(out["q_final"])
    assert dynamic_manipulability(panda, q_end) > 1.5 * dynamic_manipulability(panda, np.array(
        [0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4]))  # fmt: skip
    assert main([*args[:1], "iiwa14", *args[1:]]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no inertial data" in err[0]


def test_mass_matrix_into_an_output(panda: rd.Robot) -> None:
    Q = configurations(panda, 6)
    out = np.full((6, 7, 7), np.nan)
    assert mass_matrix(panda, Q, out=out) is out
    np.testing.assert_array_equal(out, mass_matrix(panda, Q))
    for bad in (np.empty((5, 7, 7)), np.empty((6, 7, 7), dtype=np.float32),
                np.empty((6, 7, 7, 2))[..., 0]):  # fmt: skip
        with pytest.raises(rd.InputError, match="out must be"):
            mass_matrix(panda, Q, out=bad)
    with pytest.raises(rd.InputError, match="batch"):
        mass_matrix(panda, Q[0], out=out)


# --- the blocked batch kernel (dynamics.blocked) against the single-configuration one


def single_mass_matrices(robot: rd.Robot, Q: np.ndarray) -> np.ndarray:
    """M(q) row by row through the single-configuration kernel (kernels.crba)."""
    return np.stack([mass_matrix(robot, q) for q in Q])


@pytest.mark.parametrize("name", sorted(ARMS))
def test_blocked_batch_equals_the_single_kernel_and_pinocchio(name: str) -> None:
    urdf, tip = ARMS[name]
    robot = load_urdf(erd_urdf(urdf), tip=tip)
    model = pin_model(erd_urdf(urdf), robot)
    data = model.createData()
    Q = configurations(robot, 45, seed=5)  # two full blocks of 16 and a partial one
    ref = single_mass_matrices(robot, Q)
    for threads in (1, 2):
        M = mass_matrix(robot, Q, threads=threads)
        np.testing.assert_allclose(M, ref, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(M, np.swapaxes(M, 1, 2))
    for k in range(0, 45, 4):
        np.testing.assert_allclose(M[k], pin_crba(model, data, Q[k]), rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(12))
def test_blocked_batch_on_random_chains(seed: int) -> None:
    """Any axis direction (the kernel turns each joint frame to make it z), prismatic
    joints, base and tool transforms, batch sizes around the block size."""
    rng = np.random.default_rng(300 + seed)
    robot = random_robot(700 + seed, prismatic=True)
    robot = robot.with_inertia(random_inertia(robot.n, rng))
    for count in (1, 15, 16, 17, 40):
        Q = rng.uniform(-3, 3, size=(count, robot.n))
        ref = single_mass_matrices(robot, Q)
        np.testing.assert_allclose(mass_matrix(robot, Q), ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(mass_matrix(robot, Q, threads=1), ref, rtol=0, atol=1e-12)


def test_blocked_batch_with_large_joint_values(panda: rd.Robot) -> None:
    """Angles beyond the polynomial sine's range go to math.sin / math.cos, lane by lane."""
    robot = replace(panda, joints=tuple(replace(j, lower=-1e9, upper=1e9) for j in panda.joints))
    rng = np.random.default_rng(3)
    Q = rng.uniform(-2, 2, size=(20, 7))
    Q[3, 2] = 4.0e5
    Q[3, 5] = -1.0e8
    Q[17, 0] = 123456.789
    Q[9, 1] = 99999.5  # just below the switch
    ref = single_mass_matrices(robot, Q)
    np.testing.assert_allclose(mass_matrix(robot, Q), ref, rtol=0, atol=1e-12)


def test_blocked_sine_and_cosine() -> None:
    from redundancy.dynamics.blocked import BIG_ANGLE, sin_cos

    x = np.concatenate([
        np.linspace(-10, 10, 20001), np.random.default_rng(0).uniform(-BIG_ANGLE, BIG_ANGLE, 5000),
        np.arange(-40, 41) * (np.pi / 4), [0.0, -0.0, 1e-300, BIG_ANGLE, -BIG_ANGLE],
    ])  # fmt: skip
    sc = np.array([sin_cos(float(v)) for v in x])
    np.testing.assert_allclose(sc[:, 0], np.sin(x), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(sc[:, 1], np.cos(x), rtol=0, atol=2.3e-16)


def test_mass_matrix_threads_argument(panda: rd.Robot) -> None:
    Q = configurations(panda, 3)
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(rd.InputError, match="threads must be a positive integer"):
            mass_matrix(panda, Q, threads=bad)  # type: ignore[arg-type]
