"""A law composed of the tasks package: ``tasks-manipulability``.

One :class:`~redundancy.tasks.IKSolver` step (the compiled path) of

    minimise   1/2 beta |J q_dot - nu|^2 + 1/2 lambda |q_dot|^2 - k_w xi^T q_dot
    subject to the joint-limit velocity dampers (JointPositionLimit) and |q_dot_i| <= qdot_max_i

with the tool's :class:`~redundancy.tasks.FrameTask` (gain 1, weight beta), the
tool's :class:`~redundancy.tasks.ManipulabilityTask` (weight k_w; xi the gradient of
log w by default), the solver's Tikhonov damping lambda and the limits
:class:`~redundancy.tasks.JointPositionLimit` and :class:`~redundancy.tasks.VelocityLimit`.

The frame task follows the servo's command nu exactly where nothing else pulls: each
step its target is set to [exp(dt omega) R_e, p_e + dt v] (the frame task's error is
in world axes), so that with gain 1 its commanded rate is nu = [v; omega]. Unlike
``qp-manipulability``, whose task weight beta0 / sum|e| lets the w gradient bend the
path far from the goal (and so slows the approach: on the UR5 and the iiwa14 most of
its misses end within 2x the threshold, still converging when the step budget runs
out), beta is constant here and the damping small (lambda / beta = 1e-4), so that
the approach keeps the servo's exponential rate, while the criterion's weight
(k_w / lambda = 100) moves the null space towards higher w.
The defaults were chosen on 300 trials of seed 0 (UR5, iiwa14, Panda).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, cast

import numba as nb
import numpy as np

from ..errors import InputError, ModelError
from ..kinematics import kernels as KK
from ..robot import TOOL_FRAME, Robot
from .base import ControlInfo, Controller, check_step_inputs

if TYPE_CHECKING:
    from ..tasks import Task

__all__ = ["TasksManipulability", "TasksParameters", "build_tasks_law", "servo_target"]

_jit = nb.njit(cache=True, nogil=True, fastmath=False)


@_jit
def servo_target(q, parents, axes, types, frames, nu, dt, target):  # type: ignore[no-untyped-def]
    """The frame target [exp(dt omega) R_e, p_e + dt v] (4, 4) into ``target``, R_e and
    p_e the tool pose at q (FK into ``frames`` (n + 1, 4, 4)), nu = [v; omega] (6,)
    [m/s, rad/s] in the base frame, dt [s]."""
    KK.forward(q, parents, axes, types, frames)
    n = frames.shape[0] - 1
    Te = frames[n]
    wx = dt * nu[3]
    wy = dt * nu[4]
    wz = dt * nu[5]
    th = math.sqrt(wx * wx + wy * wy + wz * wz)
    if th < 1e-8:  # Rodrigues' coefficients by their series
        a = 1.0 - th * th / 6.0
        b = 0.5 - th * th / 24.0
    else:
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / (th * th)
    # E = I + a K + b K^2, K = [w]x
    K = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
    E = np.eye(3) + a * K + b * (K @ K)
    for i in range(3):
        for j in range(3):
            target[i, j] = E[i, 0] * Te[0, j] + E[i, 1] * Te[1, j] + E[i, 2] * Te[2, j]
        target[i, 3] = Te[i, 3] + dt * nu[i]
        target[3, i] = 0.0
    target[3, 3] = 1.0


@dataclass(frozen=True)
class TasksParameters:
    """The gains of :class:`TasksManipulability` (defaults: ``tasks-manipulability``'s).

    Attributes:
        task_weight: beta, the frame task's weight (> 0).
        gradient_gain: k_w, the manipulability task's weight (>= 0; 0 leaves it out).
        log: climb log w (True) or w (False, the default: log w's gradient, 1/w times
            w's, grows without bound near a singularity and there biases the frame task).
        damping: lambda, the solver's Tikhonov damping (> 0).
        influence: rho_i, distance from a joint limit where its damper starts [rad or m].
        stop: rho_s < rho_i, distance from the limit where the joint stops [rad or m].
        damper_gain: xi_d, the damper's speed scale [rad/s or m/s] (> 0).
        dt: the step the frame task's target is set for [s] (the servo's Euler step).
    """

    task_weight: float = 1.0
    gradient_gain: float = 1e-2
    log: bool = False
    damping: float = 1e-4
    influence: float = 0.3
    stop: float = 0.01
    damper_gain: float = 2.0
    dt: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "log":
                if not isinstance(value, bool):
                    raise InputError(
                        f"tasks law parameter log must be True or False, got {value!r}"
                    )
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value < 0:  # fmt: skip
                raise InputError(
                    f"tasks law parameter {f.name} must be a finite number >= 0, got {value!r}"
                )
        for name in ("task_weight", "damping", "influence", "damper_gain", "dt"):
            if not getattr(self, name) > 0:
                raise InputError(
                    f"tasks law parameter {name} must be > 0, got {getattr(self, name)}"
                )
        if not self.stop < self.influence:
            raise InputError(f"tasks law stop {self.stop} must be < influence {self.influence}")


class TasksManipulability(Controller):
    """The law of the module docstring: frame task + manipulability task, dampers and
    velocity limits, one compiled :class:`~redundancy.tasks.IKSolver` step.

    Args:
        robot: a serial chain (its task rows, joint limits and velocity limits).
        params: the gains (:class:`TasksParameters`).

    Attributes:
        solver: the :class:`~redundancy.tasks.IKSolver` (``solver.compiled`` is True).

    Raises:
        ModelError: the robot is not a serial chain.
    """

    name = "tasks-manipulability"

    def __init__(self, robot: Robot, params: TasksParameters | None = None) -> None:
        from ..tasks import (
            FrameTask,
            IKSolver,
            JointPositionLimit,
            ManipulabilityTask,
            VelocityLimit,
        )

        self.robot = robot
        self.params = p = params if params is not None else TasksParameters()
        if not isinstance(p, TasksParameters):
            raise InputError(
                f"tasks law parameters must be TasksParameters, got {type(p).__name__}"
            )
        try:
            c = robot.chain
        except InputError as exc:
            raise ModelError(f"the tasks law steps a serial chain: {exc}") from None
        self._chain = c
        self._frames = np.empty((c.n + 1, 4, 4))
        self._target = np.eye(4)
        vmax = np.asarray(robot.velocity_limits, float)
        free = [robot.joint_names[i] for i in np.flatnonzero(~np.isfinite(vmax))]
        if free:
            # the criterion's pull (k_w / lambda = 100) runs the self-motion at the velocity
            # bounds; a made-up bound there would decide the motion (and, on a planar arm,
            # cut into the task)
            raise ModelError(f"tasks-manipulability bounds its self-motion by the joints' "
                             f"velocity limits; robot {robot.name!r} has none on "
                             f"{', '.join(free)} (use qp-manipulability)")  # fmt: skip
        self.frame_task = FrameTask(TOOL_FRAME, np.eye(4), mask=robot.task, gain=1.0,
                                    weight=p.task_weight)  # fmt: skip
        tasks: list[Task] = [self.frame_task]
        if p.gradient_gain > 0:
            tasks.append(ManipulabilityTask((TOOL_FRAME, robot.task), weight=p.gradient_gain,
                                            log=p.log))  # fmt: skip
        limits = [JointPositionLimit(robot, influence=p.influence, stop=p.stop, gain=p.damper_gain),
                  VelocityLimit(robot, vmax)]  # fmt: skip
        self.solver = IKSolver(robot, tasks, limits, dt=p.dt, solver="compiled", damping=p.damping)
        self._q = np.zeros(c.n)

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        """q_dot (n,) for q (n,) and the command ``velocity`` = nu (6,) [m/s, rad/s]
        (``pose`` is not read: the servo's nu already holds the pose error)."""
        c = self._chain
        if not (
            type(q) is np.ndarray
            and q.dtype == np.float64
            and q.shape == (c.n,)
            and type(velocity) is np.ndarray
            and velocity.dtype == np.float64
            and velocity.shape == (6,)
            and type(pose) is np.ndarray
            and pose.shape == (4, 4)
        ):  # pose is not read, but its shape is checked as every law checks it
            check_step_inputs(c.n, q, pose, velocity)
        servo_target(q, c.parents, c.axes, c.types, self._frames, velocity, self.params.dt,
                     self._target)  # fmt: skip
        self.frame_task.set_target(self._target)  # one compiled check, then the solver's record
        self._q = q
        # under limit_acceleration the change from q_dot_prev is scaled uniformly, as the
        # closed-form laws do (the IKSolver's box is built once, for its own dt)
        return self._limit_change(np.array(self.solver.solve(q)))

    @property
    def info(self) -> ControlInfo:
        from ..analysis import manipulability

        w = float(manipulability(self.robot, self._q))
        return ControlInfo(w=w, p=math.log(w) if self.params.log and w > 0 else w,
                           k1=self.params.gradient_gain, null_speed=math.nan)  # fmt: skip


def build_tasks_law(robot: Robot, obstacles: tuple[object, ...] = ()) -> TasksManipulability:
    """The registry's ``tasks-manipulability`` (no tuning options; no obstacles), made
    from its composition (:func:`~redundancy.control.compositions.tasks_composition`)
    as the registry makes it.

    Raises:
        InputError: obstacles were given (the law has no clearance limit).
    """
    from .compositions import tasks_composition

    return cast(TasksManipulability, tasks_composition(robot, obstacles=obstacles).law())
