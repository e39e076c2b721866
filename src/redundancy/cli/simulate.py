"""``redundancy simulate``: run a scenario with a control law."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..control import Damping, RateLimit
from ..errors import SimulationError
from ..plotting import plot_stroboscopic, plot_time_series
from ..progress import ProgressBar
from ..simulation import METHODS, Result, get_scenario
from .common import animation_file, output_folder, parse_floats, print_json


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("simulate", help="simulate a named scenario (see `redundancy scenarios`)")
    p.add_argument("scenario", metavar="SCENARIO")
    p.add_argument("--controller", help="control law (default: the scenario's)")
    p.add_argument("--k1", type=float, help="gain of the null-space term (default: the scenario's)")
    p.add_argument("--dt", type=float, help="integration step [s] (default: the scenario's)")
    p.add_argument("--method", choices=METHODS, default="rk4", help="integrator (default rk4)")
    p.add_argument("--duration", type=float, help="simulated time [s] (default: the scenario's)")
    p.add_argument("--feedback", help="H1 gains of (6.4): one value or one per task component")
    p.add_argument(
        "--damping",
        type=float,
        metavar="SIGMA",
        help="damped least squares below this smallest singular value",
    )
    p.add_argument("--k3", type=float, help="rate limit ||q_dot_0|| <= k3 q_dot_H (paper, sec. 4)")
    p.add_argument(
        "--out", type=output_folder, help="write result.npz, result.csv and plots to this folder"
    )
    p.add_argument("--json", action="store_true", help="print summary and 100 Hz series as JSON")
    p.add_argument(
        "--animate",
        metavar="FILE",
        type=animation_file,
        help="write an animation of the run (.gif, or .mp4 with ffmpeg)",
    )
    p.set_defaults(run=run)


def _series(result: Result) -> dict[str, Any]:
    s = result.sample(100.0)
    return {"t": s.t, "w": s.w, "q": s.q, "r": s.r, "r_ref": s.r_ref,
            "tracking_error": s.tracking_error, "criterion": s.criterion, "clearance": s.clearance}  # fmt: skip


def _write(result: Result, out: Path, robot_label: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    sc = get_scenario(result.meta["scenario"])
    files = [result.save_npz(out / "result.npz"), result.save_csv(out / "result.csv")]
    label = str(result.meta.get("controller"))
    plot_stroboscopic(
        sc.robot(), [(label, result)], path=out / "arm.png", suptitle=f"{sc.name}: {robot_label}"
    )
    plot_time_series([(label, result)], path=out / "w.png", title=f"{sc.name}: manipulability")
    return [*files, out / "arm.png", out / "w.png"]


def run(args: argparse.Namespace) -> int:
    sc = get_scenario(args.scenario)
    feedback = parse_floats(args.feedback, "--feedback") if args.feedback else None
    damping = Damping(threshold=args.damping) if args.damping is not None else None
    rate = RateLimit(k3=args.k3) if args.k3 is not None else None
    bar = ProgressBar(f"simulate {sc.name}")
    try:
        result = sc.run(args.controller, k1=args.k1, feedback=feedback, damping=damping,
                        rate_limit=rate, dt=args.dt, method=args.method, duration=args.duration,
                        progress=bar)  # fmt: skip
    except SimulationError as exc:
        if args.out:
            files = _write(exc.result, Path(args.out), "stopped early")
            print(f"redundancy: error: {exc} (the run so far is in {files[0]})", file=sys.stderr)
        else:
            print(f"redundancy: error: {exc}", file=sys.stderr)
        return 2
    files = _write(result, Path(args.out), str(result.meta.get("controller"))) if args.out else []
    if args.animate:
        from ..plotting.animation import animate

        files.append(animate(sc.robot(), result, args.animate, obstacles=sc.obstacles))
    if args.json:
        print_json({"scenario": sc.name, "summary": result.summary(), "series": _series(result)})
        return 0
    s = result.summary()
    print(f"scenario      {sc.name} ({sc.description})")
    print(f"controller    {s['controller']}, {result.meta['method']}, dt = {result.meta['dt']:g} s")
    print(f"w             {s['w_initial']:.4g} -> {s['w_final']:.4g} (min {s['w_min']:.4g}, "
          f"max {s['w_max']:.4g})")  # fmt: skip
    print(f"tracking      max error {s['max_tracking_error']:.3g} m")
    print(f"q final       [{', '.join(f'{v:.4f}' for v in s['q_final'])}]")
    print(
        f"limits        joint limit hit: {s['limit_hit']}, rate limit hit: {s['velocity_limit_hit']}"
    )
    if files:
        print("wrote " + ", ".join(str(f) for f in files))
    return 0
