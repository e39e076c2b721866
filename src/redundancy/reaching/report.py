"""Running the reaching benchmark and summarizing it per controller."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control.reach_kernels import ARRIVED, FAILED, MISSED
from ..errors import InputError
from .protocol import (
    LAWS,
    PROTOCOL,
    REFERENCE,
    Protocol,
    TrialRecords,
    benchmark_robot,
    make_law,
    names_or_default,
    sample_trials,
    trial_records,
)

__all__ = [
    "ControllerStats",
    "PairedStats",
    "ReachingResult",
    "paired_stats",
    "reaching_benchmark",
    "summarize",
    "two_hand_benchmark",
]

OUTCOMES = {ARRIVED: "arrived", FAILED: "failed", MISSED: "missed"}


@dataclass(frozen=True)
class ControllerStats:
    """Fractions of outcomes, w averaged over the trials in which every controller
    arrived, and the law's time.

    Attributes:
        arrived, failed, missed: fractions of the trials; not_arrived = failed + missed.
        mean_w: mean over the all-arrived trials of each trial's time-mean w.
        final_w: mean over the all-arrived trials of w at arrival.
        mean_steps: mean steps of the trials this law arrived in.
        trials: number of trials.
        step_time: median over the trials of the wall time per step [s] (planning excluded);
            for a peer, of its own whole step (its FK, target and solve) [s].
        plan_time: median over the trials of the planning time [s] (0 for a reactive law).
        plan_time_mean: its mean [s].
    """

    arrived: float
    failed: float
    missed: float
    mean_w: float
    final_w: float
    mean_steps: float
    trials: int
    step_time: float = math.nan
    plan_time: float = 0.0
    plan_time_mean: float = 0.0

    @property
    def not_arrived(self) -> float:
        """failed + missed."""
        return self.failed + self.missed

    def as_dict(self) -> dict[str, Any]:
        return {"arrived": self.arrived, "failed": self.failed, "missed": self.missed,
                "not_arrived": self.not_arrived, "mean_w": self.mean_w,
                "final_w": self.final_w, "mean_steps": self.mean_steps, "trials": self.trials,
                "step_time": self.step_time, "plan_time": self.plan_time,
                "plan_time_mean": self.plan_time_mean}  # fmt: skip


@dataclass(frozen=True)
class PairedStats:
    """The best law against the reference, trial by trial.

    Attributes:
        best, reference: the two laws.
        trials_both_arrived: trials in which both arrived (the pairs).
        mean_w_difference: mean over the pairs of (best's time-mean w - reference's).
        standard_error: its standard error, sd / sqrt(pairs) (sample sd, ddof 1).
        only_best_arrived, only_reference_arrived: trials that only one of them reached.
    """

    best: str
    reference: str
    trials_both_arrived: int
    mean_w_difference: float
    standard_error: float
    only_best_arrived: int
    only_reference_arrived: int

    def as_dict(self) -> dict[str, Any]:
        return {"best": self.best, "reference": self.reference,
                "trials_both_arrived": self.trials_both_arrived,
                "mean_w_difference": self.mean_w_difference,
                "standard_error": self.standard_error,
                "only_best_arrived": self.only_best_arrived,
                "only_reference_arrived": self.only_reference_arrived}  # fmt: skip


def paired_stats(
    best: str,
    reference: str,
    mean_w_best: np.ndarray,
    mean_w_reference: np.ndarray,
    arrived_best: np.ndarray,
    arrived_reference: np.ndarray,
) -> PairedStats:
    """The paired comparison of two laws from per-trial time-mean w (N,) and arrivals (N,)."""
    both = arrived_best & arrived_reference
    d = mean_w_best[both] - mean_w_reference[both]
    k = int(both.sum())
    return PairedStats(
        best=best, reference=reference, trials_both_arrived=k,
        mean_w_difference=float(d.mean()) if k else math.nan,
        standard_error=float(d.std(ddof=1) / math.sqrt(k)) if k > 1 else math.nan,
        only_best_arrived=int((arrived_best & ~arrived_reference).sum()),
        only_reference_arrived=int((arrived_reference & ~arrived_best).sum()),
    )  # fmt: skip


def time_means(records: TrialRecords) -> np.ndarray:
    """(N,) each trial's mean of w over its configurations."""
    w, s = records.w, records.steps
    return np.array([np.nanmean(w[i, : s[i] + 1]) for i in range(s.shape[0])])


