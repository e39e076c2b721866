"""The one stepping loop: a law or a solver stepped over time, q integrated, the run stopped.

Every run of the project that steps a law (or an :class:`~redundancy.tasks.IKSolver`)
over time is :func:`run_loop` with its own hooks: ``redundancy reach`` and the reaching
benchmark's trial (:func:`~redundancy.control.reach.reach`, and the viewer's
drag-follow through it), the two-hand trial
(:func:`~redundancy.reaching.two_hands.two_hand_trial`), ``redundancy simulate``
(:func:`~redundancy.simulation.simulate`) and the several-frame runs
(:func:`~redundancy.tasks.reach_frames`, :func:`~redundancy.tasks.follow_frames`), and
the viewer's drag-follow of a tree's frames
(:meth:`~redundancy.viewer.follow.FramesFollower.advance`).

One run, configuration k = 0, 1, ..., ``steps`` at time t_k = k dt [s]::

    (step first)  q_dot_k = step(t_k, q_k, q_dot_{k-1})     -- the command
    outcome = observe(k, t_k, q_k, q_dot_k)                 -- the goal source and recorder
    (else)        q_dot_k = step(t_k, q_k, q_dot_{k-1})
    q_{k+1} = integrate(q_k, q_dot_k, dt)                   -- the state update

``observe`` is the goal source and the recorder in one: it sets the reference the next
step reads (the servo's command, the trajectory's point, the tasks' targets), records
the configuration's series, and ends the run by returning an outcome (``ARRIVED``,
``STALLED`` when a :class:`Stall` says the error has stopped falling, or ``STOPPED`` for
a caller's own condition such as a tracking error). q_dot_{-1} is the
``qdot_prev`` the run is given (rest by default): the acceleration bound
abs(q_dot_k - q_dot_{k-1}) <= a_max dt is against it, inside the step (a law's
:meth:`~redundancy.control.base.Controller.limit_acceleration`, the solver's
:class:`~redundancy.tasks.AccelerationLimit`). With ``"rk4"`` the later stages of a step
are stepped against its first stage, q_dot_k, which is the step's q_dot (recorded, and
the next step's q_dot_prev).

The other stop conditions, in the order they are checked:

* a step that raises one of ``catch`` (default :class:`~redundancy.errors.NumericalError`),
  or whose q_dot is not finite, or faster than ``max_speed`` (the 2-norm of q_dot): ``FAILED``
  at k (reason ``ERROR``, ``NONFINITE`` or ``SPEED``);
* a plant that raises one of ``catch`` or returns a q that is not finite: ``FAILED`` at
  k (reason ``ERROR``);
* after the update, a ``checked`` joint at or past its limit (q is clamped to
  [lower, upper] whenever they are given): ``FAILED`` at k + 1 when ``stop_at_limit``
  (reason ``AT_LIMIT``);
* the last configuration (k = ``steps``) observed: ``MISSED`` (the time is up).

The compiled loops (:func:`~redundancy.control.reach_kernels.reach_plan` for a law's
compiled plan, :func:`~redundancy.simulation.kernels.integrate_line` for a fused law on a
line) are this loop with these hooks written in numba; the tests step the same laws
through both and compare trial by trial.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from ..checks import all_finite
from ..errors import InputError, NumericalError
from . import reach_kernels as RK

__all__ = [
    "ARRIVED",
    "AT_LIMIT",
    "ERROR",
    "FAILED",
    "INTEGRATORS",
    "MISSED",
    "NONE",
    "NONFINITE",
    "SPEED",
    "STALLED",
    "STOPPED",
    "LoopEnd",
    "Plant",
    "Stall",
    "run_loop",
]

# outcomes (the first three are the reaching benchmark's, control.reach_kernels.OUTCOMES)
ARRIVED = RK.ARRIVED
FAILED = RK.FAILED
MISSED = RK.MISSED
STOPPED = 3  # observe ended the run on a condition of its own
STALLED = 4  # observe found the error no longer falling (:class:`Stall`)

# why a run FAILED
NONE = 0
ERROR = 1  # the step raised one of ``catch`` (its message in LoopEnd.message)
NONFINITE = 2  # the step's q_dot is not finite
SPEED = 3  # |q_dot| > max_speed
AT_LIMIT = 4  # a checked joint reached or passed its limit

INTEGRATORS = ("euler", "rk4")

Step = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""step(t [s], q (n,), q_dot_prev (n,)) -> q_dot (n,) [rad/s or m/s]."""

