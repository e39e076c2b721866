"""The two-hand reaching step on TIAGo dual: tasks-two-hands and
tasks-two-hands-manipulability against mink's and pink's (issue 23).

The same steps the reaching benchmark times (``redundancy benchmark reaching --robot
tiago_dual --peers mink,pink``, :mod:`redundancy.reaching.two_hands`), each law's own
``step(q, poses, nus)`` from the benchmark's classes: ours is one compiled call (both
hands' targets, their checks and the QP, :meth:`redundancy.tasks.IKSolver.solve_twists`);
a peer's is its whole step (its FK, both targets, its solve), its FK of both hands
checked against ours (1e-9) first.

The states are those that ``tasks-two-hands`` passes through on the first trials of
seed 0 (q, both hands' poses, the servo's commands). Every law steps through all of
them; its time per step is the thread CPU time (``time.thread_time``, median of 7), so
on a shared machine a peer's long Python step is not charged the time it waited for a
core, which the reaching benchmark's wall clock does charge. Run it alone with
``python -m benchmarks.two_hands_step``; ``python -m benchmarks`` reports the ratios
``two_hands_vs_mink`` and ``two_hands_vs_pink`` (peer / ours, at least 20), and the same
for the manipulability law, ``two_hands_manipulability_vs_mink`` and ``_vs_pink``.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from .timing import median_seconds

#: (target, "min"): our two-hand steps against each peer's (issue 23: 20x mink and pink);
#: ``two_hands_*`` is tasks-two-hands, ``two_hands_manipulability_*`` its manipulability law
TARGETS: dict[str, tuple[float, str]] = {
    "two_hands_vs_mink": (20.0, "min"),
    "two_hands_vs_pink": (20.0, "min"),
    "two_hands_manipulability_vs_mink": (20.0, "min"),
    "two_hands_manipulability_vs_pink": (20.0, "min"),
}

TRIALS = 4  # the trials whose states are stepped through (about 60 steps each)


def trial_states(
    law: Any, robot: Any, trials: int
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(q, hands' poses (2, 4, 4), commands (2, 6)) of every step of our law's first trials."""
    from redundancy.control.reach_kernels import advance
    from redundancy.kinematics.tree import frame_jacobians
    from redundancy.reaching.protocol import PROTOCOL
    from redundancy.reaching.two_hands import sample_two_hand_trials, two_hand_errors

    s = PROTOCOL.settings()
    lo = np.ascontiguousarray(robot.lower, dtype=float)
    hi = np.ascontiguousarray(robot.upper, dtype=float)
    checked = s.checked(robot.n)
    starts, _, goals = sample_two_hand_trials(robot, trials, 0)
    out = []
    for i in range(trials):
        q = starts[i].copy()
        law.prepare(q.copy())
        for _ in range(s.max_steps):
            T, _ = frame_jacobians(robot, q, list(robot.tips))
            nus = np.zeros((2, 6))
            if np.all(two_hand_errors(T, goals[i], s.gain, nus) < s.threshold):
                break
            out.append((q.copy(), np.ascontiguousarray(T), nus))
            advance(q, law.step(q.copy(), T, nus.copy()), s.dt, lo, hi, checked)
    return out


def bench_two_hands(add: Any, scale: float) -> dict[str, float]:
    """Time each law's two-hand step over the same states; returns the ratios (peer / ours)."""
    from redundancy.errors import InputError, ModelError
    from redundancy.reaching.peers.two_hands import make_two_hand_peer
    from redundancy.reaching.protocol import PROTOCOL
    from redundancy.reaching.two_hands import make_two_hand_law, two_hand_robot

    try:
        robot = two_hand_robot("tiago_dual")
    except ModelError as exc:
        print(f"benchmarks: two_hands left out: {exc}", file=sys.stderr)
        return {}
    dt = PROTOCOL.dt
    ours = make_two_hand_law("tasks-two-hands", robot, dt)
    states = trial_states(ours, robot, max(1, int(TRIALS * scale)))
    q0 = states[0][0]

    def steps(law: Any) -> Any:
        law.prepare(q0.copy())
        return lambda: [law.step(q, T, nus) for q, T, nus in states]

    work = "two_hands_step/tiago_dual"
    t_ours = median_seconds(steps(ours), number=max(2, int(20 * scale))) / len(states)
    add(work, "redundancy", t_ours, states=len(states))
    # the manipulability law on the same states (q, poses, commands): its step is timed
    # where tasks-two-hands went, which is the protocol's path up to a few steps
    manip = make_two_hand_law("tasks-two-hands-manipulability", robot, dt)
    t_manip = median_seconds(steps(manip), number=max(2, int(20 * scale))) / len(states)
    add(work, "redundancy-manipulability", t_manip, states=len(states))
    ratios: dict[str, float] = {}
    for peer in ("mink", "pink"):
        try:
            law = make_two_hand_peer(peer, robot, dt)  # FK of both hands checked (1e-9)
        except InputError as exc:
            print(f"benchmarks: two_hands_vs_{peer} left out: {exc}", file=sys.stderr)
            continue
        t = median_seconds(steps(law), number=1) / len(states)
        add(work, peer, t, states=len(states))
        ratios[f"two_hands_vs_{peer}"] = t / t_ours
        ratios[f"two_hands_manipulability_vs_{peer}"] = t / t_manip
    return ratios


def main() -> None:
    def add(work: str, impl: str, seconds: float, **extra: Any) -> None:
        print(f"  {work:<26} {impl:<26} {1e6 * seconds:9.2f} us", flush=True)

    quick = "--quick" in sys.argv[1:]
    for k, v in bench_two_hands(add, 0.25 if quick else 1.0).items():
        want = TARGETS[k][0]
        print(f"  {k:<34} {v:8.2f}x  (target >= {want:g}: {'met' if v >= want else 'NOT met'})")


if __name__ == "__main__":
    main()
