"""Figure 2: three postures of one end point and their manipulability (section 2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis import manipulability, self_motion
from ..kinematics import manipulation_vector
from ..models import get_model
from ..plotting import plot_postures
from .comparison import Comparison

# Postures and values as printed in the paper's Figure 2 caption [deg].
POSTURES = {
    "θa": ((-34.1, 155.9, 28.2), 0.082),
    "θb": ((-20.1, 146.4, 53.7), 0.101),
    "θc": ((-4.7, 138.8, 75.9), 0.110),
}
END_POINT = (0.200, 0.670)
SELF_MOTION_RANGE = (0.051, 0.110)


def run(out: Path) -> tuple[list[Comparison], list[Path], list[str]]:
    arm = get_model("yoshikawa-fig2")
    rows: list[Comparison] = []
    for label, (deg, w_paper) in POSTURES.items():
        q = np.radians(deg)
        rows.append(
            Comparison("Figure 2", f"w({label})", w_paper, float(manipulability(arm, q)), 5e-4)
        )
        r = manipulation_vector(arm, q)
        for k, axis in enumerate("xy"):
            rows.append(
                Comparison(
                    "Figure 2",
                    f"{axis}({label})",
                    END_POINT[k],
                    float(r[k]),
                    1e-3,
                    "m",
                    "angles printed to 0.1 deg move the end point by up to 1 mm",
                )
            )
    sm = self_motion(arm, END_POINT, step=0.02)
    lo, hi = SELF_MOTION_RANGE
    rows.append(
        Comparison(
            "Figure 2",
            "min w over self-motion",
            lo,
            sm.w_min,
            5e-4,
            "",
            f"{len(sm.branches)} branches traced",
        )
    )
    rows.append(
        Comparison(
            "Figure 2",
            "max w over self-motion",
            hi,
            sm.w_max,
            5e-4,
            "",
            "best posture [deg]: " + ", ".join(f"{v:.1f}" for v in np.degrees(sm.q_best)),
        )
    )
    path = out / "figure2.png"
    plot_postures(
        arm,
        [(label, np.radians(deg)) for label, (deg, _) in POSTURES.items()],
        title="Figure 2: arm postures and manipulability ellipses, end point (0.200, 0.670) m",
        ellipse_scale=0.5,
        path=path,
    )
    return rows, [path], []
