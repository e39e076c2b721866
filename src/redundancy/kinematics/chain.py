"""The compact array form of a robot that the compiled kernels read."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

__all__ = ["PRISMATIC", "REVOLUTE", "Chain"]

REVOLUTE = 0
PRISMATIC = 1


@dataclass(frozen=True, eq=False)
class Chain:
    """Contiguous float64/int64 arrays describing a serial chain and its task.

    Attributes:
        parents: (n + 1, 4, 4); ``parents[i]`` is joint i's origin (the base
            folded into joint 0) and ``parents[n]`` is the tool transform.
        axes: (n, 3) unit joint axes in the joint frames.
        types: (n,) ``REVOLUTE`` (0) or ``PRISMATIC`` (1).
        rows: (m,) indices of the task's rows in the 6-row Jacobian.
        scratch: a namespace private to the calling thread, where callers of
            the kernels keep buffers they reuse for this chain.
    """

    parents: np.ndarray
    axes: np.ndarray
    types: np.ndarray
    rows: np.ndarray
    scratch: threading.local = field(
        default_factory=threading.local, init=False, repr=False, compare=False
    )

    def __reduce__(self) -> tuple[type[Chain], tuple[np.ndarray, ...]]:
        # the per-thread scratch stays behind (it cannot be pickled, nor should it travel)
        return (Chain, (self.parents, self.axes, self.types, self.rows))

    @property
    def n(self) -> int:
        return int(self.axes.shape[0])

    @property
    def m(self) -> int:
        return int(self.rows.shape[0])

    @classmethod
    def from_arrays(
        cls,
        parents: npt.ArrayLike,
        axes: npt.ArrayLike,
        revolute: npt.ArrayLike,
        rows: npt.ArrayLike,
    ) -> Chain:
        """A chain of read-only copies: ``parents`` (n + 1, 4, 4) with the base folded into
        joint 0 and the tool last, ``axes`` (n, 3), ``revolute`` (n,) bool, task ``rows`` (m,)."""
        P = np.array(parents, dtype=float)
        A = np.ascontiguousarray(axes, dtype=float)
        types = np.where(np.asarray(revolute, dtype=bool), REVOLUTE, PRISMATIC).astype(np.int64)
        R = np.array(rows, dtype=np.int64)
        for a in (P, A, types, R):
            a.setflags(write=False)
        return cls(parents=P, axes=A, types=types, rows=R)
