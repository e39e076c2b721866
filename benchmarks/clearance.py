"""Clearance timings (issue 22): one clearance evaluation in both modes, the Figure 8 run.

- ``clearance/panda-urdf``: every link of example-robot-data's Panda (``tip=
  "panda_link8"``: the hand and fingers included) against one sphere, from the frames
  of forward kinematics: ``capsules`` (the compiled kernel of the control laws) and
  ``exact`` (the links' mesh hulls through coal).
- ``clearance/panda``: the catalog Panda's capsules against the same sphere (compiled).
- ``clearance_step/fig8``: one step of the clearance law (the criterion of section 6)
  in the Figure 8 scenario, ``capsules`` (the compiled criterion, the laws' default) and
  ``exact`` (``clearance_mode="exact"``: coal, here on the catalog Panda's capsules,
  which are its shapes), and ``figure8_sim``: that scenario's whole run in each mode.
- ``clearance_step/panda-urdf``: one step of the clearance law on the URDF Panda (every
  collision element) past the same sphere, in both modes (exact: the mesh hulls).

``python -m benchmarks.clearance [--json]`` prints these alone; ``python -m benchmarks``
includes them. The ratios ``clearance_exact_vs_capsules`` (one evaluation) and
``clearance_step_exact_vs_capsules`` (one law step, URDF Panda) are the exact mode's
cost in the fast mode's.

The issue asks that the fast mode's step stay within 1.2x of its time before the
issue's work (``clearance_step_vs_before``, now / then, target <= 1.2). Both runs time
the Figure 8 step in a subprocess, side by side on the same machine, in this source and
in main before issue 22 (commit 5c00da5): ``--before DIR`` takes DIR as that source;
without it the source is extracted from the repository by ``git archive 5c00da5``
(into the temporary directory, kept there so that its kernels compile once). Where
git or the commit is not at hand (an installed package, a shallow clone) the ratio is
not reported, and the run says why.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from collections.abc import Callable
from typing import Any

import numpy as np

import redundancy as rd

from .timing import median_seconds

TARGETS = {"clearance_step_vs_before": (1.2, "max")}

#: main before issue 22's geometry: the baseline of ``clearance_step_vs_before``
BEFORE_COMMIT = "5c00da5"

#: the Figure 8 law step, timed the same way in this source and in an older one. The
#: criterion keeps its last (q, p, xi), so the step is timed over 64 postures near q0
#: taken in turn: every call measures the clearance, none reads the memo.
STEP_SCRIPT = """
import numpy as np, redundancy as rd, statistics, time
sc = rd.get_scenario("yoshikawa-fig8")
law = sc.controller("clearance")
robot = law.robot
q0 = np.array(sc.q0)
Q = q0 + 1e-3 * np.random.default_rng(8).normal(size=(64, q0.size))
pose = rd.tool_pose(robot, q0)
nu = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
for q in Q:
    law.step(q, pose, nu)
times = []
for _ in range(7):
    t0 = time.thread_time()
    for i in range({number}):
        law.step(Q[i % 64], pose, nu)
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


def before_source() -> tuple[str | None, str]:
    """A source tree of main before issue 22 (``git archive`` of :data:`BEFORE_COMMIT`
    from this checkout, kept in the temporary directory), or None and the reason."""
    here = os.path.dirname(os.path.abspath(__file__))
    out = os.path.join(tempfile.gettempdir(), f"redundancy-before-{BEFORE_COMMIT}")
    if os.path.isfile(os.path.join(out, "src", "redundancy", "__init__.py")):
        return out, "reused"
    try:
        top = subprocess.run(["git", "-C", here, "rev-parse", "--show-toplevel"], check=True,
                             capture_output=True, text=True).stdout.strip()  # fmt: skip
        blob = subprocess.run(["git", "-C", top, "archive", BEFORE_COMMIT, "src"], check=True,
                              capture_output=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError) as exc:
        err = getattr(exc, "stderr", b"") or b""
        why = err.decode(errors="replace").strip() if isinstance(err, bytes) else str(err)
        return None, f"no git checkout holding commit {BEFORE_COMMIT} ({why or exc})"
    tmp = out + f".part{os.getpid()}"
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        if hasattr(tarfile, "data_filter"):  # Python 3.11.4 and later
            tar.extractall(tmp, filter="data")
        else:  # our own repository's archive
            tar.extractall(tmp)
    os.replace(tmp, out)
    return out, "extracted"


