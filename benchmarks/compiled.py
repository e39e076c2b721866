"""Our step called from a numba loop: the compiled work without Python's dispatch."""

from __future__ import annotations

import numba as nb
import numpy as np

from redundancy.control.plan import CompiledPlan, plan_step


# not cached: numba would key the cached loop on this file alone and keep running the old
# step inlined in it after the package's kernels change (compiling it takes about a second)
@nb.njit(nogil=True)
def _loop(q, pose, v6, fb, ib, sc, law, qdot, number):  # type: ignore[no-untyped-def]
    for _ in range(number):
        plan_step(q, pose, v6, fb, ib, sc, law, qdot)


def step_loop(
    plan: CompiledPlan, q: np.ndarray, pose: np.ndarray, v6: np.ndarray, number: int
) -> np.ndarray:
    """Step ``plan`` ``number`` times at the same input inside one compiled loop; q_dot."""
    qdot = np.empty(plan.n)
    _loop(q, pose, v6, plan.floats, plan.ints, plan.scratch, plan.law, qdot, number)
    return qdot
