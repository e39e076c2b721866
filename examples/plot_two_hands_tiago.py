"""
Both hands of TIAGo dual: one tree, two ellipsoids, one measure
===============================================================

TIAGo dual (example-robot-data's ``tiago_dual.urdf``) is loaded as one tree with
the tool frames of both arms as tips: the torso lift joint and the two 7-joint arms,
15 joints. Each hand's manipulability ellipsoid (the translational part, from its
3 x 15 frame Jacobian) is drawn at the hand, projected on the robot's front (y-z)
and top (x-y) planes, over the robot's links. The stack of both hands' positions
(6 rows) has its own measure w = sqrt(det(J Jᵀ)), which the torso couples: the
command-line form is ``redundancy analyze --urdf tiago_dual.urdf --tips
arm_left_tool_link,arm_right_tool_link --task position --frame arm_left_tool_link
--frame arm_right_tool_link --q ...``.
"""

import numpy as np
from matplotlib.figure import Figure

import redundancy as rd
from redundancy.kinematics.tree import joint_poses
from redundancy.models import example_urdf, load_urdf

hands = ("arm_left_tool_link", "arm_right_tool_link")
tiago = load_urdf(example_urdf("tiago_description/robots/tiago_dual.urdf"), tips=list(hands),
                  collision=False)  # fmt: skip
arm = [0.4, 0.6, -0.5, 1.6, 0.4, 0.3, 0.2]
q = np.array([0.25, *arm, *arm])
stack = [(h, "position") for h in hands]
w_stack = rd.stack_manipulability(tiago, q, stack)
w_each = [rd.stack_manipulability(tiago, q, [s]) for s in stack]
print(f"n = {tiago.n}; w of the left hand {w_each[0]:.4f}, of the right hand {w_each[1]:.4f}, "
      f"of both (6 rows) {w_stack:.5f}")  # fmt: skip

poses, J = rd.frame_jacobians(tiago, q)
index = {name: k for k, name in enumerate(tiago.frame_names)}
# the links as segments: each joint's origin to its parent's, each frame to its joint's
origins = joint_poses(tiago, q)[:, :3, 3]
segments = [(origins[p] if p >= 0 else tiago.base[:3, 3], origins[i])
            for i, p in enumerate(tiago.parents)]  # fmt: skip
for name, f in tiago.frames.items():
    start = origins[f.joint] if f.joint >= 0 else tiago.base[:3, 3]
    segments.append((start, poses[index[name]][:3, 3]))

fig = Figure(figsize=(10.0, 5.0), layout="constrained")
axs = fig.subplots(1, 2)
t = np.linspace(0, 2 * np.pi, 100)
for ax, (a, b), title in zip(axs, ((1, 2), (0, 1)), ("front (y-z)", "top (x-y)"), strict=True):
    for p0, p1 in segments:
        ax.plot([p0[a], p1[a]], [p0[b], p1[b]], color="0.6", lw=1.5)
    for hand, color in zip(hands, ("tab:blue", "tab:red"), strict=True):
        k = index[hand]
        c = poses[k][:3, 3]
        Jp = J[k][[a, b]]  # the ellipsoid's projection: {P J q_dot : |q_dot| <= 1}
        U, s, _ = np.linalg.svd(Jp, full_matrices=False)
        e = c[[a, b], None] + 0.25 * U @ (s[:, None] * np.vstack([np.cos(t), np.sin(t)]))
        ax.plot(e[0], e[1], color=color, label=f"{hand} (w = {w_each[hands.index(hand)]:.3f})")
        ax.plot(*c[[a, b]], "o", color=color)
    ax.set_aspect("equal")
    ax.set_title(f"TIAGo dual, {title}; ellipsoids at 0.25 m per m/s")
    ax.set_xlabel("xyz"[a] + " [m]")
    ax.set_ylabel("xyz"[b] + " [m]")
axs[0].legend(loc="lower center", fontsize=8)
fig.suptitle(f"both hands' positions stacked: w = {w_stack:.5f} (6 rows, 15 joints)")
