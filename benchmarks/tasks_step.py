"""One step of the tasks package against pink's, on the same Panda URDF (issue 21).

The problem, as pink's Panda examples write it: a frame task on ``panda_link8`` (full
pose, cost 1), a posture task (cost 1e-3), the joint position limits and the velocity
limits, one QP by daqp. Ours is :func:`redundancy.tasks.solve_ik` on the URDF loaded by
:func:`redundancy.models.load_urdf`; pink's is ``pink.solve_ik`` on Pinocchio's model of
the same file (the FK is checked equal to 1e-12 first). Run it alone:

    python -m benchmarks.tasks_step

It prints the median time of each step [us] and the ratio. mink is not timed here: it
needs a MuJoCo model of the arm, which benchmarks/peers.py (another branch) sets up.
"""

from __future__ import annotations

import time

import numpy as np

from redundancy.models import example_urdf

URDF = "panda_description/urdf/panda.urdf"
FRAME = "panda_link8"
Q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])


def _median_us(fn: object, repeat: int = 7, number: int = 300) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()  # type: ignore[operator]
        times.append((time.perf_counter() - t0) / number)
    return 1e6 * float(np.median(times))


def main() -> None:
    import pink
    import pinocchio as pin
    from pink.limits import ConfigurationLimit, VelocityLimit

    import redundancy as rd
    from redundancy.models.urdf import load_urdf
    from redundancy.tasks import FrameTask, JointPositionLimit, PostureTask, solve_ik
    from redundancy.tasks import VelocityLimit as OurVelocityLimit

    path = str(example_urdf(URDF))
    robot = load_urdf(path, tip=FRAME, collision=False)
    full = pin.buildModelFromUrdf(path)
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in ("panda_finger_joint1",
                                                                      "panda_finger_joint2")],
                                  pin.neutral(full))  # fmt: skip
    data = model.createData()
    conf = pink.Configuration(model, data, Q)
    T0 = rd.frame_pose(robot, Q, FRAME)
    T_pin = conf.get_transform_frame_to_world(FRAME).homogeneous
    if not np.abs(T0 - T_pin).max() < 1e-12:
        raise RuntimeError(f"the two models' FK differ by {np.abs(T0 - T_pin).max():.3g}")

    goal = T0.copy()
    goal[:3, 3] += [0.1, 0.05, -0.05]
    dt = 0.01
    ours_tasks = [FrameTask(FRAME, goal), PostureTask(robot, Q, weight=1e-3)]
    ours_limits = [JointPositionLimit(robot), OurVelocityLimit(robot)]

    ptask = pink.tasks.FrameTask(FRAME, position_cost=1.0, orientation_cost=1.0)
    ptask.set_target(pin.SE3(goal[:3, :3], goal[:3, 3]))
    posture = pink.tasks.PostureTask(cost=1e-3)
    posture.set_target(Q)
    plimits = [ConfigurationLimit(model), VelocityLimit(model)]

    def ours() -> np.ndarray:
        return solve_ik(robot, Q, ours_tasks, ours_limits, dt=dt)

    def theirs() -> np.ndarray:
        c = pink.Configuration(model, data, Q)
        return np.asarray(pink.solve_ik(c, [ptask, posture], dt, solver="daqp", limits=plimits))

    ours(), theirs()
    t_ours, t_pink = _median_us(ours), _median_us(theirs)
    print(f"tasks.solve_ik  {t_ours:8.1f} us")
    print(f"pink.solve_ik   {t_pink:8.1f} us")
    print(f"pink / ours     {t_pink / t_ours:8.2f}x")


if __name__ == "__main__":
    main()
