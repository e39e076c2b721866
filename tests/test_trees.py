"""Whole robots: kinematic trees, named frames, stacks of frames, a mobile base.

The compiled frame kinematics are checked against a NumPy oracle written here from
the definitions (poses by the parent recursion, Jacobian columns z x (p - o)),
against the serial kernels on the catalog's chains, and w's gradient against
central differences. Pinocchio's comparison is in tests/test_trees_pinocchio.py.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import redundancy as rd
from redundancy.kinematics import tree as KT
from redundancy.models import get_model, model_names
from redundancy.models.urdf import load_urdf
from redundancy.robot import Frame, Joint, JointType, Robot
from robot_data import erd_urdf

LINK = '<link name="{0}"/>'
JOINT = ('<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/>'
         '<origin xyz="0.1 0.02 0.1" rpy="0.1 0.2 0.3"/><axis xyz="0 1 1"/>'
         '<limit lower="-1" upper="1" velocity="1" effort="1"/>{4}</joint>')  # fmt: skip


def _write(tmp: Path, body: str) -> Path:
    p = tmp / "tree.urdf"
    p.write_text(f'<?xml version="1.0"?>\n<robot name="r">{body}</robot>\n')
    return p


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def oracle_joint_poses(robot: Robot, q: np.ndarray) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for i, (j, p) in enumerate(zip(robot.joints, robot.parents, strict=True)):
        P = robot.base if p < 0 else out[p]
        M = np.eye(4)
        if j.type is JointType.PRISMATIC:
            M[:3, 3] = q[i] * j.axis
        else:
            M[:3, :3] = _rot(j.axis, q[i])
        out.append(P @ j.origin @ M)
    return out


def oracle_frame(robot: Robot, q: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Pose (4, 4) and LOCAL_WORLD_ALIGNED Jacobian (6, n) from the definitions."""
    poses = oracle_joint_poses(robot, q)
    f = robot.frames[name]
    T = (robot.base if f.joint < 0 else poses[f.joint]) @ f.offset
    J = np.zeros((6, robot.n))
    for i in robot.ancestors(f.joint) if f.joint >= 0 else ():
        z = poses[i][:3, :3] @ robot.joints[i].axis
        if robot.joints[i].is_revolute:
            J[:3, i] = np.cross(z, T[:3, 3] - poses[i][:3, 3])
            J[3:, i] = z
        else:
            J[:3, i] = z
    return T, J


@pytest.fixture
def two_arms(tmp_path: Path) -> Robot:
    """A torso joint and two 4-joint arms with tool links, one prismatic joint."""
    body = LINK.format("base") + LINK.format("torso") + JOINT.format("t", "revolute", "base",
                                                                     "torso", "")  # fmt: skip
    for side in ("l", "r"):
        prev = "torso"
        for k in range(4):
            body += LINK.format(f"{side}{k}")
            kind = "prismatic" if k == 2 else "revolute"
            body += JOINT.format(f"{side}j{k}", kind, prev, f"{side}{k}", "")
            prev = f"{side}{k}"
        body += LINK.format(f"{side}_tool") + JOINT.format(f"{side}_fix", "fixed", prev,
                                                           f"{side}_tool", "")  # fmt: skip
    return load_urdf(_write(tmp_path, body))


def test_a_urdf_tree_loads_whole(two_arms: Robot) -> None:
    r = two_arms
    assert r.n == 9 and not r.is_serial
    assert r.joint_names == ("t", "lj0", "lj1", "lj2", "lj3", "rj0", "rj1", "rj2", "rj3")
    assert r.parents == (-1, 0, 1, 2, 3, 0, 5, 6, 7)
    assert r.tips == ("l_tool", "r_tool")
    assert set(r.frame_names) == {"base", "torso", "l0", "l1", "l2", "l3", "l_tool", "r0", "r1",
                                  "r2", "r3", "r_tool"}  # fmt: skip
    with pytest.raises(rd.ModelError, match="is a tree"):
        _ = r.chain


