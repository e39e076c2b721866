"""MMC: Haviland & Corke's manipulability-maximising motion controller (2020), as published.

Each step solves one quadratic program in x = [q_dot (n); delta (6)]::

    minimise   1/2 x^T Q x + c^T x,   Q = blkdiag(lambda I_n, (1/e) I_6),  c = [-dw/dq; 0]
    subject to [J  I_6] x = nu
               q_dot_i <= ((hi_i - q_i) - rho_s) / (rho_i - rho_s)    where hi_i - q_i < rho_i
               q_dot_i >= -((q_i - lo_i) - rho_s) / (rho_i - rho_s)   where q_i - lo_i < rho_i

with lambda = 0.01, e = sum |error| of the servo's pose error [t; rpy] (tool frame),
rho_i = 0.9 rad (where a joint's velocity damper starts) and rho_s = 0.05 rad
(where it stops the joint). delta is the slack that lets the tool leave the
commanded velocity nu; its weight 1/e grows as the tool nears the goal. The paper
writes J and nu in the tool frame; here both are in the base frame, which rotates
both sides of the equality and changes neither the feasible set nor |delta|.
The dampers are bounds on the q_dot components (each a one-variable inequality);
the slack is unbounded. No joint velocity limits: the law as defined.

The QP goes to qpsolvers (daqp by default; the independent harness used
quadprog). A solve that finds no solution makes :meth:`MMC.step` raise
:class:`~redundancy.errors.NumericalError`, which :func:`~redundancy.control.reach.reach`
counts as failed. The law is published and not tuned here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, NumericalError
from ..robot import Robot
from . import qp_kernels as QK
from .base import ControlInfo, Controller, check_step_inputs
from .criteria import Manipulability
from .kinematic_step import KinematicStep
from .qp import QPProblem

__all__ = ["MMC", "MMCParameters", "mmc_problem"]

# at a pose error e at or below this the slack's weight 1/e is taken as infinite: the
# step is the QP with delta = 0, the limit of the published law (J q_dot = nu exactly)
ZERO_ERROR = 1e-12


@dataclass(frozen=True)
class MMCParameters:
    """The published gains (Haviland & Corke 2020).

    Attributes:
        damping: lambda, the weight of 1/2 |q_dot|^2 (their Y = 0.01).
        influence: rho_i [rad], distance from a limit where the damper begins.
        stop: rho_s [rad], distance from the limit where the damper stops the joint.
    """

    damping: float = 0.01
    influence: float = 0.9
    stop: float = 0.05

    def __post_init__(self) -> None:
        ok = all(isinstance(v, int | float) and math.isfinite(v)
                 for v in (self.damping, self.influence, self.stop))  # fmt: skip
        if not (ok and self.damping > 0 and 0 <= self.stop < self.influence):
            raise InputError(
                f"MMC needs damping > 0 and 0 <= stop < influence, got damping {self.damping}, "
                f"stop {self.stop}, influence {self.influence}"
            )


def mmc_problem(
    J: np.ndarray,
    nu: np.ndarray,
    grad_w: np.ndarray,
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    error: float,
    params: MMCParameters,
    out: QPProblem | None = None,
) -> QPProblem:
    """The QP of the module docstring in x = [q_dot; delta] (n + m,).

    Args:
        J: (m, n) task Jacobian (base frame; m = 6 for the published pose task).
        nu: (m,) commanded task velocity [m/s, rad/s].
        grad_w: (n,) dw/dq. q, lower, upper: (n,) joint values and limits [rad].
        error: e = sum |error| of the servo's pose error (at most ``ZERO_ERROR``:
            delta = 0).
        out: a problem of the same size to fill in place (its arrays are rewritten).
    """
    m, n = J.shape
    k = n + m
    if out is None:
        out = QPProblem(P=np.zeros((k, k)), c=np.zeros(k), G=None, h=None, A=np.zeros((m, k)),
                        b=np.zeros(m), lb=np.empty(k), ub=np.empty(k))  # fmt: skip
    P, c, A, b, lb, ub = out.P, out.c, out.A, out.b, out.lb, out.ub
    if A is None or b is None or P.shape != (k, k):
        raise InputError("mmc_problem: out must be an (n + m)-variable problem with [J I] x = nu")
    P[:n, :n] = params.damping * np.eye(n)
    exact = not float(error) > ZERO_ERROR  # the slack's weight 1/e is infinite: delta = 0
    P[n:, n:] = np.eye(m) * (1.0 if exact else 1.0 / float(error))
    c[:n] = -grad_w
    c[n:] = 0.0
    A[:, :n] = J
    A[:, n:] = np.eye(m)
    b[:] = nu
    lb[:] = -np.inf
    ub[:] = np.inf
    span = params.influence - params.stop
    d_hi = upper - q
    d_lo = q - lower
    near_hi = d_hi < params.influence
    near_lo = d_lo < params.influence
    ub[:n][near_hi] = (d_hi[near_hi] - params.stop) / span
    lb[:n][near_lo] = -(d_lo[near_lo] - params.stop) / span
    if exact:
        lb[n:] = 0.0
        ub[n:] = 0.0
    return out


class MMC(Controller):
    """Haviland & Corke's MMC (the QP of :mod:`redundancy.control.mmc`).

    ``step(q, pose, nu)``: e = sum |error| is the servo's error of the tool against
    ``pose`` (the goal, or the reference pose r*(t)); ``nu`` is the commanded tool
    velocity (6,) [m/s, rad/s], base frame. Published for the 6-D pose task; for a
    task of m < 6 rows the slack has m rows and e sums the task rows' errors.
    A joint without limits has no damper.

    Args:
        robot: the arm and its task.
        params: the gains (default: the published ones).
        solver: the qpsolvers back end (``"daqp"``, ``"quadprog"``, ...).
    """

    name = "mmc"

    def __init__(
        self, robot: Robot, params: MMCParameters | None = None, solver: str = "daqp"
    ) -> None:
        self.robot = robot
        self.params = params if params is not None else MMCParameters()
        self.solver = solver
        self._kin = KinematicStep(robot, Manipulability())  # J, w and dw/dq at q, once a step
        n, m = robot.n, robot.m
        self._rows = np.asarray(robot.task.rows, dtype=np.int64)
        self._J = np.empty((m, n))
        self._e6 = np.zeros(6)
        self._zero = np.zeros(6)
        self._lower = np.asarray(robot.lower, dtype=float)
        self._upper = np.asarray(robot.upper, dtype=float)
        self._qdot = np.empty(n)
        self._slack = math.nan
        # the step's buffers, refilled by every step
        self._problem = mmc_problem(self._J, self._zero[:m], self._grad, np.zeros(n), self._lower,
                                    self._upper, 1.0, self.params)  # fmt: skip

    # views of the kinematic state's scratch, taken when used (a view kept as an attribute
    # would be pickled as a copy)
    @property
    def _frames(self) -> np.ndarray:
        return self._kin.frames

    @property
    def _task_jacobian6(self) -> np.ndarray:
        return self._kin.J

    @property
    def _grad(self) -> np.ndarray:
        return self._kin.xi

    def problem(self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray) -> QPProblem:
        """The QP of one step at q (unchecked inputs, as :meth:`step`); its arrays are the
        controller's buffers, rewritten by the next step."""
        self._kin.compute(q, pose)
        e = float(QK.pose_error_sum(self._frames, pose, self._rows, self._e6))
        self._J[:] = self._task_jacobian6[self._rows]
        prob = mmc_problem(self._J, velocity[self._rows], self._grad, q, self._lower,
                           self._upper, e, self.params, self._problem)  # fmt: skip
        n = self.robot.n
        self._acceleration_box(prob.lb[:n], prob.ub[:n])  # when on: part of the box
        return prob

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        check_step_inputs(self.robot.n, q, pose, velocity)
        x = self.problem(q, pose, velocity).solve(self.solver)
        if x is None or not np.all(np.isfinite(x)):
            raise NumericalError(
                f"mmc: the QP has no solution at q = {np.asarray(q).tolist()} "
                f"(solver {self.solver})"
            )
        n = self.robot.n
        self._qdot[:] = x[:n]
        self._step_done(self._qdot)
        self._slack = float(np.linalg.norm(x[n:]))
        return self._qdot

    @property
    def slack(self) -> float:
        """|delta| of the last step [m/s + rad/s]: how far the tool left nu."""
        return self._slack

    @property
    def info(self) -> ControlInfo:
        w = self._kin.w
        return ControlInfo(w=w, p=w, k1=1.0, null_speed=math.nan)

    @property
    def tool_frame(self) -> np.ndarray:
        """(4, 4) tool pose computed by the last step."""
        return self._frames[-1]
