"""A controller benchmark on random reaching tasks (Haviland & Corke's protocol)."""

from .protocol import (
    BEST,
    LAWS,
    PROTOCOL,
    Protocol,
    benchmark_robot,
    sample_trials,
    sampling_bounds,
)
from .report import ControllerStats, ReachingResult, reaching_benchmark

__all__ = [
    "BEST",
    "LAWS",
    "PROTOCOL",
    "ControllerStats",
    "Protocol",
    "ReachingResult",
    "benchmark_robot",
    "reaching_benchmark",
    "sample_trials",
    "sampling_bounds",
]