def test_tips_load_the_subtree_that_moves_them(two_arms: Robot, tmp_path: Path) -> None:
    path = tmp_path / "tree.urdf"
    left = load_urdf(path, tip="l_tool")
    assert left.is_serial and left.joint_names == ("t", "lj0", "lj1", "lj2", "lj3")
    assert left.tips == ("l_tool",)
    both = load_urdf(path, tips=["r_tool", "l2"])
    assert both.joint_names == ("t", "lj0", "lj1", "lj2", "rj0", "rj1", "rj2", "rj3")
    # the right arm's frames of a left-arm robot stay frames, with the right arm locked at 0
    q = np.linspace(-0.5, 0.6, left.n)
    q9 = np.zeros(9)
    q9[:5] = q
    for name in ("r3", "r_tool", "l_tool"):
        np.testing.assert_allclose(KT.frame_pose(left, q, name), KT.frame_pose(two_arms, q9, name),
                                   atol=1e-15)  # fmt: skip


def test_bad_trees_give_one_clear_error(tmp_path: Path) -> None:
    body = (LINK.format("a") + LINK.format("b") + LINK.format("c") + LINK.format("d")
            + JOINT.format("j1", "revolute", "a", "b", "") + JOINT.format("f", "fixed", "a", "c", "")
            + JOINT.format("fl", "floating", "b", "d", ""))  # fmt: skip
    path = _write(tmp_path, body)
    cases = {
        "no moving joint between 'a' and 'c'": {"tips": ["c"]},
        "tip link 'zz' does not exist": {"tips": ["zz"]},
        "joint 'fl' is floating": {"tips": ["d"]},
        "tip link 'b' is not below base link 'c'": {"tips": ["b"], "base": "c"},
        "tips repeat": {"tips": ["b", "b"]},
        "give tip= or tips=": {"tips": ["b"], "tip": "b"},
    }
    for message, kw in cases.items():
        with pytest.raises(rd.ModelError, match=message) as exc:
            load_urdf(path, **kw)  # type: ignore[arg-type]
        assert "\n" not in str(exc.value)
    # the whole tree would move the floating joint; off the tips' paths it is left out
    with pytest.raises(rd.ModelError, match="joint 'fl' is floating"):
        load_urdf(path)
    r = load_urdf(path, tips=["b"])
    assert r.joint_names == ("j1",) and "d" not in r.frames


def test_a_mimic_joint_is_locked_and_the_warning_says_so(tmp_path: Path) -> None:
    body = (LINK.format("a") + LINK.format("b") + LINK.format("c")
            + JOINT.format("j1", "revolute", "a", "b", "")
            + JOINT.format("j2", "revolute", "b", "c", '<mimic joint="j1" offset="0.25"/>'))  # fmt: skip
    with pytest.warns(UserWarning, match=r"mimic joint 'j2' \(of 'j1'\) at 0.25 rad locked"):
        r = load_urdf(_write(tmp_path, body))
    assert r.joint_names == ("j1",)
    free = load_urdf(_write(tmp_path, body.replace('<mimic joint="j1" offset="0.25"/>', "")))
    assert free.joint_names == ("j1", "j2")
    np.testing.assert_allclose(KT.frame_pose(r, [0.3], "c"), KT.frame_pose(free, [0.3, 0.25], "c"),
                               atol=1e-15)  # fmt: skip


def test_every_catalog_model_keeps_its_chain_and_has_named_frames() -> None:
    for name in model_names():
        r = get_model(name)
        assert r.is_serial and r.tips and r.tips[0] in r.frames
        q = np.linspace(-0.7, 0.9, r.n)
        T, J = KT.frame_jacobians(r, q, [r.tips[0]])
        np.testing.assert_allclose(T[0], rd.tool_pose(r, q), atol=1e-12)
        np.testing.assert_allclose(J[0], rd.jacobian(r, q, full=True), atol=1e-12)


