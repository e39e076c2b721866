"""Figure 8 run in MuJoCo (``reproduce --physics``): the same three laws on the simulated
Panda at torque level, contacts on, with the true distance to the ball."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..simulation import get_scenario
from .comparison import Comparison
from .figure8 import LAWS


def run(out: Path) -> tuple[list[Comparison], list[Path], list[str]]:
    from ..physics import simulate_physics  # MuJoCo: only with --physics

    sc = get_scenario("yoshikawa-fig8")
    runs = {
        name: simulate_physics(sc.controller(name), sc.trajectory, np.asarray(sc.q0),
                               duration=sc.duration, dt=sc.dt, obstacles=sc.obstacles)
        for name, _ in LAWS
    }  # fmt: skip

    def touches(name: str) -> float:
        return float(runs[name].physics["first_contact"] is not None)

    def dist(name: str) -> float:
        return float(runs[name].physics["min_distance"]["ball"])

    rows = [
        Comparison("Figure 6 (MuJoCo)", "(5.3)+(6.4) touches the ball (1 = yes)", 1.0,
                   touches("pseudoinverse"), 0.0, "",
                   f"true min distance {dist('pseudoinverse'):.3f} m"),
        Comparison("Figure 8 (MuJoCo)", "(6.3)+(6.4) touches the ball (1 = yes)", 0.0,
                   touches("reference-posture"), 0.0, "",
                   f"true min distance {dist('reference-posture'):.3f} m"),
    ]  # fmt: skip
    p = runs["pseudoinverse"].physics
    notes = [
        "Figure 8 in MuJoCo: computed torque on the project's M(q), C(q, q_dot) q_dot and "
        f"g(q) at 1 kHz, the law's q_dot ramped across each tick (reference {p['reference']}) "
        f"(kp {p['kp'][0]:g} 1/s^2, kd {p['kd'][0]:g} 1/s), the law at its dt = {sc.dt:g} s, "
        "contacts on; distances are MuJoCo's mj_geomDistance on the catalog Panda's capsules.",
        f"Pseudo-inverse in MuJoCo: first contact at {p['first_contact']:.3f} s; pushing into "
        f"the ball its peak |tau|/effort is {p['peak_torque_ratio']:.3g} (torque clipped: "
        f"{p['torque_clipped']}).",
        f"Clearance law in MuJoCo: true min distance {dist('clearance'):.3f} m, touches the "
        f"ball: {bool(touches('clearance'))}.",
    ]
    import matplotlib.pyplot as plt  # matplotlib: only when plotting

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, label in LAWS:
        s = runs[name].series()
        ax.plot(s["t"], s["distance"][:, 0], label=label)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("true distance to the ball [m]")
    ax.set_title("Figure 8 in MuJoCo: distance of the arm to the ball")
    ax.legend()
    path = out / "figure8_physics.png"
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return rows, [path], notes
