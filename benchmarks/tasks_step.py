"""The IK step built with our tasks and with mink's, pink's and PlaCo's (issue 21), timed
along one trajectory that every library steps through in order.

The same problem in each library: a frame task per hand (full pose, position and
orientation cost 1), a posture task (cost 1e-3, target the benchmark's first
configuration q0), the joint position limits and the joint velocity limits, one QP by
daqp (PlaCo: its own solver), dt = 0.01 s. On the Panda (example-robot-data's URDF,
frame ``panda_link8``) and on TIAGo dual (example-robot-data's URDF, the torso and both
7-joint arms, frames ``arm_left_tool_link`` and ``arm_right_tool_link``; the other joints
locked at zero).

The states: :func:`trajectory` runs our own :class:`redundancy.tasks.IKSolver` on this
problem for ``STEPS`` (K = 60) steps from q0, q_{k+1} = q_k + dt q_dot_k, and keeps
q_0 ... q_{K-1} (K, n). It is built once; then each library solves the K states in
order, as a control loop sees them (the goals and the posture target stay fixed), and
its time per step is the thread CPU time of the whole sequence / K (median of 7
repeats). A library keeps whatever its natural code keeps between solves:

- ours: one ``IKSolver`` built once; each repeat starts with ``ik.reset()`` (every
  joint free, as a new solver's first step) and then runs ``ik.solve(q_k)`` for k = 0 ..
  K-1, the whole step (the kinematic state of the frames, every term, the bounds and the
  QP), its box QP starting from the active sets of the previous state's solve;
  ``redundancy-cold`` runs ``ik.reset(); ik.solve(q_k)`` at every state (an extra row,
  not in the ratios);
- mink: ``configuration.update(q_k)`` + ``mink.solve_ik(configuration, tasks, dt,
  "daqp", limits=[ConfigurationLimit, VelocityLimit])``, on a MuJoCo model written from
  the same URDF's tree (:func:`mujoco_model`: the library's kinematic MJCF writer, a
  body per joint, a site per frame);
- pink: ``pink.Configuration(model, data, q_k)`` + ``pink.solve_ik(configuration,
  tasks, dt, solver="daqp", limits=[ConfigurationLimit, VelocityLimit])``, on
  Pinocchio's model of the URDF with the other joints locked;
- PlaCo: in a subprocess of its own environment (it pins its Pinocchio), the K states
  passed in the JSON problem: see ``benchmarks/placo_step.py``.

Before any timing, every peer's world pose of every frame is checked equal to ours to
1e-12 at every state of the sequence. Run it alone with ``python -m
benchmarks.tasks_step``; ``python -m benchmarks`` reports the ratios (peer / ours)
``tasks_vs_mink``, ``tasks_vs_pink``, ``tasks_vs_placo`` (the Panda) and the same ending
in ``_tiago_dual``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from redundancy.models import example_urdf
from redundancy.models.urdf import load_urdf
from redundancy.robot import Robot

from .timing import median_seconds

#: (target, "min"): our step against the peers' (20x the faster of mink and pink, 2x PlaCo)
TARGETS: dict[str, tuple[float, str]] = {
    f"tasks_vs_{peer}{suffix}": (2.0 if peer == "placo" else 20.0, "min")
    for peer in ("mink", "pink", "placo")
    for suffix in ("", "_tiago_dual")
}

PROBLEMS: dict[str, tuple[str, tuple[str, ...]]] = {
    "panda": ("panda_description/urdf/panda.urdf", ("panda_link8",)),
    "tiago_dual": (
        "tiago_description/robots/tiago_dual.urdf",
        ("arm_left_tool_link", "arm_right_tool_link"),
    ),
}
DT = 0.01
POSTURE_COST = 1e-3
FK_TOL = 1e-12
STEPS = 60  # K: the states of the trajectory every library solves in order
PLACO_PYTHON = os.environ.get("REDUNDANCY_PLACO_PYTHON", "/work/venv-placo/bin/python")


class UnavailableError(Exception):
    """A peer cannot be timed here (the reason is printed, the ratio left out)."""


def _config(robot: Robot) -> np.ndarray:
    if robot.n == 7:
        return np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    arm = [0.2, 0.3, -0.4, 1.5, 0.3, 0.2, 0.1]
    return np.array([0.2, *arm, *arm])


def _goals(robot: Robot, q: np.ndarray, frames: tuple[str, ...]) -> list[np.ndarray]:
    import redundancy as rd

    out = []
    for k, f in enumerate(frames):
        T = rd.frame_pose(robot, q, f).copy()
        T[:3, 3] += [0.1, 0.05 * (-1) ** k, -0.05]
        c, s = math.cos(0.2), math.sin(0.2)
        T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ T[:3, :3]
        out.append(T)
    return out


def _check_fk(ours: list[np.ndarray], theirs: list[np.ndarray], peer: str,
              frames: tuple[str, ...]) -> None:  # fmt: skip
    for f, a, b in zip(frames, ours, theirs, strict=True):
        d = float(np.abs(np.asarray(a) - np.asarray(b)).max())
        if not d < FK_TOL:
            raise SystemExit(
                f"benchmark aborted: {peer}'s pose of {f} differs from ours by {d:.3g}"
            )


# -- the models ------------------------------------------------------------------------


def mujoco_model(robot: Robot, frames: tuple[str, ...]) -> Any:
    """A kinematic ``mujoco.MjModel`` of ``robot``'s tree, a site per frame: the library's
    writer (:func:`redundancy.physics.model.tree_xml`)."""
    import mujoco

    from redundancy.physics.model import mujoco_xml

    return mujoco.MjModel.from_xml_string(mujoco_xml(robot, sites=frames, kinematic=True))


def _pinocchio_model(path: str, robot: Robot) -> Any:
    import pinocchio as pin

    full = pin.buildModelFromUrdf(path)
    keep = set(robot.joint_names)
    lock = [i for i in range(1, full.njoints) if full.names[i] not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    names = [model.names[i] for i in range(1, model.njoints)]
    if sorted(names) != sorted(robot.joint_names):
        raise SystemExit(f"benchmark aborted: Pinocchio's joints {names} are not ours")
    return model


# -- the states -----------------------------------------------------------------------


def _solver(robot: Robot, q0: np.ndarray, frames: tuple[str, ...],
            goals: list[np.ndarray]) -> Any:  # fmt: skip
    """Our compiled IKSolver of the benchmark's problem (posture target q0)."""
    from redundancy.tasks import FrameTask, IKSolver, JointPositionLimit, PostureTask, VelocityLimit

    tasks = [FrameTask(f, T) for f, T in zip(frames, goals, strict=True)]
    ik = IKSolver(robot, [*tasks, PostureTask(robot, q0, weight=POSTURE_COST)],
                  [JointPositionLimit(robot), VelocityLimit(robot)], dt=DT)  # fmt: skip
    if not ik.compiled:
        raise SystemExit(f"benchmark aborted: the tasks step is not compiled: {ik.reason}")
    return ik