def test_frames_equal_the_oracle_on_a_tree(two_arms: Robot) -> None:
    rng = np.random.default_rng(0)
    r = two_arms
    for _ in range(20):
        q = rng.uniform(-1, 1, r.n)
        poses, J = KT.frame_jacobians(r, q)
        for k, name in enumerate(r.frame_names):
            T, Jo = oracle_frame(r, q, name)
            np.testing.assert_allclose(poses[k], T, atol=1e-14)
            np.testing.assert_allclose(J[k], Jo, atol=1e-14)


def test_frame_hessians_are_the_jacobians_derivatives(two_arms: Robot) -> None:
    r = two_arms
    q = np.random.default_rng(4).uniform(-1, 1, r.n)
    h = 1e-6
    for name in ("l_tool", "r2", "torso", "base"):
        H = KT.frame_hessian(r, q, name)
        fd = [(KT.frame_jacobian(r, q + h * e, name) - KT.frame_jacobian(r, q - h * e, name))
              / (2 * h) for e in np.eye(r.n)]  # fmt: skip
        np.testing.assert_allclose(H, fd, atol=1e-8)
    np.testing.assert_array_equal(KT.frame_hessian(r, q, "l_tool", task="position"),
                                  KT.frame_hessian(r, q, "l_tool")[:, :3])  # fmt: skip


def test_a_batch_of_frames_equals_one_at_a_time(two_arms: Robot) -> None:
    r = two_arms
    Q = np.random.default_rng(5).uniform(-1, 1, (7, r.n))
    P, J = KT.frame_jacobians(r, Q, ["l_tool", "r1"])
    assert P.shape == (7, 2, 4, 4) and J.shape == (7, 2, 6, r.n)
    for k in range(7):
        Pk, Jk = KT.frame_jacobians(r, Q[k], ["l_tool", "r1"])
        np.testing.assert_array_equal(P[k], Pk)
        np.testing.assert_array_equal(J[k], Jk)
    np.testing.assert_array_equal(KT.frame_poses(r, Q), KT.frame_jacobians(r, Q)[0])


def test_stacked_w_and_its_gradient(two_arms: Robot) -> None:
    rng = np.random.default_rng(1)
    r = two_arms
    stack = [("l_tool", "position"), ("r_tool", "position")]
    for _ in range(10):
        q = rng.uniform(-1, 1, r.n)
        Jt = np.vstack([oracle_frame(r, q, f)[1][:3] for f, _ in stack])
        np.testing.assert_allclose(KT.stacked_jacobian(r, q, stack), Jt, atol=1e-14)
        w, grad = KT.stack_manipulability_and_gradient(r, q, stack)
        assert w == pytest.approx(math.sqrt(np.linalg.det(Jt @ Jt.T)), rel=1e-12)
        h = 1e-6
        fd = [(KT.stack_manipulability(r, q + h * e, stack)
               - KT.stack_manipulability(r, q - h * e, stack)) / (2 * h) for e in np.eye(r.n)]  # fmt: skip
        np.testing.assert_allclose(grad, fd, atol=1e-7 * max(1.0, w))
    with pytest.raises(rd.InputError, match="has no frame 'nope'; frames: base, "):
        KT.stack_manipulability(r, q, ["nope"])


def test_the_svd_path_of_the_stack_at_a_singularity(two_arms: Robot) -> None:
    # both hands' full poses: 12 rows > 9 joints is refused; a position of one hand and
    # the torso's orientation are dependent at q = 0 for some rows: w stays finite
    r = two_arms
    with pytest.raises(rd.InputError, match="m must be <= n"):
        KT.stack_manipulability(r, np.zeros(r.n), [("l_tool", "pose"), ("r_tool", "pose")])
    # the torso's angular velocity has rank 1: its ry, rz rows are dependent
    w, grad = KT.stack_manipulability_and_gradient(r, np.full(r.n, 0.3), [("torso", "ry,rz")])
    assert w == pytest.approx(0.0, abs=1e-12) and np.all(np.isfinite(grad))


