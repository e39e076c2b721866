"""One step of inverse kinematics: every task's cost and every limit in one QP."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NumericalError
from .base import Limit, Task
from .state import KinematicState

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["build_qp", "solve_ik"]


def build_qp(
    state: KinematicState, tasks: Sequence[Task], limits: Sequence[Limit], dt: float,
    damping: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:  # fmt: skip
    """The QP min 1/2 x^T H x + c^T x s.t. G x <= h of one step: H (n, n), c (n,), G, h."""
    n = state.n
    H = damping * np.eye(n)
    c = np.zeros(n)
    for t in tasks:
        Ht, ct = t.qp_terms(state, dt)
        if Ht is not None:
            H += Ht
        c += ct
    Gs: list[np.ndarray] = []
    hs: list[np.ndarray] = []
    for lim in limits:
        G, h = lim.constraint(state, dt)
        G = np.asarray(G, dtype=float).reshape(-1, n)
        h = np.asarray(h, dtype=float).reshape(-1)
        if G.shape[0] != h.shape[0]:
            raise InputError(f"{type(lim).__name__}: G has {G.shape[0]} rows, h {h.shape[0]}")
        Gs.append(G)
        hs.append(h)
    G_all = np.concatenate(Gs) if Gs and sum(g.shape[0] for g in Gs) else None
    h_all = np.concatenate(hs) if G_all is not None else None
    return H, c, G_all, h_all


def solve_ik(
    robot: Robot,
    q: npt.ArrayLike | KinematicState,
    tasks: Sequence[Task],
    limits: Sequence[Limit] = (),
    dt: float = 0.01,
    solver: str = "daqp",
    *,
    damping: float = 1e-12,
    qdot_prev: npt.ArrayLike | None = None,
) -> np.ndarray:
    """The joint rates q_dot (n,) [rad/s or m/s] of one step.

    Minimises sum over tasks of 1/2 |J_i q_dot + (alpha_i / dt) e_i|^2_{W_i} (plus the
    criteria's linear terms and 1/2 damping |q_dot|^2) subject to every limit's
    G q_dot <= h, by qpsolvers' ``solver``. The kinematics of every frame the tasks
    and limits name are computed once (:class:`KinematicState`); give a state
    instead of q to share it.

    Raises:
        InputError: bad dt, damping, solver, q or terms.
        NumericalError: the QP is infeasible (the limits conflict, e.g. an acceleration
            bound against a joint's damper) or a term or the solution is not finite.
    """
    import qpsolvers

    if not isinstance(dt, int | float) or not math.isfinite(dt) or not dt > 0:
        raise InputError(f"dt must be a finite number > 0 [s], got {dt!r}")
    if not isinstance(damping, int | float) or not math.isfinite(damping) or damping < 0:
        raise InputError(f"damping must be a finite number >= 0, got {damping!r}")
    if solver not in qpsolvers.available_solvers:
        raise InputError(f"QP solver {solver!r} is not installed; available: "
                         f"{', '.join(qpsolvers.available_solvers)}")  # fmt: skip
    for t in tasks:
        if not isinstance(t, Task):
            raise InputError(f"tasks must be Task instances, got {type(t).__name__}")
    for lim in limits:
        if not isinstance(lim, Limit):
            raise InputError(f"limits must be Limit instances, got {type(lim).__name__}")
    if isinstance(q, KinematicState):
        if q.robot is not robot:
            raise InputError("the state was computed for another robot")
        state = q
    else:
        frames = [f for t in tasks for f in t.frames] + [f for lim in limits for f in lim.frames]
        state = KinematicState(robot, q, frames, qdot_prev=qdot_prev)
    H, c, G, h = build_qp(state, tasks, limits, float(dt), float(damping))
    for name, a in (("H", H), ("c", c), ("G", G), ("h", h)):
        if a is not None and not np.all(np.isfinite(a)):
            raise NumericalError(f"robot {robot.name!r}: the step's QP {name} is not finite")
    x = qpsolvers.solve_qp(H, c, G, h, solver=solver)
    if x is None:
        raise NumericalError(
            f"robot {robot.name!r}: the step's QP is infeasible (solver {solver}): its "
            f"{0 if G is None else G.shape[0]} limit rows conflict"
        )
    x = np.asarray(x, dtype=float)
    if x.shape != (robot.n,) or not np.all(np.isfinite(x)):
        raise NumericalError(f"robot {robot.name!r}: the QP solution is not finite")
    return x
