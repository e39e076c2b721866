"""A small terminal progress bar for long runs (written to stderr only on a terminal)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Call with a fraction in [0, 1]; redraws at most 10 times a second.

    Silent when the stream is not a terminal, unless ``force`` is set.
    """

    def __init__(
        self, label: str, *, stream: TextIO | None = None, force: bool = False, width: int = 30
    ) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = force or self.stream.isatty()
        self.width = width
        self._last = 0.0
        self._start = time.monotonic()

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if fraction < 1.0 and now - self._last < 0.1:
            return
        self._last = now
        f = min(max(fraction, 0.0), 1.0)
        filled = round(f * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {100 * f:5.1f}% {now - self._start:6.1f} s")
        if f >= 1.0:
            self.stream.write("\n")
        self.stream.flush()
