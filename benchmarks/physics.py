"""One control tick in physics on the Panda: the project's share against MuJoCo's (issue 24).

The project's share of a tick is what a physics run calls of it per MuJoCo step of 1 ms:
the law's step (``law.step`` of qp-manipulability, from Python) and the computed torque
as the plant applies it before every MuJoCo step
(:meth:`redundancy.physics.MujocoPlant.apply_torque`: the tick's reference, the full
inverse dynamics M(q) a + C(q, q_dot) q_dot + g(q), the clip to the effort limits and
the run's figures in one compiled call, written into MuJoCo's ``qfrc_applied``), each
with its Python call. MuJoCo's share is ``mj_step`` at 1 ms on the same model, from the
same state. Both are timed in this process, side by side.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import redundancy as rd

from .timing import median_seconds

TARGETS = {"tick_vs_mj_step": (1.0, "min")}


def bench_physics(add: Any, scale: float) -> dict[str, float]:
    """Time the tick's two shares; returns ``tick_vs_mj_step`` (mj_step / ours), or nothing
    where MuJoCo is not installed."""
    try:
        import mujoco
    except ImportError:
        print("physics benchmark skipped: MuJoCo is not installed", flush=True)
        return {}
    from redundancy.physics import MujocoPlant, mujoco_model

    panda = rd.get_model("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    law = rd.make_controller("qp-manipulability", panda)
    pose = rd.tool_pose(panda, q)
    nu = np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0])
    plant = MujocoPlant(mujoco_model(panda))
    plant.start(q)
    plant.advance(law.step(q, pose, nu).copy(), 0.01)  # one tick: the arm in motion
    model, data = plant.physics.model, plant.data
    step = law.step
    torque = plant.apply_torque

    def ours() -> None:
        step(q, pose, nu)
        torque(0.003)

    saved = (data.qpos.copy(), data.qvel.copy())

    def theirs() -> None:
        mujoco.mj_step(model, data)

    number = max(200, int(20000 * scale))
    t_ours = median_seconds(ours, number=number)
    t_mj = median_seconds(theirs, number=number)
    data.qpos[:], data.qvel[:] = saved
    add("physics_tick/panda", "redundancy", t_ours)
    add("physics_tick/panda", "mujoco-mj_step", t_mj)
    return {"tick_vs_mj_step": t_mj / t_ours}
