"""Joint-space inertia M(q) of the Panda: the batch kernel against Pinocchio's crba.

Both on example-robot-data's Panda URDF, tip panda_link8 (fingers locked at
zero and lumped into link 7, as Pinocchio's buildReducedModel does). Ours: one
call of :func:`redundancy.dynamics.mass_matrix` on a (N, 7) batch, on all
cores, into one output array reused from call to call; Pinocchio: ``pin.crba``
(which writes its data.M) called from Python once per configuration,
timed on a subset and extrapolated to N. Same numbers are checked first.
Also the CPU time per configuration of each on one thread (``mass_matrix_cpu_1thread``),
which a loaded machine changes less than the wall time.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from redundancy.dynamics import kernels as DK
from redundancy.dynamics import mass_matrix, require_inertia
from redundancy.kinematics import kernels
from redundancy.models import example_urdf, load_urdf

from .timing import median_seconds

#: (target, "min": the measured ratio must reach it)
TARGETS: dict[str, tuple[float, str]] = {"mass_matrix_batch_vs_pinocchio": (5.0, "min")}


def _pinocchio_panda() -> tuple[Any, Any, Any]:
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(example_urdf("panda_description/urdf/panda.urdf")))
    fingers = [full.getJointId("panda_finger_joint1"), full.getJointId("panda_finger_joint2")]
    model = pin.buildReducedModel(full, fingers, pin.neutral(full))
    return pin, model, model.createData()


def bench_dynamics(add: Any, scale: float) -> dict[str, float]:
    """Time M(q) single and batch, ours and Pinocchio's; returns the measured ratios."""
    robot = load_urdf(example_urdf("panda_description/urdf/panda.urdf"), tip="panda_link8")
    pin, model, data = _pinocchio_panda()
    N = 100_000
    Q = np.random.default_rng(1).uniform(robot.lower, robot.upper, size=(N, 7))
    M = mass_matrix(robot, Q[:50])
    for k in range(50):
        Mp = np.array(pin.crba(model, data, Q[k]))
        Mp = np.triu(Mp) + np.triu(Mp, 1).T  # crba fills the upper triangle
        if not np.allclose(M[k], Mp, rtol=0, atol=1e-9):
            raise SystemExit(f"benchmark aborted: M(q) disagrees with Pinocchio at {Q[k]}")
    q = Q[0]
    n_fast, n_slow = int(100_000 * scale), int(20_000 * scale)
    add("mass_matrix/panda", "redundancy", median_seconds(lambda: mass_matrix(robot, q),
                                                          number=n_fast))  # fmt: skip
    add("mass_matrix/panda", "pinocchio",
        median_seconds(lambda: pin.crba(model, data, q), number=n_slow))  # fmt: skip
    out = np.empty((N, 7, 7))  # one output reused, as Pinocchio reuses data.M
    t_ours = median_seconds(lambda: mass_matrix(robot, Q, out=out), number=1, repeat=5)
    add("mass_matrix_batch/panda", "redundancy", t_ours, configs=N, threads=kernels.threads())
    sub = Q[: max(1000, int(20_000 * scale))]
    t_pin = median_seconds(lambda: [pin.crba(model, data, x) for x in sub], number=1, repeat=3)
    add("mass_matrix_batch/panda", "pinocchio", t_pin * N / len(sub), configs=N,
        extrapolated_from=len(sub))  # fmt: skip
    # CPU time per configuration on one thread, each side: what the two cost whatever
    # else the machine runs (wall times on a shared machine depend on the load)
    c, b = robot.chain, require_inertia(robot)
    t0 = time.process_time()
    DK.batch_mass_matrix(Q, c.parents, c.axes, c.types, b.mass, b.com, b.inertia, out, 1)
    cpu_ours = (time.process_time() - t0) / N
    t0 = time.process_time()
    for x in sub:
        pin.crba(model, data, x)
    cpu_pin = (time.process_time() - t0) / len(sub)
    add("mass_matrix_cpu_1thread/panda", "redundancy", cpu_ours, per="configuration")
    add("mass_matrix_cpu_1thread/panda", "pinocchio", cpu_pin, per="call")
    return {"mass_matrix_batch_vs_pinocchio": t_pin * N / len(sub) / t_ours}