@dataclass(frozen=True, eq=False)
class ReachingResult:
    """Per-controller statistics and per-trial records of one benchmark run."""

    robot: str
    seed: int
    controllers: dict[str, ControllerStats]
    records: dict[str, TrialRecords]
    all_arrived: np.ndarray
    best: str
    paired: PairedStats | None
    limit_check: str = "all"
    peers: dict[str, dict[str, str]] | None = None
    paired_peers: dict[str, PairedStats] | None = None
    acceleration_limits: bool = False

    @property
    def outcomes(self) -> dict[str, np.ndarray]:
        """Law -> (N,) outcome codes."""
        return {k: r.outcome for k, r in self.records.items()}

    @property
    def steps(self) -> dict[str, np.ndarray]:
        """Law -> (N,) steps taken."""
        return {k: r.steps for k, r in self.records.items()}

    @property
    def w(self) -> dict[str, np.ndarray]:
        """Law -> (N, max_steps + 2) w series."""
        return {k: r.w for k, r in self.records.items()}

    def as_json(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "seed": self.seed,
            "seeds": [self.seed],
            "trials": int(self.all_arrived.shape[0]),
            "limit_check": self.limit_check,
            "acceleration_limits": self.acceleration_limits,
            "all_arrived_trials": int(self.all_arrived.sum()),
            "controllers": {k: v.as_dict() for k, v in self.controllers.items()},
            "best": self.best,
            "paired": self.paired.as_dict() if self.paired is not None else None,
            **({"peers": self.peers,
                "paired_peers": {k: v.as_dict() for k, v in (self.paired_peers or {}).items()}}
               if self.peers is not None else {}),
        }  # fmt: skip

    def table(self) -> str:
        rows = ["| controller | arrived | failed | missed | not arrived | mean w | final w | "
                "mean steps | time per step | planning per trial |",
                "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for name, s in self.controllers.items():
            plan = (f"{1e3 * s.plan_time:.2f} ms (mean {1e3 * s.plan_time_mean:.2f} ms)"
                    if s.plan_time_mean > 0 else "none")  # fmt: skip
            rows.append(f"| {name} | {100 * s.arrived:.1f}% | {100 * s.failed:.1f}% | "
                        f"{100 * s.missed:.1f}% | {100 * s.not_arrived:.1f}% | {s.mean_w:.4f} | "
                        f"{s.final_w:.4f} | {s.mean_steps:.1f} | {1e6 * s.step_time:.0f} us | "
                        f"{plan} |")  # fmt: skip
        return "\n".join(rows)

    def paired_line(self, p: PairedStats | None = None) -> str:
        """One sentence: the best law against the reference (or ``p``), paired (empty
        without both)."""
        p = self.paired if p is None else p
        if p is None:
            return ""
        return (f"{p.best} against {p.reference}, paired over the {p.trials_both_arrived} trials "
                f"both arrived in: mean w difference {p.mean_w_difference:+.4f} (standard error "
                f"{p.standard_error:.4f}); only {p.best} arrived in {p.only_best_arrived}, "
                f"only {p.reference} in {p.only_reference_arrived}")  # fmt: skip

    def write(self, out: str | Path, plot_trials: int = 4) -> list[Path]:
        """trials.csv (one row per controller and trial) and w.png (w against time)."""
        from matplotlib.figure import Figure

        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        csv_path = d / "trials.csv"
        with csv_path.open("w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(["controller", "seed", "trial", "outcome", "steps", "mean_w", "final_w",
                         "seconds", "plan_seconds"])  # fmt: skip
            for name, r in self.records.items():
                means = time_means(r)
                for i, o in enumerate(r.outcome):
                    wr.writerow([name, self.seed, i, OUTCOMES[int(o)], int(r.steps[i]),
                                 float(means[i]), float(r.w[i, r.steps[i]]), float(r.seconds[i]),
                                 float(r.plan_seconds[i])])  # fmt: skip
        fig = Figure(figsize=(6.4 * 0.75 * plot_trials, 3.6), layout="constrained")
        picks = np.flatnonzero(self.all_arrived)[:plot_trials]
        for k, i in enumerate(picks, start=1):
            ax = fig.add_subplot(1, len(picks), k)
            for name, r in self.records.items():
                series = r.w[i, : r.steps[i] + 1]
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
    protocol: tuple[float, float, float, float, int, str]
    | tuple[float, float, float, float, int, str, bool],
) -> np.ndarray:
    """One piece of a distributed run: (N, 4 + steps) rows [outcome, steps, seconds,
    plan seconds, w...].

    A top-level function of plain values, so that Dask ships it by reference.
    """
    k, gain, threshold, dt, max_steps, limit_check, *rest = protocol
    proto = Protocol(k=k, gain=gain, threshold=threshold, dt=dt, max_steps=int(max_steps),
                     limit_check=limit_check, acceleration_limits=bool(rest and rest[0]))  # fmt: skip
    r = trial_records(make_law(law, benchmark_robot(robot)), starts, poses, proto)
    return np.column_stack([r.outcome.astype(float), r.steps.astype(float), r.seconds,
                            r.plan_seconds, r.w])  # fmt: skip


