"""Clearance timings (issue 22): one clearance evaluation in both modes, the Figure 8 run.

- ``clearance/panda-urdf``: every link of example-robot-data's Panda (``tip=
  "panda_link8"``: the hand and fingers included) against one sphere, from the frames
  of forward kinematics: ``capsules`` (the compiled kernel of the control laws) and
  ``exact`` (the links' mesh hulls through coal).
- ``clearance/panda``: the catalog Panda's capsules against the same sphere (compiled).
- ``clearance_step/fig8``: one step of the clearance law (the criterion of section 6,
  capsules) in the Figure 8 scenario, and ``figure8_sim``: that scenario's whole run.

``python -m benchmarks.clearance [--json]`` prints these alone; ``python -m benchmarks``
includes them. The ratio ``clearance_exact_vs_capsules`` is the exact mode's cost in
capsule evaluations.

The issue asks that the fast mode's step stay within 1.2x of its time before the
issue's work; that needs the old source, so it is measured by
``python -m benchmarks.clearance --before DIR`` with DIR a checkout of main before
issue 22 (``git archive 5c00da5 | tar -x -C DIR``): it times the Figure 8 step there in a
subprocess, on the same machine, and reports ``clearance_step_vs_before`` (now / then,
target <= 1.2).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from typing import Any

import numpy as np

import redundancy as rd

from .timing import median_seconds

TARGETS = {"clearance_step_vs_before": (1.2, "max")}

#: the Figure 8 law step, timed the same way in this source and in an older one
STEP_SCRIPT = """
import numpy as np, redundancy as rd, statistics, time
sc = rd.get_scenario("yoshikawa-fig8")
law = sc.controller("clearance")
robot = law.robot
q = np.array(sc.q0)
pose = rd.tool_pose(robot, q)
nu = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
law.step(q, pose, nu)
times = []
for _ in range(7):
    t0 = time.thread_time()
    for _ in range({number}):
        law.step(q, pose, nu)
    times.append((time.thread_time() - t0) / {number})
print(statistics.median(times))
"""


def _step_in(src: str | None, number: int) -> float:
    """The Figure 8 clearance-law step [s] with the package from ``src``/src (None: this
    process's)."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = os.path.join(src, "src")
    out = subprocess.run([sys.executable, "-c", STEP_SCRIPT.format(number=number)], env=env,
                         check=True, capture_output=True, text=True)  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1])


def bench_clearance(add: Any, scale: float) -> dict[str, float]:
    """Time the clearance evaluations and the Figure 8 step and run; returns
    ``clearance_exact_vs_capsules`` (or nothing where coal or example-robot-data is
    missing for the URDF Panda)."""
    from redundancy.geometry import Obstacle, Sphere
    from redundancy.geometry.clearance import clearances
    from redundancy.kinematics import forward_kinematics

    ball = [Obstacle("ball", Sphere((0.45, 0.1, 0.45), 0.08))]
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    number = max(200, int(5000 * scale))
    cat = rd.get_model("panda")
    frames = forward_kinematics(cat, q)
    add("clearance/panda", "capsules",
        median_seconds(lambda: clearances(cat, frames, ball, "capsules"), number=number))  # fmt: skip
    ratios: dict[str, float] = {}
    try:
        from redundancy.geometry.exact import available
        from redundancy.models import example_urdf, load_urdf

        if not available():
            raise ImportError("coal")
        urdf = load_urdf(example_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
    except Exception as exc:
        print(f"clearance benchmark: the URDF Panda's rows skipped ({exc})", flush=True)
    else:
        f2 = forward_kinematics(urdf, q)
        t_cap = median_seconds(lambda: clearances(urdf, f2, ball, "capsules"), number=number)
        t_ex = median_seconds(lambda: clearances(urdf, f2, ball, "exact"),
                              number=max(20, number // 10))  # fmt: skip
        add("clearance/panda-urdf", "capsules", t_cap)
        add("clearance/panda-urdf", "exact", t_ex)
        ratios["clearance_exact_vs_capsules"] = t_ex / t_cap
    sc = rd.get_scenario("yoshikawa-fig8")
    law = sc.controller("clearance")
    q8 = np.array(sc.q0)
    pose = rd.tool_pose(law.robot, q8)
    nu = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
    add("clearance_step/fig8", "capsules",
        median_seconds(lambda: law.step(q8, pose, nu), number=number))  # fmt: skip
    sc.run("clearance")
    add("figure8_sim", "redundancy",
        median_seconds(lambda: sc.run("clearance"), number=1, repeat=3))  # fmt: skip
    return ratios


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.clearance", description=__doc__)
    p.add_argument("--json", action="store_true")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--before", metavar="DIR",
                   help="a source tree of main before issue 22: report clearance_step_vs_before")  # fmt: skip
    args = p.parse_args()
    rows: list[dict[str, Any]] = []

    def add(work: str, impl: str, seconds: float) -> None:
        rows.append({"work": work, "impl": impl, "median_s": seconds})
        print(f"  {work:<24} {impl:<11} {seconds:.3e} s", file=sys.stderr, flush=True)

    scale = 0.2 if args.quick else 1.0
    ratios = bench_clearance(add, scale)
    if args.before:
        n = max(200, int(5000 * scale))
        now, then = _step_in(None, n), _step_in(args.before, n)
        add("clearance_step/fig8", "now-subprocess", now)
        add("clearance_step/fig8", "before-issue-22", then)
        ratios["clearance_step_vs_before"] = now / then
    report = {"results": rows, "ratios": ratios,
              "targets": {k: {"target": TARGETS[k][0], "measured": ratios[k],
                              "met": ratios[k] <= TARGETS[k][0]}
                          for k in TARGETS if k in ratios}}  # fmt: skip
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for k, v in ratios.items():
            print(f"{k}: {v:.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