def trajectory(robot: Robot, q0: np.ndarray, frames: tuple[str, ...], goals: list[np.ndarray],
               steps: int = STEPS) -> np.ndarray:  # fmt: skip
    """The states (steps, n) [rad or m] that our IKSolver passes through from q0 (n,)
    toward the goals: q_0 = q0, q_{k+1} = q_k + dt q_dot_k (explicit Euler, dt = DT)."""
    ik = _solver(robot, q0, frames, goals)
    qs = np.empty((steps, robot.n))
    q = np.array(q0, dtype=float)
    for k in range(steps):
        qs[k] = q
        q = q + DT * ik.solve(q)
    return qs


def _poses(robot: Robot, qs: np.ndarray, frames: tuple[str, ...]) -> list[list[np.ndarray]]:
    """Our world pose (4, 4) of every frame at every state: [state][frame]."""
    import redundancy as rd

    return [[rd.frame_pose(robot, q, f).copy() for f in frames] for q in qs]


# -- the steps -------------------------------------------------------------------------


def _ours(robot: Robot, qs: np.ndarray, frames: tuple[str, ...], goals: list[np.ndarray],
          cold: bool = False) -> Any:  # fmt: skip
    """A call that solves every state of qs (K, n) in order, from a reset solver; with
    ``cold``, reset before every state. Returns the last q_dot (n,)."""
    ik = _solver(robot, qs[0], frames, goals)
    states = [np.ascontiguousarray(q) for q in qs]
    if cold:  # every step's box QP from all joints free, as a first step's (+ reset's call)

        def run_cold() -> np.ndarray:
            x = np.empty(0)
            for q in states:
                ik.reset()
                x = ik.solve(q)
            return x

        return run_cold

    def run() -> np.ndarray:
        ik.reset()  # each repeat starts cold at the first state
        x = np.empty(0)
        for q in states:
            x = ik.solve(q)
        return x

    return run


