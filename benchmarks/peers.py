"""The same work written the natural way with each peer library.

Pinocchio: computeJointJacobians and computeJointKinematicHessians, NumPy for
the rest. roboticstoolbox-python: jacob0, jacobm, numpy.linalg.pinv.
The Panda is measured at joint 7's frame (Pinocchio's kinematic Hessian is
a joint quantity); the planar arm at its tool point (a dummy fourth joint
carries the tool point in Pinocchio, its column dropped).
"""

from __future__ import annotations

import numpy as np

from redundancy.models import example_urdf


def _erd(suffix: str) -> str:
    return str(example_urdf(suffix))


class PinocchioArm:
    """w, dw/dq and the gradient-projection step with Pinocchio + NumPy."""

    def __init__(self, which: str) -> None:
        import pinocchio as pin

        self.pin = pin
        if which == "panda":
            full = pin.buildModelFromUrdf(_erd("panda_description/urdf/panda.urdf"))
            fingers = [
                full.getJointId("panda_finger_joint1"),
                full.getJointId("panda_finger_joint2"),
            ]
            self.model = pin.buildReducedModel(full, fingers, pin.neutral(full))
            self.joint = self.model.getJointId("panda_joint7")
            self.n = 7
            self.rows = slice(0, 6)
        else:
            model = pin.Model()
            parent = 0
            place = pin.SE3(np.eye(3), np.array([0.0, 0.7, 0.0]))
            axis = np.array([0.0, 0.0, -1.0])
            for i, length in enumerate((0.6, 0.85, 0.2, None)):
                jid = model.addJoint(parent, pin.JointModelRevoluteUnaligned(axis), place, f"j{i}")
                model.appendBodyToJoint(jid, pin.Inertia.Identity(), pin.SE3.Identity())
                parent = jid
                if length is not None:
                    place = pin.SE3(np.eye(3), np.array([0.0, length, 0.0]))
            self.model = model
            self.joint = parent  # the dummy joint sits at the tool point
            self.n = 3
            self.rows = slice(0, 2)
        self.data = self.model.createData()
        self.frame = pin.LOCAL_WORLD_ALIGNED

    def _q(self, q: np.ndarray) -> np.ndarray:
        if self.model.nq == self.n:
            return q
        return np.concatenate([q, np.zeros(self.model.nq - self.n)])

    def _j_h(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J (m, n) and H[r, i, l] = dJ[r, i]/dq_l at the measured frame."""
        pin = self.pin
        qq = self._q(q)
        pin.computeJointJacobians(self.model, self.data, qq)
        pin.computeJointKinematicHessians(self.model, self.data, qq)
        J = pin.getJointJacobian(self.model, self.data, self.joint, self.frame)[self.rows, : self.n]
        raw = pin.getJointKinematicHessian(self.model, self.data, self.joint, self.frame)
        # Pinocchio 4.1 hands back column-major data flagged C-contiguous (checked in the tests)
        H = np.reshape(raw.ravel(order="K"), raw.shape, order="F")[self.rows, : self.n, : self.n]
        return J, H

    def w_and_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        J, H = self._j_h(q)
        G = J @ J.T
        w = float(np.sqrt(np.linalg.det(G)))
        return w, w * np.einsum("ri,ril->l", np.linalg.solve(G, J), H)

    def step(self, q: np.ndarray, v: np.ndarray, k1: float) -> np.ndarray:
        _, xi = self.w_and_gradient(q)
        J = self.pin.getJointJacobian(self.model, self.data, self.joint, self.frame)[
            self.rows, : self.n
        ]
        Jp = np.linalg.pinv(J)
        return Jp @ v + k1 * (xi - Jp @ (J @ xi))


class RtbArm:
    """The same with roboticstoolbox-python."""

    def __init__(self, which: str) -> None:
        import roboticstoolbox as rtb

        if which == "panda":
            self.robot = rtb.models.Panda()
            self.end = "panda_link7"
            self.axes: str | list[bool] = "all"
            self.rows = slice(0, 6)
        else:
            ET = rtb.ET
            ets = (ET.ty(0.7) * ET.Rz(flip=True) * ET.ty(0.6) * ET.Rz(flip=True) * ET.ty(0.85)
                   * ET.Rz(flip=True) * ET.ty(0.2))  # fmt: skip
            self.robot = rtb.Robot(ets, name="yoshikawa-fig3")
            self.end = None
            self.axes = [True, True, False, False, False, False]
            self.rows = slice(0, 2)

    def _jacob0(self, q: np.ndarray) -> np.ndarray:
        if self.end is None:
            return self.robot.jacob0(q)
        return self.robot.jacob0(q, end=self.end)

    def w_and_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        J = self._jacob0(q)[self.rows]
        w = float(np.sqrt(np.linalg.det(J @ J.T)))
        if self.end is None:
            g = self.robot.jacobm(q, axes=self.axes)
        else:
            g = self.robot.jacobm(q, end=self.end, axes=self.axes)
        return w, np.asarray(g).reshape(-1)

    def step(self, q: np.ndarray, v: np.ndarray, k1: float) -> np.ndarray:
        J = self._jacob0(q)[self.rows]
        if self.end is None:
            xi = np.asarray(self.robot.jacobm(q, axes=self.axes)).reshape(-1)
        else:
            xi = np.asarray(self.robot.jacobm(q, end=self.end, axes=self.axes)).reshape(-1)
        Jp = np.linalg.pinv(J)
        return Jp @ v + k1 * (np.eye(J.shape[1]) - Jp @ J) @ xi
