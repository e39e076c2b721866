"""Control laws: pseudo-inverse (5.3), gradient projection (4.8), task priority (section 3).

Every law takes ``feedback`` (task-error feedback H1 of eq. 6.4) and
``damping`` (damped least squares near a singularity, :class:`Damping`).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba.core.errors import TypingError

from ..robot import Robot
from . import kernels as CK
from .base import (
    ControlInfo,
    Controller,
    Damping,
    RateLimit,
    check_step_inputs,
    gains6,
    positive_number,
)
from .criteria import Combined, Criterion, FusedTerms, JointLimits
from .plan import FUSED, CompiledPlan

__all__ = ["GradientProjection", "PseudoInverse"]


def _flatten(criterion: Criterion, weight: float = 1.0) -> list[tuple[float, Criterion]]:
    if isinstance(criterion, Combined):
        out: list[tuple[float, Criterion]] = []
        for a, c in criterion.terms:
            out += _flatten(c, weight * a)
        return out
    return [(weight, criterion)]


class _FusedLaw(Controller):
    """Shared machinery: buffers and one call of the fused kernel per step."""

    def __init__(
        self,
        robot: Robot,
        *,
        k1: float,
        criterion: Criterion | None,
        feedback: float | npt.ArrayLike | None,
        damping: Damping | None,
        rate_limit: RateLimit | None,
    ) -> None:
        self.robot = robot
        c = robot.chain
        n, m = c.n, c.m
        self._c = c
        self.k1 = float(k1)
        self.criterion = criterion
        self.feedback = feedback
        self.damping = damping
        self.rate_limit = rate_limit
        self._h1 = gains6(robot, feedback)
        terms = FusedTerms.zero(n)
        self._python_terms: list[tuple[float, Criterion]] = []
        if criterion is not None:
            for a, crit in _flatten(criterion):
                if not crit.fuse(robot, terms, a):
                    self._python_terms.append((a, crit))
        self._terms = terms
        mid, inv_range2 = JointLimits.arrays(robot)
        self._rate_cap = rate_limit.cap(robot) if rate_limit is not None else 0.0
        damp_eps = damping.threshold if damping is not None else 0.0
        damp_l2 = damping.max_damping**2 if damping is not None else 0.0
        fb, ib, _ = CK.pack_plan(
            c.parents, c.axes, c.types, c.rows, self._h1, terms.h2, terms.q_r, mid, inv_range2,
            self.k1, terms.c_w, terms.c_l, self._rate_cap, damp_eps, damp_l2, terms.c_b,
        )  # fmt: skip
        # one buffer for the floats, the scratch and q_dot (step_state: fewer arrays to unbox)
        self._state = CK.pack_state(fb, n, m)
        self._ib = ib
        self._bind()

    # views into _state (see Controller._VIEWS)
    _VIEWS = ("_fb", "_sc", "_qdot", "_compiled", "_xi_extra", "_info", "_frames", "_e6")

    def _bind(self) -> None:
        n, m = self._c.n, self._c.m
        self._fb, self._sc, self._qdot = CK.state_views(self._state, n, m)
        self._compiled = CompiledPlan(self._fb, self._ib, self._sc, np.array([float(FUSED)]), n, m)
        self._xi_extra = self._compiled.xi_extra  # a view: written in place
        self._info = self._compiled.info
        self._frames = self._compiled.frames
        self._e6 = self._compiled.task_error

    def _acceleration_buffer(self) -> np.ndarray | None:
        return self._fb  # the fused step's floats: step_state and plan_step read acc_*

    def scratch_view(self, name: str) -> np.ndarray:
        """A view of the step's scratch field ``name`` (``J``, ``X``, ``xi``, ``frames``, ...;
        see ``STEP_SCRATCH``), as the last step left it."""
        return CK.scratch_view(self._sc, name, self._c.n, self._c.m)  # InputError if unknown

    @property
    def plan(self) -> CompiledPlan | None:
        """The compiled plan, or None when some criterion is evaluated in Python."""
        return None if self._python_terms else self._compiled

    def _extra(self, q: np.ndarray) -> float:
        p = 0.0
        self._xi_extra[:] = 0.0
        for a, crit in self._python_terms:
            self._xi_extra += a * crit.gradient(self.robot, q)
            p += a * crit.value(self.robot, q)
        return p

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        """The fast path: q (n,), desired pose (4, 4) and velocity (6,), all float64 and
        C-contiguous; one call of the fused kernel.

        Values are not validated (:meth:`velocity` is the checked entry point) and the
        returned array is overwritten by the next call. Sizes and dtypes are: a q, pose
        or velocity that does not fit the robot raises ShapeError (an InputError).
        """
        if self._python_terms:
            check_step_inputs(self._c.n, q, pose, velocity)
            p_extra = self._extra(q)
            CK.step_state(q, pose, velocity, self._state, self._ib)
            self._info[CK.INFO_P] += p_extra
            return self._qdot
        try:
            CK.step_state(q, pose, velocity, self._state, self._ib)
        except TypingError:  # numba could not type the arguments (a list, a 2-D q)
            check_step_inputs(self._c.n, q, pose, velocity)
            raise
        return self._qdot

    @property
    def info(self) -> ControlInfo:
        i = self._info
        smin = i[CK.INFO_SIGMA_MIN]
        return ControlInfo(
            w=float(i[CK.INFO_W]),
            p=float(i[CK.INFO_P]),
            k1=float(i[CK.INFO_K1]),
            null_speed=float(i[CK.INFO_NULL]),
            sigma_min=float(smin) if smin >= 0 else math.nan,
            damping=float(i[CK.INFO_DAMPING]),
        )

    @property
    def tool_frame(self) -> np.ndarray:
        """(4, 4) tool pose computed by the last step."""
        return self._frames[-1]

    @property
    def task_error(self) -> np.ndarray:
        """(6,) last task error [p - p*; phi] (only filled when feedback is on)."""
        return self._e6


class PseudoInverse(_FusedLaw):
    r"""q_dot = J^+ r_dot* (eq. 5.3), with optional feedback (6.4) and damping.

    .. math:: \dot q = J^+(q)\, \dot r^* \qquad (5.3)

    With feedback, r_dot* is replaced by r_dot*_M = r_dot* - H1 (r - r*) (6.4):

    .. math:: \dot r^*_M = \dot r^* - H_1 (r - r^*) \qquad (6.4)
    """

    name = "pseudoinverse"

    def __init__(
        self,
        robot: Robot,
        *,
        feedback: float | npt.ArrayLike | None = None,
        damping: Damping | None = None,
    ) -> None:
        super().__init__(
            robot, k1=0.0, criterion=None, feedback=feedback, damping=damping, rate_limit=None
        )


class GradientProjection(_FusedLaw):
    r"""q_dot = J^+ r_dot* + k1 (I - J^+ J) xi (eq. 4.8), xi = dp/dq of a criterion.

    .. math::

        \dot q = J^+ \dot r^* + k_1 (I - J^+ J)\, \xi, \qquad
        \xi = \left(\frac{\partial p}{\partial q}\right)^T \qquad (4.8)

    The null-space term raises p: p_dot gains k1 xi^T (I - J^+ J) xi >= 0
    (eq. 4.9),

    .. math:: \dot p = \xi^T J^+ \dot r^* + k_1\, \xi^T (I - J^+ J)\, \xi \qquad (4.9)

    With ``rate_limit`` k1 is lowered, step by step, to keep
    ||q_dot_0|| <= k3 q_dot_H. With ``feedback`` r_dot* becomes r_dot*_M (6.4);
    with the reference-posture criterion this is the law (6.3)+(6.4).
    """

    name = "gradient-projection"

    def __init__(
        self,
        robot: Robot,
        criterion: Criterion,
        k1: float,
        *,
        feedback: float | npt.ArrayLike | None = None,
        damping: Damping | None = None,
        rate_limit: RateLimit | None = None,
    ) -> None:
        k1 = positive_number(k1, "k1")
        super().__init__(
            robot, k1=k1, criterion=criterion, feedback=feedback, damping=damping,
            rate_limit=rate_limit,
        )  # fmt: skip
        self.name = f"gradient-projection({criterion.name})"
