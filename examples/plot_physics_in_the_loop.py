"""
The same law in the kinematic simulator and in MuJoCo
=====================================================

The kinematic simulator integrates the law's q_dot exactly: a command that jumps to a
joint's velocity limit from rest looks perfect there. In physics the arm has mass.
:func:`~redundancy.physics.simulate_physics` runs the law on the Panda in MuJoCo at torque
level: each control tick the law sees the true q, its q_dot is ramped from the last
command across the tick into a reference (the change fed forward), and computed torque on
the project's own M(q), C(q, q_dot) q_dot and g(q) tracks it at every 1 ms MuJoCo step
(``redundancy simulate panda --physics mujoco ...`` on the command line).

The run below is the README's ``qp-manipulability`` line with task feedback H1 = 3. The
true tool error stays under a millimetre after the start; the joint torques stay well
inside their limits; joint 1, commanded at its velocity limit, stays at it (the
catalog Panda's acceleration limits ramp the command from rest, and the plant's ramped
reference keeps the true joint at the commanded speed).
"""

import matplotlib.pyplot as plt
import numpy as np

import redundancy as rd
from redundancy.physics import simulate_physics
from redundancy.simulation import task_line

panda = rd.get_model("panda")
q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
line = task_line(panda.task, [0.0, 0.05, 0.0, 0.0, 0.0, 0.0], 4.0)

kinematic = rd.simulate(rd.make_controller("qp-manipulability", panda, feedback=3.0), line, q0)
physics = simulate_physics(rd.make_controller("qp-manipulability", panda, feedback=3.0), line, q0)
s = physics.series()
effort = np.array([j.effort_limit for j in panda.joints])
print(
    {k: physics.physics[k] for k in ("peak_torque_ratio", "velocity_overshoot", "torque_clipped")}
)

fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
axes[0].semilogy(kinematic.t, np.maximum(kinematic.tracking_error, 1e-12) * 1e3, label="kinematic")
axes[0].semilogy(physics.result.t, np.maximum(physics.result.tracking_error, 1e-12) * 1e3,
                 label="MuJoCo (true)")  # fmt: skip
axes[0].set_ylabel("tool error [mm]")
axes[0].legend()
axes[1].plot(s["t"], s["tau"] / effort)
axes[1].set_ylabel("|tau| / effort limit")
axes[2].plot(s["t"], np.abs(s["qdot"]) / panda.velocity_limits)
axes[2].axhline(1.0, color="k", lw=0.8)
axes[2].set_ylabel("|q_dot| / velocity limit")
axes[2].set_xlabel("t [s]")
fig.suptitle("qp-manipulability on the Panda: kinematic against physics")
fig.tight_layout()