def test_tree_dynamics_equal_the_serial_kernels_on_a_chain() -> None:
    from redundancy.dynamics import dynamic_manipulability, gravity_torque, mass_matrix
    from redundancy.dynamics.tree import (
        stack_dynamic_manipulability,
        tree_gravity_torque,
        tree_mass_matrix,
    )

    r = load_urdf(erd_urdf("panda_description/urdf/panda.urdf"), collision=False)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(r.lower, r.upper)
        np.testing.assert_allclose(tree_mass_matrix(r, q), mass_matrix(r, q), atol=1e-12)
        np.testing.assert_allclose(tree_gravity_torque(r, q), gravity_torque(r, q), atol=1e-12)
        for limits in (False, True):
            wd = stack_dynamic_manipulability(r, q, [r.tips[0]], torque_limits=limits)
            ref = dynamic_manipulability(r, q, torque_limits=limits)
            assert wd == pytest.approx(ref, rel=1e-10)


def test_a_mobile_base_prepends_three_joints() -> None:
    arm = get_model("panda")
    mob = arm.with_mobile_base("planar", lower=(-2, -2, -math.pi), upper=(2, 2, math.pi),
                               velocity_limits=(0.5, 0.5, 1.0))  # fmt: skip
    assert mob.n == arm.n + 3 and mob.is_serial
    assert mob.joint_names[:3] == ("base_x", "base_y", "base_yaw")
    assert mob.velocity_limits[:3].tolist() == [0.5, 0.5, 1.0]
    q = np.linspace(-0.5, 0.5, arm.n)
    x, y, yaw = 0.3, -0.2, 0.7
    Tb = np.eye(4)
    Tb[:3, :3] = _rot(np.array([0.0, 0.0, 1.0]), yaw)
    Tb[:3, 3] = (x, y, 0.0)
    qm = np.concatenate([[x, y, yaw], q])
    np.testing.assert_allclose(rd.tool_pose(mob, qm), Tb @ rd.tool_pose(arm, q), atol=1e-14)
    J = rd.jacobian(mob, qm, full=True)
    np.testing.assert_allclose(J[:, :3], [[1, 0, -(rd.tool_pose(mob, qm)[1, 3] - y)],
                                          [0, 1, rd.tool_pose(mob, qm)[0, 3] - x], [0, 0, 0],
                                          [0, 0, 0], [0, 0, 0], [0, 0, 1]], atol=1e-14)  # fmt: skip
    urdf = load_urdf(erd_urdf("panda_description/urdf/panda.urdf"), collision=False)
    mob_urdf = urdf.with_mobile_base()
    assert mob_urdf.inertia is not None and mob_urdf.inertia.n == mob_urdf.n
    from redundancy.dynamics import mass_matrix

    M = mass_matrix(mob_urdf, np.concatenate([[x, y, yaw], q]))
    # the base's x and y carry the whole moving mass
    assert M[0, 0] == pytest.approx(urdf.inertia.total_mass, rel=1e-12)  # type: ignore[union-attr]
    with pytest.raises(rd.InputError, match="valid: planar"):
        arm.with_mobile_base("omni")
    with pytest.raises(rd.InputError, match="already has joint"):
        mob.with_mobile_base()


def test_robot_refuses_a_bad_tree() -> None:
    joints = (Joint("a"), Joint("b"))
    with pytest.raises(rd.ModelError, match="parent is 1"):
        Robot("r", joints, "x", parents=(-1, 1))
    with pytest.raises(rd.ModelError, match="name its tool frames"):
        Robot("r", joints, "x", parents=(-1, -1))
    with pytest.raises(rd.ModelError, match="frame names repeat"):
        Robot("r", joints, "x", parents=(-1, -1), links=(Frame("f", 0), Frame("f", 1)),
              tips=("f",))  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = Robot("r", joints, "x", parents=(-1, -1), links=(Frame("f", 0), Frame("g", 1)),
                  tips=("f", "g"))  # fmt: skip
    assert r.frames["g"].joint == 1


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    from redundancy.cli.main import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


