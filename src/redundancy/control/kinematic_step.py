"""One step's kinematic state, computed once and shared by every term of a law.

A :class:`KinematicStep` holds the compiled buffers of
:func:`~redundancy.control.kernels.kinematic_state`: at q, one call gives the frames,
the Jacobian J (6, n), w, X = (J_t^+)^T (m, n), the task error e6 (where feedback is
on) and the criterion's gradient xi (n,). The QP laws (``qp-*``, ``mmc``,
``qp-lookahead``) read their terms from it instead of running another law's step; its
buffers are also those their compiled plans step.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ..robot import Robot
from . import kernels as CK
from .base import ControlInfo, gains6
from .buffers import PLAN_FLOATS
from .criteria import Combined, Criterion, FusedTerms, JointLimits

__all__ = ["KinematicStep"]


def flatten(criterion: Criterion, weight: float = 1.0) -> list[tuple[float, Criterion]]:
    """A criterion as (weight, criterion) terms, sums of criteria opened."""
    if isinstance(criterion, Combined):
        out: list[tuple[float, Criterion]] = []
        for a, c in criterion.terms:
            out += flatten(c, weight * a)
        return out
    return [(weight, criterion)]


class KinematicStep:
    """The kinematic state of one step of ``robot`` (module docstring).

    Args:
        robot: a serial chain and its task.
        criterion: the criterion p whose gradient xi (n,) is computed (None: xi = 0).
            Criteria the kernel does not know are evaluated in Python and added.
        feedback: H1 of (6.4) per task component (one value or m), or None: where it is
            set, the task error e6 is computed too.
    """

    def __init__(
        self,
        robot: Robot,
        criterion: Criterion | None = None,
        feedback: float | npt.ArrayLike | None = None,
    ) -> None:
        self.robot = robot
        c = robot.chain
        self.n, self.m = c.n, c.m
        self.h1 = gains6(robot, feedback)
        terms = FusedTerms.zero(c.n)
        self.python_terms: list[tuple[float, Criterion]] = []
        if criterion is not None:
            for a, crit in flatten(criterion):
                if not crit.fuse(robot, terms, a):
                    self.python_terms.append((a, crit))
        mid, inv_range2 = JointLimits.arrays(robot)
        # k1 = 1: the kernel computes xi (the q_dot of (4.8) is never formed here)
        self.floats, self.ints, self.scratch = CK.pack_plan(
            c.parents, c.axes, c.types, c.rows, self.h1, terms.h2, terms.q_r, mid, inv_range2,
            1.0, terms.c_w, terms.c_l, 0.0, 0.0, 0.0, terms.c_b,
        )  # fmt: skip

    @property
    def fused(self) -> bool:
        """Whether every criterion term is computed by the kernel (then a compiled plan
        can step these buffers)."""
        return not self.python_terms

    def compute(self, q: np.ndarray, pose: np.ndarray) -> None:
        """The state at q (n,) for the desired pose (4, 4) (float64, C-contiguous, sizes
        checked by the caller)."""
        p_extra = 0.0
        if self.python_terms:
            extra = PLAN_FLOATS.view(self.floats, "xi_extra", self.n, self.m)
            extra[:] = 0.0
            for a, crit in self.python_terms:
                extra += a * crit.gradient(self.robot, q)
                p_extra += a * crit.value(self.robot, q)
        CK.kinematic_state(q, pose, self.floats, self.ints, self.scratch)
        if self.python_terms:
            self.info_array[CK.INFO_P] += p_extra

    def view(self, name: str) -> np.ndarray:
        """The scratch field ``name`` (``frames``, ``J``, ``X``, ``xi``, ``e6``, ...) as the
        last :meth:`compute` left it (a view)."""
        return CK.scratch_view(self.scratch, name, self.n, self.m)

    @property
    def frames(self) -> np.ndarray:
        """(n + 1, 4, 4) every joint frame and the tool frame."""
        return self.view("frames")

    @property
    def J(self) -> np.ndarray:  # noqa: N802 (the paper's symbol)
        """(6, n) the Jacobian, every row (the task's are ``robot.task.rows``)."""
        return self.view("J")

    @property
    def X(self) -> np.ndarray:  # noqa: N802 (the paper's symbol)
        """(m, n) X = (J_t^+)^T, the task Jacobian's pseudo-inverse transposed."""
        return self.view("X")

    @property
    def xi(self) -> np.ndarray:
        """(n,) the criterion's gradient."""
        return self.view("xi")

    @property
    def e6(self) -> np.ndarray:
        """(6,) the task error [p - p*; phi] (computed where feedback is on)."""
        return self.view("e6")

    @property
    def info_array(self) -> np.ndarray:
        """The ``INFO`` record (w, p, ...) of the last compute (a view)."""
        return self.scratch[CK.info_slice(self.n, self.m)]

    @property
    def w(self) -> float:
        """Manipulability w of the task Jacobian."""
        return float(self.info_array[CK.INFO_W])

    @property
    def step_info(self) -> ControlInfo:
        """The whole ``INFO`` record as a compiled plan's step left it (its k1 and
        null-space speed are the plan's)."""
        i = self.info_array
        smin = i[CK.INFO_SIGMA_MIN]
        return ControlInfo(
            w=float(i[CK.INFO_W]), p=float(i[CK.INFO_P]), k1=float(i[CK.INFO_K1]),
            null_speed=float(i[CK.INFO_NULL]), sigma_min=float(smin) if smin >= 0 else math.nan,
            damping=float(i[CK.INFO_DAMPING]),
        )  # fmt: skip

    def info(self, k1: float = 1.0, null_speed: float = math.nan) -> ControlInfo:
        """w and p of the last compute, with a law's k1 and null-space speed."""
        i = self.info_array
        return ControlInfo(w=float(i[CK.INFO_W]), p=float(i[CK.INFO_P]), k1=k1,
                           null_speed=null_speed)  # fmt: skip