def _mink(robot: Robot, qs: np.ndarray, frames: tuple[str, ...], goals: list[np.ndarray],
          ours: list[list[np.ndarray]]) -> Any:  # fmt: skip
    try:
        import mink
        import mujoco
    except ImportError as exc:
        raise UnavailableError(f"mink not installed ({exc})") from None
    model = mujoco_model(robot, frames)
    adr = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, nm)]
                    for nm in robot.joint_names])  # fmt: skip
    states = []
    for q in qs:
        qm = np.zeros(model.nq)
        qm[adr] = q
        states.append(qm)
    conf = mink.Configuration(model)
    for qm, pose in zip(states, ours, strict=True):
        conf.update(qm)
        _check_fk(pose, [conf.get_transform_frame_to_world(f, "site").as_matrix()
                         for f in frames], "mink", frames)  # fmt: skip
    tasks: list[Any] = []
    for f, T in zip(frames, goals, strict=True):
        task = mink.FrameTask(frame_name=f, frame_type="site", position_cost=1.0,
                              orientation_cost=1.0)  # fmt: skip
        task.set_target(mink.SE3.from_matrix(T))
        tasks.append(task)
    posture = mink.PostureTask(model=model, cost=POSTURE_COST)
    posture.set_target(states[0])
    tasks.append(posture)
    vmax = dict(zip(robot.joint_names, robot.velocity_limits.tolist(), strict=True))
    limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, vmax)]

    def run() -> np.ndarray:
        x = np.empty(0)
        for qm in states:
            conf.update(qm)
            x = mink.solve_ik(conf, tasks, DT, "daqp", limits=limits)
        return x

    return run


def _pink(robot: Robot, path: str, qs: np.ndarray, frames: tuple[str, ...],
          goals: list[np.ndarray], ours: list[list[np.ndarray]]) -> Any:  # fmt: skip
    try:
        import pink
        import pinocchio as pin
        from pink.limits import ConfigurationLimit, VelocityLimit
    except ImportError as exc:
        raise UnavailableError(f"pink not installed ({exc})") from None
    model = _pinocchio_model(path, robot)
    data = model.createData()
    idx = [model.joints[model.getJointId(nm)].idx_q for nm in robot.joint_names]
    states = []
    for q in qs:
        qp = np.zeros(model.nq)
        qp[idx] = q
        states.append(qp)
    for qp, pose in zip(states, ours, strict=True):
        conf = pink.Configuration(model, data, qp)
        _check_fk(pose, [conf.get_transform_frame_to_world(f).homogeneous for f in frames],
                  "pink", frames)  # fmt: skip
    tasks: list[Any] = []
    for f, T in zip(frames, goals, strict=True):
        task = pink.tasks.FrameTask(f, position_cost=1.0, orientation_cost=1.0)
        task.set_target(pin.SE3(T[:3, :3], T[:3, 3]))
        tasks.append(task)
    posture = pink.tasks.PostureTask(cost=POSTURE_COST)
    posture.set_target(states[0])
    tasks.append(posture)
    limits = [ConfigurationLimit(model), VelocityLimit(model)]

    def run() -> np.ndarray:
        x = np.empty(0)
        for qp in states:
            c = pink.Configuration(model, data, qp)
            x = np.asarray(pink.solve_ik(c, tasks, DT, solver="daqp", limits=limits))
        return x

    return run


