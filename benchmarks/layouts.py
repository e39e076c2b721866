"""The record layouts' kernels against an older source tree, side by side (issue 21).

Issue 21 moved the offsets of the dynamics, tree and lookahead kernels' records into layout
declarations (:mod:`redundancy.dynamics.blocked`, :mod:`redundancy.dynamics.kernels`,
:mod:`redundancy.kinematics.tree_kernels`): numba sees the generated offsets as
compile-time constants, so the compiled code should be as fast as with spelled numbers.
This checks it. ``python -m benchmarks.layouts --before DIR``, DIR a source tree from
before the change (with ``src/``), times in subprocesses, round by round in turn (now,
then, now, ...), so that the machine's load changes hit both alike:

- ``mass_matrix_batch_1thread/panda``: M(q) of 4,096 configurations on one thread (the
  blocked kernel: packed joint rows, work rows);
- ``mass_matrix/panda``, ``dynamic_w_gradient/panda``: M(q) and w_d with its gradient at
  one configuration (the spatial-inertia record);
- ``tree_mass_matrix/tiago_dual``: M(q) and g(q) of TIAGo dual's tree (the tree CRBA's
  composite record);
- ``lookahead_step/panda``: one qp-lookahead step (its path's w read from the step's info).

Each is the median over rounds of a subprocess's median CPU time per call
(:func:`.timing.median_seconds`, ``time.thread_time``). The ratios ``<work>_vs_before``
are now / then: 1 is the same speed, above 1 slower. ``--json`` prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from typing import Any

#: the timings, run with one source tree's package (prints one JSON object)
SCRIPT = """
import json, sys
import numpy as np
import redundancy as rd
from redundancy.control.registry import make_controller
from redundancy.dynamics import dynamic_manipulability_and_gradient, mass_matrix
from redundancy.dynamics.tree import tree_mass_matrix_and_gravity
from redundancy.models import example_urdf, load_urdf
sys.path.insert(0, {bench!r})
from timing import median_seconds

scale = {scale}
out = {{}}
panda = rd.get_model("panda")
rng = np.random.default_rng(0)
Q = rng.uniform(panda.lower, panda.upper, size=(4096, 7))
M = np.empty((4096, 7, 7))
q = Q[0].copy()
out["mass_matrix_batch_1thread/panda"] = median_seconds(
    lambda: mass_matrix(panda, Q, out=M, threads=1), number=max(2, int(20 * scale)))
out["mass_matrix/panda"] = median_seconds(lambda: mass_matrix(panda, q),
                                          number=max(200, int(20000 * scale)))
out["dynamic_w_gradient/panda"] = median_seconds(
    lambda: dynamic_manipulability_and_gradient(panda, q), number=max(100, int(5000 * scale)))
tiago = load_urdf(example_urdf("tiago_description/robots/tiago_dual.urdf"), collision=False)
qt = np.clip(np.zeros(tiago.n), np.nan_to_num(tiago.lower), np.nan_to_num(tiago.upper))
out["tree_mass_matrix/tiago_dual"] = median_seconds(
    lambda: tree_mass_matrix_and_gravity(tiago, qt), number=max(20, int(1000 * scale)))
law = make_controller("qp-lookahead", panda)
pose = rd.tool_pose(panda, q).copy()
pose[:3, 3] += 0.05
v = np.zeros(6)
out["lookahead_step/panda"] = median_seconds(lambda: law.step(q, pose, v),
                                             number=max(50, int(2000 * scale)))
print(json.dumps(out))
"""


def _run(src: str, scale: float) -> dict[str, float]:
    """One subprocess's timings with the package of ``src``/src [s per call]."""
    env = dict(os.environ, PYTHONPATH=os.path.join(src, "src"))
    bench = os.path.dirname(os.path.abspath(__file__))
    code = SCRIPT.format(bench=bench, scale=scale)
    proc = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                          capture_output=True, text=True)  # fmt: skip
    result: dict[str, float] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def compare(now: str, before: str, rounds: int, scale: float) -> dict[str, Any]:
    """Median timings of both trees over ``rounds`` interleaved rounds, and now / then."""
    _run(now, 0.01), _run(before, 0.01)  # compile into both trees' caches first
    runs: dict[str, list[dict[str, float]]] = {"now": [], "before": []}
    for _ in range(rounds):
        runs["now"].append(_run(now, scale))
        runs["before"].append(_run(before, scale))
    med = {
        side: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for side, rs in runs.items()
    }
    ratios = {f"{k.split('/')[0]}_vs_before": med["now"][k] / med["before"][k] for k in med["now"]}
    return {"seconds": med, "ratios": ratios, "rounds": rounds}


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.layouts", description=__doc__)
    p.add_argument("--before", metavar="DIR", required=True,
                   help="a source tree (with src/) from before the layouts change")  # fmt: skip
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="fewer calls per timing")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    now = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    report = compare(now, args.before, args.rounds, 0.2 if args.quick else 1.0)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    for work, t_now in report["seconds"]["now"].items():
        t_then = report["seconds"]["before"][work]
        print(f"  {work:<34} now {t_now:.3e} s   before {t_then:.3e} s   "
              f"now/before {t_now / t_then:.3f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
