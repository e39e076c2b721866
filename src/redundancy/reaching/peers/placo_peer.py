"""PlaCo (Rhoban's QP kinematics solver) as a reaching-benchmark law.

Setup from PlaCo's introduction example ``kinematics/6axis_basic.py``
(Rhoban/placo-examples; PlaCo's docs have no Panda example, and this is the arm example
they start from): ``RobotWrapper(urdf, Flags.ignore_collisions)``, a
``KinematicsSolver`` with the floating base masked, one frame task configured
``"soft"`` with position and orientation weights 1.0, ``solver.dt`` the step, and the
solver's defaults otherwise (its joint limits on, its velocity limits off, its own
regularization).

The model is the URDF of :func:`~redundancy.reaching.peers.arms.peer_arm`
(example-robot-data's Panda and UR5, the project's own model written as URDF otherwise)
with the project's joint limits; the Panda's fingers are masked (PlaCo's way of locking a
joint, at 0 as in the reduced model of the other Pinocchio peer).
"""

from __future__ import annotations

import numpy as np

from ...errors import ModelError, NumericalError
from ...robot import Robot
from . import PeerLaw, se3_exp
from .arms import peer_arm, placo_robot


class PlacoPeer(PeerLaw):
    peer = "placo"
    source = "placo-examples kinematics/6axis_basic.py"
    setup = ("RobotWrapper(urdf, Flags.ignore_collisions); KinematicsSolver with "
             "mask_fbase(True); add_frame_task(frame).configure(frame, 'soft', 1.0, 1.0); "
             "solver.dt = the step; the solver's default joint limits and regularization")  # fmt: skip

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        import placo

        arm = peer_arm(robot)
        self.frame = arm.frame
        urdf = arm.urdf
        self.wrapper = placo_robot(urdf)
        self.joints = [j.name for j in robot.joints]
        names = list(self.wrapper.joint_names())
        if names[: robot.n] != self.joints:
            raise ModelError(f"PlaCo's joints {names} do not start with {robot.name}'s")
        for j in robot.joints:  # the project's limits (the UR5 URDF's elbow is +-pi)
            self.wrapper.set_joint_limits(j.name, float(j.lower), float(j.upper))
        self.solver = placo.KinematicsSolver(self.wrapper)
        self.solver.mask_fbase(True)
        for name in arm.locked:
            self.solver.mask_dof(name)
        self.task = self.solver.add_frame_task(self.frame, np.eye(4))
        self.task.configure(self.frame, "soft", 1.0, 1.0)
        self.solver.dt = self.dt
        # the joints' velocity offsets after the floating base's 6
        self._v = np.array([self.wrapper.get_joint_v_offset(j) for j in self.joints])
        self._update(np.zeros(robot.n))
        self.base = (np.asarray(self.wrapper.get_T_world_frame(arm.base_frame))
                     if arm.base_frame else np.eye(4))  # fmt: skip
        self.base_inv = np.linalg.inv(self.base)
        self._rotated = bool(arm.base_frame)
        servo = ("solve(False) and q_dot = dq / dt, stepped by the protocol's Euler step "
                 "(the example applies solve(True)); the frame task's errors are in the "
                 "world frame, so its target is [p_e + dt v, exp(dt omega) R_e]")  # fmt: skip
        if robot.name == "panda":
            self.departures = ("model: example-robot-data's Panda URDF with the fingers masked "
                               f"(the example is a 6-axis arm); {servo}")  # fmt: skip
        else:
            where = f", read in its {arm.base_frame} frame" if arm.base_frame else ""
            self.departures = (f"model: {arm.origin}{where}, frame {arm.frame}, the project's "
                               f"joint limits; {servo}")  # fmt: skip

    def _update(self, q: np.ndarray) -> None:
        w = self.wrapper
        for name, value in zip(self.joints, q, strict=True):
            w.set_joint(name, float(value))
        w.update_kinematics()

    def frame_pose(self, q: np.ndarray) -> np.ndarray:
        self._update(q)
        return np.asarray(self.base_inv @ np.asarray(self.wrapper.get_T_world_frame(self.frame)))

    def peer_step(self, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        self._update(q)
        Te = np.asarray(self.wrapper.get_T_world_frame(self.frame))
        if self._rotated:  # nu (the project's base frame) written in PlaCo's world
            Rb = self.base[:3, :3]
            nu = np.concatenate([Rb @ nu[:3], Rb @ nu[3:]])
        T = np.eye(4)
        T[:3, 3] = Te[:3, 3] + self.dt * nu[:3]
        T[:3, :3] = se3_exp(np.concatenate([np.zeros(3), self.dt * nu[3:]]))[:3, :3] @ Te[:3, :3]
        self.task.T_world_frame = T
        try:
            dq = np.asarray(self.solver.solve(False))
        except RuntimeError as exc:  # PlaCo raises its QP's failure as a RuntimeError
            raise NumericalError(f"PlaCo found no step: {exc}") from None
        return dq[self._v] / self.dt


def make(robot: Robot, dt: float) -> PlacoPeer:
    return PlacoPeer(robot, dt)