def _placo(robot: Robot, path: str, qs: np.ndarray, frames: tuple[str, ...],
           goals: list[np.ndarray], ours: list[list[np.ndarray]], number: int) -> float:  # fmt: skip
    """PlaCo's time per step [s] over the states qs (K, n), from its own environment."""
    if not Path(PLACO_PYTHON).exists():
        raise UnavailableError(
            f"no PlaCo environment at {PLACO_PYTHON} (set REDUNDANCY_PLACO_PYTHON)"
        )
    problem = {"urdf": path, "joints": list(robot.joint_names), "q": qs[0].tolist(),
               "states": qs.tolist(), "frames": list(frames),
               "goals": [g.tolist() for g in goals], "posture": POSTURE_COST, "dt": DT,
               "number": number, "repeat": 7}  # fmt: skip
    script = str(Path(__file__).with_name("placo_step.py"))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    out = subprocess.run([PLACO_PYTHON, script], input=json.dumps(problem), text=True,
                         capture_output=True, env=env, timeout=600)  # fmt: skip
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["no output"])[-1]
        raise UnavailableError(f"PlaCo's run failed: {last}")
    res = json.loads(out.stdout)
    if len(res["poses"]) != len(ours):
        raise SystemExit(f"benchmark aborted: PlaCo gave poses at {len(res['poses'])} "
                         f"states, not {len(ours)}")  # fmt: skip
    for pose, theirs in zip(ours, res["poses"], strict=True):
        _check_fk(pose, [np.array(p) for p in theirs], "PlaCo", frames)
    return float(res["median_s"])


def bench_tasks(add: Any, scale: float) -> dict[str, float]:
    """Time the step of each library along the same states on each robot; returns the
    ratios (peer / ours), each time per step [s] the sequence's time / K."""
    ratios: dict[str, float] = {}
    for name, (suffix, frames) in PROBLEMS.items():
        path = str(example_urdf(suffix))
        robot = (load_urdf(path, tip=frames[0], collision=False) if len(frames) == 1
                 else load_urdf(path, tips=list(frames), collision=False))  # fmt: skip
        q0 = _config(robot)
        goals = _goals(robot, q0, frames)
        qs = trajectory(robot, q0, frames, goals)
        ours_fk = _poses(robot, qs, frames)
        K = len(qs)
        key = "" if name == "panda" else f"_{name}"
        work = f"tasks_step/{name}"
        fast = max(4, int(100 * scale))  # sequences: 100 x 60 steps at scale 1
        t_ours = median_seconds(_ours(robot, qs, frames, goals), number=fast) / K
        add(work, "redundancy", t_ours, n=robot.n, frames=len(frames), states=K)
        # every step reset (its box QP from all joints free): what a step costs with no
        # start from the previous state's active sets
        t_cold = median_seconds(_ours(robot, qs, frames, goals, cold=True), number=fast) / K
        add(work, "redundancy-cold", t_cold, n=robot.n, frames=len(frames), states=K)
        slow = max(1, int(5 * scale))  # sequences: 5 x 60 = 300 steps at scale 1
        for peer in ("mink", "pink"):
            try:
                if peer == "mink":
                    run = _mink(robot, qs, frames, goals, ours_fk)
                else:
                    run = _pink(robot, path, qs, frames, goals, ours_fk)
            except UnavailableError as exc:
                print(f"benchmarks: tasks_vs_{peer}{key} left out: {exc}", file=sys.stderr)
                continue
            t = median_seconds(run, number=slow) / K
            add(work, peer, t, states=K)
            ratios[f"tasks_vs_{peer}{key}"] = t / t_ours
        try:
            t = _placo(robot, path, qs, frames, goals, ours_fk, slow)
        except UnavailableError as exc:
            print(f"benchmarks: tasks_vs_placo{key} left out: {exc}", file=sys.stderr)
        else:
            add(work, "placo", t, states=K)
            ratios[f"tasks_vs_placo{key}"] = t / t_ours
    return ratios


def main() -> None:
    results: list[tuple[str, str, float]] = []

    def add(work: str, impl: str, seconds: float, **extra: Any) -> None:
        results.append((work, impl, seconds))
        print(f"  {work:<22} {impl:<11} {1e6 * seconds:9.1f} us", flush=True)

    quick = "--quick" in sys.argv[1:]
    ratios = bench_tasks(add, 0.2 if quick else 1.0)
    for k, v in ratios.items():
        want = TARGETS[k][0]
        print(f"  {k:<28} {v:8.2f}x  (target >= {want:g}: {'met' if v >= want else 'NOT met'})")


if __name__ == "__main__":
    main()
