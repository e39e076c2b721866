"""The two kinds of term of a step: a task (a cost) and a limit (inequalities).

A :class:`Task` is an error e(q) (k,) and its Jacobian J(q) = de/dq (k, n). With a gain
alpha in (0, 1] (the fraction of the error removed in one step, as in mink and pink)
and a weight W (a scalar or k per-row costs), it adds to the step's QP the cost::

    1/2 |J q_dot + (alpha / dt) e|_W^2,    i.e.  H += J^T W J,  c += (alpha / dt) J^T W e.

A task that is not a least-squares residual (a criterion such as w) overrides
:meth:`Task.qp_terms`. A :class:`Limit` gives G (r, n) and h (r,) with G q_dot <= h.

To add your own, subclass in your code and give ``frames`` (the frame names you read
from the state), ``error`` and ``jacobian`` (for a task) or ``constraint`` (for a limit);
:func:`~redundancy.tasks.solve_ik` takes them like the built-in ones.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from .state import KinematicState

__all__ = ["BoxLimit", "Limit", "Task", "check_gain", "check_weight"]


def check_gain(gain: float, what: str) -> float:
    """A task gain alpha in (0, 1]."""
    if not isinstance(gain, int | float) or not (0 < gain <= 1):
        raise InputError(f"{what} gain must be a number in (0, 1], got {gain!r}")
    return float(gain)


def check_weight(weight: npt.ArrayLike, what: str) -> np.ndarray:
    """A weight >= 0: a scalar, or one cost per row (read-only array)."""
    w = np.array(weight, dtype=float)
    if w.ndim > 1 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError(f"{what} weight must be finite and >= 0 (a scalar or one per row), "
                         f"got {weight!r}")  # fmt: skip
    w.setflags(write=False)
    return w


_ONE = np.ones(())
_ONE.setflags(write=False)


class Task:
    """A least-squares term of a step: subclass and give ``error`` and ``jacobian``.

    A subclass sets (or inherits) three class or instance attributes: ``frames``, the
    frame names the task reads from the :class:`KinematicState`; ``gain``, alpha in
    (0, 1], the fraction of the error removed per step; and ``weight``, a scalar or (k,)
    costs of the error's rows.
    """

    frames: tuple[str, ...] = ()
    gain: float = 1.0
    weight: np.ndarray = _ONE

    _target_views: list[weakref.ref[np.ndarray]] | None = None

    def _bind_target(self, view: np.ndarray) -> None:
        """Write the target into ``view`` now and at every later target (an
        :class:`~redundancy.tasks.IKSolver`'s packed record; held weakly, so a solver that
        is gone is forgotten)."""
        views = [r for r in (self._target_views or []) if r() is not None]
        view[...] = np.reshape(getattr(self, "target"), view.shape)  # noqa: B009
        views.append(weakref.ref(view))
        self._target_views = views

    def __getstate__(self) -> dict[str, object]:
        """Pickled without the solvers' views (a copy is bound by its own solver)."""
        state = dict(self.__dict__)
        state.pop("_target_views", None)
        return state

    def _write_target(self, value: np.ndarray) -> None:
        """The new target into every bound view (see :meth:`_bind_target`)."""
        if not self._target_views:
            return
        live = []
        for r in self._target_views:
            v = r()
            if v is not None:
                v[...] = np.reshape(value, v.shape)
                live.append(r)
        self._target_views = live

    def error(self, state: KinematicState) -> np.ndarray:
        """The error e(q) (k,) that the task drives to zero."""
        raise NotImplementedError(f"{type(self).__name__} does not define error(state)")

    def jacobian(self, state: KinematicState) -> np.ndarray:
        """The error's Jacobian de/dq (k, n)."""
        raise NotImplementedError(f"{type(self).__name__} does not define jacobian(state)")

    def qp_terms(self, state: KinematicState, dt: float) -> tuple[np.ndarray | None, np.ndarray]:
        """The task's part of the QP's cost 1/2 x^T H x + c^T x: (H (n, n) or None, c (n,)).

        Raises:
            InputError: the error and Jacobian do not fit together, or a weight has the
                wrong length.
        """
        e = np.asarray(self.error(state), dtype=float).reshape(-1)
        J = np.asarray(self.jacobian(state), dtype=float)
        n = state.n
        if J.shape != (e.shape[0], n):
            raise InputError(f"{type(self).__name__}: the Jacobian has shape {J.shape}, "
                             f"expected ({e.shape[0]}, {n}) for an error of {e.shape[0]} rows")  # fmt: skip
        w = np.asarray(self.weight, dtype=float)
        if w.ndim == 1 and w.shape[0] != e.shape[0]:
            raise InputError(f"{type(self).__name__}: {w.shape[0]} weights for "
                             f"{e.shape[0]} error rows")  # fmt: skip
        WJ = (w.reshape(-1, 1) if w.ndim == 1 else w) * J
        H = J.T @ WJ
        c = (self.gain / dt) * (WJ.T @ e)
        return H, c

    def add_terms(self, state: KinematicState, dt: float, H: np.ndarray, c: np.ndarray) -> None:
        """Add the task's terms to the step's H (n, n) and c (n,) in place (by default
        from :meth:`qp_terms`; the built-in tasks do it compiled or without copies)."""
        Ht, ct = self.qp_terms(state, dt)
        if Ht is not None:
            H += Ht
        c += ct


class Limit:
    """Linear inequalities G q_dot <= h of a step: subclass and give ``constraint``."""

    frames: tuple[str, ...] = ()

    def constraint(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """G (r, n) and h (r,) with G q_dot <= h (r may be 0)."""
        raise NotImplementedError(f"{type(self).__name__} does not define constraint(state, dt)")


class BoxLimit(Limit):
    """A limit that bounds each joint rate alone: lo <= q_dot <= hi. Subclass and give
    ``bounds``; the solver intersects every box limit into the QP's bounds, and a joint
    whose bounds cross is reported by name."""

    def bounds(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """lo, hi (n,) [rad/s or m/s]; -inf, inf where a joint is free."""
        raise NotImplementedError(f"{type(self).__name__} does not define bounds(state, dt)")

    def constraint(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.bounds(state, dt)
        eye = np.eye(state.n)
        up, dn = np.isfinite(hi), np.isfinite(lo)
        return np.concatenate([eye[up], -eye[dn]]), np.concatenate([hi[up], -lo[dn]])


def positive(value: float, what: str) -> float:
    """A finite number > 0."""
    if not isinstance(value, int | float) or not math.isfinite(value) or not value > 0:
        raise InputError(f"{what} must be a finite number > 0, got {value!r}")
    return float(value)
