"""One number of the paper beside the value computed here."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Comparison"]


@dataclass(frozen=True)
class Comparison:
    """One number of the paper beside the value computed here.

    ``tolerance`` is the half-width of the paper's last printed digit unless a
    note says otherwise; ``agrees`` is whether the two are that close.
    """

    experiment: str
    quantity: str
    paper: float
    computed: float
    tolerance: float
    unit: str = ""
    note: str = ""
    known_discrepancy: bool = False

    @property
    def agrees(self) -> bool:
        return math.isfinite(self.computed) and abs(self.computed - self.paper) <= self.tolerance

    @property
    def verdict(self) -> str:
        if self.agrees:
            return "yes"
        return "no (known, see note)" if self.known_discrepancy else "NO"