Observe = Callable[[int, float, np.ndarray, "np.ndarray | None"], "int | None"]
"""observe(k, t [s], q (n,), q_dot (n,) or None when not stepped yet) -> an outcome, or None."""


class Plant(Protocol):
    """What the joints' motion comes from, when not the law's q_dot integrated exactly.

    The loop samples the law once per step dt at the plant's true q and hands it the
    law's q_dot; the plant returns the true q after dt (for example a robot in MuJoCo
    under computed torque: :class:`redundancy.physics.MujocoPlant`).
    """

    def start(self, q0: np.ndarray) -> None:
        """Put the plant at rest at q0 (n,)."""

    def advance(self, qdot: np.ndarray, dt: float) -> np.ndarray:
        """The true q (n,) after dt [s] under the commanded q_dot (n,)."""
        ...


class Stall:
    """The stall rule: a run has stalled when its error has not fallen by ``gain`` below
    its best for ``steps`` steps.

    ``observe`` hands it each configuration's error (:meth:`see`) and returns
    ``STALLED`` when it says so; it keeps the best configuration seen. A watch can span
    several runs (a follow that steps a few steps per frame): give :meth:`see` a step
    count that goes on across them, and :meth:`reset` it for a new goal.

    Args:
        steps: steps without progress before the run has stalled (>= 1).
        gain: the fall of the error that counts as progress [the error's unit, >= 0].
    """

    def __init__(self, steps: int, gain: float) -> None:
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise InputError(f"stall steps must be a whole number >= 1, got {steps!r}")
        if not (math.isfinite(gain) and gain >= 0):
            raise InputError(f"stall gain must be a finite number >= 0, got {gain!r}")
        self.steps, self.gain = steps, float(gain)
        self.reset()

    def reset(self) -> None:
        """Forget the errors seen (a new goal)."""
        self.best = math.inf
        self.best_step = 0
        self.best_q: np.ndarray | None = None

    def see(self, step: int, error: float, q: np.ndarray | None = None) -> bool:
        """Whether the run has stalled at ``step`` with this ``error``; an error below the
        best so far becomes the best (with its q (n,), copied), and one below it by more
        than ``gain`` is progress."""
        if error < self.best:
            if error < self.best - self.gain:
                self.best_step = step
            self.best = error
            self.best_q = None if q is None else np.array(q, dtype=float)
        return step - self.best_step >= self.steps


@dataclass(frozen=True, eq=False)
class LoopEnd:
    """How a run of :func:`run_loop` ended.

    Attributes:
        outcome: ``ARRIVED``, ``FAILED``, ``MISSED``, ``STALLED`` or ``STOPPED``.
        steps: the configuration index k the run ended at (k steps taken; k + 1
            configurations, the last one observed unless the run failed before it).
        q: (n,) the joint values at the end (clamped to the limits, if given).
        qdot: (n,) the last step's q_dot (q_dot_prev before any step).
        reason: why a ``FAILED`` run failed (``ERROR``, ``NONFINITE``, ``SPEED`` or
            ``AT_LIMIT``); ``NONE`` otherwise.
        message: the message of a caught error ("" otherwise).
    """

    outcome: int
    steps: int
    q: np.ndarray
    qdot: np.ndarray
    reason: int = NONE
    message: str = ""


