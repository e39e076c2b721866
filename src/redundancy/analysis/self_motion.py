"""Self-motion: all postures that put the tool point at one position.

For a degree of redundancy n - m = 1 the postures q with f(q) = r form curves
in joint space (one or more closed loops, or arcs that end at joint limits).
:func:`self_motion` finds every branch from many seeds and traces each one by
predictor-corrector continuation along the Jacobian's null vector, recording
w along the way. Yoshikawa's Figure 2 remark ("the manipulability can vary
from 0.051 to 0.110") is a statement about this set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError, WorkspaceError
from ..kinematics import kernels
from ..robot import Robot
from ..seeding import generator

__all__ = ["SelfMotion", "SelfMotionBranch", "self_motion"]


@dataclass(frozen=True, eq=False)
class SelfMotionBranch:
    """One connected branch of the self-motion set.

    Attributes:
        q: (K, n) postures along the branch [rad or m], consecutive samples
            about ``step`` apart in joint space.
        w: (K,) manipulability at each posture.
        closed: True for a closed loop, False for an arc ending at joint limits.
    """

    q: np.ndarray
    w: np.ndarray
    closed: bool


@dataclass(frozen=True, eq=False)
class SelfMotion:
    """The self-motion set of one tool position and the range of w over it.

    Attributes:
        position: (m,) the tool position [m].
        branches: every branch found.
        w_min, w_max: the range of w over all branches.
        q_best, q_worst: (n,) postures where w is largest and smallest.
    """

    robot_name: str
    position: np.ndarray
    branches: tuple[SelfMotionBranch, ...]
    w_min: float
    w_max: float
    q_best: np.ndarray
    q_worst: np.ndarray


class _Chain:
    """Buffers for repeated position/Jacobian evaluations of one robot."""

    def __init__(self, robot: Robot) -> None:
        c = robot.chain
        self.c = c
        self.frames = np.empty((c.n + 1, 4, 4))
        self.J = np.empty((6, c.n))
        self.pos_rows = np.array(robot.task.rows)

    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.c
        kernels.forward(q, c.parents, c.axes, c.types, self.frames)
        kernels.jacobian(self.frames, c.axes, c.types, self.J)
        return self.frames[-1, self.pos_rows, 3].copy(), self.J[self.pos_rows].copy()


def _wrap(d: np.ndarray, circular: np.ndarray) -> np.ndarray:
    out = d.copy()
    out[circular] = (out[circular] + math.pi) % (2 * math.pi) - math.pi
    return out


def _newton(
    ev: _Chain, q: np.ndarray, target: np.ndarray, iters: int = 60, tol: float = 1e-12
) -> np.ndarray | None:
    """Damped Newton (least-norm) onto f(q) = target; None if it does not converge."""
    lam = 1e-6
    for _ in range(iters):
        r, J = ev.evaluate(q)
        e = target - r
        err = float(np.linalg.norm(e))
        if err < tol:
            return q
        dq = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(len(e)), e)
        step = float(np.linalg.norm(dq))
        if step > 0.5:
            dq *= 0.5 / step
        q_new = q + dq
        r_new, _ = ev.evaluate(q_new)
        if np.linalg.norm(target - r_new) < err:
            q, lam = q_new, max(lam * 0.3, 1e-12)
        else:
            lam *= 10.0
            if lam > 1e6:
                return None
    r, _ = ev.evaluate(q)
    return q if np.linalg.norm(target - r) < 1e-10 else None


def _null_vector(J: np.ndarray) -> np.ndarray:
    return np.linalg.svd(J)[2][-1]


def _inside(robot: Robot, q: np.ndarray) -> bool:
    return bool(np.all(q >= robot.lower) and np.all(q <= robot.upper))


def _trace(
    robot: Robot,
    ev: _Chain,
    q0: np.ndarray,
    target: np.ndarray,
    direction: float,
    step: float,
    circular: np.ndarray,
    max_steps: int,
) -> tuple[list[np.ndarray], bool]:
    """Follow the branch through q0 in one direction until it closes or hits a limit."""
    _, J = ev.evaluate(q0)
    t0 = direction * _null_vector(J)
    t = t0
    q = q0
    pts = [q0]
    travelled = 0.0
    for _ in range(max_steps):
        h = step
        while True:
            q_new = _newton(ev, q + h * t, target, iters=20)
            if q_new is not None and np.linalg.norm(_wrap(q_new - q, circular)) < 2.5 * h:
                break
            h *= 0.5
            if h < step * 1e-4:
                return pts, False
        _, J = ev.evaluate(q_new)
        t_new = _null_vector(J)
        if float(t_new @ t) < 0:
            t_new = -t_new
        q, t = q_new, t_new
        travelled += h
        if not _inside(robot, q):
            return pts, False
        pts.append(q)
        if (
            travelled > 4 * step
            and np.linalg.norm(_wrap(q - q0, circular)) < 1.5 * step
            and float(t @ t0) > 0
        ):
            return pts, True
    return pts, False


MIN_STEP = 1e-4  # [rad or m]; max_steps (200,000) samples then cover 20 rad
MAX_STEP = 0.5  # [rad or m]; the tracer caps a single move at 0.5


def self_motion(
    robot: Robot,
    position: npt.ArrayLike,
    *,
    seeds: int = 64,
    step: float = 0.01,
    seed: int = 0,
    max_steps: int = 200_000,
) -> SelfMotion:
    """Trace the whole self-motion set of a tool position (redundancy degree 1).

    Args:
        robot: a robot with a position-only task and n - m = 1.
        position: (m,) tool position [m] in the task's coordinates.
        seeds: random starting postures used to find every branch.
        step: joint-space spacing of the traced samples [rad or m].
        seed: seed of the random starting postures.
        max_steps: bound on the samples of one branch.

    Raises:
        InputError: the task is not position-only, n - m != 1, or the position
            has the wrong size or is not finite.
        WorkspaceError: no posture reaches the position.
    """
    if not robot.task.is_position_only:
        raise InputError(
            f"self-motion needs a position task; {robot.name!r} has {robot.task.name!r}"
        )
    if robot.redundancy != 1:
        raise InputError(
            f"self-motion tracing needs a degree of redundancy 1; {robot.name!r} with task "
            f"{robot.task.name!r} has n - m = {robot.redundancy}"
        )
    try:
        target = np.array(position, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"position must be numbers: {exc}") from None
    if target.shape != (robot.m,) or not np.all(np.isfinite(target)):
        raise InputError(
            f"position must be {robot.m} finite numbers ({', '.join(robot.task.components)}), "
            f"got {np.array(position).tolist()}"
        )
    if not MIN_STEP <= step <= MAX_STEP:
        # below MIN_STEP a branch of max_steps samples may be too short to close;
        # above MAX_STEP the tracer's Newton corrections lose the branch
        raise InputError(f"step must be between {MIN_STEP:g} and {MAX_STEP:g} rad, got {step:g}")
    ev = _Chain(robot)
    circular = robot.revolute & ((robot.upper - robot.lower) >= 2 * math.pi)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    rng = generator(seed)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InputError(f"seeds (starting postures) must be a whole number >= 1, got {seeds!r}")
    branches: list[SelfMotionBranch] = []
    cloud = np.empty((0, robot.n))
    for q_seed in rng.uniform(lo, hi, size=(seeds, robot.n)):
        q0 = _newton(ev, q_seed, target)
        if q0 is None or not _inside(robot, q0):
            continue
        if (
            len(cloud)
            and np.min(np.linalg.norm(_wrap_all(cloud - q0, circular), axis=1)) < 3 * step
        ):
            continue
        fwd, closed = _trace(robot, ev, q0, target, 1.0, step, circular, max_steps)
        if closed:
            pts = fwd
        else:
            back, _ = _trace(robot, ev, q0, target, -1.0, step, circular, max_steps)
            pts = back[::-1] + fwd[1:]
        Qb = np.array(pts)
        Wb = _w_along(robot, Qb)
        branches.append(SelfMotionBranch(q=Qb, w=Wb, closed=closed))
        cloud = np.vstack([cloud, Qb])
    if not branches:
        raise WorkspaceError(
            f"position {target.tolist()} is outside the workspace of {robot.name!r}: "
            f"no posture reaches it (from {seeds} starting postures)"
        )
    q_best, w_max = _extreme(robot, ev, branches, target, circular, largest=True)
    q_worst, w_min = _extreme(robot, ev, branches, target, circular, largest=False)
    return SelfMotion(
        robot_name=robot.name,
        position=target,
        branches=tuple(branches),
        w_min=w_min,
        w_max=w_max,
        q_best=q_best,
        q_worst=q_worst,
    )


def _wrap_all(D: np.ndarray, circular: np.ndarray) -> np.ndarray:
    out = D.copy()
    out[:, circular] = (out[:, circular] + math.pi) % (2 * math.pi) - math.pi
    return out


def _w_along(robot: Robot, Q: np.ndarray) -> np.ndarray:
    c = robot.chain
    fb, ib, sc = kernels.pack_chain(c.parents, c.axes, c.types, c.rows)
    w = np.empty(Q.shape[0])
    kernels.serial_manipulability(np.ascontiguousarray(Q, dtype=float), fb, ib, sc, w)
    return w


def _extreme(
    robot: Robot,
    ev: _Chain,
    branches: list[SelfMotionBranch],
    target: np.ndarray,
    circular: np.ndarray,
    *,
    largest: bool,
) -> tuple[np.ndarray, float]:
    """The extreme of w over the samples, refined by a parabola through its neighbours."""
    sign = 1.0 if largest else -1.0
    bi = int(np.argmax([sign * b.w.max() if largest else sign * b.w.min() for b in branches]))
    b = branches[bi]
    k = int(np.argmax(sign * b.w))
    K_ = len(b.w)
    if b.closed or 0 < k < K_ - 1:
        km, kp = (k - 1) % K_, (k + 1) % K_
        wm, w0, wp = b.w[km], b.w[k], b.w[kp]
        denom = wm - 2 * w0 + wp
        delta = 0.5 * (wm - wp) / denom if abs(denom) > 1e-300 else 0.0
        delta = float(np.clip(delta, -1.0, 1.0))
        half = 0.5 * _wrap(b.q[kp] - b.q[km], circular)
        q_ref = _newton(ev, b.q[k] + delta * half, target)
        if q_ref is not None and _inside(robot, q_ref):
            from .manipulability import manipulability

            w_ref = float(manipulability(robot, q_ref))
            if sign * w_ref >= sign * w0:
                return q_ref, w_ref
    return b.q[k].copy(), float(b.w[k])
