"""pink (Pinocchio differential IK) as a reaching-benchmark law.

Setup from pink's ``examples/arm_panda.py`` (stephane-caron/pink): a ``FrameTask`` on
the end frame with position and orientation costs 1.0 and ``lm_damping=1.0``, a
``PostureTask`` of cost 1e-3 and a ``DampingTask`` of cost 1e-3, the posture target set
from the configuration at the start, ``solve_ik`` with the daqp solver and its defaults
(``damping=1e-12``; the model's configuration and velocity limits, which ``solve_ik``
uses when given none).

The Pinocchio model is example-robot-data's Panda URDF with the fingers locked (the
example loads robot_descriptions' Panda, which downloads at run time).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import ModelError, NumericalError
from ...robot import Robot
from . import PeerLaw, body_twist_target

# robot name -> (example-robot-data URDF, end frame, joints to lock)
PINOCCHIO_ROBOTS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand",
              ("panda_finger_joint1", "panda_finger_joint2")),
}  # fmt: skip


def pinocchio_arm(robot: Robot) -> tuple[Any, str, str]:
    """(reduced ``pinocchio.Model``, end frame, URDF path) of the robot's example-robot-data
    URDF with the joints that the project's model lacks locked at 0."""
    import pinocchio as pin

    from ...models import example_urdf

    if robot.name not in PINOCCHIO_ROBOTS:
        raise ModelError(
            f"no example-robot-data model of {robot.name!r} for the Pinocchio peers; "
            f"known: {', '.join(PINOCCHIO_ROBOTS)}"
        )
    path, frame, locked = PINOCCHIO_ROBOTS[robot.name]
    urdf = str(example_urdf(path))
    full = pin.buildModelFromUrdf(urdf)
    ids = [full.getJointId(j) for j in locked]
    model = pin.buildReducedModel(full, ids, pin.neutral(full))
    names = [model.names[i] for i in range(1, model.njoints)]
    if names != [j.name for j in robot.joints]:
        raise ModelError(f"the Pinocchio model's joints {names} are not {robot.name}'s")
    return model, frame, urdf


class PinkPeer(PeerLaw):
    peer = "pink"
    source = "pink examples/arm_panda.py"
    setup = ("FrameTask(frame, position_cost=1.0, orientation_cost=1.0, lm_damping=1.0, "
             "gain=1.0); PostureTask(cost=1e-3, target = the trial's start); DampingTask("
             "cost=1e-3); solve_ik(solver='daqp', damping=1e-12) with the model's default "
             "configuration and velocity limits")  # fmt: skip
    departures = ("model: example-robot-data's Panda URDF, fingers locked, frame panda_hand "
                  "(the example's robot_descriptions Panda and its panda_hand_tcp download at "
                  "run time); the posture target is the trial's start (the example's start is "
                  "its home pose); the frame-task target is T_e exp(dt nu) so that the task "
                  "commands the protocol's nu")  # fmt: skip

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        import pink
        from pink.tasks import DampingTask, FrameTask, PostureTask

        self._pink = pink
        self.model, self.frame, self.urdf = pinocchio_arm(robot)
        self.data = self.model.createData()
        self.configuration = pink.Configuration(self.model, self.data, np.zeros(robot.n))
        self.task = FrameTask(self.frame, position_cost=1.0, orientation_cost=1.0,
                              lm_damping=1.0)  # fmt: skip
        self.posture = PostureTask(cost=1e-3)
        self.damping = DampingTask(cost=1e-3)
        self.tasks = [self.task, self.posture, self.damping]
        self.posture.set_target(np.zeros(robot.n))

    def prepare(self, q0: np.ndarray, goal: np.ndarray, settings: object) -> None:
        super().prepare(q0, goal, settings)
        self.configuration.update(np.asarray(q0, dtype=float))
        self.posture.set_target_from_configuration(self.configuration)

    def frame_pose(self, q: np.ndarray) -> np.ndarray:
        self.configuration.update(q)
        return np.asarray(self.configuration.get_transform_frame_to_world(self.frame).homogeneous)

    def peer_step(self, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        import pinocchio as pin

        pink = self._pink
        c = self.configuration
        c.update(q)
        Te = c.get_transform_frame_to_world(self.frame).homogeneous
        self.task.set_target(pin.SE3(body_twist_target(Te, nu, self.dt)))
        try:
            v = pink.solve_ik(c, self.tasks, self.dt, solver="daqp")
        except pink.PinkError as exc:
            raise NumericalError(f"pink found no step: {exc}") from None
        return np.asarray(v, dtype=float)


def make(robot: Robot, dt: float) -> PinkPeer:
    return PinkPeer(robot, dt)
