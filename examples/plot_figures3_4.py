"""
Figures 3 and 4: avoiding a singularity
=======================================

The paper's section 5 moves the end point of a planar 3R arm (model
``yoshikawa-fig3``) straight down at 0.01 m/s for 10 s from
θ(0) = [-90°, 175°, 0°], once with the pseudo-inverse law (5.3)

.. math:: \\dot q = J^+ \\dot r^*

and once with gradient projection (4.8) on w, with :math:`k_1 = 5`:

.. math:: \\dot q = J^+ \\dot r^* + k_1 (I - J^+ J) \\frac{\\partial w}{\\partial q}^T.

With (5.3) the elbow stays folded and w falls towards zero; with (4.8) the
arm uses its self-motion to raise w while the end point follows the same line.
"""

from redundancy.plotting import plot_stroboscopic, plot_time_series
from redundancy.simulation import get_scenario

scenario = get_scenario("yoshikawa-fig3")
arm = scenario.robot()
pinv = scenario.run("pseudoinverse")
grad = scenario.run("manipulability")  # (4.8) with w, k1 from the scenario (5)

for name, run in (("(5.3)", pinv), ("(4.8)", grad)):
    print(
        f"{name}: w from {run.w[0]:.4f} to {run.w[-1]:.4f} (min {run.w.min():.4f}), "
        f"tracking error at most {run.tracking_error.max():.1e} m"
    )

fig3 = plot_stroboscopic(
    arm, [("(a) pseudo-inverse (5.3)", pinv), ("(b) gradient projection (4.8)", grad)], every=0.5
)

# %%
# Figure 4: w against time
# ------------------------

fig4 = plot_time_series([("(a) (5.3)", pinv), ("(b) (4.8)", grad)], title="Figure 4")
