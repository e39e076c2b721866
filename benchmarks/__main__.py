"""python -m benchmarks [--json] [--quick] [--skip-cold]: the side-by-side benchmark table."""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

import redundancy as rd

from .dynamics import TARGETS as DYNAMICS_TARGETS
from .dynamics import bench_dynamics
from .peers import PinocchioArm, RtbArm
from .timing import median_seconds

# (target, "max" when the measured value must stay below it, "min" when above)
TARGETS: dict[str, tuple[float, str]] = {
    "step_s": (3e-6, "max"),
    "step_vs_pinocchio": (10.0, "min"),
    "step_vs_rtb": (50.0, "min"),
    "batch_configs_per_s": (1e6, "min"),
    "batch_vs_pinocchio": (15.0, "min"),
    "figure3_sim_s": (0.1, "max"),
    "cold_start_s": (20.0, "max"),
    "warm_reproduce_s": (5.0, "max"),
    **DYNAMICS_TARGETS,
}


def _ours(which: str) -> rd.Robot:
    # the Panda at joint 7's frame, as the peers measure it (see peers.py)
    return (
        rd.get_model("panda").with_tool(np.eye(4))
        if which == "panda"
        else rd.get_model("yoshikawa-fig3")
    )


def _config(which: str) -> np.ndarray:
    if which == "panda":
        return np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    return np.radians([-30.0, 120.0, 40.0])


def _check(a: np.ndarray | float, b: np.ndarray | float, what: str) -> None:
    if not np.allclose(a, b, atol=1e-9, rtol=1e-9):
        raise SystemExit(f"benchmark aborted: {what} disagree: {a} vs {b}")


