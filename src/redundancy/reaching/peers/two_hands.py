"""mink, pink and PlaCo on the two-hand protocol (:mod:`redundancy.reaching.two_hands`).

None of them has a TIAGo dual example of differential IK, so mink and pink run their
Panda example's setup (:mod:`.mink_peer`, :mod:`.pink_peer`) and PlaCo its arm
example's (:mod:`.placo_peer`), each with one frame task per hand:

* **mink** (``examples/arm_panda.py``): a ``FrameTask`` per hand site (position and
  orientation costs 1.0, ``lm_damping=1.0``), a ``PostureTask`` of cost 1e-2 whose target
  is the trial's start, ``solve_ik`` with daqp and ``damping=1e-3`` and the default
  ``ConfigurationLimit``. The MuJoCo model is the project's tree written as kinematic
  MJCF by :func:`redundancy.physics.model.mujoco_xml` (``kinematic=True``), a site per
  hand, the same writer as ``benchmarks/tasks_step.py`` uses.
* **pink** (``examples/arm_panda.py``): a ``FrameTask`` per hand (costs 1.0,
  ``lm_damping=1.0``), a ``PostureTask`` and a ``DampingTask`` of cost 1e-3, ``solve_ik``
  with daqp and the model's configuration and velocity limits. The Pinocchio model is
  example-robot-data's ``tiago_dual.urdf`` with every joint the project's model does not
  move (wheels, head, grippers) locked at zero.

* **PlaCo** (``kinematics/6axis_basic.py``): ``RobotWrapper(urdf,
  Flags.ignore_collisions)``, a ``KinematicsSolver`` with the floating base masked, a
  frame task per hand configured ``"soft"`` with weights 1.0, ``solver.dt`` the step and
  the solver's defaults otherwise (its joint limits on, its velocity limits off). The
  model is example-robot-data's ``tiago_dual.urdf`` with the project's joint limits and
  every other joint masked (at zero). PlaCo pins its own Pinocchio, so it runs in an
  environment of its own (``docs/guide/peers.md``).

mink's and pink's step sets each hand's target to T_h exp(dt V_h), V_h the body twist of
the hand's command (their frame tasks' errors are in the frame's own frame); PlaCo's to
[p_h + dt v_h, exp(dt omega_h) R_h] (its errors are in the world): with gain 1 the tasks
command the protocol's nu_h. Before any trial :func:`check_same_model_hands` compares
the peer's FK of both hands with the project's at 10 random q (1e-9).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...errors import InputError, ModelError, NumericalError
from ...kinematics.tree import frame_poses
from ...robot import Robot
from ...seeding import generator
from ..two_hands import TwoHandLaw, world_twist_target
from . import FK_TOLERANCE, PEERS, available, body_twist_target, check_names

__all__ = [
    "TWO_HAND_PEERS",
    "MinkTwoHands",
    "PinkTwoHands",
    "PlacoTwoHands",
    "check_same_model_hands",
    "make_two_hand_peer",
]  # fmt: skip

#: the peers that run the two-hand protocol
TWO_HAND_PEERS = ("mink", "pink", "placo")


class TwoHandPeer(TwoHandLaw):
    """A peer library on two hands; its step time is its whole step (FK, targets, solve).

    Attributes: as :class:`~redundancy.reaching.peers.PeerLaw`'s (``source``, ``setup``,
    ``departures``, ``frame``: the hands' frames, comma separated).
    """

    source: str = ""
    setup: str = ""
    departures: str = ""

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        self.name = self.peer
        self.frame = ", ".join(self.hands)

    def hand_poses(self, q: np.ndarray) -> np.ndarray:
        """(2, 4, 4) the peer's FK of both hands at q (n,), in the project's base frame."""
        raise NotImplementedError

    @property
    def version(self) -> str:
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version(PEERS[self.peer].distribution)
        except PackageNotFoundError:
            return "unknown"

    def describe(self) -> dict[str, str]:
        return {"library": PEERS[self.peer].distribution, "version": self.version,
                "frame": self.frame, "source": self.source, "setup": self.setup,
                "departures": self.departures}  # fmt: skip


_SERVO = ("one solve_ik per protocol step (the example iterates toward a fixed target); each "
          "hand's frame-task target is T_h exp(dt V_h) so that the tasks command the "
          "protocol's nu_h")  # fmt: skip


class MinkTwoHands(TwoHandPeer):
    peer = "mink"
    source = "mink examples/arm_panda.py (two frame tasks)"

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        import mink
        import mujoco

        from ...physics.model import mujoco_xml

        self._mink = mink
        self.model = mujoco.MjModel.from_xml_string(
            mujoco_xml(robot, sites=self.hands, kinematic=True)
        )
        ids = [
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in robot.joint_names
        ]
        self._qadr = np.array([self.model.jnt_qposadr[i] for i in ids])
        self._vadr = np.array([self.model.jnt_dofadr[i] for i in ids])
        if self.model.nq != robot.n or self.model.nv != robot.n:
            raise ModelError(
                f"mink's model of {robot.name!r} has {self.model.nv} dofs, not {robot.n}"
            )
        self._qm = np.zeros(self.model.nq)
        self.configuration = mink.Configuration(self.model)
        self.tasks_hands = [mink.FrameTask(frame_name=h, frame_type="site", position_cost=1.0,
                                           orientation_cost=1.0, lm_damping=1.0)
                            for h in self.hands]  # fmt: skip
        self.posture = mink.PostureTask(model=self.model, cost=1e-2)
        self.tasks: list[Any] = [*self.tasks_hands, self.posture]
        self.limits: list[Any] = [mink.ConfigurationLimit(self.model)]
        self.setup = ("FrameTask(site, position_cost=1.0, orientation_cost=1.0, lm_damping=1.0, "
                      "gain=1.0) per hand; PostureTask(cost=1e-2, target = the trial's start); "
                      "solve_ik(solver='daqp', damping=1e-3) with the default "
                      "ConfigurationLimit(model)")  # fmt: skip
        self.departures = ("mink has no two-arm TIAGo example of differential IK, so this is "
                           "its Panda setup with a frame task per hand; model: the project's "
                           "tree written as kinematic MJCF (mujoco_xml(kinematic=True), a "
                           "site per hand; the menagerie's TIAGo downloads at run time); "
                           + _SERVO)  # fmt: skip

    def _update(self, q: np.ndarray) -> None:
        self._qm[self._qadr] = q
        self.configuration.update(self._qm)

    def prepare(self, q0: np.ndarray) -> None:
        self._update(np.asarray(q0, dtype=float))
        self.posture.set_target_from_configuration(self.configuration)

    def hand_poses(self, q: np.ndarray) -> np.ndarray:
        self._update(q)
        c = self.configuration
        return np.array([c.get_transform_frame_to_world(h, "site").as_matrix() for h in self.hands])

    def step(self, q: np.ndarray, poses: np.ndarray, nus: np.ndarray) -> np.ndarray:
        mink = self._mink
        self._update(q)
        c = self.configuration
        for task, h, nu in zip(self.tasks_hands, self.hands, nus, strict=True):
            Te = c.get_transform_frame_to_world(h, "site").as_matrix()
            task.set_target(mink.SE3.from_matrix(body_twist_target(Te, nu, self.dt)))
        try:
            v = mink.solve_ik(c, self.tasks, self.dt, "daqp", damping=1e-3, limits=self.limits)
        except mink.MinkError as exc:
            raise NumericalError(f"mink found no step: {exc}") from None
        if v is None:
            raise NumericalError("mink found no step")
        return np.asarray(v, dtype=float)[self._vadr]


class PinkTwoHands(TwoHandPeer):
    peer = "pink"
    source = "pink examples/arm_panda.py (two frame tasks)"

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        import pink
        import pinocchio as pin
        from pink.tasks import DampingTask, FrameTask, PostureTask

        from ...models import example_urdf
        from ...models.catalog import TIAGO_DUAL_URDF

        if robot.name != "tiago_dual":
            raise ModelError(f"pink's two-hand model is TIAGo dual's URDF, not {robot.name!r}")
        self._pink = pink
        full = pin.buildModelFromUrdf(str(example_urdf(TIAGO_DUAL_URDF)))
        keep = set(robot.joint_names)
        lock = [i for i in range(1, full.njoints) if full.names[i] not in keep]
        model = pin.buildReducedModel(full, lock, pin.neutral(full))
        names = [model.names[i] for i in range(1, model.njoints)]
        if sorted(names) != sorted(robot.joint_names) or model.nq != robot.n:
            raise ModelError(f"the Pinocchio model's joints {names} are not {robot.name}'s")
        self._qi = np.array([model.joints[model.getJointId(j)].idx_q for j in robot.joint_names])
        self._vi = np.array([model.joints[model.getJointId(j)].idx_v for j in robot.joint_names])
        lo, hi = np.empty(robot.n), np.empty(robot.n)
        vmax = np.empty(robot.n)
        lo[self._qi], hi[self._qi] = robot.lower, robot.upper
        vmax[self._vi] = robot.velocity_limits
        model.lowerPositionLimit, model.upperPositionLimit = lo, hi
        model.velocityLimit = vmax
        self.model = model
        self.data = model.createData()
        self._qp = np.zeros(model.nq)
        self.configuration = pink.Configuration(model, self.data, self._qp)
        self.tasks_hands = [FrameTask(h, position_cost=1.0, orientation_cost=1.0, lm_damping=1.0)
                            for h in self.hands]  # fmt: skip
        self.posture = PostureTask(cost=1e-3)
        self.posture.set_target(self._qp.copy())
        self.tasks: list[Any] = [*self.tasks_hands, self.posture, DampingTask(cost=1e-3)]
        self.setup = ("FrameTask(frame, position_cost=1.0, orientation_cost=1.0, lm_damping=1.0, "
                      "gain=1.0) per hand; PostureTask(cost=1e-3, target = the trial's start); "
                      "DampingTask(cost=1e-3); solve_ik(solver='daqp', damping=1e-12) with the "
                      "model's configuration and velocity limits (the project's)")  # fmt: skip
        self.departures = ("pink has no two-arm TIAGo example, so this is its Panda setup with a "
                           "frame task per hand; model: example-robot-data's tiago_dual.urdf, "
                           "the joints the project's model does not move locked at zero (the "
                           "robot_descriptions model downloads at run time); " + _SERVO)  # fmt: skip

    def _update(self, q: np.ndarray) -> None:
        self._qp[self._qi] = q
        self.configuration.update(self._qp)

    def prepare(self, q0: np.ndarray) -> None:
        self._update(np.asarray(q0, dtype=float))
        self.posture.set_target_from_configuration(self.configuration)

    def hand_poses(self, q: np.ndarray) -> np.ndarray:
        self._update(q)
        c = self.configuration
        return np.array([c.get_transform_frame_to_world(h).homogeneous for h in self.hands])

    def step(self, q: np.ndarray, poses: np.ndarray, nus: np.ndarray) -> np.ndarray:
        import pinocchio as pin

        pink = self._pink
        self._update(q)
        c = self.configuration
        for task, h, nu in zip(self.tasks_hands, self.hands, nus, strict=True):
            Tw = c.get_transform_frame_to_world(h).homogeneous
            task.set_target(pin.SE3(body_twist_target(Tw, nu, self.dt)))
        try:
            v = pink.solve_ik(c, self.tasks, self.dt, solver="daqp")
        except pink.PinkError as exc:
            raise NumericalError(f"pink found no step: {exc}") from None
        return np.asarray(v, dtype=float)[self._vi]


class PlacoTwoHands(TwoHandPeer):
    peer = "placo"
    source = "placo-examples kinematics/6axis_basic.py (two frame tasks)"

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot, dt)
        import placo

        from ...models import example_urdf
        from ...models.catalog import TIAGO_DUAL_URDF
        from .arms import placo_robot

        if robot.name != "tiago_dual":
            raise ModelError(f"PlaCo's two-hand model is TIAGo dual's URDF, not {robot.name!r}")
        urdf = str(example_urdf(TIAGO_DUAL_URDF))
        self.wrapper = placo_robot(urdf)
        self.joints = list(robot.joint_names)
        names = list(self.wrapper.joint_names())
        missing = [j for j in self.joints if j not in names]
        if missing:
            raise ModelError(f"PlaCo's model of {robot.name!r} lacks the joints {missing}")
        for j in robot.joints:  # the project's limits
            self.wrapper.set_joint_limits(j.name, float(j.lower), float(j.upper))
        self.solver = placo.KinematicsSolver(self.wrapper)
        self.solver.mask_fbase(True)
        self.locked = [j for j in names if j not in set(self.joints)]
        for name in self.locked:  # wheels, head, grippers: at 0, as pink's reduced model
            self.solver.mask_dof(name)
        self.tasks_hands = []
        for h in self.hands:
            task = self.solver.add_frame_task(h, np.eye(4))
            task.configure(h, "soft", 1.0, 1.0)
            self.tasks_hands.append(task)
        self.solver.dt = self.dt
        self._v = np.array([self.wrapper.get_joint_v_offset(j) for j in self.joints])
        self._update(np.zeros(robot.n))
        self.setup = ("RobotWrapper(urdf, Flags.ignore_collisions); KinematicsSolver with "
                      "mask_fbase(True); add_frame_task(hand).configure(hand, 'soft', 1.0, "
                      "1.0) per hand; solver.dt = the step; the solver's default joint "
                      "limits and regularization")  # fmt: skip
        self.departures = ("PlaCo has no two-arm example, so this is its arm example's setup "
                           "with a frame task per hand; model: example-robot-data's "
                           "tiago_dual.urdf with the project's joint limits, the joints the "
                           "project's model does not move masked (at zero); solve(False) and "
                           "q_dot = dq / dt, stepped by the protocol's Euler step; the frame "
                           "tasks' errors are in the world frame, so each hand's target is "
                           "[p_h + dt v_h, exp(dt omega_h) R_h]")  # fmt: skip

    def _update(self, q: np.ndarray) -> None:
        w = self.wrapper
        for name, value in zip(self.joints, q, strict=True):
            w.set_joint(name, float(value))
        w.update_kinematics()

    def hand_poses(self, q: np.ndarray) -> np.ndarray:
        self._update(q)
        return np.array([np.asarray(self.wrapper.get_T_world_frame(h)) for h in self.hands])

    def step(self, q: np.ndarray, poses: np.ndarray, nus: np.ndarray) -> np.ndarray:
        self._update(q)
        for task, h, nu in zip(self.tasks_hands, self.hands, nus, strict=True):
            Te = np.asarray(self.wrapper.get_T_world_frame(h))
            task.T_world_frame = world_twist_target(Te, nu, self.dt)
        try:
            dq = np.asarray(self.solver.solve(False))
        except RuntimeError as exc:  # PlaCo raises its QP's failure as a RuntimeError
            raise NumericalError(f"PlaCo found no step: {exc}") from None
        return dq[self._v] / self.dt


def check_same_model_hands(
    law: TwoHandPeer, robot: Robot, samples: int = 10, seed: int = 0, tol: float = FK_TOLERANCE
) -> float:
    """The largest |peer FK - project FK| of both hands over ``samples`` random q within the
    limits; ModelError naming the hand frame and the difference above ``tol``."""
    rng = generator(seed)
    Q = rng.uniform(np.asarray(robot.lower, float), np.asarray(robot.upper, float),
                    size=(samples, robot.n))  # fmt: skip
    ours = np.asarray(frame_poses(robot, Q, list(law.hands)))
    worst = 0.0
    for h, name in enumerate(law.hands):
        d = 0.0
        for i in range(samples):
            e = float(np.abs(law.hand_poses(np.ascontiguousarray(Q[i]))[h] - ours[i, h]).max())
            d = max(d, e) if math.isfinite(e) else math.inf
        if not d <= tol:
            raise ModelError(
                f"peer {law.peer}: FK of frame {name!r} differs from {robot.name}'s by {d:.3g} "
                f"(largest entry of the pose difference at {samples} random q; at most "
                f"{tol:g} is accepted), so it would not run the same model"
            )
        worst = max(worst, d)
    return worst


def make_two_hand_peer(name: str, robot: Robot, dt: float, check: bool = True) -> TwoHandPeer:
    """The peer ``name`` on the two hands of ``robot`` (FK of both hands checked first).

    Raises:
        InputError: an unknown peer, one not installed, or one without a two-hand adapter.
        ModelError: its FK of a hand differs from the project's.
    """
    check_names([name])
    if name not in TWO_HAND_PEERS:
        raise InputError(f"peer {name!r} has no two-hand adapter; two-hand peers: "
                         f"{', '.join(TWO_HAND_PEERS)}")  # fmt: skip
    if not available(name):
        raise InputError(f"peer {name!r} needs {PEERS[name].distribution}, which is not "
                         "installed: pip install 'redundancy[peers]'")  # fmt: skip
    kinds: dict[str, type[TwoHandPeer]] = {"mink": MinkTwoHands, "pink": PinkTwoHands,
                                           "placo": PlacoTwoHands}  # fmt: skip
    law = kinds[name](robot, dt)
    if check:
        check_same_model_hands(law, robot)
    return law
