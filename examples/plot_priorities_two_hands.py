"""
Two hands, a table and acceleration limits, in strict priorities
================================================================

TIAGo dual holds its left hand where it is (level 1) while its right hand reaches
for a point 5 cm below a table (level 2), and a posture takes what is left (level 3).
The table is a limit written in this script, not in the project: a velocity damper
on the right hand's height, ``-dz/dt <= 5 (z - z_table)``, so the hand comes down
onto the plane and never crosses it. Joint position and velocity limits and an
acceleration limit of 5 rad/s² (5 m/s² for the torso) hold at every level, from
rest. :func:`redundancy.tasks.solve_hierarchy` solves each step by lexicographic
QPs: the left hand stays put to a few micrometres while the right one is stopped by
the table, and every joint's change of rate per step, divided by dt, stays within its
bound.
"""

import numpy as np
from matplotlib.figure import Figure

import redundancy as rd
from redundancy.models import example_urdf, load_urdf
from redundancy.tasks import (
    AccelerationLimit,
    FrameTask,
    JointPositionLimit,
    KinematicState,
    Limit,
    PostureTask,
    VelocityLimit,
    solve_hierarchy,
)

hands = ("arm_left_tool_link", "arm_right_tool_link")
tiago = load_urdf(example_urdf("tiago_description/robots/tiago_dual.urdf"), tips=list(hands),
                  collision=False)  # fmt: skip


class AboveTable(Limit):
    """Keep a frame above the plane z = height: -dz/dt <= gain (z - height)."""

    def __init__(self, frame: str, height: float, gain: float = 5.0) -> None:
        self.frames = (frame,)
        self.frame, self.height, self.gain = frame, height, gain

    def constraint(self, state: KinematicState, dt: float) -> tuple[np.ndarray, np.ndarray]:
        z = state.pose(self.frame)[2, 3]
        return -state.jacobian(self.frame)[2:3], np.array([self.gain * (z - self.height)])


arm = [0.2, 0.3, -0.4, 1.5, 0.3, 0.2, 0.1]
q = np.array([0.2, *arm, *arm])
left = rd.frame_pose(tiago, q, hands[0])
right = rd.frame_pose(tiago, q, hands[1]).copy()
table = right[2, 3] - 0.08  # the table top, 8 cm below the right hand
right[:3, 3] += [0.1, -0.05, -0.13]  # the goal: 5 cm below the table top
a_max = 5.0
levels = [FrameTask(hands[0], left, gain=0.1),
          FrameTask(hands[1], right, mask="position", gain=0.05),
          PostureTask(tiago, q, gain=0.01)]  # fmt: skip
limits = [AboveTable(hands[1], table), JointPositionLimit(tiago), VelocityLimit(tiago),
          AccelerationLimit(tiago, a_max=a_max)]  # fmt: skip

dt, steps = 0.01, 400
t = np.arange(steps + 1) * dt
z_right, drift, acc = np.zeros(steps + 1), np.zeros(steps + 1), np.zeros(steps + 1)
z_right[0] = rd.frame_pose(tiago, q, hands[1])[2, 3]
qdot = np.zeros(tiago.n)
for k in range(1, steps + 1):
    new = solve_hierarchy(tiago, q, levels, limits, dt=dt, qdot_prev=qdot)
    acc[k] = np.abs(new - qdot).max() / dt
    qdot = new
    q = q + qdot * dt
    z_right[k] = rd.frame_pose(tiago, q, hands[1])[2, 3]
    drift[k] = np.linalg.norm(rd.frame_pose(tiago, q, hands[0])[:3, 3] - left[:3, 3])
print(f"right hand: {1e3 * (z_right.min() - table):.3g} mm above the table at its lowest; "
      f"left hand: at most {1e6 * drift.max():.3g} um from where it was held; "
      f"largest |dq_dot|/dt {acc.max():.3g} (bound {a_max:g})")  # fmt: skip

fig = Figure(figsize=(9, 3.2), layout="constrained")
ax1, ax2, ax3 = fig.subplots(1, 3)
ax1.plot(t, 100 * (z_right - table), label="right hand")
ax1.axhline(0.0, color="k", lw=1, label="table top")
ax1.axhline(100 * (right[2, 3] - table), color="C3", ls="--", lw=1, label="its goal")
ax1.set(xlabel="t [s]", ylabel="height above the table [cm]", title="level 2, under the table")
ax1.legend(fontsize=8)
ax2.plot(t, 1e6 * drift)
ax2.set(xlabel="t [s]", ylabel="[µm]", title="level 1: the left hand held")
ax3.plot(t[1:], acc[1:])
ax3.axhline(a_max, color="k", lw=1, ls="--", label="a_max")
ax3.set(xlabel="t [s]", ylabel="max_i |Δq̇_i| / dt", title="acceleration")
ax3.legend(fontsize=8)