TIAGO = "tiago_description/robots/tiago_dual.urdf"
HANDS = "arm_left_tool_link,arm_right_tool_link"


def test_cli_models_lists_joints_and_frames(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    code, out, _ = _cli(capsys, "models", "--urdf", erd_urdf(TIAGO), "--tips", HANDS, "--json")
    d = json.loads(out)
    robot = load_urdf(erd_urdf(TIAGO), tips=HANDS.split(","), collision=False)
    assert code == 0 and [j["name"] for j in d["joints"]] == list(robot.joint_names)
    assert d["joints"][0] == {"name": "torso_lift_joint", "type": "prismatic", "parent": None,
                              "lower": 0.0, "upper": 0.35, "velocity_limit": 0.07,
                              "effort_limit": 2000.0}  # fmt: skip
    assert d["frames"] == list(robot.frame_names) and d["tips"] == HANDS.split(",")
    code, out, _ = _cli(capsys, "models", "panda", "--mobile-base", "planar", "--json")
    assert [j["name"] for j in json.loads(out)["joints"]][:4] == ["base_x", "base_y", "base_yaw",
                                                                  "panda_joint1"]  # fmt: skip


def test_cli_analyze_on_frames(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    robot = load_urdf(erd_urdf(TIAGO), tips=HANDS.split(","), task="position", collision=False)
    q = np.linspace(0.05, 0.9, robot.n)
    qtext = ",".join(repr(float(v)) for v in q)
    base = ["analyze", "--urdf", erd_urdf(TIAGO), "--tips", HANDS, "--task", "position"]
    code, out, _ = _cli(capsys, *base, "--frame", "arm_left_tool_link", "--frame",
                        "arm_right_tool_link", "--q", qtext, "--json")  # fmt: skip
    d = json.loads(out)
    stack = [(f, "position") for f in HANDS.split(",")]
    assert code == 0 and d["w"] == pytest.approx(
        KT.stack_manipulability(robot, q, stack), rel=1e-14
    )
    for f in HANDS.split(","):
        np.testing.assert_allclose(d["frames"][f]["pose"], KT.frame_pose(robot, q, f), atol=1e-15)
        w_f = KT.stack_manipulability(robot, q, [(f, "position")])
        assert d["frames"][f]["w"] == pytest.approx(w_f, rel=1e-14)
    code, _, err = _cli(capsys, *base, "--frame", "nope", "--q", qtext)
    assert code == 2 and "no frame 'nope'; frames: base_footprint, " in err and err.count("\n") == 1
    # one frame on a chain: today's keys, today's numbers
    code, one, _ = _cli(capsys, "analyze", "panda", "--frame", "tool", "--q", "0.1,0.2,0.3,-1,0.2,1,0.3",
                        "--json")  # fmt: skip
    code2, plain, _ = _cli(capsys, "analyze", "panda", "--q", "0.1,0.2,0.3,-1,0.2,1,0.3", "--json")
    assert code == code2 == 0 and json.loads(one) == json.loads(plain)
    code, _, err = _cli(capsys, "analyze", "--urdf", erd_urdf(TIAGO), "--tips", "base_link",
                        "--q", "1")  # fmt: skip
    assert code == 2 and "no moving joint between 'base_footprint' and 'base_link'" in err


def test_cli_refuses_a_tree_where_a_chain_is_needed(capsys: pytest.CaptureFixture[str]) -> None:
    tree = ["--urdf", erd_urdf(TIAGO), "--tips", HANDS]
    q = ",".join(["0.3"] * 15)
    code, _, err = _cli(capsys, "simulate", *tree, "--q0", q, "--velocity", "0,0.05,0,0,0,0",
                        "--duration", "0.1")  # fmt: skip
    assert code == 2 and "is a tree (tool frames arm_left_tool_link, arm_right_tool_link)" in err
    code, _, err = _cli(capsys, "analyze", *tree, "--q", q, "--dynamic")
    assert code == 2 and "--dynamic measures a serial chain's tool frame" in err
    code, _, err = _cli(capsys, "models", "--tips", "a")
    assert code == 2 and "go with MODEL or --urdf" in err
    # --mobile-base on analyze: three more joints, the arm's measure at zero base motion
    code, out, _ = _cli(capsys, "analyze", "panda", "--mobile-base", "planar", "--q",
                        "0,0,0,0.1,0.2,0.3,-1,0.2,1,0.3", "--json")  # fmt: skip
    import json

    mobile = get_model("panda").with_mobile_base()
    q10 = np.array([0, 0, 0, 0.1, 0.2, 0.3, -1, 0.2, 1, 0.3])
    assert code == 0 and json.loads(out)["w"] == pytest.approx(rd.manipulability(mobile, q10),
                                                               rel=1e-14)  # fmt: skip


def test_a_tree_on_a_mobile_base(two_arms: Robot) -> None:
    mob = two_arms.with_mobile_base("planar")
    assert mob.n == 12 and mob.parents[:4] == (-1, 0, 1, 2) and not mob.is_serial
    q = np.linspace(-0.8, 0.8, mob.n)
    Tb = np.eye(4)
    Tb[:3, :3] = _rot(np.array([0.0, 0.0, 1.0]), q[2])
    Tb[:3, 3] = (q[0], q[1], 0.0)
    for name in ("base", "l_tool", "r2"):
        T, J = oracle_frame(mob, q, name)
        np.testing.assert_allclose(KT.frame_pose(mob, q, name), T, atol=1e-14)
        np.testing.assert_allclose(Tb @ KT.frame_pose(two_arms, q[3:], name), T, atol=1e-14)
        np.testing.assert_allclose(KT.frame_jacobian(mob, q, name), J, atol=1e-14)


def test_the_viewer_shows_a_tree_with_an_ellipsoid_per_frame() -> None:
    pytest.importorskip("viser")
    from redundancy.viewer import RobotViewer, free_port

    robot = load_urdf(erd_urdf(TIAGO), tips=HANDS.split(","), collision=False)
    viewer = RobotViewer(robot, port=free_port())
    try:
        viewer.wait_ready()
        assert viewer.frames == tuple(HANDS.split(","))
        q = np.linspace(0.05, 0.3, robot.n)
        viewer.set_q(q)
        # the visual meshes sit on their joints' frames, the main ellipsoid at the first hand
        poses = KT.joint_poses(robot, q)
        for vm, handle in viewer.scene.visual_handles:
            F = np.asarray(robot.base) if vm.frame < 0 else poses[vm.frame]
            np.testing.assert_allclose(handle.position, F[:3, 3], atol=1e-6)
        np.testing.assert_allclose(
            viewer.tool_position, KT.frame_pose(robot, q, HANDS.split(",")[0])[:3, 3]
        )
        nodes = viewer.scene._frame_nodes
        assert [name for name, _, _ in nodes] == HANDS.split(",")
        for (_, mesh, _), T in zip(nodes, KT.frame_poses(robot, q, HANDS.split(",")), strict=True):
            np.testing.assert_allclose(mesh.position, T[:3, 3], atol=1e-6)
        for name in HANDS.split(","):
            w = KT.stack_manipulability(robot, q, [(name, "position")])
            assert f"{name}: velocity ellipsoid (position), w = {w:.4g}" in viewer.legend.content
        # a tree has no single self-motion; its follow drags a target per named frame
        assert viewer.null_slider.disabled and not viewer.follow.disabled
        assert list(viewer.targets) == HANDS.split(",")
    finally:
        viewer.close()
    with pytest.raises(rd.InputError, match="has no frame 'nope'"):
        RobotViewer(robot, port=free_port(), frames=["nope"])
    # a chain keeps its tool ellipsoid and drag-follow, and gains the named frames'
    panda = get_model("panda")
    viewer = RobotViewer(panda, port=free_port(), frames=["link4"])
    try:
        viewer.wait_ready()
        assert "link4: velocity ellipsoid (position)" in viewer.legend.content
        assert not viewer.follow.disabled
    finally:
        viewer.close()
