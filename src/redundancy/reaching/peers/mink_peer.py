"""mink (MuJoCo differential IK) as a reaching-benchmark law.

Setup from mink's ``examples/arm_panda.py`` (kevinzakka/mink): a ``FrameTask`` on the
end site with position and orientation costs 1.0 and ``lm_damping=1.0``, a
``PostureTask`` of cost 1e-2 whose target is set from the configuration at the start,
``solve_ik`` with the daqp solver and ``damping=1e-3``, and mink's default limits (a
``ConfigurationLimit`` of the model, which ``solve_ik`` adds when given none).

The MuJoCo model is the project's own robot written as MJCF by
:func:`redundancy.physics.model.mujoco_xml` (the same URDF as the project's model), with
a site at the project's tool frame: the example's menagerie MJCF downloads at run time.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import NumericalError
from ...robot import Robot
from . import PeerLaw, body_twist_target

SITE = "redundancy_tool"


def _quat(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def mujoco_model_with_site(robot: Robot) -> Any:
    """The ``mujoco.MjModel`` of ``robot`` with a site ``redundancy_tool`` at its tool frame."""
    import mujoco

    from ...physics.model import mujoco_xml

    spec = mujoco.MjSpec.from_string(mujoco_xml(robot, contacts=False))
    body = spec.body(robot.joints[-1].name)
    T = np.asarray(robot.tool, dtype=float)
    body.add_site(name=SITE, pos=T[:3, 3], quat=_quat(T[:3, :3]))
    return spec.compile()


class MinkPeer(PeerLaw):
    peer = "mink"
    frame = SITE
    source = "mink examples/arm_panda.py"
    setup = ("FrameTask(site, position_cost=1.0, orientation_cost=1.0, lm_damping=1.0, "
             "gain=1.0); PostureTask(cost=1e-2, target = the trial's start); solve_ik(solver="
             "'daqp', damping=1e-3) with the default ConfigurationLimit(model)")  # fmt: skip
    departures = ("model: the project's MJCF of the same URDF with a site at the tool frame "
                  "(the example's menagerie MJCF downloads at run time); one solve_ik per "
                  "protocol step (the example's converge_ik iterates up to 20 per control "
                  "tick toward a fixed target); the frame-task target is T_e exp(dt nu) so "
                  "that the task commands the protocol's nu")  # fmt: skip

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        import mink

        self._mink = mink
        self.model = mujoco_model_with_site(robot)
        self.configuration = mink.Configuration(self.model)
        self.task = mink.FrameTask(frame_name=SITE, frame_type="site", position_cost=1.0,
                                   orientation_cost=1.0, lm_damping=1.0)  # fmt: skip
        self.posture = mink.PostureTask(model=self.model, cost=1e-2)
        self.tasks = [self.task, self.posture]
        self.limits = [mink.ConfigurationLimit(self.model)]
        self.solve_damping = 1e-3  # the example's converge_ik passes damping=1e-3

    def prepare(self, q0: np.ndarray, goal: np.ndarray, settings: object) -> None:
        """The posture target: the trial's start, as the example sets it from its start."""
        super().prepare(q0, goal, settings)
        self.configuration.update(np.asarray(q0, dtype=float))
        self.posture.set_target_from_configuration(self.configuration)

    def frame_pose(self, q: np.ndarray) -> np.ndarray:
        self.configuration.update(q)
        return np.asarray(self.configuration.get_transform_frame_to_world(SITE, "site").as_matrix())

    def peer_step(self, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        mink = self._mink
        c = self.configuration
        c.update(q)
        Te = c.get_transform_frame_to_world(SITE, "site").as_matrix()
        self.task.set_target(mink.SE3.from_matrix(body_twist_target(Te, nu, self.dt)))
        try:
            v = mink.solve_ik(
                c, self.tasks, self.dt, "daqp", damping=self.solve_damping, limits=self.limits
            )
        except mink.MinkError as exc:
            raise NumericalError(f"mink found no step: {exc}") from None
        if v is None:
            raise NumericalError("mink found no step")
        return np.asarray(v, dtype=float)


def make(robot: Robot, dt: float) -> MinkPeer:
    return MinkPeer(robot, dt)
