"""The record layouts' kernels against an older source tree, side by side (issue 21).

Issue 21 moved the offsets of the dynamics, tree and lookahead kernels' records into layout
declarations (:mod:`redundancy.dynamics.blocked`, :mod:`redundancy.dynamics.kernels`,
:mod:`redundancy.kinematics.tree_kernels`): numba sees the generated offsets as
compile-time constants, so the compiled code should be as fast as with spelled numbers.
This checks it. ``python -m benchmarks.layouts --before DIR``, DIR a source tree from
before the change (with ``src/``), times in subprocesses, round by round in turn (now,
then, then, now, ...), so that the machine's load changes hit both alike:

- ``mass_matrix_batch_1thread/panda``: M(q) of 4,096 configurations on one thread (the
  blocked kernel: packed joint rows, work rows);
- ``mass_matrix/panda``, ``dynamic_w_gradient/panda``: M(q) and w_d with its gradient at
  one configuration (the spatial-inertia record);
- ``tree_mass_matrix/tiago_dual``: M(q) and g(q) of TIAGo dual's tree (the tree CRBA's
  composite record);
- ``lookahead_step/panda``: one qp-lookahead step (its path's w read from the step's info).

Each round is a subprocess's median CPU time per call (:func:`.timing.median_seconds`,
``time.thread_time``); the ratios ``<work>_vs_before`` are now / then of the best round
of each: 1 is the same speed, above 1 slower. ``same_machine_code`` says, per kernel,
whether the two trees compile it to the same assembly (symbol names, comments and
directives left out): the stronger check, as the timings of one tree move by a few %
from run to run. ``--json`` prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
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


#: the record kernels' machine code, run with one source tree's package and a fresh numba
#: cache (inspection needs code compiled in the process): one JSON object, kernel -> the
#: sha256 of its assembly with symbol names, comments and directives left out
ASM_SCRIPT = """
import hashlib, json, re
import numpy as np
import redundancy as rd
from redundancy.control import lookahead_kernels as LK
from redundancy.control.registry import make_controller
from redundancy.dynamics import blocked as BL, kernels as DK
from redundancy.dynamics import dynamic_manipulability_and_gradient, mass_matrix
from redundancy.dynamics.tree import tree_mass_matrix_and_gravity
from redundancy.kinematics import tree_kernels as TK
from redundancy.models import example_urdf, load_urdf

panda = rd.get_model("panda")
Q = np.random.default_rng(0).uniform(panda.lower, panda.upper, size=(40, 7))
mass_matrix(panda, Q, threads=1)
mass_matrix(panda, Q[0])
dynamic_manipulability_and_gradient(panda, Q[0])
tree = load_urdf(example_urdf("panda_description/urdf/panda.urdf"), collision=False)
tree_mass_matrix_and_gravity(tree, Q[0])
law = make_controller("qp-lookahead", panda)
goal = rd.tool_pose(panda, Q[0]).copy()
goal[0, 3] += 0.1
law.goal_posture(Q[0], goal)

def code(asm):
    out = []
    for line in asm.splitlines():
        line = line.split(";")[0].split("#")[0].rstrip()
        op = line.lstrip()
        if line and not (op.startswith(".") and not op.startswith((".LBB", ".LCPI"))):
            out.append(re.sub(r"_ZN[\\w$]+", "SYM", line))
    return hashlib.sha256("\\n".join(out).encode()).hexdigest()[:16]

kernels = {"blocked M(q) batch": BL.batch_mass_matrix_serial,
           "M(q), g(q) at one q": DK.mass_matrix_gravity, "w_d gradient": DK.dynamic_w_gradient,
           "tree M(q), g(q)": TK.tree_mass_matrix_gravity, "lookahead path_w": LK.path_w}
print(json.dumps({k: [code(a) for a in f.inspect_asm().values()] for k, f in kernels.items()}))
"""


def _run(src: str, script: str, env_extra: dict[str, str] | None = None) -> Any:
    """One subprocess's JSON output with the package of ``src``/src."""
    env = dict(os.environ, PYTHONPATH=os.path.join(src, "src"), **(env_extra or {}))
    proc = subprocess.run([sys.executable, "-c", script], env=env, check=True,
                          capture_output=True, text=True)  # fmt: skip
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _timings(src: str, scale: float) -> dict[str, float]:
    """One subprocess's timings [s per call]."""
    bench = os.path.dirname(os.path.abspath(__file__))
    result: dict[str, float] = _run(src, SCRIPT.format(bench=bench, scale=scale))
    return result


def machine_code(src: str) -> dict[str, list[str]]:
    """The record kernels' machine-code digests with the package of ``src``/src."""
    with tempfile.TemporaryDirectory() as cache:
        result: dict[str, list[str]] = _run(src, ASM_SCRIPT, {"NUMBA_CACHE_DIR": cache})
    return result


def compare(now: str, before: str, rounds: int, scale: float) -> dict[str, Any]:
    """Timings of both trees over ``rounds`` interleaved rounds: per work, the median and
    the best over rounds, and the ratios now / then of the best (a round's median moves
    with where the process's buffers land, by up to about 15% between two runs of one
    tree; the best of several rounds by a few %)."""
    _timings(now, 0.01), _timings(before, 0.01)  # compile into both trees' caches first
    runs: dict[str, list[dict[str, float]]] = {"now": [], "before": []}
    for r in range(rounds):  # the order alternates, so that neither side always goes first
        for side in ("now", "before") if r % 2 == 0 else ("before", "now"):
            runs[side].append(_timings(now if side == "now" else before, scale))
    works = list(runs["now"][0])
    med = {
        side: {k: statistics.median(r[k] for r in rs) for k in works} for side, rs in runs.items()
    }
    best = {side: {k: min(r[k] for r in rs) for k in works} for side, rs in runs.items()}
    ratios = {f"{k.split('/')[0]}_vs_before": best["now"][k] / best["before"][k] for k in works}
    return {"median_s": med, "best_s": best, "ratios": ratios, "rounds": rounds}


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.layouts", description=__doc__)
    p.add_argument("--before", metavar="DIR", required=True,
                   help="a source tree (with src/) from before the layouts change")  # fmt: skip
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--quick", action="store_true", help="fewer calls per timing")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    now = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code_now, code_then = machine_code(now), machine_code(args.before)
    report = compare(now, args.before, args.rounds, 0.2 if args.quick else 1.0)
    report["same_machine_code"] = {k: code_now[k] == code_then.get(k) for k in code_now}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    for work, t_now in report["best_s"]["now"].items():
        t_then = report["best_s"]["before"][work]
        print(f"  {work:<34} best now {t_now:.3e} s   before {t_then:.3e} s   "
              f"now/before {t_now / t_then:.3f}")  # fmt: skip
    for kernel, same in report["same_machine_code"].items():
        print(f"  machine code of {kernel}: {'the same' if same else 'DIFFERENT'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
