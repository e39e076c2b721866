"""The memory budget of one command: estimated before anything large is allocated.

Every entry point that allocates in proportion to a user's numbers (steps of a
simulation, cells of a map, variants of a design, trials of a benchmark)
estimates the bytes first and calls :func:`require_memory`, so that an
impossible request is refused with one line instead of being killed by the
operating system halfway through.
"""

from __future__ import annotations

import os

from .errors import InputError

__all__ = ["MEMORY_LIMIT", "TEXT_BYTES_FACTOR", "require_memory", "require_text_memory"]

# bytes in memory per byte of a CSV of numbers once read and parsed (the text,
# its lines, Python floats and lists): an upper estimate
TEXT_BYTES_FACTOR = 8

# the most one request may allocate for its results [bytes]; the machines this
# project runs on have 24 GiB shared by several processes
MEMORY_LIMIT = 4 * 2**30


def require_memory(nbytes: float, what: str, advice: str) -> None:
    """Refuse a request whose estimated memory exceeds :data:`MEMORY_LIMIT`.

    Args:
        nbytes: estimated bytes (a float, so that huge counts do not overflow).
        what: what would be allocated, e.g. ``"1000000 steps of 3 joints"``.
        advice: how to ask for less, e.g. ``"use a larger dt"``.

    Raises:
        InputError: naming the estimate, the limit and the advice.
    """
    if not nbytes <= MEMORY_LIMIT:  # also refuses NaN
        raise InputError(
            f"{what} would need {nbytes / 2**30:.3g} GiB, more than the limit of "
            f"{MEMORY_LIMIT / 2**30:.0f} GiB; {advice}"
        )


def require_text_memory(path: str | os.PathLike[str], what: str) -> None:
    """Refuse a text table whose parsing would exceed :data:`MEMORY_LIMIT`, by its size."""
    size = os.path.getsize(path)
    require_memory(TEXT_BYTES_FACTOR * float(size), f"reading {what} ({size} bytes)",
                   "give a smaller file")  # fmt: skip
