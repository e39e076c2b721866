"""mink (MuJoCo differential IK) as a reaching-benchmark law.

Setup from mink's example of the arm (kevinzakka/mink):

* ``panda``: ``examples/arm_panda.py``: a ``FrameTask`` on the end site with position
  and orientation costs 1.0 and ``lm_damping=1.0``, a ``PostureTask`` of cost 1e-2 whose
  target is set from the configuration at the start, ``solve_ik`` with the daqp solver
  and ``damping=1e-3``, and mink's default limits (a ``ConfigurationLimit`` of the model,
  which ``solve_ik`` adds when given none).
* ``iiwa14``: ``examples/arm_iiwa.py``: the same tasks and limits, the quadprog solver.
* ``ur5``: ``examples/arm_ur5e.py`` (mink's UR arm is the UR5e): the frame task alone,
  a ``ConfigurationLimit`` and a ``VelocityLimit`` of pi rad/s per joint (its
  ``CollisionAvoidanceLimit`` keeps the wrist off a floor and a wall, which the protocol
  has not), quadprog, ``damping=1e-3``.
* other arms: the Panda setup.

quadprog is used where it is installed, else daqp (both solve the convex QP exactly, so
the step is the same to the solvers' tolerance); the setup records which ran.

The MuJoCo model is the project's own robot written as MJCF by
:func:`redundancy.physics.model.mujoco_xml` (the same URDF as the project's model), with
a site at the project's tool frame: the example's menagerie MJCF downloads at run time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...errors import NumericalError
from ...inertia import Inertia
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

    if robot.inertia is None:  # MuJoCo needs bodies with mass; mink's IK never reads it
        n = robot.n
        robot = robot.with_inertia(Inertia(np.ones(n), np.zeros((n, 3)),
                                           np.tile(1e-3 * np.eye(3), (n, 1, 1)),
                                           source="placeholder for a kinematic model"))  # fmt: skip
    spec = mujoco.MjSpec.from_string(mujoco_xml(robot, contacts=False))
    body = spec.body(robot.joints[-1].name)
    T = np.asarray(robot.tool, dtype=float)
    body.add_site(name=SITE, pos=T[:3, 3], quat=_quat(T[:3, :3]))
    return spec.compile()


def _solver() -> str:
    """quadprog where installed (the UR and iiwa examples' solver), else daqp."""
    import qpsolvers

    return "quadprog" if "quadprog" in qpsolvers.available_solvers else "daqp"


class MinkPeer(PeerLaw):
    peer = "mink"
    frame = SITE

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        import mink

        self._mink = mink
        self.model = mujoco_model_with_site(robot)
        self.configuration = mink.Configuration(self.model)
        self.task = mink.FrameTask(frame_name=SITE, frame_type="site", position_cost=1.0,
                                   orientation_cost=1.0, lm_damping=1.0)  # fmt: skip
        self.posture = mink.PostureTask(model=self.model, cost=1e-2)
        self.tasks: list[Any] = [self.task, self.posture]
        self.limits: list[Any] = [mink.ConfigurationLimit(self.model)]
        self.solve_damping = 1e-3  # the examples' converge_ik / solve_ik pass damping=1e-3
        self.solver = "daqp"
        model = ("model: the project's MJCF of the same model with a site at the tool frame "
                 "(the example's menagerie MJCF downloads at run time)")  # fmt: skip
        servo = ("one solve_ik per protocol step (the example iterates toward a fixed "
                 "target); the frame-task target is T_e exp(dt nu) so that the task commands "
                 "the protocol's nu")  # fmt: skip
        frame_task = ("FrameTask(site, position_cost=1.0, orientation_cost=1.0, "
                      "lm_damping=1.0, gain=1.0)")  # fmt: skip
        posture = "PostureTask(cost=1e-2, target = the trial's start)"
        if robot.name == "ur5":
            self.solver = _solver()
            self.tasks = [self.task]
            self.limits.append(mink.VelocityLimit(
                self.model, {j.name: math.pi for j in robot.joints}))  # fmt: skip
            self.source = "mink examples/arm_ur5e.py"
            self.setup = (f"{frame_task}; solve_ik(solver='{self.solver}', damping=1e-3) with "
                          "ConfigurationLimit(model) and VelocityLimit(model, pi rad/s each)")  # fmt: skip
            self.departures = (f"{model}; the UR5 of the catalog, not the example's UR5e; "
                               "no CollisionAvoidanceLimit (the example's keeps the wrist off "
                               "a floor and a wall, which the protocol has not); "
                               + ("" if self.solver == "quadprog" else
                                  "daqp, as quadprog is not installed here; ") + servo)  # fmt: skip
        else:
            if robot.name == "iiwa14":
                self.solver = _solver()
                self.source = "mink examples/arm_iiwa.py"
            else:
                self.source = "mink examples/arm_panda.py"
            self.setup = (f"{frame_task}; {posture}; solve_ik(solver='{self.solver}', "
                          "damping=1e-3) with the default ConfigurationLimit(model)")  # fmt: skip
            extra = ""
            if robot.name not in ("panda", "iiwa14"):
                extra = f"mink has no {robot.name} example, so this is its Panda setup; "
            elif robot.name == "iiwa14" and self.solver != "quadprog":
                extra = "daqp, as quadprog is not installed here; "
            self.departures = f"{model}; {extra}{servo}"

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
                c,
                self.tasks,
                self.dt,
                self.solver,
                damping=self.solve_damping,
                limits=self.limits,
            )
        except mink.MinkError as exc:
            raise NumericalError(f"mink found no step: {exc}") from None
        if v is None:
            raise NumericalError("mink found no step")
        return np.asarray(v, dtype=float)


def make(robot: Robot, dt: float) -> MinkPeer:
    return MinkPeer(robot, dt)
