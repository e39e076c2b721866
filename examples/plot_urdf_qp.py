"""
A URDF arm under the QP law
===========================

Any URDF chain runs under any registered law. Here the Franka Panda of
example-robot-data (loaded from its URDF, tool at ``panda_link8``, the 6-D pose
task) moves its hand along +y at 0.05 m/s for 4 s from
q0 = [0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4] rad under three laws of the
registry: the pseudo-inverse (5.3), gradient projection (4.8) on w, and
``qp-manipulability``, the constrained law

.. math::

    \\dot q = \\arg\\min_{\\dot q}\\ \\tfrac12 \\beta \\|J \\dot q - \\nu\\|^2
      + \\tfrac12 \\lambda \\|\\dot q\\|^2 - k_w \\frac{\\partial w}{\\partial q} \\dot q
    \\quad \\text{subject to} \\quad l_i \\le \\dot q_i \\le u_i ,

whose bounds are the joint rate limits tightened by velocity dampers near the
joint position limits (:class:`~redundancy.control.QPParameters` names its gains).
"""

import numpy as np
from matplotlib.figure import Figure

import redundancy as rd
from redundancy.models import example_urdf, load_urdf
from redundancy.simulation import Line

panda = load_urdf(example_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
runs = {}
for name in ("pseudoinverse", "manipulability", "qp-manipulability"):
    law = rd.make_controller(name, panda)
    runs[name] = rd.simulate(law, Line(velocity=[0.0, 0.05, 0.0]), q0, duration=4.0, dt=0.01)
for name, run in runs.items():
    inside = not bool(run.limit_hit.any())
    print(
        f"{name:<18} w {run.w[0]:.4f} -> {run.w[-1]:.4f}, tracking error at most "
        f"{run.tracking_error.max():.1e} m, joints inside their limits: {inside}"
    )

fig = Figure(figsize=(9.0, 3.8), layout="constrained")
ax_w, ax_l = fig.subplots(1, 2)
for name, run in runs.items():
    ax_w.plot(run.t, run.w, label=name)
    # the joint closest to a limit, as a fraction of its half range (1 = at the limit)
    mid, half = 0.5 * (panda.upper + panda.lower), 0.5 * (panda.upper - panda.lower)
    ax_l.plot(run.t, np.max(np.abs(run.q - mid) / half, axis=1), label=name)
ax_w.set_xlabel("t [s]")
ax_w.set_ylabel("manipulability w")
ax_w.legend(fontsize=8)
ax_l.set_xlabel("t [s]")
ax_l.set_ylabel("max |q - mid| / half range")
ax_l.set_title("closest approach to a joint limit", fontsize=10)

# %%
# Reaching a goal
# ---------------
# :func:`~redundancy.control.reach` servos the tool to a goal pose (here
# a position, keeping the start's orientation). Its default settings are the
# reaching benchmark's, whose arrival rule is loose (the sum of the position
# error [m] and the roll-pitch-yaw error [rad] below 0.17); a tighter
# threshold and more steps bring the tool onto the goal.

from redundancy.control import ReachSettings, goal_pose, reach  # noqa: E402

law = rd.make_controller("qp-manipulability", panda)
goal = goal_pose(panda, q0, [0.45, 0.25, 0.45])
for label, settings in (
    ("benchmark rule", ReachSettings()),
    ("threshold 1e-4", ReachSettings(threshold=1e-4, max_steps=500)),
):
    result = reach(law, q0, goal, settings)
    print(
        f"{label:<15} {result.outcome} in {result.steps} steps, position error "
        f"{result.position_error * 1e3:.3f} mm, rotation error {result.rotation_error:.1e} rad, "
        f"within limits: {result.within_limits}"
    )

fig_reach = Figure(figsize=(5.0, 3.4), layout="constrained")
ax = fig_reach.subplots()
ax.plot(np.arange(result.w.size) * settings.dt, result.w)
ax.set_xlabel("t [s]")
ax.set_ylabel("manipulability w")
ax.set_title("w while reaching the goal (threshold 1e-4)", fontsize=10)
