"""w and its gradient of TIAGo dual's two hands alone: the kernels side by side (issue 23).

The stack of the reaching law ``tasks-two-hands-manipulability`` (both hands' poses: 12
rows, 15 joints, a prismatic torso lift shared), at the states that ``tasks-two-hands``
passes through on the first trials of seed 0 (:func:`.two_hands_step.trial_states`).
Each kernel of :mod:`redundancy.kinematics.tree_kernels` runs over all of the states
inside one compiled loop (no Python between calls), so the time per call is the
kernel's own. Times are thread CPU time (``time.thread_time``), the kernels interleaved
within each of 15 rounds and the median round taken, so the ratios are measured side by
side in one run:

* ``stack_w_gradient_branched``: the kernel the step used before (Woodbury over the
  trunk, each frame's gradient by :func:`redundancy.kinematics.kernels.contract_hessian`);
* ``stack_w_gradient_woodbury``: the step's kernel now (d log w/dq, as the step asks);
* ``stack_w_gradient_cholesky``: one 12 x 12 factor, the general fallback;
* ``stack_w_gradient_dense``: the SVD-capable dense kernel.

Run it with ``python -m benchmarks.stack_gradient``.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numba as nb
import numpy as np


@nb.njit(cache=False, nogil=True)
def _loop_log(kernel: Any, Js: Any, fj: Any, parent: Any, types: Any, slot: Any, comp: Any,
              grad: Any) -> float:  # fmt: skip
    acc = 0.0
    for s in range(Js.shape[0]):
        acc += kernel(Js[s], fj, parent, types, slot, comp, grad, True)
    return acc


@nb.njit(cache=False, nogil=True)
def _loop(kernel: Any, Js: Any, fj: Any, parent: Any, types: Any, slot: Any, comp: Any,
          grad: Any) -> float:  # fmt: skip
    acc = 0.0
    for s in range(Js.shape[0]):
        acc += kernel(Js[s], fj, parent, types, slot, comp, grad)
    return acc


def bench_stack_gradient(rounds: int = 15) -> dict[str, float]:
    """Time per call [s] of each kernel at the states, and the ratio branched / woodbury."""
    from redundancy.kinematics import tree as KT
    from redundancy.kinematics import tree_kernels as TK
    from redundancy.reaching.protocol import PROTOCOL
    from redundancy.reaching.two_hands import make_two_hand_law, two_hand_robot

    from .two_hands_step import TRIALS, trial_states

    robot = two_hand_robot("tiago_dual")
    states = trial_states(make_two_hand_law("tasks-two-hands", robot, PROTOCOL.dt), robot,
                          TRIALS)  # fmt: skip
    hands = list(robot.tips)
    st = KT.parse_stack(robot, hands)
    t = robot.tree
    Js = np.ascontiguousarray(
        np.stack([KT.frame_jacobians(robot, q, list(st.names))[1] for q, _, _ in states])
    )
    args = (Js, t.fjoint[st.sel], t.parent, t.types, st.slot, st.comp, np.empty(robot.n))
    runs = {
        "branched": (_loop, TK.stack_w_gradient_branched),
        "woodbury": (_loop_log, TK.stack_w_gradient_woodbury),
        "cholesky": (_loop_log, TK.stack_w_gradient_cholesky),
        "dense": (_loop, TK.stack_w_gradient_dense),
    }
    for loop, kernel in runs.values():
        loop(kernel, *args)  # compile
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, (loop, kernel) in runs.items():
            t0 = time.thread_time()
            for _ in range(20):
                loop(kernel, *args)
            times[name].append((time.thread_time() - t0) / (20 * len(states)))
    out = {name: statistics.median(v) for name, v in times.items()}
    out["branched_vs_woodbury"] = out["branched"] / out["woodbury"]
    out["states"] = float(len(states))
    return out


def main() -> None:
    res = bench_stack_gradient()
    states = int(res.pop("states"))
    ratio = res.pop("branched_vs_woodbury")
    print(f"  stack w gradient, tiago_dual two hands, {states} states (thread time, median of 15)")
    for name, sec in res.items():
        print(f"  {name:<10} {1e6 * sec:7.3f} us")
    print(f"  branched / woodbury {ratio:6.2f}x")


if __name__ == "__main__":
    main()