def _bench_arm(which: str, add: Any, scale: float) -> None:
    """Work items 1 and 2 on one arm, after checking the three give the same numbers."""
    robot = _ours(which)
    q = _config(which)
    v = np.zeros(robot.m)
    v[0] = 0.05
    v6 = np.zeros(6)
    v6[list(robot.task.rows)] = v
    pose = rd.tool_pose(robot, q).copy()
    law = rd.GradientProjection(robot, rd.Manipulability(), k1=1.0)
    pin_arm = PinocchioArm("panda" if which == "panda" else "fig3")
    rtb_arm = RtbArm("panda" if which == "panda" else "fig3")
    # same numbers first
    w, g = rd.manipulability_and_gradient(robot, q)
    qd = law.step(q, pose, v6).copy()
    for name, impl in (("pinocchio", pin_arm), ("rtb", rtb_arm)):
        w2, g2 = impl.w_and_gradient(q)
        _check(w, w2, f"w ({name}, {which})")
        _check(g, g2, f"dw/dq ({name}, {which})")
        _check(qd, impl.step(q, v, 1.0), f"step ({name}, {which})")
    n_fast, n_slow = int(200_000 * scale), int(3_000 * scale)
    add(
        f"step/{which}",
        "redundancy",
        median_seconds(lambda: law.step(q, pose, v6), number=n_fast),
    )
    add(
        f"step/{which}",
        "pinocchio",
        median_seconds(lambda: pin_arm.step(q, v, 1.0), number=n_slow),
    )
    add(f"step/{which}", "rtb", median_seconds(lambda: rtb_arm.step(q, v, 1.0), number=n_slow))
    add(
        f"w_grad/{which}",
        "redundancy",
        median_seconds(lambda: rd.manipulability_and_gradient(robot, q), number=n_fast // 4),
    )
    add(
        f"w_grad/{which}",
        "pinocchio",
        median_seconds(lambda: pin_arm.w_and_gradient(q), number=n_slow),
    )
    add(
        f"w_grad/{which}",
        "rtb",
        median_seconds(lambda: rtb_arm.w_and_gradient(q), number=n_slow),
    )


def run(quick: bool, skip_cold: bool) -> dict[str, Any]:
    results: list[dict[str, Any]] = []
    scale = 0.2 if quick else 1.0

    def add(work: str, impl: str, seconds: float, **extra: Any) -> None:
        results.append({"work": work, "impl": impl, "median_s": seconds, **extra})
        print(f"  {work:<24} {impl:<11} {seconds:.3e} s", file=sys.stderr, flush=True)

    for which in ("panda", "yoshikawa-fig3"):
        _bench_arm(which, add, scale)

    # batch: 100,000 random Panda configurations, w and dw/dq for each
    panda = _ours("panda")
    N = 100_000
    Q = np.random.default_rng(0).uniform(panda.lower, panda.upper, size=(N, 7))
    t_batch = median_seconds(lambda: rd.manipulability_and_gradient(panda, Q), number=1, repeat=5)
    add("batch/panda", "redundancy", t_batch, configs=N, threads=rd.kinematics.kernels.threads())
    pin_arm = PinocchioArm("panda")
    rtb_arm = RtbArm("panda")
    sub = Q[: int(2000 * scale)]
    W, _ = rd.manipulability_and_gradient(panda, sub[:50])
    for k in range(50):
        _check(W[k], pin_arm.w_and_gradient(sub[k])[0], "batch w (pinocchio)")
    t_pin = median_seconds(lambda: [pin_arm.w_and_gradient(x) for x in sub], number=1, repeat=3)
    add("batch/panda", "pinocchio", t_pin * N / len(sub), configs=N, extrapolated_from=len(sub))
    sub_r = sub[: max(50, len(sub) // 4)]
    t_rtb = median_seconds(lambda: [rtb_arm.w_and_gradient(x) for x in sub_r], number=1, repeat=3)
    add("batch/panda", "rtb", t_rtb * N / len(sub_r), configs=N, extrapolated_from=len(sub_r))

    dynamics = bench_dynamics(add, scale)  # M(q) against Pinocchio's crba (benchmarks/dynamics.py)

    # the Figure 3 run: 10 s at 1 kHz, RK4, law (4.8)
    sc = rd.get_scenario("yoshikawa-fig3")
    sc.run("manipulability", dt=0.001)
    add(
        "figure3_sim",
        "redundancy",
        median_seconds(lambda: sc.run("manipulability", dt=0.001), number=1, repeat=5),
    )

    if not skip_cold:
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            cmd = [sys.executable, "-m", "redundancy", "reproduce", "--out", out]
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            add("cold_start", "redundancy", time.perf_counter() - t0)
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            add("warm_reproduce", "redundancy", time.perf_counter() - t0)

    def med(work: str, impl: str) -> float:
        return next(r["median_s"] for r in results if r["work"] == work and r["impl"] == impl)

    ratios = {
        "step_vs_pinocchio": med("step/panda", "pinocchio") / med("step/panda", "redundancy"),
        "step_vs_rtb": med("step/panda", "rtb") / med("step/panda", "redundancy"),
        "batch_configs_per_s": N / med("batch/panda", "redundancy"),
        "batch_vs_pinocchio": med("batch/panda", "pinocchio") / med("batch/panda", "redundancy"),
        "w_grad_vs_pinocchio": med("w_grad/panda", "pinocchio") / med("w_grad/panda", "redundancy"),
        "w_grad_vs_rtb": med("w_grad/panda", "rtb") / med("w_grad/panda", "redundancy"),
        "planar_step_vs_pinocchio": med("step/yoshikawa-fig3", "pinocchio")
        / med("step/yoshikawa-fig3", "redundancy"),
        "planar_step_vs_rtb": med("step/yoshikawa-fig3", "rtb")
        / med("step/yoshikawa-fig3", "redundancy"),
    }
    measured = {
        "step_s": med("step/panda", "redundancy"),
        "step_vs_pinocchio": ratios["step_vs_pinocchio"],
        "step_vs_rtb": ratios["step_vs_rtb"],
        "batch_configs_per_s": ratios["batch_configs_per_s"],
        "batch_vs_pinocchio": ratios["batch_vs_pinocchio"],
        "figure3_sim_s": med("figure3_sim", "redundancy"),
        **dynamics,
    }
    if not skip_cold:
        measured["cold_start_s"] = med("cold_start", "redundancy")
        measured["warm_reproduce_s"] = med("warm_reproduce", "redundancy")
    met = {
        k: (v <= TARGETS[k][0] if TARGETS[k][1] == "max" else v >= TARGETS[k][0])
        for k, v in measured.items()
    }
    versions = {}
    for pkg in ("numpy", "numba", "pin", "roboticstoolbox-python"):
        try:
            versions[pkg] = importlib_version(pkg)
        except Exception:  # pragma: no cover - a peer not installed
            versions[pkg] = None
    return {
        "machine": {
            "cpu": _cpu(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "versions": versions,
            "quick": quick,
        },
        "results": results,
        "ratios": ratios,
        "targets": {
            k: {"target": TARGETS[k][0], "measured": measured[k], "met": met[k]} for k in measured
        },
    }


def importlib_version(pkg: str) -> str:
    import importlib.metadata

    return importlib.metadata.version(pkg)


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def table(report: dict[str, Any]) -> str:
    rows = [
        "| work | redundancy | pinocchio | rtb | pinocchio / ours | rtb / ours |",
        "|---|---|---|---|---|---|",
    ]
    works: list[str] = []
    for r in report["results"]:
        if r["work"] not in works:
            works.append(r["work"])
    for w in works:
        by = {r["impl"]: r["median_s"] for r in report["results"] if r["work"] == w}
        ours = by.get("redundancy")
        cells = [f"{by[i]:.3g} s" if i in by else "-" for i in ("redundancy", "pinocchio", "rtb")]
        ratios = [f"{by[i] / ours:.0f}x" if i in by and ours else "-" for i in ("pinocchio", "rtb")]
        rows.append("| " + " | ".join([w, *cells, *ratios]) + " |")
    rows.append("")
    rows.append("| target | wanted | measured | met |")
    rows.append("|---|---|---|---|")
    for k, t in report["targets"].items():
        rows.append(
            f"| {k} | {t['target']:g} | {t['measured']:.3g} | {'yes' if t['met'] else 'NO'} |"
        )
    return "\n".join(rows)


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--skip-cold", action="store_true", help="skip the cold-start runs")
    args = parser.parse_args()
    report = run(args.quick, args.skip_cold)
    if args.json:
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        m = report["machine"]
        print(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, {m['versions']}\n")
        print(table(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
