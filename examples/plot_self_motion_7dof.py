"""
The self-motion of a 7-DOF arm
==============================

The Franka Panda has seven joints; holding its hand at one pose (the 6-D task)
leaves one degree of redundancy, so the postures that hold the hand still form
curves in joint space: its self-motion. Two ways to move along it:

1. gradient projection (4.8) with a hand that should stay still,
   :math:`\\dot r^* = 0`, so that only the null-space term
   :math:`k_1 (I - J^+ J)\\,\\partial w/\\partial q^T` moves the arm, up the
   gradient of w to the best posture of that hand pose;
2. walking the null space itself, :math:`\\dot q \\propto n(q)` with
   :math:`J n = 0`, and recording w along the way.
"""

import numpy as np
from matplotlib.figure import Figure

import redundancy as rd
from redundancy.simulation import Hold

panda = rd.get_model("panda")  # 6-D task by default: n - m = 1
q0 = np.array([0.3, -0.3, 0.4, -2.2, 0.2, 2.0, 0.8])
law = rd.GradientProjection(panda, rd.Manipulability(), k1=20.0)
run = rd.simulate(law, Hold(), q0, duration=5.0, dt=0.01)
print(
    f"(4.8): w from {run.w[0]:.4f} to {run.w[-1]:.4f}; hand moved {run.tracking_error.max():.1e} m"
)

fig = Figure(figsize=(9.0, 3.6), layout="constrained")
ax_w, ax_q = fig.subplots(1, 2)
ax_w.plot(run.t, run.w)
ax_w.set_xlabel("t [s]")
ax_w.set_ylabel("manipulability w")
ax_w.set_title("hand held still, arm climbs w", fontsize=10)
ax_q.plot(run.t, run.q)
ax_q.set_xlabel("t [s]")
ax_q.set_ylabel("joint angles [rad]")
ax_q.legend([f"q{i + 1}" for i in range(7)], fontsize=7, ncol=2)

# %%
# Walking the self-motion
# -----------------------
# Step along the Jacobian's null vector (the last right singular vector of the
# 6 x 7 J), keep its sign from step to step, and pull the hand back onto its
# pose with one pseudo-inverse correction per step. The walk stops at a joint
# limit. From this start it goes the other way from the one (4.8) took: w
# first falls through a valley, then rises past the value (4.8) settled at.
# Gradient projection climbs to the nearest local maximum of w over the
# self-motion, not necessarily the highest one.

target = rd.tool_pose(panda, q0).copy()
q = q0.copy()
direction = None
qs, ws = [q.copy()], [float(rd.manipulability(panda, q))]
for _ in range(2000):
    J = rd.jacobian(panda, q)
    n = np.linalg.svd(J)[2][-1]
    if direction is not None and n @ direction < 0:
        n = -n
    direction = n
    q = q + 0.01 * n
    # one correction step back onto the hand pose: position and orientation error
    T = rd.tool_pose(panda, q)
    dp = target[:3, 3] - T[:3, 3]
    R = target[:3, :3] @ T[:3, :3].T
    dr = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    q = q + np.linalg.pinv(rd.jacobian(panda, q)) @ np.concatenate([dp, dr])
    if np.any(q < panda.lower) or np.any(q > panda.upper):
        break
    qs.append(q.copy())
    ws.append(float(rd.manipulability(panda, q)))
Q = np.array(qs)
hand = np.linalg.norm(rd.forward_kinematics(panda, Q)[:, -1, :3, 3] - target[:3, 3], axis=1)
print(
    f"walked {len(Q)} steps of 0.01 rad; w from {min(ws):.4f} to {max(ws):.4f}; "
    f"hand within {hand.max():.1e} m of its point"
)

fig_walk = Figure(figsize=(9.0, 3.6), layout="constrained")
ax_w, ax_q = fig_walk.subplots(1, 2)
s = 0.01 * np.arange(len(Q))
ax_w.plot(s, ws)
ax_w.set_xlabel("arc length in joint space [rad]")
ax_w.set_ylabel("manipulability w")
ax_w.set_title("w along the self-motion", fontsize=10)
ax_q.plot(s, Q)
ax_q.set_xlabel("arc length in joint space [rad]")
ax_q.set_ylabel("joint angles [rad]")
