"""Figures 3 and 4: singularity avoidance on the planar 3R arm (section 5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.workspace import PlanarArm3R, planar_best_w_rows
from ..kinematics import manipulation_vector
from ..plotting import plot_stroboscopic, plot_time_series
from ..simulation import Result, get_scenario
from .comparison import Comparison

PAPER_R0 = (0.45, 0.84)  # as printed in section 5
PAPER_SETTLING_TIME = 4.0  # "in about 4 sec the state is around the maximum manipulability state"


def best_w_along(result: Result, times: np.ndarray) -> np.ndarray:
    """Max of w over the self-motion of the reference end point at each time.

    Closed-form planar 3R inverse kinematics over 3,600 end angles (the
    tests check it against the traced self-motion).
    """
    arm = PlanarArm3R.from_robot(get_scenario("yoshikawa-fig3").robot())
    out = []
    for t in times:
        k = int(np.argmin(np.abs(result.t - t)))
        x, y = result.r_ref[k]
        out.append(float(planar_best_w_rows(arm, np.array([x]), np.array([y]), phis=3600)[0, 0]))
    return np.array(out)


def run(out: Path) -> tuple[list[Comparison], list[Path], list[str]]:
    sc = get_scenario("yoshikawa-fig3")
    arm = sc.robot()
    pinv = sc.run("pseudoinverse")
    grad = sc.run("manipulability")
    times = np.arange(0.0, 10.01, 0.25)
    best = best_w_along(grad, times)
    grad_at = np.interp(times, grad.t, grad.w)
    reached = times[grad_at >= 0.95 * best]
    settle = float(reached[0]) if reached.size else float("nan")
    stays = bool(reached.size and np.all(grad_at[times >= settle] >= 0.95 * best[times >= settle]))
    r0 = manipulation_vector(arm, sc.q0)
    k4 = int(np.searchsorted(pinv.t, 4.0))
    theta2_dev = float(np.max(np.abs(np.degrees(pinv.q[k4:, 1]) - 180.0)))
    k1 = sc.k1
    rows = [
        Comparison("Figure 3", "r(0) x", PAPER_R0[0], float(r0[0]), 5e-3, "m"),
        Comparison(
            "Figure 3", "r(0) y", PAPER_R0[1], float(r0[1]), 5e-3, "m",
            "paper misprint: the stated lengths and angles give 0.792; the angles are used",
            known_discrepancy=True,
        ),
        Comparison(
            "Figure 4", "(4.8): time to 95% of the best w [s]", PAPER_SETTLING_TIME, settle, 1.0,
            "s", "stays there to t = 10 s" if stays else "does NOT stay there",
        ),
    ]  # fmt: skip
    notes = [
        f"Figure 3/4 (5.3): w falls from {pinv.w[0]:.4f} to {pinv.w.min():.4f} at "
        f"t = {pinv.t[int(np.argmin(pinv.w))]:.2f} s; from t = 4 s on theta2 stays within "
        f"{theta2_dev:.2f} deg of 180 (the elbow stays folded; the law cannot leave the singularity).",
        f"Figure 3/4 (4.8), k1 = {k1:g}: w rises from {grad.w[0]:.4f} to {grad.w[-1]:.4f}; the best "
        f"w over the self-motion of the current end point is {best[-1]:.4f} at t = 10 s.",
        f"Tracking error: {pinv.tracking_error.max():.2e} m with (5.3), "
        f"{grad.tracking_error.max():.2e} m with (4.8) (RK4, dt = {sc.dt:g} s, no feedback).",
    ]
    fig3 = out / "figure3.png"
    plot_stroboscopic(
        arm, [("(a) q̇ = J⁺ṙ*  (5.3)", pinv), (f"(b) (4.8), k1 = {k1:g}", grad)], every=0.5,
        suptitle="Figure 3: singularity avoidance, arm drawn every 0.5 s", path=fig3,
    )  # fmt: skip
    fig4 = out / "figure4.png"
    plot_time_series(
        [("(a) (5.3)", pinv), (f"(b) (4.8), k1 = {k1:g}", grad)],
        title="Figure 4: measure of manipulability",
        reference=(times, best, "best w over the self-motion of r*(t)"), path=fig4,
    )  # fmt: skip
    for name, res in (("pseudoinverse", pinv), ("manipulability", grad)):
        res.save_csv(out / f"figure3_{name}.csv")
    return rows, [fig3, fig4], notes
