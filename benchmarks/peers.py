"""The same work written with each peer library the fastest natural way a careful user would.

Both peers compute the step q_dot = J+ v + k1 (I - J+ J) xi of (4.8) with
xi = dw/dq (5.2) as follows, which is what a user who knows NumPy writes:

* one kinematics pass: the Jacobian J and the kinematic Hessian H from one
  forward pass (Pinocchio: ``computeJointJacobians`` then
  ``computeJointKinematicHessians`` on the stored joint Jacobians;
  roboticstoolbox: the compiled ``ETS.jacob0`` then ``ETS.hessian0`` from that J);
* no ``pinv``: J+ = J^T (J J^T)^-1 from one ``numpy.linalg.solve`` of
  G = J J^T against J (X = G^-1 J, so J+ = X^T), and w = sqrt(det G);
* the gradient as one matrix product: dw/dq_l = w sum_{r,i} X[r, i] H[r, i, l],
  over H's own memory (no copy, no einsum).

The Panda is measured at joint 7's frame (Pinocchio's kinematic Hessian is a
joint quantity); the planar arm at its tool point (a dummy fourth joint carries
the tool point in Pinocchio, its column dropped). ``benchmarks/__main__`` checks
every peer's numbers against ours (1e-9) before timing it.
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
        """J (m, n) and H as an (n, m n) matrix, H[l, i m + r] = dJ[r, i]/dq_l, at the frame."""
        pin = self.pin
        pin.computeJointJacobians(self.model, self.data, self._q(q))
        pin.computeJointKinematicHessians(self.model, self.data)  # from the stored data.J
        J = pin.getJointJacobian(self.model, self.data, self.joint, self.frame)
        raw = pin.getJointKinematicHessian(self.model, self.data, self.joint, self.frame)
        # Pinocchio 4.1 hands back column-major (6, nv, nv) data flagged C-contiguous (checked
        # in the tests): read as C-ordered (nv, nv, 6) it is H[l, i, r], no copy
        nv = self.model.nv
        H = raw.ravel(order="K").reshape(nv, nv, 6)
        if self.n == nv and self.rows == slice(0, 6):
            return J, H.reshape(nv, nv * 6)
        return (
            J[self.rows, : self.n],
            np.ascontiguousarray(H[: self.n, : self.n, self.rows]).reshape(self.n, -1),
        )

    def _w_x_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        J, H = self._j_h(q)
        G = J @ J.T
        X = np.linalg.solve(G, J)  # G^-1 J = (J+)^T
        w = float(np.sqrt(np.linalg.det(G)))
        return w, J, X, w * (H @ X.T.ravel())

    def w_and_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        w, _, _, g = self._w_x_gradient(q)
        return w, g

    def step(self, q: np.ndarray, v: np.ndarray, k1: float) -> np.ndarray:
        _, J, X, xi = self._w_x_gradient(q)
        return X.T @ (v - k1 * (J @ xi)) + k1 * xi


class RtbArm:
    """The same with roboticstoolbox-python."""

    def __init__(self, which: str) -> None:
        import roboticstoolbox as rtb

        if which == "panda":
            self.ets = rtb.models.Panda().ets(end="panda_link7")
            self.rows = slice(0, 6)
        else:
            ET = rtb.ET
            ets = (ET.ty(0.7) * ET.Rz(flip=True) * ET.ty(0.6) * ET.Rz(flip=True) * ET.ty(0.85)
                   * ET.Rz(flip=True) * ET.ty(0.2))  # fmt: skip
            self.ets = ets
            self.rows = slice(0, 2)

    def _w_x_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        J = self.ets.jacob0(q)
        H = self.ets.hessian0(q, J0=J)  # (n, 6, n): H[l, r, i] = dJ[r, i]/dq_l
        if self.rows != slice(0, 6):
            J = J[self.rows]
            H = np.ascontiguousarray(H[:, self.rows, :])
        G = J @ J.T
        X = np.linalg.solve(G, J)  # G^-1 J = (J+)^T
        w = float(np.sqrt(np.linalg.det(G)))
        return w, J, X, w * (H.reshape(H.shape[0], -1) @ X.ravel())

    def w_and_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        w, _, _, g = self._w_x_gradient(q)
        return w, g

    def step(self, q: np.ndarray, v: np.ndarray, k1: float) -> np.ndarray:
        _, J, X, xi = self._w_x_gradient(q)
        return X.T @ (v - k1 * (J @ xi)) + k1 * xi
