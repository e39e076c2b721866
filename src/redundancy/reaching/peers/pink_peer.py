"""pink (Pinocchio differential IK) as a reaching-benchmark law.

Setup from pink's own example of the arm, else its Panda example:

* ``panda`` and arms without a pink example (``iiwa14``): ``examples/arm_panda.py``
  (stephane-caron/pink): a ``FrameTask`` on the end frame with position and orientation
  costs 1.0 and ``lm_damping=1.0``, a ``PostureTask`` of cost 1e-3 and a ``DampingTask``
  of cost 1e-3, the posture target set from the configuration at the start, ``solve_ik``
  with the daqp solver and its defaults (``damping=1e-12``; the model's configuration
  and velocity limits, which ``solve_ik`` uses when given none).
* ``ur5``: ``examples/arm_ur5.py``: the same frame task and a ``PostureTask`` of cost
  1e-3, no damping task, daqp.

The Pinocchio model is the URDF of :func:`~redundancy.reaching.peers.arms.peer_arm`
(example-robot-data's where it has the arm) with the joints the project lacks locked:
the examples load robot_descriptions' models, which download at run time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import ModelError, NumericalError
from ...robot import Robot
from . import PeerLaw, body_twist_target
from .arms import EXAMPLE_ROBOT_DATA, PeerArm, peer_arm

# kept for the callers of the first round: robot name -> (URDF, end frame, locked joints)
PINOCCHIO_ROBOTS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    k: v[:3] for k, v in EXAMPLE_ROBOT_DATA.items()
}


def pinocchio_arm(robot: Robot) -> tuple[Any, str, str]:
    """(reduced ``pinocchio.Model``, end frame, URDF path) of the robot's peer URDF with the
    joints that the project's model lacks locked at 0 and the project's joint limits."""
    model, arm = pinocchio_model(robot)
    return model, arm.frame, arm.urdf


def pinocchio_model(robot: Robot) -> tuple[Any, PeerArm]:
    """(reduced ``pinocchio.Model`` with the project's limits, its :class:`PeerArm`)."""
    import pinocchio as pin

    arm = peer_arm(robot)
    full = pin.buildModelFromUrdf(arm.urdf)
    ids = [full.getJointId(j) for j in arm.locked]
    model = pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full
    names = [model.names[i] for i in range(1, model.njoints)]
    if names != [j.name for j in robot.joints] or model.nq != robot.n:
        raise ModelError(f"the Pinocchio model's joints {names} are not {robot.name}'s")
    model.lowerPositionLimit = np.asarray(robot.lower, dtype=float).copy()
    model.upperPositionLimit = np.asarray(robot.upper, dtype=float).copy()
    model.velocityLimit = np.array([j.velocity_limit for j in robot.joints], dtype=float)
    return model, arm


def _base_inverse(model: Any, arm: PeerArm) -> np.ndarray:
    """(4, 4) inv(T_world_base) of the arm's base frame (identity for the URDF's root)."""
    import pinocchio as pin

    if not arm.base_frame:
        return np.eye(4)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return np.asarray(data.oMf[model.getFrameId(arm.base_frame)].inverse().homogeneous)


class PinkPeer(PeerLaw):
    peer = "pink"

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        import pink
        from pink.tasks import DampingTask, FrameTask, PostureTask

        self._pink = pink
        self.model, arm = pinocchio_model(robot)
        self.frame = arm.frame
        self.base_inv = _base_inverse(self.model, arm)
        self._rotated = bool(arm.base_frame)
        self.data = self.model.createData()
        self.configuration = pink.Configuration(self.model, self.data, np.zeros(robot.n))
        self.task = FrameTask(self.frame, position_cost=1.0, orientation_cost=1.0,
                              lm_damping=1.0)  # fmt: skip
        self.posture = PostureTask(cost=1e-3)
        self.tasks: list[Any] = [self.task, self.posture]
        limits = ("the model's default configuration and velocity limits (the project's "
                  "limits)")  # fmt: skip
        common = ("the posture target is the trial's start (the example's start is its "
                  "home pose); the frame-task target is T_e exp(dt nu) so that the task "
                  "commands the protocol's nu")  # fmt: skip
        if robot.name == "ur5":
            self.source = "pink examples/arm_ur5.py"
            self.setup = ("FrameTask(frame, position_cost=1.0, orientation_cost=1.0, "
                          "lm_damping=1.0, gain=1.0); PostureTask(cost=1e-3, target = the "
                          f"trial's start); solve_ik(solver='daqp', damping=1e-12) with {limits}")  # fmt: skip
            self.departures = (f"model: {arm.origin} read in its base frame, frame tool0 "
                               "(the example's robot_descriptions UR5 downloads at run time; "
                               "its ee_link is tool0 turned, at the same point, and the costs "
                               "are isotropic, so the step is the same), elbow range +-2 pi "
                               f"and velocity limits pi rad/s as the project's UR5; {common}")  # fmt: skip
        else:
            self.damping = DampingTask(cost=1e-3)
            self.tasks.append(self.damping)
            self.source = "pink examples/arm_panda.py"
            self.setup = ("FrameTask(frame, position_cost=1.0, orientation_cost=1.0, "
                          "lm_damping=1.0, gain=1.0); PostureTask(cost=1e-3, target = the "
                          "trial's start); DampingTask(cost=1e-3); solve_ik(solver='daqp', "
                          f"damping=1e-12) with {limits}")  # fmt: skip
            if robot.name == "panda":
                self.departures = ("model: example-robot-data's Panda URDF, fingers locked, "
                                   "frame panda_hand (the example's robot_descriptions Panda "
                                   f"and its panda_hand_tcp download at run time); {common}")  # fmt: skip
            else:
                self.departures = (f"pink has no {robot.name} arm example, so this is its "
                                   f"Panda setup; model: {arm.origin}; {common}")  # fmt: skip
        self.posture.set_target(np.zeros(robot.n))

    def prepare(self, q0: np.ndarray, goal: np.ndarray, settings: object) -> None:
        super().prepare(q0, goal, settings)
        self.configuration.update(np.asarray(q0, dtype=float))
        self.posture.set_target_from_configuration(self.configuration)

    def frame_pose(self, q: np.ndarray) -> np.ndarray:
        self.configuration.update(q)
        T = self.configuration.get_transform_frame_to_world(self.frame).homogeneous
        return np.asarray(self.base_inv @ T)

    def peer_step(self, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        import pinocchio as pin

        pink = self._pink
        c = self.configuration
        c.update(q)
        Tw = c.get_transform_frame_to_world(self.frame).homogeneous
        # nu written in the URDF's world has the same body twist as nu in the project's base
        self.task.set_target(pin.SE3(body_twist_target(Tw, self._world(nu), self.dt)))
        try:
            v = pink.solve_ik(c, self.tasks, self.dt, solver="daqp")
        except pink.PinkError as exc:
            raise NumericalError(f"pink found no step: {exc}") from None
        return np.asarray(v, dtype=float)

    def _world(self, nu: np.ndarray) -> np.ndarray:
        """nu (6,) of the project's base frame written in the URDF's world."""
        if not self._rotated:
            return nu
        Rb = self.base_inv[:3, :3].T
        return np.concatenate([Rb @ nu[:3], Rb @ nu[3:]])


def make(robot: Robot, dt: float) -> PinkPeer:
    return PinkPeer(robot, dt)
