"""URDF loading: real files no one here wrote, checked against Pinocchio; bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redundancy as rd
from redundancy.cli.main import main
from redundancy.kinematics import forward_kinematics
from redundancy.models import load_urdf
from robot_data import erd_urdf

pin = pytest.importorskip("pinocchio")

ARMS = [  # (file, tip): the catalog's arms and others
    ("panda_description/urdf/panda.urdf", "panda_link8"),
    ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    ("xarm_description/urdf/xarm7.urdf", None),
    ("z1_description/urdf/z1.urdf", "link06"),
    ("so_arm_description/urdf/so100.urdf", None),
    ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
]


@pytest.mark.parametrize("urdf, tip", ARMS)
def test_urdf_chain_agrees_with_pinocchio(urdf: str, tip: str | None) -> None:
    path = erd_urdf(urdf)
    robot = load_urdf(path, tip=tip, collision=False)
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    # the link's body frame (so100's link "gripper" shares its name with a joint)
    frame = model.getFrameId(tip or robot.source.split("-> ")[1].rstrip(")"), pin.BODY)
    joints = [model.joints[model.getJointId(name)] for name in robot.joint_names]
    rng = np.random.default_rng(11)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    for q in rng.uniform(lo, hi, size=(15, robot.n)):
        qp = pin.neutral(model)
        for jm, v in zip(joints, q, strict=True):
            if jm.nq == 2:  # continuous joints are (cos, sin) in Pinocchio
                qp[jm.idx_q : jm.idx_q + 2] = (np.cos(v), np.sin(v))
            else:
                qp[jm.idx_q] = v
        pin.forwardKinematics(model, data, qp)
        pin.updateFramePlacements(model, data)
        np.testing.assert_allclose(rd.tool_pose(robot, q), data.oMf[frame].homogeneous, atol=1e-9)
        J = pin.computeFrameJacobian(model, data, qp, frame, pin.LOCAL_WORLD_ALIGNED)
        vidx = [model.joints[model.getJointId(name)].idx_v for name in robot.joint_names]
        np.testing.assert_allclose(
            rd.jacobian(robot, q, full=True), np.asarray(J)[:, vidx], atol=1e-9
        )


def test_urdf_limits_and_geometry() -> None:
    robot = load_urdf(erd_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
    catalog = rd.get_model("panda")
    np.testing.assert_allclose(robot.lower, catalog.lower)
    np.testing.assert_allclose(robot.upper, catalog.upper)
    np.testing.assert_allclose(robot.velocity_limits, catalog.velocity_limits)
    assert {g.name for g in robot.geometry} >= {f"panda_link{i}" for i in range(8)}
    assert all(g.capsule.radius > 0.01 for g in robot.geometry if g.name.startswith("panda_link"))
    # past the tip: the hand and the fingers (small boxes) at their locked position
    assert {"panda_hand", "panda_leftfinger", "panda_rightfinger"} <= {
        g.name for g in robot.geometry
    }


def test_mesh_bounding_capsule_encloses_the_mesh() -> None:
    import trimesh

    from redundancy.geometry import Sphere, signed_distance
    from redundancy.geometry.links import bounding_capsule

    path = Path(erd_urdf("panda_description/meshes/collision/link4.stl"))
    verts = np.asarray(trimesh.load(path, force="mesh").vertices)
    cap = bounding_capsule(verts)
    for v in verts[::7]:
        assert signed_distance(Sphere(v, 1e-9), cap).distance <= 1e-9


def _write(tmp: Path, body: str) -> Path:
    p = tmp / "robot.urdf"
    p.write_text(f'<?xml version="1.0"?>\n<robot name="r">{body}</robot>\n')
    return p


LINK = '<link name="{0}"/>'
JOINT = ('<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/>'
         '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
         '<limit lower="-1" upper="1" velocity="1" effort="1"/>{4}</joint>')  # fmt: skip


def test_bad_urdfs_give_one_line_errors(tmp_path: Path) -> None:
    cases = {
        "does not parse as XML": "<link name='a'><unclosed></link>",
        "cannot read collision mesh": LINK.format("a") + '<link name="b"><collision><geometry>'
        '<mesh filename="package://nowhere/missing.stl"/></geometry></collision></link>'
        + JOINT.format("j", "revolute", "a", "b", ""),
        "floating": LINK.format("a") + LINK.format("b") + JOINT.format("j", "floating", "a", "b", ""),
        "closed chain": LINK.format("a") + LINK.format("b") + LINK.format("c")
        + JOINT.format("j1", "revolute", "a", "b", "") + JOINT.format("j2", "revolute", "b", "c", "")
        + JOINT.format("j3", "revolute", "a", "c", ""),
        "no moving joint below": LINK.format("a") + LINK.format("b")
        + JOINT.format("j1", "fixed", "a", "b", ""),
    }  # fmt: skip
    for message, body in cases.items():
        path = _write(tmp_path, body)
        with pytest.raises(rd.ModelError, match=message) as exc:
            load_urdf(path)
        assert str(path) in str(exc.value) and "\n" not in str(exc.value)
    ok = _write(
        tmp_path, LINK.format("a") + LINK.format("b") + JOINT.format("j", "revolute", "a", "b", "")
    )
    with pytest.raises(rd.ModelError, match="tip link 'zzz' does not exist"):
        load_urdf(ok, tip="zzz")
    assert load_urdf(ok).n == 1


def test_cli_urdf_option(capsys: pytest.CaptureFixture[str]) -> None:
    path = erd_urdf("xarm_description/urdf/xarm7.urdf")
    code = main(["analyze", "--urdf", path, "--q", "0,0.3,0,0.5,0,0.2,0", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "w" in out
    code = main(["analyze", "--urdf", path + ".missing", "--q", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "no such URDF file" in err and err.count("\n") == 1


def test_fixed_joints_are_folded() -> None:
    """panda_hand hangs on a fixed joint rotated -pi/4 beyond the flange."""
    path = erd_urdf("panda_description/urdf/panda.urdf")
    hand = load_urdf(path, tip="panda_hand", collision=False)
    flange = load_urdf(path, tip="panda_link8", collision=False)
    q = np.array([0.1, -0.2, 0.3, -1.5, 0.2, 1.2, 0.4])
    T = forward_kinematics(flange, q)[-1] @ rd.transforms.rot_z(-np.pi / 4)
    np.testing.assert_allclose(rd.tool_pose(hand, q), T, atol=1e-12)


def _limits_file(tmp: Path, limit: str, joint_type: str = "revolute", extra: str = "") -> Path:
    return _write(tmp, LINK.format("a") + f'<link name="b">{extra}</link>'
                  + f'<joint name="elbow" type="{joint_type}"><parent link="a"/><child link="b"/>'
                  f'<axis xyz="0 0 1"/><limit {limit}/></joint>')  # fmt: skip


@pytest.mark.parametrize(
    "limit, message",
    [  # before: each loaded, the first four as an unlimited joint, the last three as 10 or 1
        ('lower="-1" upper="1" velocity="-1" effort="1"', "velocity limit must be >= 0"),
        ('lower="-1" upper="1" velocity="nan" effort="1"', "must be a finite number"),
        ('lower="-1" upper="1" velocity="1" effort="-5"', "effort limit must be >= 0"),
        ('lower="-1" upper="1" velocity="1" effort="nan"', "must be a finite number"),
        ('lower="nan" upper="1" velocity="1" effort="1"', "must be a finite number"),
        ('lower="-1" upper="NaN" velocity="1" effort="1"', "must be a finite number"),
        ('lower="-1" upper="inf" velocity="1" effort="1"', "leave the attribute out"),
        ('lower="-1" upper="1" velocity="1e999" effort="1"', "must be a finite number"),
        ('lower="2" upper="1" velocity="1" effort="1"', "lower 2 is above upper 1"),
        ('lower="-1" upper="1" velocity="1_0" effort="1"', "'1_0' is not a number"),
        ('lower="-１" upper="1" velocity="1" effort="1"', "U+FF11 FULLWIDTH DIGIT ONE"),
        ('lower="-1" upper="1" velocity="1" effort="1\u00a0"', "U+00A0"),
    ],
)
def test_bad_joint_limits_are_refused_naming_the_joint(
    tmp_path: Path, limit: str, message: str
) -> None:
    path = _limits_file(tmp_path, limit)
    with pytest.raises(rd.ModelError) as exc:
        load_urdf(path)
    text = str(exc.value)
    assert message in text and "joint 'elbow' <limit" in text and str(path) in text, text
    assert "\n" not in text


def test_good_joint_limits_are_read_as_written(tmp_path: Path) -> None:
    j = load_urdf(
        _limits_file(tmp_path, 'lower="-1.5" upper=" 2e0 " velocity="3" effort="4"')
    ).joints[0]
    assert (j.lower, j.upper, j.velocity_limit, j.effort_limit) == (-1.5, 2.0, 3.0, 4.0)
    # 0 (how many files say "not given") and a missing attribute: no limit
    j = load_urdf(_limits_file(tmp_path, 'lower="-1" upper="1" velocity="0" effort="0.0"')).joints[
        0
    ]
    assert j.velocity_limit == j.effort_limit == np.inf
    j = load_urdf(_limits_file(tmp_path, 'velocity="2"')).joints[0]
    assert (j.lower, j.upper, j.velocity_limit, j.effort_limit) == (-np.inf, np.inf, 2.0, np.inf)
    # a continuous joint's lower and upper are not used (but must still be numbers)
    j = load_urdf(_limits_file(tmp_path, 'lower="1" upper="-1" velocity="2" effort="1"',
                               "continuous")).joints[0]  # fmt: skip
    assert (j.lower, j.upper) == (-np.inf, np.inf)
    with pytest.raises(rd.ModelError, match="joint 'elbow' <limit lower='nan'>"):
        load_urdf(_limits_file(tmp_path, 'lower="nan" velocity="2"', "continuous"))


@pytest.mark.parametrize(
    "extra, message",
    [  # before: 10 m boxes, a traceback (LinAlgError), a silent NaN mesh scale
        ('<collision><geometry><box size="1_0 1 1"/></geometry></collision>',
         "link 'b' <box size='1_0 1 1'>: value 1 of 3: '1_0' is not a number"),
        ('<collision><geometry><box size="inf 1 1"/></geometry></collision>',
         "link 'b' <box size='inf 1 1'>: value 1 of 3: expected a finite number"),
        ('<visual><geometry><mesh filename="x.stl" scale="nan 1 1"/></geometry></visual>',
         "link 'b' <mesh scale='nan 1 1'>"),
        ('<inertial><mass value="２"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" '
         'iyz="0"/></inertial>', "link 'b' <mass value='２'>"),
        ('<collision><origin xyz="0 0 0_1"/><geometry><sphere radius="0.1"/></geometry>'
         "</collision>", "link 'b' <origin xyz='0 0 0_1'>: value 3 of 3"),
    ],
)  # fmt: skip
def test_other_numbers_of_a_urdf_are_read_strictly(
    tmp_path: Path, extra: str, message: str
) -> None:
    path = _limits_file(tmp_path, 'lower="-1" upper="1" velocity="1" effort="1"', extra=extra)
    with pytest.raises(rd.ModelError) as exc:
        load_urdf(path)
    assert message in str(exc.value) and str(path) in str(exc.value), str(exc.value)