def best_law(names: Sequence[str], stats: dict[str, ControllerStats]) -> str:
    """The project's law (not published) with the fewest failures, then the most
    arrivals, then the highest mean w; "" when the run has none."""
    ours = [n for n in names if not LAWS[n].published]
    if not ours:
        return ""
    return min(ours, key=lambda n: (stats[n].failed, -stats[n].arrived, -stats[n].mean_w))


def summarize(
    ran: Sequence[str],
    records: dict[str, TrialRecords],
    step_times: dict[str, float],
    trials: int,
) -> tuple[np.ndarray, dict[str, ControllerStats], dict[str, np.ndarray]]:
    """(all-arrived mask (N,), each law's :class:`ControllerStats`, each law's per-trial
    time-mean w (N,)); ``step_times`` overrides a law's step time (a peer's own)."""
    all_arrived = np.all([records[n].outcome == ARRIVED for n in ran], axis=0)
    stats = {}
    means = {}
    for name in ran:
        rec = records[name]
        o, s, w = rec.outcome, rec.steps, rec.w
        means[name] = time_means(rec)
        finals = np.array([w[i, s[i]] for i in range(trials)])
        arrived = o == ARRIVED
        sel = all_arrived
        stats[name] = ControllerStats(
            arrived=float(arrived.mean()),
            failed=float((o == FAILED).mean()),
            missed=float((o == MISSED).mean()),
            mean_w=float(means[name][sel].mean()) if sel.any() else math.nan,
            final_w=float(finals[sel].mean()) if sel.any() else math.nan,
            mean_steps=float(s[arrived].mean()) if arrived.any() else math.nan,
            trials=trials,
            step_time=step_times.get(name, float(np.median(rec.step_seconds))),
            plan_time=float(np.median(rec.plan_seconds)),
            plan_time_mean=float(np.mean(rec.plan_seconds)),
        )
    return all_arrived, stats, means


def two_hand_benchmark(
    robot: str = "tiago_dual",
    trials: int = 2000,
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    protocol: Protocol = PROTOCOL,
    progress: Callable[[float], None] | None = None,
    peers: Sequence[str] = (),
) -> ReachingResult:
    """The two-hand protocol (:mod:`redundancy.reaching.two_hands`) on a two-arm robot:
    the project's two-hand laws and the ``peers`` on the same seeded trials, summarized
    as :func:`reaching_benchmark` summarizes the single-arm one (the best law: the
    fewest failures, then the most arrivals, then the highest mean w; each peer paired
    with it). The step time of every law is its own step (the peers' whole step: FK,
    targets, solve), median over the trials of each trial's mean."""
    from . import two_hands as TH

    names = TH.names_or_default(controllers)
    r = TH.two_hand_robot(robot)
    peer_laws = []
    if peers:
        from .peers import check_names
        from .peers.two_hands import make_two_hand_peer

        for p in check_names(list(peers)):
            peer_laws.append(make_two_hand_peer(p, r, protocol.dt))
    if trials < 1:
        raise InputError(f"the benchmark needs at least one trial, got {trials}")
    starts, _, poses = TH.sample_two_hand_trials(r, trials, seed, protocol.k)
    laws = [TH.make_two_hand_law(n, r, protocol.dt) for n in names] + peer_laws
    records: dict[str, TrialRecords] = {}
    own: dict[str, float] = {}
    total = len(laws) * trials
    for c, law in enumerate(laws):

        def tick(i: int, c: int = c) -> None:
            if progress is not None and i % 50 == 0:
                progress((c * trials + i) / total)

        records[law.name], per_trial = TH.two_hand_records(law, starts, poses, protocol, tick)
        ok = per_trial[np.isfinite(per_trial)]
        own[law.name] = float(np.median(ok)) if ok.size else math.nan
    if progress is not None:
        progress(1.0)
    ran = [law.name for law in laws]
    all_arrived, stats, means = summarize(ran, records, own, trials)
    best = min(names, key=lambda n: (stats[n].failed, -stats[n].arrived, -stats[n].mean_w))
    setups = None
    paired_peers = None
    if peer_laws:
        setups = {law.peer: law.describe() for law in peer_laws}
        paired_peers = {law.peer: paired_stats(best, law.peer, means[best], means[law.peer],
                                               records[best].outcome == ARRIVED,
                                               records[law.peer].outcome == ARRIVED)
                        for law in peer_laws}  # fmt: skip
    return ReachingResult(r.name, seed, stats, records, all_arrived, best, None,
                          protocol.limit_check, setups, paired_peers)  # fmt: skip


