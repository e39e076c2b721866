"""Robot models: builders, catalog, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import redundancy as rd
from redundancy.models import DHRow, from_dh, planar_arm
from redundancy.transforms import rot_x, rot_z, translation


def _random_table(rng: np.random.Generator, n: int) -> list[DHRow]:
    rows = []
    for _ in range(n):
        kind = rd.JointType.PRISMATIC if rng.random() < 0.3 else rd.JointType.REVOLUTE
        a, alpha, d, offset, theta = rng.uniform(-1, 1, 5)
        rows.append(DHRow(a=a, alpha=alpha * 3, d=d, offset=offset, theta=theta * 3, type=kind))
    return rows


def _theta_d(row: DHRow, q: float) -> tuple[float, float]:
    if row.type is rd.JointType.REVOLUTE:
        return q + row.offset, row.d
    return row.theta, q + row.offset


@pytest.mark.parametrize("seed", range(5))
def test_standard_dh_is_the_textbook_product(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rows = _random_table(rng, 6)
    robot = from_dh("t", rows, convention="standard")
    q = rng.uniform(-2, 2, 6)
    T = np.eye(4)
    for row, qi in zip(rows, q, strict=True):
        theta, d = _theta_d(row, qi)
        T = T @ rot_z(theta) @ translation(z=d) @ translation(x=row.a) @ rot_x(row.alpha)
    np.testing.assert_allclose(rd.tool_pose(robot, q), T, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_modified_dh_is_the_textbook_product(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    rows = _random_table(rng, 7)
    robot = from_dh("t", rows, convention="modified")
    q = rng.uniform(-2, 2, 7)
    T = np.eye(4)
    for row, qi in zip(rows, q, strict=True):
        theta, d = _theta_d(row, qi)
        T = T @ rot_x(row.alpha) @ translation(x=row.a) @ rot_z(theta) @ translation(z=d)
    np.testing.assert_allclose(rd.tool_pose(robot, q), T, atol=1e-12)


def test_catalog_entries_have_sources_and_default_tasks() -> None:
    for name in rd.model_names():
        robot = rd.get_model(name)
        assert robot.source and robot.name == name
        assert robot.task.name == ("planar" if robot.planar else "pose")
    assert rd.get_model("puma560").redundancy == 0
    assert rd.get_model("panda").redundancy == 1
    assert rd.get_model("yoshikawa-fig3").redundancy == 1


def test_panda_limits_from_the_manufacturer() -> None:
    p = rd.get_model("panda")
    np.testing.assert_allclose(p.lower[[1, 3, 5]], [-1.7628, -3.0718, -0.0175])
    np.testing.assert_allclose(p.upper[[1, 3, 5]], [1.7628, -0.0698, 3.7525])
    np.testing.assert_allclose(p.velocity_limits, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(rd.tool_pose(p, np.zeros(7))[:3, 3], [0.088, 0.0, 0.926], atol=1e-15)


def test_unknown_model_lists_known_ones() -> None:
    with pytest.raises(rd.ModelError) as exc:
        rd.get_model("pandas")
    for name in rd.model_names():
        assert name in str(exc.value)


def test_task_parsing_and_errors() -> None:
    assert rd.Task.parse("planar").rows == (0, 1)
    assert rd.Task.parse("z, x").components == ("x", "z")
    assert rd.Task.parse("6d").m == 6
    assert rd.Task.parse("rz,x").name == "x,rz"
    with pytest.raises(rd.InputError, match="valid"):
        rd.Task.parse("x,q")
    with pytest.raises(rd.InputError, match="repeat"):
        rd.Task(("x", "x"))
    with pytest.raises(rd.InputError, match="m must be <= n"):
        rd.get_model("yoshikawa-fig2", task="x,y,rz,rx")


def test_joint_and_robot_validation() -> None:
    with pytest.raises(rd.ModelError, match="rigid"):
        rd.Joint(name="j", origin=np.diag([2.0, 1, 1, 1]))
    with pytest.raises(rd.ModelError, match="axis"):
        rd.Joint(name="j", axis=[0.0, 0.0, 0.0])
    with pytest.raises(rd.ModelError, match="ordered"):
        rd.Joint(name="j", lower=1.0, upper=0.0)
    with pytest.raises(rd.ModelError, match="velocity"):
        rd.Joint(name="j", velocity_limit=0.0)
    with pytest.raises(rd.ModelError, match="no joints"):
        rd.Robot(name="r", joints=(), task=rd.Task.parse("x"))
    with pytest.raises(rd.ModelError, match="positive"):
        planar_arm([1.0, -1.0])


def test_check_q_messages() -> None:
    p = rd.get_model("panda")
    with pytest.raises(rd.InputError, match=r"7 joints.*got 3"):
        p.check_q([1, 2, 3])
    with pytest.raises(rd.InputError, match="finite"):
        p.check_q([0, 0, 0, math.inf, 0, 0, 0])
    with pytest.raises(rd.InputError, match="numbers"):
        p.check_q(["a"] * 7)
    with pytest.raises(rd.InputError, match="shape"):
        p.check_q(np.zeros((2, 2, 7)))
    with pytest.raises(rd.InputError):
        rd.jacobian(p, [np.nan] * 7)


def test_robot_is_immutable() -> None:
    p = rd.get_model("panda")
    with pytest.raises(AttributeError):
        p.name = "x"  # type: ignore[misc]
    with pytest.raises(ValueError):
        p.joints[0].origin[0, 3] = 1.0
    with pytest.raises(ValueError):
        p.lower[0] = 0.0
