"""Seeds of the library's random draws, checked where a caller hands them in.

Every function that draws at random (sampled workspace maps, self-motion
starting postures, benchmark trials) takes a ``seed`` and makes its generator
with :func:`generator`, so a bad seed is an :class:`~redundancy.errors.InputError`
naming it, not NumPy's ``ValueError``, and the same seed always gives the same
draws.
"""

from __future__ import annotations

import numbers

import numpy as np

from .errors import InputError

__all__ = ["check_seed", "generator"]


def check_seed(seed: object, what: str = "seed") -> int:
    """``seed`` as an int, or an InputError unless it is a whole number >= 0."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or int(seed) < 0:
        raise InputError(f"{what} must be a whole number >= 0, got {seed!r}")
    return int(seed)


def generator(seed: object, *stream: int) -> np.random.Generator:
    """NumPy's generator for ``seed`` (checked), on sub-stream ``stream`` if given."""
    s = check_seed(seed)
    return np.random.default_rng([s, *stream] if stream else s)
