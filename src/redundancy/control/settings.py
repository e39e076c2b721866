"""The servo's settings of :func:`~redundancy.control.reach.reach`, in a module of their own.

:class:`~redundancy.control.base.Controller` takes them in ``prepare`` and
:mod:`redundancy.control.reach` steps laws with them: both import this module, so that
neither imports the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["LIMIT_CHECKS", "ReachSettings"]

LIMIT_CHECKS = ("all", "published")


@dataclass(frozen=True)
class ReachSettings:
    """The servo's numbers (defaults: Haviland & Corke 2020's reaching protocol).

    Attributes:
        gain: servo gain on the pose error [1/s].
        threshold: arrival when sum |e| falls below this [m + rad].
        dt: Euler step [s].
        max_steps: steps before the run counts as missed.
        limit_check: ``"all"`` joints' limits count for failure, or ``"published"``:
            joints 1 to n - 2 only, as the original benchmark code checks them.
        stop_at_limit: end the run as failed when a checked joint reaches its limit
            (else clamp and go on).
        acceleration_limits: a_max (n,) [rad/s^2 or m/s^2] of the bound |q_dot -
            q_dot_prev| <= a_max dt on every step of the law
            (:meth:`~redundancy.control.base.Controller.limit_acceleration`), inf for a
            joint without one; None (the default, and the reaching protocol's): no bound.
    """

    gain: float = 1.0
    threshold: float = 0.17
    dt: float = 0.05
    max_steps: int = 101
    limit_check: str = "all"
    stop_at_limit: bool = True
    acceleration_limits: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        acc: object = self.acceleration_limits
        if acc is not None:
            try:
                a = tuple(float(x) for x in np.asarray(acc, dtype=float).reshape(-1))
            except (TypeError, ValueError):
                a = (math.nan,)
            if not a or any(not x > 0 for x in a):
                raise InputError(
                    f"reach acceleration limits must be numbers > 0 (inf for none) "
                    f"[rad/s^2 or m/s^2], got {acc!r}"
                )
            object.__setattr__(self, "acceleration_limits", a)
        for name in ("gain", "threshold", "dt"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"reach {name} must be a positive number, got {v!r}")
        steps: object = self.max_steps
        if isinstance(steps, np.integer):  # a count read from an array is a count too
            steps = int(steps)
            object.__setattr__(self, "max_steps", steps)
        if isinstance(steps, bool) or not isinstance(steps, int):
            steps = -1
        if not 0 <= steps <= 10_000_000:
            raise InputError(
                f"reach max_steps must be an integer in 0..1e7, got {self.max_steps!r}"
            )
        if self.limit_check not in LIMIT_CHECKS:
            raise InputError(
                f"limit check {self.limit_check!r} is not one of {', '.join(LIMIT_CHECKS)}"
            )

    def checked(self, n: int) -> np.ndarray:
        """(n,) bool: the joints whose limits count."""
        out = np.ones(n, dtype=np.bool_)
        if self.limit_check == "published":
            out[max(n - 2, 0) :] = False
        return out
