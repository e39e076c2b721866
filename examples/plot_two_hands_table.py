"""
Two hands, a table and acceleration limits: tasks and limits in one QP per step
===============================================================================

TIAGo dual (example-robot-data's ``tiago_dual.urdf``, one tree of 15 joints) moves
both hands at once with :func:`redundancy.tasks.solve_ik`: a
:class:`~redundancy.tasks.FrameTask` per hand, a small damping, and four limits in the
same QP: the joint position dampers, the joint velocity limits, acceleration limits
given for this robot (:class:`~redundancy.tasks.AccelerationLimit`, 4 rad/s² per arm
joint and 0.5 m/s² for the torso lift; TIAGo's documentation gives none) and an
:class:`~redundancy.tasks.ObstacleLimit` that keeps every link 3 cm from a table.

The left hand's goal lies 10 cm *under* the table top, so it can never be reached:
the clearance limit (a velocity damper, ``-nᵀ J_p q̇ <= gain (d - d_safe) / dt``) slows
the hand down as it nears the top and stops it at d_safe, while it still slides towards
the goal's x and y. The right hand's goal is above the table and is reached. The
robot starts from rest, so the acceleration limits shape the first tenth of a second.

The arms' link shapes here are capsules sized by hand (joint to joint, 5 cm radius, and
a 6 cm capsule over each hand), to keep the example quick; loading the URDF with its
collision meshes (``collision=True``, the default) gives the links' mesh hulls and
their enclosing capsules instead. The same limit is ``reach --goal FRAME=... --obstacle
box:...`` on the command line.
"""

import numpy as np
from matplotlib.figure import Figure

from redundancy.geometry import Box, Capsule, Obstacle
from redundancy.geometry.clearance import clearances
from redundancy.geometry.links import LinkGeometry
from redundancy.models import example_urdf, load_urdf
from redundancy.tasks import (
    AccelerationLimit,
    DampingTask,
    FrameTask,
    JointPositionLimit,
    KinematicState,
    ObstacleLimit,
    VelocityLimit,
    solve_ik,
)
from redundancy.tasks.collision import geometry_frames

hands = ("arm_left_tool_link", "arm_right_tool_link")
tiago = load_urdf(example_urdf("tiago_description/robots/tiago_dual.urdf"), tips=list(hands),
                  collision=False)  # fmt: skip

# capsules along each arm (frame i to joint i + 1's origin) and over each hand
shapes = []
for side, first in (("left", 1), ("right", 8)):
    for i in range(first, first + 6):
        end = tiago.joints[i + 1].origin[:3, 3]
        shapes.append(LinkGeometry(f"arm_{side}_{i - first + 1}", i, Capsule((0, 0, 0), end, 0.05)))
    tool = tiago.frame(f"arm_{side}_tool_link")
    shapes.append(LinkGeometry(f"hand_{side}", tool.joint,
                               Capsule(tool.offset[:3, 3], 3.5 * tool.offset[:3, 3], 0.06)))  # fmt: skip
tiago = tiago.with_geometry(shapes)

table = Obstacle("table", Box([0.65, 0.0, 0.53], [0.3, 0.7, 0.02]))  # top at z = 0.55 m
top = 0.55
d_safe, dt, steps = 0.03, 0.01, 300
# a start posture with both hands 40 cm above the table, the arms forward
q0 = np.array([0.141, 1.36, 0.535, 0.158, 1.449, -0.867, 1.288, 0.198,
               1.366, 0.535, 0.156, 1.449, -0.871, 1.289, 0.197])  # fmt: skip
a_max = np.array([0.5, *[4.0] * 7, *[4.0] * 7])  # [m/s², rad/s²]

start = KinematicState(tiago, q0, list(hands))
goals = {}
for hand, xyz in zip(hands, ([0.70, 0.30, top - 0.10], [0.65, -0.20, 0.80]), strict=True):
    T = start.pose(hand).copy()
    T[:3, 3] = xyz
    goals[hand] = T
tasks = [FrameTask(h, T, mask="position", gain=1.0 * dt) for h, T in goals.items()]
tasks.append(DampingTask(1e-3))
clear = ObstacleLimit(tiago, [table], d_safe=d_safe, influence=0.2, gain=0.05)
limits = [JointPositionLimit(tiago), VelocityLimit(tiago), AccelerationLimit(tiago, a_max), clear]


def outline(cap: Capsule, a: int = 0, b: int = 2) -> np.ndarray:
    """The outline (K, 2) of a capsule projected on world axes a, b (its convex hull)."""
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = cap.radius * np.column_stack([np.cos(t), np.sin(t)])
    pts = np.vstack([np.asarray(e)[[a, b]] + ring for e in (cap.a, cap.b)])
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def turns_left(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
        return bool((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]) > 0)

    def half(points: np.ndarray) -> list[np.ndarray]:
        h: list[np.ndarray] = []
        for p in points:
            while len(h) >= 2 and not turns_left(h[-2], h[-1], p):
                h.pop()
            h.append(p)
        return h

    return np.array(half(pts)[:-1] + half(pts[::-1])[:-1])


