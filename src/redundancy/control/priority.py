"""Any number of prioritized tasks, and a criterion in the null space that is left.

Level 1 is the robot's own task (the tool pose or position of ``robot.task``);
levels 2, 3, ... are further manipulation vectors r_i = f_i(q) with Jacobians
J_i (:class:`~redundancy.control.secondary.SecondaryTask`: a link point, a set
of joints). Two methods:

``"recursive"`` (Nakamura, Hanafusa & Yoshikawa 1987; Siciliano & Slotine 1991)::

    q_dot_0 = 0,  P_0 = I
    q_dot_i = q_dot_{i-1} + (J_i P_{i-1})^+ (v_i - J_i q_dot_{i-1})
    P_i     = P_{i-1} - (J_i P_{i-1})^+ (J_i P_{i-1})

Each level is met as well as it can be without disturbing the levels above;
level i is exact when it is compatible with them. Near an algorithmic
singularity (J_i P_{i-1} losing rank while J_i does not), (J_i P_{i-1})^+ grows
without bound.

``"robust"`` (Chiaverini 1997, singularity-robust)::

    q_dot = J_1^+ v_1 + P_1 J_2^+ v_2 + P_2 J_3^+ v_3 + ...

with P_i the projector onto the null space of the stacked [J_1; ...; J_i]. No
level inverts a projected Jacobian, so nothing grows at an algorithmic
singularity; the price is that a lower level is met exactly only where its own
pseudo-inverse solution happens to lie in the null space left to it.

In both, q_dot += k1 P_L xi for a criterion's gradient xi in the null space
P_L of every level (the section 3 idea of the paper, for any number of levels).
v_i = r_dot_i* - H_i (r_i - r_i*) carries each level's feedback (6.4).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..kinematics import kernels as K
from ..robot import Robot
from . import kernels as CK
from .base import (
    ControlInfo,
    Controller,
    Damping,
    check_step_inputs,
    gains6,
    positive_number,
)
from .criteria import Criterion
from .projection import damped_pinv
from .secondary import SecondaryTask

__all__ = ["METHODS", "PriorityStack", "TaskLevel"]

METHODS = ("recursive", "robust")
LevelReference = Callable[[float], tuple[npt.ArrayLike, npt.ArrayLike]]


@dataclass(frozen=True, eq=False)
class TaskLevel:
    """One level below the robot's task.

    Attributes:
        task: the manipulation vector r_i = f_i(q) and its Jacobian.
        reference: t -> (r_i*(t), r_dot_i*(t)); None holds r_i still (r_dot_i* = 0, no feedback).
        feedback: H_i of (6.4) for this level (one value or one per row), or None.
    """

    task: SecondaryTask
    reference: LevelReference | None = None
    feedback: float | npt.ArrayLike | None = None


class PriorityStack(Controller):
    """Levels of tasks under strict priority (module docstring), level 1 the robot's task.

    Args:
        robot: the robot; its task is level 1.
        levels: the levels below it, highest priority first (any number).
        method: ``"recursive"`` or ``"robust"``.
        criterion, k1: optional criterion for the null space left by every level.
        feedback: H1 of (6.4) for level 1.
        damping: damped least squares in every inverse (default: SVD pseudo-inverses).
        rcond: without damping, the SVD's cut: singular values below rcond sigma_max are
            dropped.
    """

    name = "priority"

    def __init__(
        self,
        robot: Robot,
        levels: Sequence[TaskLevel],
        *,
        method: str = "recursive",
        criterion: Criterion | None = None,
        k1: float = 0.0,
        feedback: float | npt.ArrayLike | None = None,
        damping: Damping | None = None,
        rcond: float = 1e-10,
    ) -> None:
        if method not in METHODS:
            raise InputError(f"unknown priority method {method!r}; valid: {', '.join(METHODS)}")
        if criterion is not None:
            k1 = positive_number(k1, "k1 (with a criterion)")
        self.robot = robot
        self.levels = tuple(levels)
        for lv in self.levels:
            if not isinstance(lv, TaskLevel):
                raise InputError(f"levels must be TaskLevel objects, got {type(lv).__name__}")
        self.method = method
        self.criterion = criterion
        self.k1 = float(k1)
        self.damping = damping
        self.rcond = positive_number(rcond, "rcond")
        self._h1 = gains6(robot, feedback)
        c = robot.chain
        self._frames = np.empty((c.n + 1, 4, 4))
        self._J = np.empty((6, c.n))
        self._e6 = np.zeros(6)
        self._info = ControlInfo(0.0, 0.0, 0.0, 0.0)
        self._last: list[np.ndarray] = []

    def level_jacobians(self, q: npt.ArrayLike) -> list[np.ndarray]:
        """[J_1, J_2, ...] at q, J_1 the robot's task rows."""
        Q = self.robot.check_q(q, batch=False)
        c = self.robot.chain
        K.forward(Q, c.parents, c.axes, c.types, self._frames)
        K.jacobian(self._frames, c.axes, c.types, self._J)
        out = [self._J[list(self.robot.task.rows)].copy()]
        out += [
            np.atleast_2d(lv.task.jacobian(self.robot, self._frames, self._J)) for lv in self.levels
        ]
        return out

    def _commands(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float
    ) -> list[np.ndarray]:
        robot = self.robot
        rows = list(robot.task.rows)
        v1 = np.asarray(velocity, dtype=float)[rows].copy()
        if np.any(self._h1):
            CK.task_error(self._frames, np.ascontiguousarray(pose, float), self._e6)
            v1 -= self._h1[rows] * self._e6[rows]
        out = [v1]
        for lv in self.levels:
            k = lv.task.jacobian(robot, self._frames, self._J).shape[0]
            if lv.reference is None:
                out.append(np.zeros(k))
                continue
            r_ref, v_ref = (np.asarray(a, dtype=float).reshape(-1) for a in lv.reference(t))
            if r_ref.shape != (k,) or v_ref.shape != (k,):
                raise InputError(
                    f"a level's reference must give {k} values, got {r_ref.size}, {v_ref.size}"
                )
            v = v_ref.copy()
            if lv.feedback is not None:
                h = np.broadcast_to(np.asarray(lv.feedback, dtype=float), (k,))
                v -= h * (lv.task.value(robot, self._frames, q) - r_ref)
            out.append(v)
        return out

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        check_step_inputs(self.robot.n, q, pose, velocity)
        Js = self.level_jacobians(q)
        vs = self._commands(q, pose, velocity, t)
        n = self.robot.n
        qdot = np.zeros(n)
        P = np.eye(n)
        if self.method == "recursive":
            for J, v in zip(Js, vs, strict=True):
                JP = J @ P
                JPp = damped_pinv(JP, self.damping, rcond=self.rcond)
                qdot = qdot + JPp @ (v - J @ qdot)
                P = P - JPp @ JP
        else:
            stacked = np.zeros((0, n))
            for J, v in zip(Js, vs, strict=True):
                qdot = qdot + P @ (damped_pinv(J, self.damping, rcond=self.rcond) @ v)
                stacked = np.vstack([stacked, J])
                P = np.eye(n) - damped_pinv(stacked, rcond=self.rcond) @ stacked
        self._last = [P]
        J1 = Js[0]
        w = float(np.sqrt(max(np.linalg.det(J1 @ J1.T), 0.0)))
        p, null = 0.0, 0.0
        if self.criterion is not None:
            q0 = self.k1 * (P @ self.criterion.gradient(self.robot, q))
            qdot = qdot + q0
            p = self.criterion.value(self.robot, q)
            null = float(np.linalg.norm(q0))
        self._info = ControlInfo(w=w, p=p, k1=self.k1, null_speed=null)
        return self._limit_change(np.ascontiguousarray(qdot, dtype=float))

    @property
    def null_projector(self) -> np.ndarray:
        """(n, n) the projector onto the null space left by every level at the last step."""
        if not self._last:
            raise InputError("no step has been taken yet")
        return self._last[0]

    @property
    def info(self) -> ControlInfo:
        return self._info
