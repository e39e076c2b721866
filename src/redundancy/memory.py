"""The memory budget of one command: estimated before anything large is allocated.

Every entry point that allocates in proportion to a user's numbers (steps of a
simulation, cells of a map, variants of a design, trials of a benchmark, the rows
of a file) estimates the bytes first and calls :func:`require_memory`, so that an
impossible request is refused with one line instead of being killed by the
operating system halfway through.

The limit is :data:`MEMORY_LIMIT`, or ``$REDUNDANCY_MEMORY_LIMIT`` (bytes, e.g.
``512M`` or ``2G``) when set: a smaller budget on a smaller machine, or in tests
that check a peak at the budget's edge.

Tables of numbers in text (waypoint and result CSVs) are read row by row into a
flat float buffer (:func:`read_number_rows`), never as a Python float for every
cell; their estimate counts the file's fields first (:func:`count_fields`, one
pass of 1 MiB blocks) and charges :data:`TABLE_BYTES_PER_VALUE` for each, plus
what the reader's caller allocates from the table (:func:`require_table_memory`).
Each figure is checked against the peak resident memory of a fresh process that
reads such a file at the budget's edge (tests/test_hardening.py).
"""

from __future__ import annotations

import array
import os
import re
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from .errors import InputError

__all__ = [
    "MEMORY_LIMIT",
    "NPZ_BYTES_FACTOR",
    "TABLE_BYTES_PER_VALUE",
    "count_fields",
    "memory_limit",
    "read_number_rows",
    "require_memory",
    "require_table_memory",
    "table_estimate",
]

# the most one request may allocate for its results [bytes]; the machines this
# project runs on have 24 GiB shared by several processes
MEMORY_LIMIT = 4 * 2**30

# peak bytes per number of a text table read by read_number_rows: 8 for its double in
# the flat buffer, and the buffer's over-allocation (1/16) as it grows
TABLE_BYTES_PER_VALUE = 9.0
# and per line: the line the csv module holds while reading it, and slack
TABLE_BYTES_PER_ROW = 16.0
# the longest line is held whole while it is read, as text and as the csv module's list of
# field strings (about 60 bytes for a field of one digit and its comma): bytes per byte
LINE_BYTES_PER_BYTE = 64.0
# peak bytes per byte of series loaded from a .npz result (numpy reads each array in
# 16 MiB pieces into its final place; the checks add boolean masks): measured 1.05
NPZ_BYTES_FACTOR = 1.25
# what reading a file costs besides its arrays, whatever its size: the zip and csv
# readers' buffers, and for `view --result` the rendering of the curve of w (16 to 19 MB
# measured, the curve being drawn as an envelope of fixed size: viewer/plots.py)
FIXED_BYTES = 32 * 2**20

