"""The catalog's Panda and UR5 against Pinocchio on the URDFs of example-robot-data.

Neither the URDFs nor Pinocchio were written here: they are the independent
oracle for forward kinematics, Jacobians and the kinematic Hessian.
"""

from __future__ import annotations

import numpy as np
import pytest

import redundancy as rd
from robot_data import erd_urdf

pin = pytest.importorskip("pinocchio")


def configurations(robot: rd.Robot, count: int = 25) -> np.ndarray:
    rng = np.random.default_rng(7)
    lo = np.maximum(robot.lower, -np.pi)
    hi = np.minimum(robot.upper, np.pi)
    return rng.uniform(lo, hi, size=(count, robot.n))


class PinArm:
    def __init__(self, urdf: str, base: str | None, tip: str, n: int) -> None:
        self.model = pin.buildModelFromUrdf(erd_urdf(urdf))
        self.data = self.model.createData()
        self.base = None if base is None else self.model.getFrameId(base)
        self.tip = self.model.getFrameId(tip)
        self.n = n

    def q(self, q_arm: np.ndarray) -> np.ndarray:
        q = pin.neutral(self.model)
        q[: self.n] = q_arm
        return q

    def pose_and_jacobian(self, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = self.q(q_arm)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        T = self.data.oMf[self.tip].homogeneous.copy()
        J = pin.computeFrameJacobian(self.model, self.data, q, self.tip, pin.LOCAL_WORLD_ALIGNED)
        J = np.asarray(J)[:, : self.n]
        if self.base is not None:
            B = self.data.oMf[self.base].homogeneous
            T = np.linalg.inv(B) @ T
            R = B[:3, :3].T
            J = np.vstack([R @ J[:3], R @ J[3:]])
        return T, J


ARMS = {
    "panda": ("panda_description/urdf/panda.urdf", None, "panda_link8"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base", "tool0"),
}


@pytest.mark.parametrize("name", sorted(ARMS))
def test_tool_pose_and_jacobian_agree_with_pinocchio(name: str) -> None:
    robot = rd.get_model(name)
    urdf, base, tip = ARMS[name]
    arm = PinArm(urdf, base, tip, robot.n)
    for q in configurations(robot):
        T, J = arm.pose_and_jacobian(q)
        np.testing.assert_allclose(rd.tool_pose(robot, q), T, atol=1e-9)
        np.testing.assert_allclose(rd.jacobian(robot, q, full=True), J, atol=1e-9)


def test_panda_joint_frames_agree_with_pinocchio() -> None:
    """Modified DH frames are the URDF joint frames of the Panda."""
    robot = rd.get_model("panda")
    arm = PinArm(*ARMS["panda"], robot.n)
    for q in configurations(robot, 10):
        pin.forwardKinematics(arm.model, arm.data, arm.q(q))
        frames = rd.forward_kinematics(robot, q)
        for i in range(7):
            jid = arm.model.getJointId(f"panda_joint{i + 1}")
            np.testing.assert_allclose(frames[i], arm.data.oMi[jid].homogeneous, atol=1e-9)


def _pinocchio_hessian(arm: PinArm, q: np.ndarray, joint: int) -> np.ndarray:
    """Pinocchio's joint kinematic Hessian as H[l, r, i] = dJ[r, i]/dq_l.

    Pinocchio 4.1 hands back its Eigen tensor with column-major data in an
    array flagged C-contiguous; which reading is right is decided here against
    central differences of Pinocchio's own Jacobian, not assumed.
    """
    qq = arm.q(q)
    pin.computeJointJacobians(arm.model, arm.data, qq)
    pin.computeJointKinematicHessians(arm.model, arm.data, qq)
    raw = np.asarray(
        pin.getJointKinematicHessian(arm.model, arm.data, joint, pin.LOCAL_WORLD_ALIGNED)
    )

    def jac(x: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(arm.model, arm.data, x)
        return np.asarray(
            pin.getJointJacobian(arm.model, arm.data, joint, pin.LOCAL_WORLD_ALIGNED)
        ).copy()

    h = 1e-6
    nv = arm.model.nv
    fd = np.stack([(jac(qq + h * e) - jac(qq - h * e)) / (2 * h) for e in np.eye(nv)])
    readings = {
        "as flagged": np.transpose(raw, (2, 0, 1)),
        "column-major": np.transpose(
            np.reshape(raw.ravel(order="K"), raw.shape, order="F"), (2, 0, 1)
        ),
    }
    errors = {k: float(np.abs(v - fd).max()) for k, v in readings.items()}
    best = min(errors, key=errors.__getitem__)
    assert errors[best] < 1e-6, f"no reading of Pinocchio's Hessian matches differences: {errors}"
    return readings[best][: arm.n, :, : arm.n]


def test_panda_hessian_agrees_with_pinocchio() -> None:
    robot = rd.get_model("panda").with_tool(np.eye(4))  # Pinocchio's joint Hessian is at joint 7
    arm = PinArm(*ARMS["panda"], 7)
    jid = arm.model.getJointId("panda_joint7")
    for q in configurations(robot, 5):
        np.testing.assert_allclose(
            rd.hessian(robot, q, full=True), _pinocchio_hessian(arm, q, jid), atol=1e-9
        )
