"""Compiled checks of input arrays, for the boundary checks of :mod:`redundancy.robot`."""

from __future__ import annotations

import math

import numba as nb

__all__ = ["all_finite"]


@nb.njit(cache=True, nogil=True, fastmath=False)
def all_finite(x):  # type: ignore[no-untyped-def]
    """Whether every element of a 1-D array is finite (cheaper than numpy for small arrays)."""
    for i in range(x.shape[0]):  # noqa: SIM110 (numba has no generator all())
        if not math.isfinite(x[i]):
            return False
    return True