def capsules_at(q: np.ndarray) -> list[tuple[str, Capsule]]:
    frames = geometry_frames(KinematicState(tiago, q))
    return [(g.name, g.capsule.transformed(frames[g.frame])) for g in tiago.geometry]


q, qdot = q0.copy(), np.zeros(tiago.n)
paths = {h: [start.pose(h)[:3, 3]] for h in hands}
hand_clearance: dict[str, list[float]] = {"hand_left": [], "hand_right": []}
accel_use = []  # max over joints of |Δq̇| / (a_max dt) at each step

for _ in range(steps):
    state = KinematicState(tiago, q, list(hands), qdot_prev=qdot)
    new = solve_ik(tiago, state, tasks, limits, dt=dt)
    accel_use.append(float(np.max(np.abs(new - qdot) / (a_max * dt))))
    qdot = new
    q = q + dt * qdot
    state = KinematicState(tiago, q, list(hands))
    for h in hands:
        paths[h].append(state.pose(h)[:3, 3])
    cs = clearances(tiago, geometry_frames(state), [table])
    for name in hand_clearance:
        hand_clearance[name].append(min(c.distance for c in cs if c.link == name))

lowest = min(min(v) for v in hand_clearance.values())
print(f"smallest hand clearance {lowest * 1000:.2f} mm (d_safe {d_safe * 1000:.0f} mm); "
      f"largest acceleration used {max(accel_use):.3f} of the limit")  # fmt: skip
for h in hands:
    err = np.linalg.norm(paths[h][-1] - goals[h][:3, 3])
    print(f"{h}: {err * 100:.1f} cm from its goal")

fig = Figure(figsize=(11.0, 7.0), layout="constrained")
grid = fig.add_gridspec(2, 2, width_ratios=(1.25, 1.0))
side = fig.add_subplot(grid[:, 0])
colors = {"arm_left_tool_link": "tab:blue", "arm_right_tool_link": "tab:red"}
labels = {"arm_left_tool_link": "left hand", "arm_right_tool_link": "right hand"}
side.fill_between([0.35, 0.95], top - 0.04, top, color="0.55", label="table")
side.axhline(top + d_safe, xmin=0.0, xmax=1.0, color="0.5", ls=":", lw=1)
side.text(0.36, top + d_safe + 0.004, "d_safe above the top", fontsize=8, color="0.4")
for qq, alpha in ((q0, 0.15), (q, 0.35)):  # start, end
    for name, cap in capsules_at(qq):
        if "left" in name:  # the left arm, nearest the viewer of this side view
            side.fill(*outline(cap).T, color="tab:blue", alpha=alpha, lw=0)
side.plot([], [], color="tab:blue", alpha=0.35, lw=6, label="left arm's capsules, start and end")
for h, P in paths.items():
    P = np.asarray(P)
    side.plot(P[:, 0], P[:, 2], color=colors[h], lw=2, label=f"{labels[h]} (tool frame)")
    side.plot(*P[0, [0, 2]], "o", color=colors[h], mfc="white")
    side.plot(*goals[h][[0, 2], 3], "x", color=colors[h], ms=9, mew=2)
side.set_aspect("equal")
side.set_xlim(-0.1, 1.0)
side.set_xlabel("x (forward) [m]")
side.set_ylabel("z (up) [m]")
side.set_title("hand paths, side view: start (o), goal (x)")
side.set_ylim(0.25, 1.12)
side.legend(loc="lower left", fontsize=8)

t = dt * np.arange(1, steps + 1)
ax = fig.add_subplot(grid[0, 1])
for name, h in zip(hand_clearance, hands, strict=True):
    ax.plot(t, 100 * np.asarray(hand_clearance[name]), color=colors[h], label=labels[h])
ax.axhline(100 * d_safe, color="k", ls="--", lw=1, label="d_safe")
ax.set_ylabel("hand capsule to table [cm]")
ax.set_title("the clearance limit stops the left hand at d_safe")
ax.legend(fontsize=8)
ax = fig.add_subplot(grid[1, 1], sharex=ax)
ax.plot(t, accel_use, color="tab:green")
ax.axhline(1.0, color="k", ls="--", lw=1)
ax.set_ylim(0, 1.15)
ax.set_xlabel("t [s]")
ax.set_ylabel("max |Δq̇| / (a_max dt)")
ax.set_title("acceleration used, of the given limits (from rest)")
fig.suptitle("TIAGo dual: two frame tasks, joint, velocity, acceleration and clearance limits")
