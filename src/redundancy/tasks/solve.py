"""One step of inverse kinematics: every task's cost and every limit in one QP."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..errors import InputError, NumericalError
from .base import BoxLimit, Limit, Task
from .state import KinematicState

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["StepQP", "build_qp", "solve_ik"]

_BIG = 1e30  # daqp's infinity: a free bound


@dataclass(frozen=True, eq=False)
class StepQP:
    """min 1/2 x^T H x + c^T x subject to G x <= h, lb <= x <= ub (G, h None: no rows).

    Shapes: H (n, n), c (n,), G (r, n), h (r,), lb, ub (n,) (+-1e30 where free).
    """

    H: np.ndarray
    c: np.ndarray
    G: np.ndarray | None
    h: np.ndarray | None
    lb: np.ndarray
    ub: np.ndarray

    def objective(self, x: npt.ArrayLike) -> float:
        """1/2 x^T H x + c^T x."""
        v = np.asarray(x, dtype=float)
        return float(0.5 * v @ self.H @ v + self.c @ v)


def build_qp(
    state: KinematicState, tasks: Sequence[Task], limits: Sequence[Limit], dt: float,
    damping: float = 1e-12,
) -> StepQP:  # fmt: skip
    """The QP of one step (see :func:`solve_ik`).

    Raises:
        InputError: a term has the wrong shape.
        NumericalError: a joint's bounds cross (the message names the joint and the
            limits), or a term is not finite.
    """
    n = state.n
    H = np.eye(n)
    H *= damping
    c = np.zeros(n)
    for t in tasks:
        t.add_terms(state, dt, H, c)
    lb = np.full(n, -_BIG)
    ub = np.full(n, _BIG)
    boxes: list[tuple[str, np.ndarray, np.ndarray]] = []
    Gs: list[np.ndarray] = []
    hs: list[np.ndarray] = []
    for lim in limits:
        if isinstance(lim, BoxLimit):
            lo, hi = lim.bounds(state, dt)
            np.maximum(lb, lo, out=lb)  # NaN propagates, and is refused below
            np.minimum(ub, hi, out=ub)
            boxes.append((type(lim).__name__, lo, hi))
            continue
        G, h = lim.constraint(state, dt)
        G = np.asarray(G, dtype=float).reshape(-1, n)
        h = np.asarray(h, dtype=float).reshape(-1)
        if G.shape[0] != h.shape[0]:
            raise InputError(f"{type(lim).__name__}: G has {G.shape[0]} rows, h {h.shape[0]}")
        Gs.append(G)
        hs.append(h)
    if boxes:
        if np.isnan(lb).any() or np.isnan(ub).any():
            bad = [nm for nm, lo, hi in boxes if np.isnan(lo).any() or np.isnan(hi).any()]
            raise NumericalError(f"robot {state.robot.name!r}: the bounds of "
                                 f"{', '.join(bad)} are NaN")  # fmt: skip
        if (lb > ub).any():
            i = int(np.flatnonzero(lb > ub)[0])
            who_lo = next(nm for nm, lo, _ in boxes if lo[i] == lb[i])
            who_hi = next(nm for nm, _, hi in boxes if hi[i] == ub[i])
            raise NumericalError(
                f"robot {state.robot.name!r}: the step is infeasible: joint "
                f"{state.robot.joint_names[i]!r} must have q_dot >= {lb[i]:.6g} ({who_lo}) "
                f"and <= {ub[i]:.6g} ({who_hi})"
            )
    rows = sum(g.shape[0] for g in Gs)
    G_all = np.concatenate(Gs) if rows else None
    h_all = np.concatenate(hs) if rows else None
    for name, a in (("H", H), ("c", c), ("G", G_all), ("h", h_all)):
        if a is not None and not np.isfinite(a).all():
            raise NumericalError(f"robot {state.robot.name!r}: the step's QP {name} is not finite")
    return StepQP(H, c, G_all, h_all, lb, ub)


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

    Minimises the sum over tasks of ``1/2 |J_i q_dot + (alpha_i / dt) e_i|^2_{W_i}`` (plus
    the criteria's linear terms and ``1/2 damping |q_dot|^2``) subject to every limit's
    G q_dot <= h (box limits as bounds), by qpsolvers' ``solver``. The kinematics of
    every frame the tasks and limits name are computed once (:class:`KinematicState`);
    give a state instead of q to share it.

    Raises:
        InputError: bad dt, damping, solver, q or terms.
        NumericalError: the QP is infeasible (the limits conflict, e.g. an acceleration
            bound against a joint's damper: the message names the joint) or a term or
            the solution is not finite.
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
        if qdot_prev is not None:
            raise InputError("give qdot_prev to the KinematicState, not with a state to solve_ik")
        state = q
    else:
        frames = [f for t in tasks for f in t.frames] + [f for lim in limits for f in lim.frames]
        state = KinematicState(robot, q, frames, qdot_prev=qdot_prev)
    qp = build_qp(state, tasks, limits, float(dt), float(damping))
    x = qpsolvers.solve_qp(qp.H, qp.c, qp.G, qp.h, None, None, qp.lb, qp.ub, solver=solver)
    if x is None:
        rows = 0 if qp.G is None else qp.G.shape[0]
        raise NumericalError(
            f"robot {robot.name!r}: the step's QP is infeasible (solver {solver}): its "
            f"{rows} limit rows conflict with each other or with the joint bounds"
        )
    x = np.asarray(x, dtype=float)
    if x.shape != (robot.n,) or not np.all(np.isfinite(x)):
        raise NumericalError(f"robot {robot.name!r}: the QP solution is not finite")
    return x
