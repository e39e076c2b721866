"""
Velocity and dynamic ellipsoids of the Panda along a path
=========================================================

The manipulability ellipsoid (Yoshikawa 1984) holds the tool velocities
J q_dot with ||q_dot|| <= 1; the dynamic manipulability ellipsoid (Yoshikawa
1985) holds the tool accelerations J M^-1 tau with ||tau|| <= 1 from rest,
centred at the gravity offset -J M^-1 g. Here the Franka Panda of
example-robot-data (its URDF's link inertias, tip ``panda_link8``, the fingers
locked and lumped into link 7) moves its hand along +y at 0.05 m/s for 4 s
from q0 = [0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4] under gradient projection on w
(``manipulability``) and on log w_d (``dynamic-manipulability``). The top
row shows the translational parts of both ellipsoids, projected on the x-y
plane, at five instants of each run; the bottom row w and w_d along the runs.
"""

import numpy as np
from matplotlib.figure import Figure

import redundancy as rd
from redundancy.dynamics import dynamic_ellipsoid, dynamic_manipulability
from redundancy.models import example_urdf, load_urdf
from redundancy.simulation import Line

panda = load_urdf(example_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
position = panda.with_task("position")  # the translational ellipsoids (3 x 7 Jacobian)
q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
runs = {}
for name in ("manipulability", "dynamic-manipulability"):
    law = rd.make_controller(name, panda)
    runs[name] = rd.simulate(law, Line(velocity=[0.0, 0.05, 0.0]), q0, duration=4.0, dt=0.01)
for name, run in runs.items():
    wd = np.asarray(dynamic_manipulability(panda, run.q))
    print(f"{name:<24} w {run.w[0]:.4f} -> {run.w[-1]:.4f}, w_d {wd[0]:.0f} -> {wd[-1]:.0f}, "
          f"tracking error at most {run.tracking_error.max():.1e} m")  # fmt: skip


def projected_ellipse(A: np.ndarray, center: np.ndarray, scale: float) -> np.ndarray:
    """The x-y projection {P A x : |x| <= 1} of an ellipsoid, as a closed curve (2, 100)."""
    U, s, _ = np.linalg.svd(A[:2], full_matrices=False)
    t = np.linspace(0, 2 * np.pi, 100)
    return center[:2, None] + scale * U @ (s[:, None] * np.vstack([np.cos(t), np.sin(t)]))


fig = Figure(figsize=(10.0, 7.6), layout="constrained")
axs = fig.subplots(2, 2)
instants = np.linspace(0, 400, 5).astype(int)
shapes = {name: [(rd.tool_pose(panda, run.q[k])[:3, 3], rd.jacobian(position, run.q[k]),
                  dynamic_ellipsoid(position, run.q[k])) for k in instants]
          for name, run in runs.items()}  # fmt: skip
# one scale per kind over both runs: the largest semi-axis drawn 0.02 m long
s_vel = 0.02 / max(np.linalg.norm(J[:2], 2) for v in shapes.values() for _, J, _ in v)
s_dyn = 0.02 / max(r[0] for v in shapes.values() for _, _, (_, r) in v)
print(f"drawn at {s_vel:.3g} m per m/s and {s_dyn:.3g} m per m/s^2")
for col, name in enumerate(runs):
    ax = axs[0, col]
    for k, (p, J, (axes, radii)) in enumerate(shapes[name]):
        v = projected_ellipse(J, p, s_vel)
        d = projected_ellipse(axes * radii, p, s_dyn)
        ax.plot(
            v[0], v[1], color="C0", label="velocity, $\\|\\dot q\\| \\leq 1$" if k == 0 else None
        )
        ax.plot(
            d[0], d[1], color="C1", label="acceleration, $\\|\\tau\\| \\leq 1$" if k == 0 else None
        )
        ax.plot(*p[:2], "k.")
    xc = np.mean([p[0] for p, _, _ in shapes[name]])
    ax.set_xlim(xc - 0.12, xc + 0.12)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{name}: ellipsoids on the x-y plane", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
ax_w, ax_d = axs[1]
for name, run in runs.items():
    ax_w.plot(run.t, run.w, label=name)
    ax_d.plot(run.t, dynamic_manipulability(panda, run.q), label=name)
ax_w.set_ylabel("manipulability w")
ax_d.set_ylabel("dynamic manipulability $w_d$")
for ax in (ax_w, ax_d):
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=8)
