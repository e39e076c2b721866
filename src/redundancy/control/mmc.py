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
from . import kernels as CK
from . import qp_kernels as QK
from .base import ControlInfo, Controller
from .criteria import Manipulability
from .laws import GradientProjection
from .qp import QPProblem

__all__ = ["MMC", "MMCParameters", "mmc_problem"]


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
) -> QPProblem:
    """The QP of the module docstring in x = [q_dot; delta] (n + 6,).

    Args:
        J: (6, n) Jacobian (base frame). nu: (6,) commanded tool velocity [m/s, rad/s].
        grad_w: (n,) dw/dq. q, lower, upper: (n,) joint values and limits [rad].
        error: e = sum |error| of the servo's pose error (> 0).
    """
    n = J.shape[1]
    P = np.zeros((n + 6, n + 6))
    P[:n, :n] = params.damping * np.eye(n)
    P[n:, n:] = np.eye(6) / max(float(error), 1e-12)
    c = np.concatenate([-np.asarray(grad_w, dtype=float), np.zeros(6)])
    lb = np.full(n + 6, -np.inf)
    ub = np.full(n + 6, np.inf)
    span = params.influence - params.stop
    d_hi = upper - q
    d_lo = q - lower
    near_hi = d_hi < params.influence
    near_lo = d_lo < params.influence
    ub[:n][near_hi] = (d_hi[near_hi] - params.stop) / span
    lb[:n][near_lo] = -(d_lo[near_lo] - params.stop) / span
    A = np.hstack([J, np.eye(6)])
    return QPProblem(P=P, c=c, G=None, h=None, A=A, b=np.array(nu, dtype=float), lb=lb, ub=ub)


class MMC(Controller):
    """Haviland & Corke's MMC (the QP of :mod:`redundancy.control.mmc`), a 6-D pose task.

    ``step(q, pose, nu)``: e = sum |error| is the servo's error of the tool against
    ``pose`` (the goal, or the reference pose r*(t)); ``nu`` is the commanded tool
    velocity (6,) [m/s, rad/s], base frame.

    Args:
        robot: an arm with finite joint limits and the 6-D pose task.
        params: the gains (default: the published ones).
        solver: the qpsolvers back end (``"daqp"``, ``"quadprog"``, ...).
    """

    name = "mmc"

    def __init__(
        self, robot: Robot, params: MMCParameters | None = None, solver: str = "daqp"
    ) -> None:
        if robot.m != 6:
            raise InputError(
                f"mmc needs the 6-D pose task; robot {robot.name!r} has a {robot.m}-row task"
            )
        if not (np.all(np.isfinite(robot.lower)) and np.all(np.isfinite(robot.upper))):
            raise InputError(f"mmc needs finite joint limits; robot {robot.name!r} lacks some")
        self.robot = robot
        self.params = params if params is not None else MMCParameters()
        self.solver = solver
        self._kin = GradientProjection(robot, Manipulability(), 1.0)  # J, w and dw/dq at q
        n = robot.n
        self._frames, self._J, *_ = CK.unpack_scratch(self._kin._sc, n, 6)
        self._grad = CK.unpack_scratch(self._kin._sc, n, 6)[6]
        self._rows = np.asarray(robot.task.rows, dtype=np.int64)
        self._e6 = np.zeros(6)
        self._zero = np.zeros(6)
        self._lower = np.asarray(robot.lower, dtype=float)
        self._upper = np.asarray(robot.upper, dtype=float)
        self._qdot = np.empty(n)
        self._slack = math.nan

    def problem(self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray) -> QPProblem:
        """The QP of one step at q (unchecked inputs, as :meth:`step`)."""
        self._kin.step(q, pose, self._zero)
        e = float(QK.pose_error_sum(self._frames, pose, self._rows, self._e6))
        return mmc_problem(self._J, velocity, self._grad, q, self._lower, self._upper, e,
                           self.params)  # fmt: skip

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        x = self.problem(q, pose, velocity).solve(self.solver)
        if x is None or not np.all(np.isfinite(x)):
            raise NumericalError(
                f"mmc: the QP has no solution at q = {np.asarray(q).tolist()} "
                f"(solver {self.solver})"
            )
        n = self.robot.n
        self._qdot[:] = x[:n]
        self._slack = float(np.linalg.norm(x[n:]))
        return self._qdot

    @property
    def slack(self) -> float:
        """|delta| of the last step [m/s + rad/s]: how far the tool left nu."""
        return self._slack

    @property
    def info(self) -> ControlInfo:
        i = self._kin.info
        return ControlInfo(w=i.w, p=i.w, k1=1.0, null_speed=math.nan)

    @property
    def tool_frame(self) -> np.ndarray:
        """(4, 4) tool pose computed by the last step."""
        return self._frames[-1]
