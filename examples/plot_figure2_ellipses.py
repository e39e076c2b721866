"""
Figure 2: three postures of one end point and their ellipses
============================================================

Yoshikawa's Figure 2 draws the planar 3R arm (model ``yoshikawa-fig2``) in
three postures that put its end point at (0.200, 0.670) m, each with its
manipulability ellipse: the end-point velocities :math:`J\\dot q` reachable
with :math:`\\|\\dot q\\| \\le 1` rad/s. The measure of manipulability

.. math:: w = \\sqrt{\\det J(q) J^T(q)} = \\sigma_1 \\sigma_2

is proportional to the ellipse's area. The paper prints w = 0.082, 0.101 and
0.110 for the three postures.
"""

import numpy as np

import redundancy as rd
from redundancy.plotting import plot_postures

arm = rd.get_model("yoshikawa-fig2")
postures = {
    "θa": np.radians([-34.1, 155.9, 28.2]),
    "θb": np.radians([-20.1, 146.4, 53.7]),
    "θc": np.radians([-4.7, 138.8, 75.9]),
}
for label, q in postures.items():
    a = rd.analyze(arm, q)
    print(f"{label}: w = {a.w:.4f}, singular values {a.singular_values.round(4)}")

fig = plot_postures(arm, list(postures.items()), ellipse_scale=0.5)

# %%
# Every posture of that end point
# -------------------------------
# The arm has one degree of redundancy for the planar position task, so the
# postures that reach (0.200, 0.670) form curves in joint space: its
# self-motion. The paper remarks that w "can vary from 0.051 to 0.110" along it.

sm = rd.self_motion(arm, [0.200, 0.670])
print(f"w over the self-motion: {sm.w_min:.4f} to {sm.w_max:.4f}, {len(sm.branches)} branches")
print("best posture [deg]:", np.degrees(sm.q_best).round(1))

fig_best = plot_postures(
    arm, [("best", sm.q_best), ("worst", sm.q_worst)], ellipse_scale=0.5, title="extremes of w"
)
