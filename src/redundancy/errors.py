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
    "ShapeError",
    "SimulationError",
    "WorkspaceError",
]


class RedundancyError(Exception):
    """Base class of every error raised by ``redundancy``."""


class ModelError(RedundancyError):
    """A robot model is unknown or its definition is inconsistent."""


class InputError(RedundancyError, ValueError):
    """A numeric input has the wrong shape, is not finite, or is out of range."""


class ShapeError(InputError):
    """An array given to a step has the wrong length or shape for the law's robot.

    Raised by the compiled fast path, where a message cannot be formatted: the
    arguments are ``(what, got, expected)`` and the message is made from them.
    """

    def __str__(self) -> str:
        if len(self.args) == 3:
            what, got, expected = self.args
            return f"step: {what}: {got} given, {expected} expected"
        return super().__str__()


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
