"""Numbers typed by users: the one strict reader of number text.

Every number the package reads from text (command-line options, CSV files, a
URDF's joint limits) goes through :func:`parse_number` or :func:`parse_whole`.
Python's ``float()`` and ``int()`` are lenient in ways that read a typing slip
as another value: ``float("1_0")`` is 10, ``float("\\uff11")`` (a full-width
one) is 1, as are the digits of every other script. Here a number is

* ``[+-]? (digits [. digits?] | . digits) ([eE] [+-]? digits)?`` with ASCII
  digits ``0-9`` only (:data:`NUMBER_PATTERN`), or
* ``inf``, ``infinity`` or ``nan`` (any case, with a sign), only where the
  caller asks for them (``finite=False``); elsewhere they are refused here with
  the same message the finite check would give,

with ASCII blanks around it allowed. A finite number whose value overflows
(``1e999``) is refused where finite numbers are asked for.

Whole numbers (:func:`parse_whole`) are ``[+-]? digits``: no point, no exponent,
no underscores.
"""

from __future__ import annotations

import math
import re
import unicodedata
from collections.abc import Iterable, Sequence

import numpy as np

from .errors import InputError

__all__ = [
    "NUMBER_PATTERN",
    "NUMBER_SYNTAX",
    "WHOLE_PATTERN",
    "parse_number",
    "parse_numbers",
    "parse_row",
    "parse_table",
    "parse_whole",
]

#: what a number may look like (ASCII digits; the exponent's digits are required)
NUMBER_PATTERN = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: what a whole number may look like
WHOLE_PATTERN = re.compile(r"[+-]?[0-9]+")
#: the words that name the non-finite values, with ``finite=False``
_NON_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
#: a row of plain decimal fields: only the characters of NUMBER_PATTERN, commas and
#: blanks (no letter but e, no underscore, nothing outside ASCII), where float() reads
#: exactly NUMBER_PATTERN (see parse_table)
_PLAIN_ROW = re.compile(r"[0-9eE+\-., \t\r\n]*")
#: the blanks allowed around a number (ASCII only: no other space character)
_BLANKS = " \t\r\n"
#: what separates the numbers of a list: commas and ASCII blanks
_SEPARATORS = re.compile(r"[, \t\r\n]+")

#: the syntax, as said in error messages
NUMBER_SYNTAX = (
    "numbers are ASCII digits with an optional sign, decimal point and exponent, "
    "e.g. 2, -0.5, 1.5e-3"
)
WHOLE_SYNTAX = "whole numbers are ASCII digits with an optional sign, e.g. 12"


def _shown(text: str) -> str:
    """``text`` in quotes (cut short when long)."""
    return repr(text) if len(text) <= 40 else repr(text[:37]) + "..."


def _why(text: str) -> str:
    """What in ``text`` is not allowed, in parentheses: its first character outside
    printable ASCII, by name, or its underscores; or nothing."""
    odd = next((c for c in text if not (" " <= c <= "~")), None)
    if odd is not None:
        name = unicodedata.name(odd, "")
        return f" (it holds U+{ord(odd):04X}{' ' + name if name else ''})"
    if "_" in text:
        return " (underscores do not group digits here)"
    return ""


def _error(what: str, message: str) -> InputError:
    """The error ``what: message`` (just ``message`` when ``what`` is empty)."""
    return InputError(f"{what}: {message}" if what else message)


def parse_number(text: str, what: str, *, finite: bool = True) -> float:
    """The number written ``text``, by the strict rule of this module.

    Args:
        text: the token, with or without ASCII blanks around it.
        what: names the value in the error (e.g. ``"--dt"``, ``"waypoints.csv line 3"``).
        finite: refuse ``inf``, ``nan`` and values that overflow (the default); with
            False they are read (``inf``, ``-inf``, ``nan`` in any case).

    Raises:
        InputError: ``text`` is not a number, or (``finite``) not a finite one. The
            message names the token and says what is valid.
    """
    if not isinstance(text, str):
        raise _error(what, f"expected a number as text, got {type(text).__name__}")
    token = text.strip(_BLANKS)
    if NUMBER_PATTERN.fullmatch(token):
        value = float(token)
        if finite and not math.isfinite(value):
            raise _error(
                what, f"{_shown(text)} is too large (beyond 1.8e308); give a finite number"
            )
        return value
    if _NON_FINITE.fullmatch(token):
        if finite:
            raise _error(what, f"expected a finite number, got {_shown(text)}")
        return float(token)
    if not token:
        raise _error(what, f"expected a number, got an empty value; {NUMBER_SYNTAX}")
    raise _error(what, f"{_shown(text)} is not a number{_why(text)}; {NUMBER_SYNTAX}")


