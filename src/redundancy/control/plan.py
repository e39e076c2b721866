"""The compiled form of a control law: what numba loops take instead of a Python object.

A :class:`CompiledPlan` holds four flat arrays. ``floats``, ``ints`` and
``scratch`` are the fused step's buffers (laid out in
:mod:`redundancy.control.kernels`): the chain, the gains of (4.8)/(6.4) and
the built-in criteria, and the scratch every step writes (frames, J, w, the
criterion gradient xi, ``info``). ``law`` says which law the plan steps
(its ``kind`` field, first, is one of :data:`KINDS`) and carries that law's own parameters.

One compiled entry point steps any plan::

    plan_step(q, pose, velocity, plan.floats, plan.ints, plan.scratch, plan.law, qdot)

so a user's numba loop, the simulator and the reaching benchmark run every
compiled law the same way. ``Controller.plan`` is ``None`` for a law that has
no compiled form (one solved by a QP library, a Python criterion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..kinematics.layout import carve
from . import kernels as CK
from . import qp_kernels as QK
from .buffers import LAW

__all__ = ["BOX_QP", "FUSED", "KINDS", "CompiledPlan", "plan_step"]

FUSED = 0  # gradient projection (4.8) / pseudo-inverse (5.3) with feedback (6.4): step_packed
BOX_QP = 1  # the weighted-task QP with bounds only (and maybe a posture term): box_qp_step
KINDS = {FUSED: "fused gradient projection", BOX_QP: "box-constrained QP"}
_KIND = LAW["kind"].key  # the law vector's first field (control.buffers.LAW)


@dataclass(frozen=True, eq=False)
class CompiledPlan:
    """The public compiled form of a law (see the module docstring).

    Attributes:
        floats: float64 buffer of the fused step (chain, gains, criteria weights).
        ints: int64 buffer (n, m, joint types, task rows).
        scratch: float64 scratch written by every step (frames, J, xi, info).
        law: float64 law data; its ``kind`` field is the kind (:data:`FUSED` or :data:`BOX_QP`).
        n: joints; m: task rows.
    """

    floats: np.ndarray
    ints: np.ndarray
    scratch: np.ndarray
    law: np.ndarray
    n: int
    m: int

    @property
    def kind(self) -> int:
        """:data:`FUSED` or :data:`BOX_QP`."""
        return int(self.law[LAW["kind"].index()])

    @property
    def info(self) -> np.ndarray:
        """(INFO_SIZE,) view: w, p, k1 used, ||q_dot_0||, sigma_min, lambda^2 of the last step."""
        return self.scratch[CK.info_slice(self.n, self.m)]

    @property
    def frames(self) -> np.ndarray:
        """(n + 1, 4, 4) view: every joint frame and the tool frame of the last step."""
        return self.scratch[CK.frames_slice(self.n)].reshape(self.n + 1, 4, 4)

    @property
    def task_error(self) -> np.ndarray:
        """(6,) view: the last task error [p - p*; phi] (filled when feedback is on)."""
        return self.scratch[CK.e6_slice(self.n, self.m)]

    @property
    def xi_extra(self) -> np.ndarray:
        """(n,) view into ``floats``: gradient of criteria evaluated outside the kernel."""
        return self.floats[CK.xi_extra_slice(self.n)]

    def step(self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, qdot: np.ndarray) -> None:
        """One unchecked compiled step into ``qdot`` (all float64, C-contiguous)."""
        plan_step(q, pose, velocity, self.floats, self.ints, self.scratch, self.law, qdot)


@nb.njit(cache=True, nogil=True, fastmath=False)
def plan_step(q, T_ref, v_ref, fb, ib, sc, law, qdot):  # type: ignore[no-untyped-def]
    """q_dot (n,) of the plan's law at q for the desired pose T_ref (4, 4) and velocity v_ref (6,).

    With the plan's acceleration bound on (``acc_*`` of the float buffer, set by
    :meth:`~redundancy.control.base.Controller.limit_acceleration`), |q_dot - q_dot_prev|
    <= a_max dt: part of the box of a box-QP plan, the change scaled uniformly for a fused
    one; q_dot_prev then becomes this q_dot."""
    if carve(law, _KIND, 0, 0) == BOX_QP:
        QK.box_qp_step(q, T_ref, v_ref, fb, ib, sc, law, qdot)
    else:
        CK.step_packed(q, T_ref, v_ref, fb, ib, sc, qdot)
        CK.limit_change(fb, ib, qdot)
