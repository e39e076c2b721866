"""The library's exceptions.

Every error that ``redundancy`` raises on purpose derives from
:class:`RedundancyError`, so callers can catch one type. The command line turns
these into a one-line message and a non-zero exit status.
"""

from __future__ import annotations

__all__ = ["InputError", "ModelError", "RedundancyError", "WorkspaceError"]


class RedundancyError(Exception):
    """Base class of every error raised by ``redundancy``."""


class ModelError(RedundancyError):
    """A robot model is unknown or its definition is inconsistent."""


class InputError(RedundancyError, ValueError):
    """A numeric input has the wrong shape, is not finite, or is out of range."""


class WorkspaceError(RedundancyError):
    """A requested end-effector position or pose cannot be reached."""
