"""python -m benchmarks [--json] [--quick] [--skip-cold] [--cpp]: the side-by-side benchmark table.

``--cpp`` adds the C++ anchor (benchmarks/cpp/anchor.cpp: Pinocchio header-only, fixed-size
Eigen), skipped with one line where no compiler or headers are found.
"""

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

import numba as nb
import numpy as np

import redundancy as rd
from redundancy.models.dh import DHRow, from_dh

from . import cpp
from .clearance import TARGETS as CLEARANCE_TARGETS
from .clearance import bench_clearance
from .compiled import step_loop
from .dynamics import TARGETS as DYNAMICS_TARGETS
from .dynamics import bench_dynamics
from .peers import PinocchioArm, RtbArm
from .physics import TARGETS as PHYSICS_TARGETS
from .physics import bench_physics
from .tasks_step import TARGETS as TASKS_TARGETS
from .tasks_step import bench_tasks
from .timing import median_seconds
from .trees import bench_trees
from .two_hands_step import TARGETS as TWO_HANDS_TARGETS
from .two_hands_step import bench_two_hands

# (target, "max" when the measured value must stay below it, "min" when above)
TARGETS: dict[str, tuple[float, str]] = {
    "step_s": (3e-6, "max"),
    "step_vs_pinocchio": (15.0, "min"),
    "step_vs_rtb": (50.0, "min"),
    "batch_configs_per_s": (1e6, "min"),
    "batch_vs_pinocchio": (15.0, "min"),
    "figure3_sim_s": (0.1, "max"),
    "cold_start_s": (20.0, "max"),
    "warm_reproduce_s": (5.0, "max"),
    # with --cpp (issue 15)
    "compiled_step_vs_cpp": (1.0, "min"),
    "step_vs_pinocchio_cpp": (1.0, "min"),
    "batch_per_core_vs_cpp": (1.2, "min"),
    # with --cpp (issue 20): every frame of tiago_dual, the compiled call against C++
    "tree_frames_compiled_vs_cpp": (1.0, "min"),
    **DYNAMICS_TARGETS,
    **PHYSICS_TARGETS,
    # issue 21: the tasks step against mink, pink (20x the faster) and PlaCo (2x)
    **TASKS_TARGETS,
    **CLEARANCE_TARGETS,
    # issue 23: the two-hand reaching step on TIAGo dual against mink's and pink's (20x)
    **TWO_HANDS_TARGETS,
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
    plan = law.plan
    if plan is not None:
        _check(step_loop(plan, q, pose, v6, 1), qd, f"compiled loop ({which})")
        add(
            f"step/{which}",
            "redundancy-compiled",
            median_seconds(lambda: step_loop(plan, q, pose, v6, n_fast), number=1) / n_fast,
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


def chain(n: int) -> rd.Robot:
    """An n-joint spatial chain (standard DH, alternating twists of +-90 deg), 6-D task."""
    rows = [DHRow(a=0.3 / n**0.5, alpha=(1 if i % 2 else -1) * np.pi / 2, d=0.05) for i in range(n)]
    return from_dh(f"chain-{n}", rows)


def _bench_chains(add: Any, scale: float) -> None:
    """The step on 50- and 200-joint chains, to compare its growth with n against the Panda."""
    for n in (50, 200):
        robot = chain(n)
        q = np.random.default_rng(n).uniform(-1.0, 1.0, n)
        pose = rd.tool_pose(robot, q).copy()
        v6 = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
        law = rd.GradientProjection(robot, rd.Manipulability(), k1=1.0)
        plan = law.plan
        number = max(200, int(20_000 * scale * 7 / n))
        step = law.step
        add(
            f"step/chain-{n}",
            "redundancy",
            median_seconds(lambda s=step, a=(q, pose, v6): s(*a), number=number),
            n=n,
        )
        if plan is not None:
            t = median_seconds(
                lambda p=plan, a=(q, pose, v6, number): step_loop(p, *a),
                number=1,
            )
            add(f"step/chain-{n}", "redundancy-compiled", t / number, n=n)


def _bench_cpp(add: Any, scale: float, Q: np.ndarray) -> bool:
    """The C++ anchor's step (both paths) and batch, after checking its numbers against ours."""
    robot = _ours("panda")
    q = _config("panda")
    v6 = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    pose = rd.tool_pose(robot, q).copy()
    law = rd.GradientProjection(robot, rd.Manipulability(), k1=1.0)
    pin_arm = PinocchioArm("panda")
    try:
        out = cpp.run(pin_arm.model, pin_arm.pin, q, v6, 1.0, Q, number=int(200_000 * scale))
    except cpp.UnavailableError as exc:
        print(f"benchmarks: C++ anchor skipped: {exc}", file=sys.stderr)
        return False
    qd = law.step(q, pose, v6).copy()
    _check(qd, np.array(out["qdot_hessian"]), "step (pinocchio-cpp)")
    _check(qd, np.array(out["qdot_linear"]), "step (pinocchio-cpp-linear)")
    k = len(out["batch_w_hessian"])
    W, G = rd.manipulability_and_gradient(robot, Q[:k])
    for path in ("hessian", "linear"):
        _check(W, np.array(out[f"batch_w_{path}"]), f"batch w (pinocchio-cpp, {path})")
        _check(G.ravel(), np.array(out[f"batch_grad_{path}"]), f"batch dw/dq (cpp, {path})")
    N = int(out["batch_configs"])
    add("step/panda", "pinocchio-cpp", out["step_hessian_s"], pinocchio=out["pinocchio"])
    add("step/panda", "pinocchio-cpp-linear", out["step_linear_s"], pinocchio=out["pinocchio"])
    add("batch/panda", "pinocchio-cpp", out["batch_hessian_s"], configs=N, threads=1)
    add("batch/panda", "pinocchio-cpp-linear", out["batch_linear_s"], configs=N, threads=1)
    return True


def run(quick: bool, skip_cold: bool, with_cpp: bool = False) -> dict[str, Any]:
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
    threads = rd.kinematics.kernels.threads()
    t_batch = median_seconds(
        lambda: rd.manipulability_and_gradient(panda, Q), number=1, repeat=5,
        clock=time.perf_counter,
    )  # fmt: skip
    cpu_batch = median_seconds(
        lambda: rd.manipulability_and_gradient(panda, Q), number=1, repeat=5,
        clock=time.process_time,
    )  # fmt: skip
    add("batch/panda", "redundancy", t_batch, configs=N, threads=threads, cpu_s=cpu_batch)
    nb.set_num_threads(1)
    try:
        t_one = median_seconds(
            lambda: rd.manipulability_and_gradient(panda, Q), number=1, repeat=5,
            clock=time.process_time,
        )  # fmt: skip
    finally:
        nb.set_num_threads(threads)
    add("batch/panda", "redundancy-1-thread", t_one, configs=N, threads=1)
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
    trees = bench_trees(add, scale, with_cpp)  # every frame of tiago_dual (benchmarks/trees.py)
    physics = bench_physics(add, scale)  # a control tick against mj_step (benchmarks/physics.py)
    tasks = bench_tasks(
        add, scale
    )  # the IK step against mink, pink, PlaCo (benchmarks/tasks_step.py)
    clearance = bench_clearance(
        add, scale
    )  # both clearance modes, Figure 8 (benchmarks/clearance.py)
    two_hands = bench_two_hands(
        add, scale
    )  # the two-hand reaching step against mink's and pink's (benchmarks/two_hands_step.py)

    _bench_chains(add, scale)
    has_cpp = with_cpp and _bench_cpp(add, scale, Q)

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
        "dispatch_s": med("step/panda", "redundancy") - med("step/panda", "redundancy-compiled"),
        "batch_threads_speedup": med("batch/panda", "redundancy-1-thread")
        / med("batch/panda", "redundancy"),
        # cost per joint of the compiled step against the Panda's (1 = linear in n)
        "chain50_per_joint_vs_panda": med("step/chain-50", "redundancy-compiled")
        / 50
        / (med("step/panda", "redundancy-compiled") / 7),
        "chain200_per_joint_vs_panda": med("step/chain-200", "redundancy-compiled")
        / 200
        / (med("step/panda", "redundancy-compiled") / 7),
        **trees,
        **physics,
        **tasks,
        **clearance,
        **two_hands,
    }
    if has_cpp:
        ratios["compiled_step_vs_cpp"] = med("step/panda", "pinocchio-cpp-linear") / med(
            "step/panda", "redundancy-compiled"
        )
        ratios["step_vs_pinocchio_cpp"] = med("step/panda", "pinocchio-cpp") / med(
            "step/panda", "redundancy"
        )
        ratios["batch_per_core_vs_cpp"] = med("batch/panda", "pinocchio-cpp-linear") / med(
            "batch/panda", "redundancy-1-thread"
        )
    measured = {
        "step_s": med("step/panda", "redundancy"),
        "step_vs_pinocchio": ratios["step_vs_pinocchio"],
        "step_vs_rtb": ratios["step_vs_rtb"],
        "batch_configs_per_s": ratios["batch_configs_per_s"],
        "batch_vs_pinocchio": ratios["batch_vs_pinocchio"],
        "figure3_sim_s": med("figure3_sim", "redundancy"),
        **dynamics,
    }
    if has_cpp:
        for key in ("compiled_step_vs_cpp", "step_vs_pinocchio_cpp", "batch_per_core_vs_cpp"):
            measured[key] = ratios[key]
    if "tree_frames_compiled_vs_cpp" in ratios:
        measured["tree_frames_compiled_vs_cpp"] = ratios["tree_frames_compiled_vs_cpp"]
    if "tick_vs_mj_step" in ratios:  # MuJoCo installed
        measured["tick_vs_mj_step"] = ratios["tick_vs_mj_step"]
    for key in CLEARANCE_TARGETS:  # where the source before issue 22 is at hand
        if key in ratios:
            measured[key] = ratios[key]
    for key in TASKS_TARGETS:  # where the peer is installed
        if key in ratios:
            measured[key] = ratios[key]
    for key in TWO_HANDS_TARGETS:  # where the peer is installed
        if key in ratios:
            measured[key] = ratios[key]
    if not skip_cold:
        measured["cold_start_s"] = med("cold_start", "redundancy")
        measured["warm_reproduce_s"] = med("warm_reproduce", "redundancy")
    met = {
        k: (v <= TARGETS[k][0] if TARGETS[k][1] == "max" else v >= TARGETS[k][0])
        for k, v in measured.items()
    }
    versions = {}
    for pkg in ("numpy", "numba", "pin", "roboticstoolbox-python", "mink", "pin-pink", "mujoco"):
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
            "clock": "thread CPU time (single-threaded work, C++ included); wall time for "
            "the threaded batch (its CPU time in cpu_s); process CPU time for the 1-thread batch",
            "load_average": list(os.getloadavg()),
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
    """Markdown: one row per work, one column per implementation; then ratios and targets."""
    works: list[str] = []
    impls: list[str] = []
    for r in report["results"]:
        if r["work"] not in works:
            works.append(r["work"])
        if r["impl"] not in impls:
            impls.append(r["impl"])
    rows = ["| work | " + " | ".join(impls) + " |", "|---" * (len(impls) + 1) + "|"]
    for w in works:
        by = {r["impl"]: r["median_s"] for r in report["results"] if r["work"] == w}
        rows.append(
            "| " + " | ".join([w, *(f"{by[i]:.3g} s" if i in by else "" for i in impls)]) + " |"
        )
    rows += ["", "| ratio | value |", "|---|---|"]
    rows += [f"| {k} | {v:.3g} |" for k, v in report["ratios"].items()]
    rows += ["", "| target | wanted | measured | met |", "|---|---|---|---|"]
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
    parser.add_argument("--cpp", action="store_true", help="add the C++ Pinocchio anchor")
    args = parser.parse_args()
    report = run(args.quick, args.skip_cold, args.cpp)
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
