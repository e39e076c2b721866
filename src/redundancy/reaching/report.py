"""Running the reaching benchmark and summarizing it per controller."""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control.reach_kernels import ARRIVED, FAILED, MISSED
from ..errors import InputError
from .protocol import (
    BEST,
    LAWS,
    PROTOCOL,
    Protocol,
    benchmark_robot,
    make_law,
    names_or_default,
    run_trials,
    sample_trials,
)

__all__ = ["ControllerStats", "ReachingResult", "reaching_benchmark"]

OUTCOMES = {ARRIVED: "arrived", FAILED: "failed", MISSED: "missed"}


@dataclass(frozen=True)
class ControllerStats:
    """Fractions of outcomes, and w averaged over the trials in which every controller arrived."""

    arrived: float
    failed: float
    missed: float
    mean_w: float
    final_w: float
    mean_steps: float
    trials: int

    def as_dict(self) -> dict[str, Any]:
        return {"arrived": self.arrived, "failed": self.failed, "missed": self.missed,
                "mean_w": self.mean_w, "final_w": self.final_w, "mean_steps": self.mean_steps,
                "trials": self.trials}  # fmt: skip


@dataclass(frozen=True, eq=False)
class ReachingResult:
    """Per-controller statistics and per-trial records of one benchmark run."""

    robot: str
    seed: int
    controllers: dict[str, ControllerStats]
    outcomes: dict[str, np.ndarray]
    steps: dict[str, np.ndarray]
    w: dict[str, np.ndarray]
    all_arrived: np.ndarray
    best: str

    def as_json(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "seed": self.seed,
            "trials": int(self.all_arrived.shape[0]),
            "all_arrived_trials": int(self.all_arrived.sum()),
            "controllers": {k: v.as_dict() for k, v in self.controllers.items()},
            "best": self.best,
        }

    def table(self) -> str:
        rows = ["| controller | arrived | failed | missed | mean w | final w | mean steps |",
                "|---|---|---|---|---|---|---|"]  # fmt: skip
        for name, s in self.controllers.items():
            rows.append(f"| {name} | {100 * s.arrived:.1f}% | {100 * s.failed:.1f}% | "
                        f"{100 * s.missed:.1f}% | {s.mean_w:.4f} | {s.final_w:.4f} | "
                        f"{s.mean_steps:.1f} |")  # fmt: skip
        return "\n".join(rows)

    def write(self, out: str | Path, plot_trials: int = 4) -> list[Path]:
        """trials.csv (one row per controller and trial) and w.png (w against time)."""
        from matplotlib.figure import Figure

        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        csv_path = d / "trials.csv"
        with csv_path.open("w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(["controller", "trial", "outcome", "steps", "mean_w", "final_w"])
            for name in self.controllers:
                for i, o in enumerate(self.outcomes[name]):
                    series = self.w[name][i, : self.steps[name][i] + 1]
                    wr.writerow([name, i, OUTCOMES[int(o)], int(self.steps[name][i]),
                                 float(np.nanmean(series)), float(series[-1])])  # fmt: skip
        fig = Figure(figsize=(6.4 * 0.75 * plot_trials, 3.6), layout="constrained")
        picks = np.flatnonzero(self.all_arrived)[:plot_trials]
        for k, i in enumerate(picks, start=1):
            ax = fig.add_subplot(1, len(picks), k)
            for name in self.controllers:
                series = self.w[name][i, : self.steps[name][i] + 1]
                ax.plot(np.arange(series.size) * PROTOCOL.dt, series, label=name)
            ax.set_title(f"trial {i}", fontsize=9)
            ax.set_xlabel("t [s]")
            if k == 1:
                ax.set_ylabel("manipulability w")
                ax.legend(fontsize=7)
        png = d / "w.png"
        fig.savefig(png, dpi=120)
        return [csv_path, png]


def trials_chunk(
    robot: str,
    law: str,
    starts: np.ndarray,
    poses: np.ndarray,
    protocol: tuple[float, float, float, float, int],
) -> np.ndarray:
    """One piece of a distributed run: (N, 2 + steps) rows [outcome, steps, w...].

    A top-level function of plain values, so that Dask ships it by reference.
    """
    k, gain, threshold, dt, max_steps = protocol
    proto = Protocol(k=k, gain=gain, threshold=threshold, dt=dt, max_steps=int(max_steps))
    r = benchmark_robot(robot)
    o, s, w = run_trials(make_law(law, r), starts, poses, proto, None)
    return np.column_stack([o.astype(float), s.astype(float), w])


def reaching_benchmark(
    robot: str = "panda",
    trials: int = 2000,
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    protocol: Protocol = PROTOCOL,
    progress: Callable[[float], None] | None = None,
    scheduler: str | None = None,
    chunks: int = 8,
) -> ReachingResult:
    """Run every controller on the same seeded trials (Haviland & Corke's protocol).

    With ``scheduler`` (a Dask distributed scheduler's address) the trials run
    in ``chunks`` pieces on the cluster; the result is the same as here.
    """
    names = names_or_default(controllers)
    if trials < 1:
        raise InputError(f"the benchmark needs at least one trial, got {trials}")
    from ..memory import require_memory

    # the w series of every trial and controller, with the starts and goal poses
    require_memory(8.0 * trials * (len(names) * (protocol.max_steps + 6) + 40),
                   f"{trials} trials of {len(names)} controllers", "use fewer --trials")  # fmt: skip
    r = benchmark_robot(robot)
    starts, _, poses = sample_trials(r, trials, seed, protocol.k)
    outcomes: dict[str, np.ndarray] = {}
    steps: dict[str, np.ndarray] = {}
    ws: dict[str, np.ndarray] = {}
    total = len(names) * trials
    for c, name in enumerate(names):
        if scheduler:
            from ..analysis.sweep import run_chunks

            parts = np.array_split(np.arange(trials), max(1, min(chunks, trials)))
            proto = (protocol.k, protocol.gain, protocol.threshold, protocol.dt, protocol.max_steps)
            args = [(robot, name, starts[idx], poses[idx], proto) for idx in parts]
            rows = np.vstack(run_chunks(trials_chunk, args, key="reaching", scheduler=scheduler))
            o, s, w = rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64), rows[:, 2:]
        else:
            law = make_law(name, r)

            def tick(i: int, c: int = c) -> None:
                if progress is not None and i % 50 == 0:
                    progress((c * trials + i) / total)

            o, s, w = run_trials(law, starts, poses, protocol, tick)
        outcomes[name], steps[name], ws[name] = o, s, w
    if progress is not None:
        progress(1.0)
    all_arrived = np.all([outcomes[n] == ARRIVED for n in names], axis=0)
    stats = {}
    for name in names:
        o, s, w = outcomes[name], steps[name], ws[name]
        means = np.array([np.nanmean(w[i, : s[i] + 1]) for i in range(trials)])
        finals = np.array([w[i, s[i]] for i in range(trials)])
        arrived = o == ARRIVED
        sel = all_arrived
        stats[name] = ControllerStats(
            arrived=float(arrived.mean()),
            failed=float((o == FAILED).mean()),
            missed=float((o == MISSED).mean()),
            mean_w=float(means[sel].mean()) if sel.any() else float("nan"),
            final_w=float(finals[sel].mean()) if sel.any() else float("nan"),
            mean_steps=float(s[arrived].mean()) if arrived.any() else float("nan"),
            trials=trials,
        )
    ours = [n for n in names if not LAWS[n].published]
    best = BEST if BEST in names else (max(ours, key=lambda n: stats[n].mean_w) if ours else "")
    return ReachingResult(r.name, seed, stats, outcomes, steps, ws, all_arrived, best)