def run_loop(
    q0: npt.ArrayLike,
    step: Step,
    observe: Observe,
    *,
    dt: float,
    steps: int,
    step_first: bool = False,
    step_at_end: bool = True,
    integrator: str | Plant = "euler",
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    checked: np.ndarray | None = None,
    stop_at_limit: bool = False,
    max_speed: float = math.inf,
    catch: tuple[type[Exception], ...] = (NumericalError,),
    qdot_prev: npt.ArrayLike | None = None,
    progress: Callable[[int], None] | None = None,
) -> LoopEnd:
    """Step ``step`` from q0 for up to ``steps`` steps of dt (see the module docstring).

    Args:
        q0: (n,) start joint values [rad or m] (copied).
        step: the law or solver (``Step``).
        observe: the goal source and recorder (``Observe``).
        dt: the step [s].
        steps: the most steps (configurations 0 .. steps).
        step_first: step before observing each configuration (a recorder that records
            q_dot with q), else after (a servo that stops on arrival before stepping).
        step_at_end: with ``step_first``, step at the last configuration too (else it
            is observed with q_dot None).
        integrator: ``"euler"`` (q + dt q_dot), ``"rk4"`` (classical Runge-Kutta on
            ``step``) or a :class:`Plant` (the true q after dt; started at q0).
        lower, upper: (n,) joint limits q is clamped to after every update (both or
            neither).
        checked: (n,) bool, the joints whose limits count for ``AT_LIMIT`` (default none).
        stop_at_limit: end the run ``FAILED`` when a checked joint reaches its limit.
        max_speed: the largest 2-norm of q_dot [rad/s] before the run fails.
        catch: the errors of a step that end the run ``FAILED`` (others propagate).
        qdot_prev: (n,) q_dot before the first step (default rest).
        progress: called with k after each update.

    Raises:
        InputError: an unknown integrator, dt not > 0, or steps < 0.
    """
    if isinstance(integrator, str) and integrator not in INTEGRATORS:
        raise InputError(f"unknown integration method {integrator!r}; valid: "
                         f"{', '.join(INTEGRATORS)}")  # fmt: skip
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"time step dt must be > 0, got {dt}")
    if steps < 0:
        raise InputError(f"steps must be >= 0, got {steps}")
    if (lower is None) != (upper is None):
        raise InputError("give both joint limits (lower and upper) or neither")
    q = np.array(q0, dtype=float).reshape(-1)
    n = q.shape[0]
    prev = np.zeros(n) if qdot_prev is None else np.array(qdot_prev, dtype=float).reshape(-1)
    lo = None if lower is None else np.ascontiguousarray(lower, dtype=float)
    hi = None if upper is None else np.ascontiguousarray(upper, dtype=float)
    chk = np.zeros(n, dtype=np.bool_) if checked is None else np.ascontiguousarray(checked)
    plant = None if isinstance(integrator, str) else integrator
    rk4 = integrator == "rk4"
    if plant is not None:
        plant.start(q.copy())

    def rate(t: float, x: np.ndarray, before: np.ndarray) -> tuple[np.ndarray | None, int, str]:
        try:
            out = np.ascontiguousarray(step(t, x, before), dtype=float)
        except catch as exc:
            return None, ERROR, str(exc)
        if out.shape != (n,):
            return None, ERROR, f"the step returned shape {out.shape}, not ({n},)"
        if not all_finite(out):
            return None, NONFINITE, ""
        if max_speed < math.inf and float(np.linalg.norm(out)) > max_speed:
            return None, SPEED, ""
        return out, NONE, ""

    def end(outcome: int, k: int, reason: int = NONE, message: str = "") -> LoopEnd:
        return LoopEnd(outcome, k, q, prev.copy(), reason, message)

    for k in range(steps + 1):
        t = k * dt
        qd: np.ndarray | None = None
        if step_first and (k < steps or step_at_end):
            qd, why, msg = rate(t, q, prev)
            if qd is None:
                return end(FAILED, k, why, msg)
        code = observe(k, t, q, qd)
        if code is not None:
            if qd is not None:
                prev = qd
            return end(code, k)
        if k == steps:
            if qd is not None:
                prev = qd
            return end(MISSED, k)
        if qd is None:
            qd, why, msg = rate(t, q, prev)
            if qd is None:
                return end(FAILED, k, why, msg)
        if plant is not None:
            try:
                x = np.array(plant.advance(qd, dt), dtype=float)
            except catch as exc:
                return end(FAILED, k, ERROR, str(exc))
            if not np.all(np.isfinite(x)):
                return end(FAILED, k, ERROR, "the plant's joint values are not finite")
        elif rk4:
            k2, why, msg = rate(t + 0.5 * dt, q + 0.5 * dt * qd, qd)
            if k2 is None:
                return end(FAILED, k, why, msg)
            k3, why, msg = rate(t + 0.5 * dt, q + 0.5 * dt * k2, qd)
            if k3 is None:
                return end(FAILED, k, why, msg)
            k4, why, msg = rate(t + dt, q + dt * k3, qd)
            if k4 is None:
                return end(FAILED, k, why, msg)
            x = q + (dt / 6.0) * (qd + 2 * k2 + 2 * k3 + k4)
        elif lo is not None and hi is not None:  # the servo's step, compiled
            x = q.copy()
            at_limit = RK.advance(x, qd, dt, lo, hi, chk) == RK.STEP_AT_LIMIT
        else:
            x = q + dt * qd
        prev = qd
        if (plant is not None or rk4) and lo is not None and hi is not None:
            at_limit = RK.clamp(x, lo, hi, chk)
        elif lo is None:
            at_limit = False
        q = x
        if at_limit and stop_at_limit:
            return end(FAILED, k + 1, AT_LIMIT)
        if progress is not None:
            progress(k)
    return end(MISSED, steps)  # pragma: no cover (the loop returns at k == steps)
