"""One step of inverse kinematics: every task's cost and every limit in one QP."""

from __future__ import annotations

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
    solver: str = "auto",
    *,
    damping: float = 1e-12,
    qdot_prev: npt.ArrayLike | None = None,
) -> np.ndarray:
    """The joint rates q_dot (n,) [rad/s or m/s] of one step.

    Minimises the sum over tasks of ``1/2 |J_i q_dot + (alpha_i / dt) e_i|^2_{W_i}`` (plus
    the criteria's linear terms and ``1/2 damping |q_dot|^2``) subject to every limit's
    G q_dot <= h (box limits as bounds). The kinematics of every frame the tasks and
    limits name are computed once (:class:`KinematicState`); give a state instead of q
    to share it. ``solver`` is ``"auto"`` (the compiled path of
    :class:`~redundancy.tasks.IKSolver` where every term has one, else daqp),
    ``"compiled"``, or a qpsolvers backend. For a loop, build an
    :class:`~redundancy.tasks.IKSolver` once and call its ``solve``.

    Raises:
        InputError: bad dt, damping, solver, q or terms.
        NumericalError: the QP is infeasible (the limits conflict, e.g. an acceleration
            bound against a joint's damper: the message names the joint) or a term or
            the solution is not finite.
    """
    from .solver import IKSolver

    if isinstance(q, KinematicState):
        if q.robot is not robot:
            raise InputError("the state was computed for another robot")
        if qdot_prev is not None:
            raise InputError("give qdot_prev to the KinematicState, not with a state to solve_ik")
        ik = IKSolver(robot, tasks, limits, dt=dt,
                      solver="daqp" if solver in ("auto", "compiled") else solver,
                      damping=damping)  # fmt: skip
        return ik.solve_state(q)
    ik = IKSolver(robot, tasks, limits, dt=dt, solver=solver, damping=damping)
    return ik.solve(q, qdot_prev)