_SIZE = re.compile(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([kKmMgGtT]?)i?[bB]?\s*")
_UNITS = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def memory_limit() -> float:
    """The budget [bytes]: ``$REDUNDANCY_MEMORY_LIMIT`` if set, else :data:`MEMORY_LIMIT`.

    Raises:
        InputError: the variable is set to something that is not a size.
    """
    text = os.environ.get("REDUNDANCY_MEMORY_LIMIT")
    if text is None or not text.strip():
        return float(MEMORY_LIMIT)
    m = _SIZE.fullmatch(text)
    if m is None or float(m.group(1)) <= 0:
        raise InputError(
            f"REDUNDANCY_MEMORY_LIMIT must be a size in bytes > 0 such as 4G, 512M or "
            f"1000000, got {text!r}"
        )
    return float(m.group(1)) * _UNITS[m.group(2).lower()]


def require_memory(nbytes: float, what: str, advice: str) -> None:
    """Refuse a request whose estimated memory exceeds :func:`memory_limit`.

    Args:
        nbytes: estimated bytes (a float, so that huge counts do not overflow).
        what: what would be allocated, e.g. ``"1000000 steps of 3 joints"``.
        advice: how to ask for less, e.g. ``"use a larger dt"``.

    Raises:
        InputError: naming the estimate, the limit and the advice.
    """
    limit = memory_limit()
    if not nbytes <= limit:  # also refuses NaN
        raise InputError(
            f"{what} would need {nbytes / 2**30:.3g} GiB, more than the limit of "
            f"{limit / 2**30:.3g} GiB; {advice}"
        )


def count_fields(path: str | os.PathLike[str]) -> tuple[int, int, int]:
    """(fields, lines, longest line in bytes) of a comma-separated text file, counted in
    1 MiB blocks: upper bounds of what a table reader finds there (a quoted comma counts
    too; ``\\r`` and ``\\n`` each end a line)."""
    commas = lines = longest = 0
    run = 0  # bytes since the last line end
    with open(path, "rb") as fh:
        while block := fh.read(2**20):
            commas += block.count(b",")
            b = np.frombuffer(block, dtype=np.uint8)
            ends = np.flatnonzero((b == 10) | (b == 13))
            if ends.size == 0:
                run += len(block)
                continue
            lines += int(ends.size)
            gaps = np.diff(ends) - 1
            longest = max(longest, run + int(ends[0]), int(gaps.max(initial=0)))
            run = len(block) - 1 - int(ends[-1])
    if run:
        lines += 1  # a last line without its end
        longest = max(longest, run)
    return commas + lines, lines, longest


def table_estimate(
    path: str | os.PathLike[str], *, per_value: float = 0.0, per_row: float = 0.0
) -> tuple[float, int, int]:
    """(peak bytes, fields, lines) of reading the text table at ``path`` with
    :func:`read_number_rows`, by its fields, lines and longest line (:func:`count_fields`).

    Args:
        per_value, per_row: what the caller allocates besides the reader's buffer, in bytes
            per number and per row of the file (its copies of the columns, its checks'
            temporaries), at the moment of its peak.
    """
    fields, lines, longest = count_fields(path)
    need = ((TABLE_BYTES_PER_VALUE + per_value) * fields
            + (TABLE_BYTES_PER_ROW + per_row) * lines
            + LINE_BYTES_PER_BYTE * longest + FIXED_BYTES)  # fmt: skip
    return need, fields, lines


def require_table_memory(
    path: str | os.PathLike[str], what: str, *, per_value: float = 0.0, per_row: float = 0.0
) -> None:
    """Refuse a text table whose reading would exceed :func:`memory_limit`, by
    :func:`table_estimate` (same arguments)."""
    need, fields, lines = table_estimate(path, per_value=per_value, per_row=per_row)
    require_memory(need, f"reading {what} ({fields} fields on {lines} lines)",
                   "give a smaller file")  # fmt: skip


def read_number_rows(
    rows: Iterable[Sequence[str]],
    width: int,
    convert: Callable[[Sequence[str], int], Sequence[float]],
    *,
    first_line: int = 1,
    on_width: Callable[[int, int], Exception] | None = None,
) -> np.ndarray:
    """The numbers of a table's rows as a (K, width) float array, without a Python float
    per cell: each row is converted and appended to one flat buffer of doubles.

    Args:
        rows: the fields row by row, as ``csv.reader`` gives them from an open file
            (so that the text is never held whole). Empty rows are skipped.
        width: the fields every row must have.
        convert: ``convert(row, line)`` gives the row's numbers (raising the caller's
            error for a field that is not a number).
        first_line: the line number of the first row (for the errors).
        on_width: ``on_width(line, fields)`` gives the error for a row of another width
            (default: an InputError naming the line).
    """
    buf = array.array("d")
    for k, row in enumerate(rows):
        if not row:
            continue
        if len(row) != width:
            line = first_line + k
            if on_width is not None:
                raise on_width(line, len(row))
            raise InputError(f"line {line} has {len(row)} fields, need {width}")
        buf.extend(convert(row, first_line + k))
    if not buf:
        return np.empty((0, width))
    return np.frombuffer(buf, dtype=float).reshape(-1, width)
