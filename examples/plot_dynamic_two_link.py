"""
Best posture for velocity and for acceleration: a two-link arm
==============================================================

A planar two-link arm with point masses m1, m2 at the ends of its links
(lengths l1, l2) has, at elbow angle theta2,

.. math::

    w = l_1 l_2 |\\sin\\theta_2|, \\qquad
    \\det M = l_1^2 l_2^2 m_2 (m_1 + m_2 \\sin^2\\theta_2), \\qquad
    w_d = \\frac{|\\det J|}{\\det M} = \\frac{|\\sin\\theta_2|}{l_1 l_2 m_2 (m_1 + m_2 \\sin^2\\theta_2)} ,

so the measure of manipulability w (Yoshikawa 1984) is best with the elbow at
a right angle, while the dynamic manipulability w_d (Yoshikawa 1985) is best
where sin theta2 = sqrt(m1 / m2) when the outer mass is the heavier: folding
the elbow moves the outer mass closer to the shoulder and makes the arm
easier to accelerate. The curves are computed by the library's kernels
(:func:`redundancy.manipulability`, :func:`redundancy.dynamics.dynamic_manipulability`)
and checked here against the closed form.
"""

import math

import numpy as np
from matplotlib.figure import Figure

import redundancy as rd
from redundancy.dynamics import Inertia, RigidBody, dynamic_ellipsoid, dynamic_manipulability
from redundancy.models.planar import planar_arm

l1, l2, m1, m2 = 0.5, 0.5, 1.0, 4.0  # [m], [kg]
arm = planar_arm((l1, l2), name="two-link").with_inertia(
    Inertia.from_bodies([RigidBody(m1, (0.0, l1, 0.0)), RigidBody(m2, (0.0, l2, 0.0))])
)
t2 = np.linspace(1e-3, np.pi - 1e-3, 1201)
Q = np.column_stack([np.zeros_like(t2), t2])
w = np.asarray(rd.manipulability(arm, Q))
wd = np.asarray(dynamic_manipulability(arm, Q))
closed = np.abs(np.sin(t2)) / (l1 * l2 * m2 * (m1 + m2 * np.sin(t2) ** 2))
assert np.allclose(wd, closed, rtol=1e-10)
best_w = t2[np.argmax(w)]
best_wd = t2[np.argmax(np.where(t2 < np.pi / 2, wd, 0.0))]  # w_d is symmetric about 90 deg
print(f"best w   at theta2 = {math.degrees(best_w):6.2f} deg (closed form 90)")
print(f"best w_d at theta2 = {math.degrees(best_wd):6.2f} deg and its mirror "
      f"{180 - math.degrees(best_wd):.2f} (closed form asin(sqrt(m1/m2)) = "
      f"{math.degrees(math.asin(math.sqrt(m1 / m2))):.2f})")  # fmt: skip
print(f"w_d at the best w posture is {wd[np.argmax(w)] / wd.max():.3f} of its best")

fig = Figure(figsize=(10.0, 4.2), layout="constrained")
ax, ax_arm = fig.subplots(1, 2)
ax.plot(np.degrees(t2), w / w.max(), label="w / max w")
ax.plot(np.degrees(t2), wd / wd.max(), label="$w_d$ / max $w_d$")
for best, style in ((best_w, "C0"), (best_wd, "C1")):
    ax.axvline(math.degrees(best), color=style, ls=":")
ax.set_xlabel(r"elbow angle $\theta_2$ [deg]")
ax.set_ylabel("normalized measure")
ax.set_title(f"two-link arm, l1 = l2 = {l1} m, m1 = {m1} kg, m2 = {m2} kg", fontsize=10)
ax.legend()


def ellipse(center: np.ndarray, U: np.ndarray, radii: np.ndarray, scale: float) -> np.ndarray:
    s = np.linspace(0, 2 * np.pi, 100)
    return center[:, None] + scale * U @ (radii[:, None] * np.vstack([np.cos(s), np.sin(s)]))


postures = [np.array([-0.5 * b, b]) for b in (best_w, best_wd)]  # end point above the base
vel = [np.linalg.svd(rd.jacobian(arm, q))[:2] for q in postures]
dyn = [dynamic_ellipsoid(arm, q) for q in postures]
# one scale per kind of ellipse, so that the two postures compare
s_vel = 0.3 / max(r.max() for _, r in vel)
s_dyn = 0.3 / max(r.max() for _, r in dyn)
for k, (q, label) in enumerate(zip(postures, ("best w", "best $w_d$"), strict=True)):
    frames = rd.forward_kinematics(arm, q)
    dx = 1.2 * k
    pts = np.vstack([[0.0, 0.0], frames[1:, :2, 3]]) + np.array([dx, 0.0])
    ax_arm.plot(pts[:, 0], pts[:, 1], "-o", color="0.3")
    ev = ellipse(pts[-1], *vel[k], s_vel)
    ax_arm.plot(
        ev[0], ev[1], color="C0", label="velocity, $\\|\\dot q\\| \\leq 1$" if k == 0 else None
    )
    ed = ellipse(pts[-1], *dyn[k], s_dyn)
    ax_arm.plot(
        ed[0], ed[1], color="C1", label="acceleration, $\\|\\tau\\| \\leq 1$" if k == 0 else None
    )
    ax_arm.text(dx, -0.12, f"{label}: $\\theta_2$ = {math.degrees(q[1]):.0f} deg", ha="center")
ax_arm.set_aspect("equal")
ax_arm.set_ylim(-0.25, 1.45)
ax_arm.set_title("the two postures and their ellipses (one scale per kind)", fontsize=10)
ax_arm.legend(loc="upper left", fontsize=8)
ax_arm.set_xlabel("x [m]")
ax_arm.set_ylabel("y [m]")
