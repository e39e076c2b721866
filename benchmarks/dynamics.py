"""Joint-space inertia M(q) of the Panda: the batch kernel against Pinocchio's crba.

Both on example-robot-data's Panda URDF, tip panda_link8 (fingers locked at
zero and lumped into link 7, as Pinocchio's buildReducedModel does). Ours: one
call of :func:`redundancy.dynamics.mass_matrix` on a (N, 7) batch into one
output array reused from call to call, on all of numba's threads and on one
thread (no thread pool); Pinocchio: ``pin.crba(model, data, q)`` called from
Python once per configuration in its fastest plain loop (``crba`` bound to a
local name, one ``data`` reused, each q its own contiguous float64 array made
beforehand), timed on a subset and extrapolated to N. The three are timed
round by round, interleaved, and their medians compared, so that a change of
load on a shared machine hits all three alike. Same numbers are checked first.
Also the CPU time per configuration of each on one thread
(``mass_matrix_cpu_1thread``), which a loaded machine changes less than the wall time.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from redundancy.dynamics import mass_matrix
from redundancy.kinematics import kernels
from redundancy.models import example_urdf, load_urdf

from .timing import median_seconds

#: (target, "min": the measured ratio must reach it)
TARGETS: dict[str, tuple[float, str]] = {
    "mass_matrix_batch_vs_pinocchio": (5.0, "min"),
    "mass_matrix_batch_1thread_vs_pinocchio": (5.0, "min"),
}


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
    q = Q[0].copy()
    n_fast, n_slow = int(100_000 * scale), int(20_000 * scale)
    add("mass_matrix/panda", "redundancy", median_seconds(lambda: mass_matrix(robot, q),
                                                          number=n_fast))  # fmt: skip
    add("mass_matrix/panda", "pinocchio",
        median_seconds(lambda: pin.crba(model, data, q), number=n_slow))  # fmt: skip

    out = np.empty((N, 7, 7))  # one output reused, as Pinocchio reuses data.M
    qs = [np.ascontiguousarray(x) for x in Q[:20_000]]  # about as long a run as ours
    crba = pin.crba

    def pin_loop() -> None:
        for x in qs:
            crba(model, data, x)

    threads = kernels.threads()
    calls = {
        "all": lambda: mass_matrix(robot, Q, out=out),
        "one": lambda: mass_matrix(robot, Q, out=out, threads=1),
        "pin": pin_loop,
    }
    per = {"all": N, "one": N, "pin": len(qs)}
    wall: dict[str, list[float]] = {k: [] for k in calls}
    cpu: dict[str, list[float]] = {"one": [], "pin": []}
    for f in calls.values():
        f()  # warm up
    for _ in range(5 if scale < 1 else 9):
        for key, f in calls.items():
            t0, c0 = time.perf_counter(), time.thread_time()
            f()
            wall[key].append((time.perf_counter() - t0) / per[key])
            if key in cpu:
                cpu[key].append((time.thread_time() - c0) / per[key])
    t = {k: statistics.median(v) for k, v in wall.items()}
    add("mass_matrix_batch/panda", "redundancy", t["all"] * N, configs=N, threads=threads)
    add("mass_matrix_batch/panda", "pinocchio", t["pin"] * N, configs=N,
        extrapolated_from=len(qs))  # fmt: skip
    add("mass_matrix_batch_1thread/panda", "redundancy", t["one"] * N, configs=N, threads=1)
    add("mass_matrix_batch_1thread/panda", "pinocchio", t["pin"] * N, configs=N,
        extrapolated_from=len(qs))  # fmt: skip
    # CPU time per configuration on one thread, each side: what the two cost whatever
    # else the machine runs (wall times on a shared machine depend on the load)
    add("mass_matrix_cpu_1thread/panda", "redundancy", statistics.median(cpu["one"]),
        per="configuration")  # fmt: skip
    add("mass_matrix_cpu_1thread/panda", "pinocchio", statistics.median(cpu["pin"]), per="call")
    return {
        "mass_matrix_batch_vs_pinocchio": t["pin"] / t["all"],
        "mass_matrix_batch_1thread_vs_pinocchio": t["pin"] / t["one"],
    }
