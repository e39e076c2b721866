"""The library's exceptions.

Every error that ``redundancy`` raises on purpose derives from
:class:`RedundancyError`, so callers can catch one type. The command line turns
these into a one-line message and a non-zero exit status.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "InputError",
    "ModelError",
    "NumericalError",
    "RedundancyError",
    "SimulationError",
    "WorkspaceError",
]


class RedundancyError(Exception):
    """Base class of every error raised by ``redundancy``."""


class ModelError(RedundancyError):
    """A robot model is unknown or its definition is inconsistent."""


class InputError(RedundancyError, ValueError):
    """A numeric input has the wrong shape, is not finite, or is out of range."""


class WorkspaceError(RedundancyError):
    """A requested end-effector position or pose cannot be reached."""


class NumericalError(RedundancyError):
    """A computation produced NaN or infinity (e.g. a criterion returned NaN)."""


class SimulationError(RedundancyError):
    """A simulation stopped early; ``result`` holds the run up to that point.

    Attributes:
        t: simulated time [s] at which the run stopped.
        result: the :class:`~redundancy.simulation.Result` recorded until then.
    """

    def __init__(self, message: str, *, t: float, result: Any) -> None:
        super().__init__(message)
        self.t = t
        self.result = result
