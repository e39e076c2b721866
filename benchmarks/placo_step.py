"""PlaCo's step of the tasks benchmark, run by the Python of PlaCo's own environment.

PlaCo pins its Pinocchio (pin 3.8), so it lives in an environment of its own
(``/work/venv-placo``, or ``$REDUNDANCY_PLACO_PYTHON``); :mod:`benchmarks.tasks_step`
runs this file with that Python, a JSON problem on stdin, and reads one JSON object on
stdout: the frames' world poses at q (checked against ours before any time counts) and
the median time of a step [s]. It imports neither the project nor anything but PlaCo
and NumPy.

The step is PlaCo's loop as its examples write it (placo-examples ``kinematics/``): set
the state, ``update_kinematics()``, ``solve(False)`` (the step is not applied: the next
state comes from the problem), with the problem: a soft frame task per frame (position
and orientation weights 1.0), a soft joints task on the posture ``q`` (weight
``posture``), the joint limits and the velocity limits on, the floating base and the
joints that the problem leaves out masked. The states are ``states`` (K, n), in the
problem's joint order (default: ``q`` alone); one timed call solves all K in order, and
the time reported is per step (the call's thread CPU time / K, median of ``repeat``).
The poses reported are the frames' at every state ([state][frame], each (4, 4)).
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time


def main() -> None:
    import numpy as np
    import placo

    p = json.load(sys.stdin)
    share = p["urdf"].split(os.sep + "example-robot-data" + os.sep)[0]
    os.environ["ROS_PACKAGE_PATH"] = share  # the meshes' package:// paths
    robot = placo.RobotWrapper(p["urdf"], placo.Flags.ignore_collisions)
    joints = p["joints"]
    for name in robot.joint_names():
        robot.set_joint(name, 0.0)
    states = p.get("states", [p["q"]])
    qfull, poses = [], []
    for q in states:  # each state's full configuration and frame poses, before any timing
        for name, v in zip(joints, q, strict=True):
            robot.set_joint(name, float(v))
        robot.update_kinematics()
        qfull.append(np.array(robot.state.q))
        poses.append([np.asarray(robot.get_T_world_frame(f)).tolist() for f in p["frames"]])

    solver = placo.KinematicsSolver(robot)
    solver.mask_fbase(True)
    for name in robot.joint_names():
        if name not in joints:
            solver.mask_dof(name)
    for f, goal in zip(p["frames"], p["goals"], strict=True):
        task = solver.add_frame_task(f, np.array(goal))
        task.configure(f, "soft", 1.0, 1.0)
    posture = solver.add_joints_task()
    posture.set_joints({name: float(v) for name, v in zip(joints, p["q"], strict=True)})
    posture.configure("posture", "soft", float(p["posture"]))
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(True)
    solver.dt = float(p["dt"])

    def run() -> object:
        x = None
        for qf in qfull:
            robot.state.q = qf
            robot.update_kinematics()
            x = solver.solve(False)
        return x

    run()
    times = []
    number = int(p["number"])
    for _ in range(int(p["repeat"])):
        t0 = time.thread_time()
        for _ in range(number):
            run()
        times.append((time.thread_time() - t0) / (number * len(qfull)))
    json.dump({"poses": poses, "median_s": statistics.median(times),
               "placo": getattr(placo, "__version__", None)}, sys.stdout)  # fmt: skip


if __name__ == "__main__":
    main()