def step_vs_before(add: Any, number: int, before: str | None = None) -> dict[str, float]:
    """``clearance_step_vs_before``: the Figure 8 clearance-law step now over its time in
    ``before`` (default :func:`before_source`), each timed in a subprocess, side by side;
    nothing (and a line saying why) where the old source is not at hand."""
    why = "given"
    if before is None:
        before, why = before_source()
    if before is None:
        print(f"clearance benchmark: clearance_step_vs_before not measured: {why}", flush=True)
        return {}
    try:
        then = _step_in(before, number)
        now = _step_in(None, number)
    except subprocess.CalledProcessError as exc:
        print(f"clearance benchmark: clearance_step_vs_before not measured: the step failed "
              f"({exc.stderr.strip().splitlines()[-1] if exc.stderr else exc})", flush=True)  # fmt: skip
        return {}
    add("clearance_step/fig8", "now-subprocess", now)
    add("clearance_step/fig8", f"before-{BEFORE_COMMIT}", then)
    return {"clearance_step_vs_before": now / then}


def bench_clearance(add: Any, scale: float, before: bool = True) -> dict[str, float]:
    """Time the clearance evaluations, the clearance law's step in both modes and the
    Figure 8 run; returns ``clearance_exact_vs_capsules`` and
    ``clearance_step_exact_vs_capsules`` (where coal and example-robot-data are there
    for the URDF Panda) and, with ``before``, ``clearance_step_vs_before`` (where the old
    source is at hand: :func:`step_vs_before`)."""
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
        steps = {}
        pose_u = rd.tool_pose(urdf, q)
        for mode in ("capsules", "exact"):
            law_u = rd.make_controller("clearance", urdf, obstacles=ball, clearance_mode=mode)
            steps[mode] = median_seconds(_stepper(law_u, q, pose_u), number=number
                                         if mode == "capsules" else max(20, number // 10))  # fmt: skip
            add("clearance_step/panda-urdf", mode, steps[mode])
        ratios["clearance_step_exact_vs_capsules"] = steps["exact"] / steps["capsules"]
    sc = rd.get_scenario("yoshikawa-fig8")
    q8 = np.array(sc.q0)
    for mode in ("capsules", "exact") if _has_coal() else ("capsules",):
        law = sc.controller("clearance", clearance_mode=mode)
        add("clearance_step/fig8", mode,
            median_seconds(_stepper(law, q8, rd.tool_pose(law.robot, q8)),
                           number=number if mode == "capsules" else max(20, number // 10)))  # fmt: skip
    sc.run("clearance")
    add("figure8_sim", "redundancy",
        median_seconds(lambda: sc.run("clearance"), number=1, repeat=3))  # fmt: skip
    if _has_coal():
        add("figure8_sim", "redundancy-exact",
            median_seconds(lambda: sc.run("clearance", clearance_mode="exact"), number=1,
                           repeat=3))  # fmt: skip
    if before:
        ratios.update(step_vs_before(add, number))
    return ratios


def _stepper(law: Any, q: np.ndarray, pose: np.ndarray) -> Callable[[], object]:
    """One step of ``law`` toward ``pose`` with the tool moving 0.1 m/s along y, at the
    next of 64 postures within about 1 mm rad of q (the clearance criterion keeps its
    last value: a step at the same q again would time its memo, not the clearance)."""
    nu = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
    Q = q + 1e-3 * np.random.default_rng(8).normal(size=(64, q.size))
    k = [0]

    def step() -> object:
        k[0] = (k[0] + 1) % 64
        return law.step(Q[k[0]], pose, nu)

    return step


def _has_coal() -> bool:
    from redundancy.geometry.exact import available

    return available()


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
    ratios = bench_clearance(add, scale, before=not args.before)
    if args.before:
        ratios.update(step_vs_before(add, max(200, int(5000 * scale)), args.before))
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
