"""
Figures 6 to 8: passing an obstacle with a taught posture
=========================================================

Section 6 of the paper moves the hand along a line while the forearm must stay
clear of an obstacle. UJIBOT's kinematics are not published, so the scenario
``yoshikawa-fig8`` stages the experiment on the Franka Panda: a ball of radius
0.05 m sits where the pseudo-inverse law's forearm passes.

The reference-posture law (6.3) with the task-error feedback (6.4),

.. math::

    \\dot q = J^+ \\dot r^*_M + k_1 (I - J^+ J)\\, H_2 (q_r - q), \\qquad
    \\dot r^*_M = \\dot r^* - H_1 (r - r^*),

pulls the arm towards a taught posture :math:`q_r` that clears the ball, in
the null space of the hand's task.
"""

from redundancy.plotting import plot_stroboscopic, plot_time_series
from redundancy.simulation import get_scenario

scenario = get_scenario("yoshikawa-fig8")
robot = scenario.robot()
laws = {
    "pseudoinverse": "(5.3)+(6.4)",
    "reference-posture": "(6.3)+(6.4), taught posture",
    "clearance": "clearance criterion",
}
runs = {name: scenario.run(name) for name in laws}
for name, run in runs.items():
    hit = "hits the ball" if run.collision is not None else "clear"
    print(
        f"{laws[name]:<28} min clearance {run.min_clearance:+.3f} m ({hit}), "
        f"hand error at most {run.tracking_error.max():.1e} m"
    )

labelled = [(label, runs[name]) for name, label in laws.items()]
fig = plot_stroboscopic(robot, labelled, every=1.0, obstacles=scenario.obstacles)

# %%
# Clearance and manipulability along the run
# ------------------------------------------

fig_clearance = plot_time_series(labelled, series="clearance", ylabel="clearance [m]")
fig_w = plot_time_series(labelled, title="manipulability")