def reaching_benchmark(
    robot: str = "panda",
    trials: int = 2000,
    seed: int = 0,
    controllers: Sequence[str] | None = None,
    protocol: Protocol = PROTOCOL,
    progress: Callable[[float], None] | None = None,
    scheduler: str | None = None,
    chunks: int = 8,
    peers: Sequence[str] = (),
) -> ReachingResult:
    """Run every controller on the same seeded trials (Haviland & Corke's protocol).

    With ``scheduler`` (a Dask distributed scheduler's address) the trials run
    in ``chunks`` pieces on the cluster; the result is the same as here (but the
    wall times). The best of the project's laws (:func:`best_law`) is compared
    with ``mmc``, trial by trial, when both ran.

    ``peers`` (names from :data:`redundancy.reaching.peers.PEERS`) run on the same trials
    in this process, after their FK is checked against the project's (see
    :mod:`redundancy.reaching.peers`); each is then compared with the best law, trial by
    trial (``paired_peers``). A two-arm robot (``tiago_dual``) runs the two-hand protocol
    (:func:`two_hand_benchmark`). Installing them is the caller's business: an uninstalled
    one raises InputError here (the CLI skips it with a note).
    """
    from .two_hands import TWO_HAND_ROBOTS

    if robot in TWO_HAND_ROBOTS:
        if scheduler:
            raise InputError(f"the two-hand protocol of {robot!r} runs here only; drop --scheduler")
        return two_hand_benchmark(robot, trials, seed, controllers, protocol, progress, peers)
    names = names_or_default(controllers)
    peer_laws = []
    if peers and protocol.acceleration_limits:
        raise InputError("the peers run without acceleration limits: give the protocol's "
                         "acceleration limits without peers")  # fmt: skip
    if peers:
        from .peers import check_names, make_peer

        for p in check_names(list(peers)):
            peer_laws.append(make_peer(p, benchmark_robot(robot), protocol.dt))
    if trials < 1:
        raise InputError(f"the benchmark needs at least one trial, got {trials}")
    from ..memory import require_memory

    # the w series of every trial and controller, with the starts and goal poses
    require_memory(8.0 * trials * (len(names) * (protocol.max_steps + 8) + 40),
                   f"{trials} trials of {len(names)} controllers", "use fewer --trials")  # fmt: skip
    r = benchmark_robot(robot)
    starts, _, poses = sample_trials(r, trials, seed, protocol.k)
    records: dict[str, TrialRecords] = {}
    total = len(names) * trials
    for c, name in enumerate(names):
        if scheduler:
            from ..analysis.sweep import run_chunks

            parts = np.array_split(np.arange(trials), max(1, min(chunks, trials)))
            proto = (protocol.k, protocol.gain, protocol.threshold, protocol.dt, protocol.max_steps,
                     protocol.limit_check, protocol.acceleration_limits)  # fmt: skip
            args = [(robot, name, starts[idx], poses[idx], proto) for idx in parts]
            rows = np.vstack(run_chunks(trials_chunk, args, key="reaching", scheduler=scheduler))
            records[name] = TrialRecords(rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64),
                                         rows[:, 4:], rows[:, 2], rows[:, 3])  # fmt: skip
        else:
            law = make_law(name, r)

            def tick(i: int, c: int = c) -> None:
                if progress is not None and i % 50 == 0:
                    progress((c * trials + i) / total)

            records[name] = trial_records(law, starts, poses, protocol, tick)
    peer_step: dict[str, float] = {}
    for law in peer_laws:
        records[law.peer] = trial_records(law, starts, poses, protocol)
        law.start_trial()  # closes the last trial; the first record is the untimed warm-up
        own = law.trial_step_seconds[1:]
        peer_step[law.peer] = float(np.median(own)) if own else math.nan
    if progress is not None:
        progress(1.0)
    ran = names + [law.peer for law in peer_laws]
    all_arrived, stats, means = summarize(ran, records, peer_step, trials)
    best = best_law(names, stats)
    paired = None
    if best and REFERENCE in names:
        paired = paired_stats(best, REFERENCE, means[best], means[REFERENCE],
                              records[best].outcome == ARRIVED,
                              records[REFERENCE].outcome == ARRIVED)  # fmt: skip
    setups = None
    paired_peers = None
    if peer_laws:
        setups = {law.peer: law.describe() for law in peer_laws}
        paired_peers = {}
        if best:
            for law in peer_laws:
                paired_peers[law.peer] = paired_stats(
                    best, law.peer, means[best], means[law.peer],
                    records[best].outcome == ARRIVED, records[law.peer].outcome == ARRIVED,
                )  # fmt: skip
    return ReachingResult(r.name, seed, stats, records, all_arrived, best, paired,
                          protocol.limit_check, setups, paired_peers,
                          protocol.acceleration_limits)  # fmt: skip
