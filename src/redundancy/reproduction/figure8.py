"""Figures 6 to 8: obstacle avoidance with a taught posture (section 6), on the Panda."""

from __future__ import annotations

from pathlib import Path

from ..plotting import plot_stroboscopic, plot_time_series
from ..simulation import get_scenario
from .comparison import Comparison

LAWS = (
    ("pseudoinverse", "(5.3)+(6.4): pseudo-inverse"),
    ("reference-posture", "(6.3)+(6.4): taught posture"),
    ("clearance", "clearance criterion (beyond the paper)"),
)


def run(out: Path) -> tuple[list[Comparison], list[Path], list[str]]:
    sc = get_scenario("yoshikawa-fig8")
    robot = sc.robot()
    runs = {name: sc.run(name) for name, _ in LAWS}
    limits = sc.run("joint-limits")
    pinv, taught = runs["pseudoinverse"], runs["reference-posture"]
    rows = [
        Comparison("Figure 6", "(5.3)+(6.4) hits the obstacle (1 = yes)", 1.0,
                   float(pinv.collision is not None), 0.0, "",
                   f"min clearance {pinv.min_clearance:.3f} m"),
        Comparison("Figure 8", "(6.3)+(6.4) hits the obstacle (1 = yes)", 0.0,
                   float(taught.collision is not None), 0.0, "",
                   f"min clearance {taught.min_clearance:.3f} m"),
        Comparison("Figure 8", "(6.3)+(6.4) hand tracking error, at most", 0.0,
                   float(taught.tracking_error.max()), 1e-3, "m", "the issue asks for 1 mm"),
    ]  # fmt: skip
    notes = [
        f"Figures 6-8 on the Franka Panda (UJIBOT's kinematics are not published): {sc.notes}",
        f"Clearance law (no taught posture): min clearance {runs['clearance'].min_clearance:.3f} m, "
        f"tracking error {runs['clearance'].tracking_error.max():.1e} m.",
        f"Joint-limit law on the same run: joints inside the limits throughout: "
        f"{not bool(limits.limit_hit.any())}.",
        "Geometry: the catalog Panda's link capsules, which enclose the convex hulls of "
        "example-robot-data's Panda collision meshes, the hand and fingers included "
        "(issue 22). Before them the capsules ran joint to joint with radii of 5-8 cm, "
        "did not enclose the links and had no hand; with them the minimum clearances "
        "read -0.115 m (pseudo-inverse), 0.040 m (taught posture) and 0.030 m "
        "(clearance law). The fitted capsules are thinner about several links, so these "
        "read higher now; who hits the ball is unchanged.",
        "Clearance mode: capsules (the fast mode, the laws' default) for the clearance law "
        "and for the recorded clearance of every run. These capsules are the catalog "
        "Panda's own shapes, so clearance_mode='exact' (coal) measures the same capsules "
        "and reads the same to 1e-6 m (tests/test_clearance_modes.py); the mesh hulls "
        "themselves are measured on the URDF Panda (analyze --urdf, tests/test_collision.py).",
    ]
    fig = out / "figure8.png"
    plot_stroboscopic(robot, [(label, runs[name]) for name, label in LAWS], every=1.0,
                      obstacles=sc.obstacles, path=fig,
                      suptitle="Figures 6-8: trajectory control past an obstacle (Panda)")  # fmt: skip
    clr = out / "figure8_clearance.png"
    plot_time_series([(label, runs[name]) for name, label in LAWS], series="clearance",
                     ylabel="clearance [m]", title="Clearance to the obstacle", path=clr)  # fmt: skip
    wfig = out / "figure8_w.png"
    plot_time_series([(label, runs[name]) for name, label in LAWS], title="Manipulability",
                     path=wfig)  # fmt: skip
    return rows, [fig, clr, wfig], notes