def parse_whole(text: str, what: str, *, low: int = 0, high: int = 2**63 - 1) -> int:
    """The whole number written ``text`` (``[+-]? digits``, ASCII), from ``low`` to ``high``.

    Raises:
        InputError: ``text`` is not a whole number or lies outside ``[low, high]``.
    """
    if not isinstance(text, str):
        raise _error(what, f"expected a whole number as text, got {type(text).__name__}")
    token = text.strip(_BLANKS)
    if not WHOLE_PATTERN.fullmatch(token):
        if not token:
            raise _error(what, "expected a whole number, got an empty value")
        raise _error(what, f"{_shown(text)} is not a whole number{_why(text)}; {WHOLE_SYNTAX}")
    sign = -1 if token[0] == "-" else 1
    digits = token.lstrip("+-").lstrip("0") or "0"
    # int() refuses more than 4300 digits; such a number is out of any range here anyway
    value = sign * int(digits) if len(digits) <= 40 else sign * (2**200)
    if not low <= value <= high:
        raise _error(what, f"expected a whole number from {low} to {high}, got {_shown(token)}")
    return value


def parse_numbers(text: str, what: str, *, finite: bool = True) -> list[float]:
    """Numbers separated by commas or ASCII blanks (``"0.1, -2 3e-1"``), each by
    :func:`parse_number`; an empty list for blank text.

    Raises:
        InputError: a token that is not a number (named, with its place in the list).
    """
    parts = [p for p in _SEPARATORS.split(text) if p]
    out = []
    for k, part in enumerate(parts, start=1):
        place = f"value {k} of {len(parts)}"
        label = (f"{what} ({place})" if what else place) if len(parts) > 1 else what
        out.append(parse_number(part, label, finite=finite))
    return out


def parse_row(
    row: Sequence[str],
    what: str,
    *,
    line: int,
    columns: Sequence[str] | None = None,
    finite: bool = True,
) -> list[float]:
    """The numbers of one CSV row, each field by the rule of :func:`parse_number`.

    A row that holds only digits, signs, points, ``e``, commas and blanks is read by
    ``float()``, which reads exactly :data:`NUMBER_PATTERN` on such text (no
    underscores, no other script's digits can be there); any other row is read field
    by field by :func:`parse_number`. So every field obeys the same rule, at the speed
    of ``float()`` for plain files.

    Args:
        row: the fields (as ``csv.reader`` gives them).
        what: names the file in errors.
        line: the row's line number in the file (for the errors).
        columns: the column names (for the errors).
        finite: refuse inf, nan and overflow (see :func:`parse_number`).

    Raises:
        InputError: a field that is not a number, naming the line, the column and the
            token, and saying what is valid.
    """
    if _PLAIN_ROW.fullmatch(",".join(row)):
        try:
            values = [float(field) for field in row]
        except ValueError:
            pass  # parse_number below names the field
        else:
            if not finite or all(map(math.isfinite, values)):
                return values
    out = []
    for c, field in enumerate(row):
        name = columns[c] if columns is not None and c < len(columns) else f"{c + 1}"
        out.append(parse_number(field, f"{what} line {line}, column {name}".strip(), finite=finite))
    return out


def parse_table(
    rows: Iterable[Sequence[str]],
    what: str,
    *,
    first_line: int = 1,
    columns: Sequence[str] | None = None,
    finite: bool = True,
) -> np.ndarray:
    """The numbers of a CSV table's rows, each row by :func:`parse_row`; a (K, width)
    float array. Empty rows (blank lines) are skipped.

    Args:
        rows: the fields, row by row (as ``csv.reader`` gives them).
        what: names the file in errors.
        first_line: the line number of the first row in the file (for the errors).
        columns: the header: every row must have one field per column (named in the
            errors). Without it, every row must be as long as the first.
        finite: refuse inf, nan and overflow (see :func:`parse_number`).

    Raises:
        InputError: a field that is not a number (see :func:`parse_row`), or a row of
            the wrong length.
    """
    out: list[list[float]] = []
    width = len(columns) if columns is not None else None
    for k, row in enumerate(rows):
        if not row:
            continue
        line = first_line + k
        if width is None:
            width = len(row)
        if len(row) != width:
            need = f"the header has {width} ({','.join(columns)})" if columns else f"{width}"
            raise InputError(f"{what} line {line} has {len(row)} fields; {need}".strip())
        out.append(parse_row(row, what, line=line, columns=columns, finite=finite))
    return np.array(out, dtype=float).reshape(len(out), width or 0)
