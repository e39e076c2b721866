"""
Task priority with three levels
===============================

A 7-DOF arm with a 3-D hand task has four redundant degrees; the
:class:`~redundancy.control.PriorityStack` spends them on further tasks under
strict priority (Nakamura, Hanafusa & Yoshikawa 1987; Siciliano & Slotine 1991):

1. the hand's position follows a line (the robot's own task);
2. the elbow (the origin of joint 4's frame) keeps its height;
3. all seven joints are pulled towards a rest posture :math:`q_r`, which they
   cannot all reach while levels 1 and 2 hold.

The recursive method solves level after level in the null space left by the
levels above,

.. math::

    \\dot q_i = \\dot q_{i-1} + (J_i P_{i-1})^+ (v_i - J_i \\dot q_{i-1}), \\qquad
    P_i = P_{i-1} - (J_i P_{i-1})^+ (J_i P_{i-1}),

so level 1 is exact, level 2 is exact while it is compatible with level 1, and
level 3 gets only what is left. The singularity-robust method (Chiaverini 1997)
projects each level's own pseudo-inverse solution instead, and never inverts a
projected Jacobian.

Along this line the elbow-height level meets an algorithmic singularity near the
end of the run (:math:`J_2 P_1` loses rank while :math:`J_2` does not): the
recursive method's joint speeds grow without bound there, and the integration
error reaches even level 1; the robust method stays smooth and lets level 2 give
way instead.
"""

import numpy as np
from matplotlib.figure import Figure

import redundancy as rd
from redundancy.control import JointSubset, LinkPoint, PriorityStack, TaskLevel
from redundancy.simulation import Line

panda = rd.get_model("panda", task="position")  # n - m = 4
q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
q_rest = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
elbow = LinkPoint(frame=3, components=(2,))  # z of joint 4's frame origin
rest = JointSubset(indices=tuple(range(7)))


def rest_reference(t: float) -> tuple[np.ndarray, np.ndarray]:
    return q_rest, np.zeros(7)


levels = [TaskLevel(elbow), TaskLevel(rest, reference=rest_reference, feedback=1.0)]
runs = {}
for method in ("recursive", "robust"):
    law = PriorityStack(panda, levels, method=method)
    runs[method] = rd.simulate(law, Line(velocity=[0.0, 0.1, 0.0]), q0, duration=3.0, dt=0.01)


def elbow_height(q: np.ndarray) -> float:
    return float(elbow.value(panda, rd.forward_kinematics(panda, q), q)[0])


z0 = elbow_height(q0)
fig = Figure(figsize=(9.0, 6.4), layout="constrained")
axes = fig.subplots(2, 2).ravel()
for method, run in runs.items():
    dz = np.array([elbow_height(q) - z0 for q in run.q])
    rest_error = np.linalg.norm(run.q - q_rest, axis=1)
    axes[0].semilogy(run.t, np.maximum(run.tracking_error, 1e-16), label=method)
    axes[1].semilogy(run.t, np.maximum(np.abs(dz), 1e-16), label=method)
    axes[2].plot(run.t, rest_error, label=method)
    axes[3].semilogy(run.t, np.abs(run.qdot).max(axis=1), label=method)
    print(
        f"{method:<9} level 1 (hand) error at most {run.tracking_error.max():.1e} m, "
        f"level 2 (elbow height) drift at most {np.abs(dz).max():.1e} m, "
        f"level 3 |q - q_r| from {rest_error[0]:.3f} to {rest_error[-1]:.3f} rad, "
        f"fastest joint {np.abs(run.qdot).max():.2g} rad/s"
    )
for ax, title in zip(
    axes,
    (
        "level 1: hand error [m]",
        "level 2: elbow height drift [m]",
        "level 3: |q - q_r| [rad]",
        "fastest joint [rad/s]",
    ),
    strict=True,
):
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("t [s]")
axes[0].legend(fontsize=8)
