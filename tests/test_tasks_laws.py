"""The paper's laws as compositions of tasks: (5.3), (4.8), (6.3) and (6.4) are a frame
task with a criterion in its null space (issue 21).

Each paper law is stepped beside the hierarchy built from tasks alone,
``solve_hierarchy(robot, q, [[FrameTrackTask], [CriterionTask]], method="nullspace")``, at
seeded random non-singular postures: the joint rates agree to 1e-9 (relative). Every
registered law (``law_names()``) is made from its composition, and is stepped beside it
(1e-9 on the null-space laws, 1e-8 on the QP laws).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import redundancy as rd
from redundancy.control import qp_kernels as QK
from redundancy.control.criteria import Clearance, JointLimits, Manipulability, ReferencePosture
from redundancy.errors import InputError, ModelError, NumericalError
from redundancy.geometry import Obstacle, Sphere
from redundancy.tasks import (
    CriterionTask,
    DampingTask,
    FrameTrackTask,
    GradientTask,
    JointPositionLimit,
    KinematicState,
    ManipulabilityTask,
    PostureTask,
    VelocityLimit,
    build_qp,
    solve_hierarchy,
    solve_ik,
)

DT = 0.01


def _postures(robot: rd.Robot, seed: int, count: int = 5) -> list[np.ndarray]:
    """Seeded random postures within the limits, away from singularities (w > 1e-2 of the
    largest seen)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    Q = rng.uniform(lo + 0.1, hi - 0.1, size=(60, robot.n))
    w = rd.manipulability(robot, Q)
    keep = Q[w > 1e-2 * w.max()]
    return [np.array(q) for q in keep[:count]]


def _reference(robot: rd.Robot, q: np.ndarray, rng: np.random.Generator, offset: bool):
    """A desired pose (the tool's, moved by up to 2 cm along the task's position axes when
    ``offset``) and a desired velocity on the task's components."""
    T = rd.tool_pose(robot, q).copy()
    mask = np.array([c in robot.task.components for c in ("x", "y", "z", "rx", "ry", "rz")])
    if offset:
        T[:3, 3] += np.where(mask[:3], rng.uniform(-0.02, 0.02, 3), 0.0)
    v = np.where(mask, rng.uniform(-0.1, 0.1, 6), 0.0)
    return T, v


def _composed(robot: rd.Robot, q, T, v, criterion, k1: float, h1: float) -> np.ndarray:
    """The law built from tasks: the tool's frame task (feedback gain h1, the target's
    velocity fed forward) at level 1, the criterion's rates k1 xi at level 2."""
    track = FrameTrackTask("tool", T, v, mask=robot.task, gain=h1 * DT)
    levels: list[list] = [[track]]
    if criterion is not None:
        levels.append([CriterionTask(criterion, k1)])
    return solve_hierarchy(robot, q, levels, method="nullspace", dt=DT)


def _stepped(law: rd.Controller, q, T, v) -> np.ndarray:
    return law.velocity(q, rd.Reference(T, v))


CASES: list[tuple[str, str, Callable[[rd.Robot], object], float, float | None]] = [
    # (name, model, criterion (None: the pseudo-inverse law), k1, feedback H1)
    ("(5.3)", "yoshikawa-fig2", lambda r: None, 1.0, None),
    ("(5.3)+(6.4)", "yoshikawa-fig2", lambda r: None, 1.0, 3.0),
    ("(4.8) w", "yoshikawa-fig2", lambda r: Manipulability(), 5.0, None),
    ("(4.8) w + (6.4)", "yoshikawa-fig3", lambda r: Manipulability(), 5.0, 3.0),
    ("(6.3)+(6.4)", "yoshikawa-fig3", lambda r: ReferencePosture(np.full(r.n, 0.4), 0.3), 1.0, 3.0),
    ("(4.8) joint limits", "panda", lambda r: JointLimits(), 2.0, None),
    ("(4.8) w, pose", "panda", lambda r: Manipulability(), 5.0, None),
    ("(6.3) pose", "panda", lambda r: ReferencePosture(np.zeros(r.n), 0.3), 1.0, None),
    (
        "clearance + (6.4)",
        "yoshikawa-fig3",
        lambda r: Clearance([Obstacle("ball", Sphere([0.5, 0.5, 0.0], 0.1))], 1.5),
        1.0,
        3.0,
    ),
]


@pytest.mark.parametrize(("name", "model", "criterion", "k1", "h1"), CASES,
                         ids=[c[0] for c in CASES])  # fmt: skip
def test_paper_law_is_a_frame_task_with_a_criterion_in_its_null_space(
    name: str, model: str, criterion: Callable[[rd.Robot], object], k1: float, h1: float | None
) -> None:
    robot = rd.get_model(model)
    crit = criterion(robot)
    if crit is None:
        law = rd.PseudoInverse(robot, feedback=h1)
    else:
        law = rd.GradientProjection(robot, crit, k1, feedback=h1)  # type: ignore[arg-type]
    rng = np.random.default_rng(4)
    # with feedback, a pose error (on position rows, where the laws' error and the frame
    # task's are the same vector); without, the tool's own pose: the law reads no error
    offset = h1 is not None
    checked = 0
    for q in _postures(robot, seed=21):
        T, v = _reference(robot, q, rng, offset)
        ours = _composed(robot, q, T, v, crit, k1, h1 if h1 is not None else 1.0 / DT)
        ref = _stepped(law, q, T, v)
        np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
        checked += 1
    assert checked >= 3
    if crit is not None:  # the criterion term is there: without it the step differs
        T, v = _reference(robot, q, rng, offset)
        alone = _composed(robot, q, T, v, None, k1, h1 if h1 is not None else 1.0 / DT)
        assert np.abs(alone - _stepped(law, q, T, v)).max() > 1e-6


def test_criterion_task_in_one_qp_is_its_least_squares_cost() -> None:
    """In solve_ik the criterion task alone is 1/2 |q_dot - k1 xi|^2: its solution is k1 xi
    (with no damping); the identity J (I - J+ J) = 0 makes the hierarchy's level 2 leave the
    tool still."""
    robot = rd.get_model("panda")
    q = _postures(robot, seed=3, count=1)[0]
    task = CriterionTask(Manipulability(), 5.0)
    x = solve_ik(robot, q, [task], damping=0.0)
    xi = Manipulability().gradient(robot, q)
    np.testing.assert_allclose(x, 5.0 * xi, rtol=1e-9, atol=1e-12)
    hold = FrameTrackTask("tool", rd.tool_pose(robot, q), np.zeros(6), mask=robot.task)
    y = solve_hierarchy(robot, q, [[hold], [task]], method="nullspace", dt=DT)
    J = rd.jacobian(robot, q)
    assert np.abs(J @ y).max() < 1e-10 * np.abs(y).max()
    assert np.abs(y).max() > 1e-3  # it moves: the self-motion along w


def test_criterion_task_refuses() -> None:
    """Not a criterion, a bad gain, a gradient that is not finite: one clear error each."""
    with pytest.raises(InputError, match="takes a criterion"):
        CriterionTask("manipulability", 1.0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="k1"):
        CriterionTask(Manipulability(), -1.0)
    robot = rd.get_model("yoshikawa-fig2")

    class Broken(Manipulability):
        def gradient(self, robot: rd.Robot, q: np.ndarray) -> np.ndarray:
            return np.full(robot.n, np.nan)

    with pytest.raises(NumericalError, match="not 3 finite"):
        CriterionTask(Broken(), 1.0).rates(KinematicState(robot, np.full(3, 0.5)))


def test_gradient_task_is_the_criterions_linear_cost() -> None:
    """GradientTask(p, weight=k) adds c = -k dp/dq and no curvature; with a damping lambda
    alone the step is (k / lambda) xi; bad input is refused by name."""
    robot = rd.get_model("panda")
    q = _postures(robot, seed=3, count=1)[0]
    crit = JointLimits()
    task = GradientTask(crit, weight=2.5)
    state = KinematicState(robot, q, ["tool"])
    H, c = task.qp_terms(state, DT)
    xi = crit.gradient(robot, q)
    assert H is None and np.abs(xi).max() > 1e-3
    np.testing.assert_allclose(c, -2.5 * xi, rtol=1e-15, atol=0)
    assert task.value(state) == pytest.approx(crit.value(robot, q), rel=1e-15)
    x = solve_ik(robot, q, [task, DampingTask(0.5)], solver="daqp")
    np.testing.assert_allclose(x, (2.5 / 0.5) * xi, rtol=1e-9, atol=1e-12)
    with pytest.raises(InputError, match="takes a criterion"):
        GradientTask("joint-limits")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="weight"):
        GradientTask(crit, weight=0.0)

    class Broken(JointLimits):
        def gradient(self, robot: rd.Robot, q: np.ndarray) -> np.ndarray:
            return np.full(robot.n, np.inf)

    with pytest.raises(NumericalError, match="not 7 finite"):
        GradientTask(Broken()).qp_terms(state, DT)


def test_qp_manipulability_is_a_composition_of_tasks_and_limits() -> None:
    """qp-manipulability's QP is one solve of the tool's FrameTrackTask (weight
    beta = 5 / sum|e|, e the servo error, feedback H1 as the gain H1 dt), a
    ManipulabilityTask (k_w = 5), a DampingTask (0.01), the joint dampers
    (JointPositionLimit: 0.7 rad, 0.01 rad, 2 rad/s) and the VelocityLimit: the same H,
    c and bounds to 1e-12 (relative), and the same joint rates to 1e-8, at seeded random
    postures of the Panda with a position error and a random desired velocity."""
    robot = rd.get_model("panda")
    h1 = 3.0
    law = rd.make_controller("qp-manipulability", robot, feedback=h1)
    rng = np.random.default_rng(21)
    rows = np.arange(6)
    for _ in range(6):
        q = rng.uniform(robot.lower + 0.05, robot.upper - 0.05)
        T = rd.tool_pose(robot, q).copy()
        T[:3, 3] += rng.uniform(-0.03, 0.03, 3)  # the rotation errors are zero
        v = rng.uniform(-0.1, 0.1, 6)
        err = QK.pose_error_sum(rd.forward_kinematics(robot, q), T, rows, np.empty(6))
        beta = 5.0 / max(float(err), 1e-6)
        tasks = [
            FrameTrackTask("tool", T, v, mask=robot.task, gain=h1 * DT, weight=beta),
            ManipulabilityTask("tool", weight=5.0),
            DampingTask(0.01),
        ]
        limits = [JointPositionLimit(robot), VelocityLimit(robot)]
        state = KinematicState(robot, q, ["tool"])
        ours = build_qp(state, tasks, limits, DT)
        theirs = law.problem(q, T, v)
        for a, b in ((ours.H, theirs.P), (ours.c, theirs.c)):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
        np.testing.assert_allclose(ours.lb, theirs.lb, atol=1e-14)
        np.testing.assert_allclose(ours.ub, theirs.ub, atol=1e-14)
        x = solve_ik(robot, state, tasks, limits, dt=DT)
        ref = law.velocity(q, rd.Reference(T, v))
        assert np.abs(x - ref).max() <= 1e-8 * max(1.0, np.abs(ref).max())


def _registry_options(name: str, robot: rd.Robot) -> dict[str, object]:
    if name == "clearance":
        return {"obstacles": [Obstacle("ball", Sphere([0.5, 0.5, 0.0], 0.1))], "influence": 1.5}
    if name == "reference-posture":
        return {"q_ref": np.full(robot.n, 0.4), "h2": 0.3}
    return {}


def _near_singular(robot: rd.Robot, seed: int, count: int = 2) -> list[np.ndarray]:
    """Seeded random postures where damped least squares is on (0.01 < sigma_min < 0.035,
    below Damping()'s threshold 0.04) and the arm is still not singular."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    Q = rng.uniform(lo + 0.1, hi - 0.1, size=(3000, robot.n))
    s = np.linalg.svd(rd.jacobian(robot, Q), compute_uv=False).min(axis=1)
    return [np.array(q) for q in Q[(s > 0.01) & (s < 0.035)][:count]]


def test_the_registry_names_its_compositions() -> None:
    """Every registered law is a composition, and its controller holds it: the law is made
    from it (law_names(), LAWS and compose agree); an unknown name says which are known."""
    from redundancy.control.registry import law_names

    robot = rd.get_model("panda")
    for name in law_names():
        comp = rd.control.compose(name, robot, **_registry_options(name, robot))  # type: ignore[arg-type]
        assert isinstance(comp, rd.control.Composition) and comp.description
        law = rd.make_controller(name, robot, **_registry_options(name, robot))  # type: ignore[arg-type]
        held = law.composition
        assert held is not None  # the same definition
        assert (held.method, held.description, held.k1, type(held.criterion), type(held.qp)) == (
            comp.method,
            comp.description,
            comp.k1,
            type(comp.criterion),
            type(comp.qp),
        )
        assert law.composition is not None and type(law.composition.law()) is type(law)
    with pytest.raises(InputError, match="known controllers"):
        rd.control.compose("nope", robot)
    with pytest.raises(InputError, match="does not take"):
        rd.control.compose("mmc", robot, k1=2.0)  # the refusal of an option the law ignores
    with pytest.raises(InputError, match="k1 must be a positive number"):
        rd.control.compose("manipulability", robot, k1=-1.0)  # when composed, not at a step


MODELS = ("yoshikawa-fig2", "panda")


def test_every_registered_law_steps_as_its_composition() -> None:
    """Every law of the registry (law_names()) beside its composition, at seeded random
    non-singular postures of a planar arm and of the Panda, with a position error (the
    target's orientation is the tool's: see the guide for a rotation error with feedback)
    and a random desired velocity, with and without feedback (6.4) where the law takes it,
    and at postures where damped least squares is on: the same joint rates to 1e-9
    (null-space laws) and 1e-8 (QP laws, relative to max(1, |q_dot|)). A model is skipped
    only where the law itself cannot be built on it (no inertia, no velocity limits), and
    each law runs on at least one model; every law with damping or the k1 rate limit is
    seen damping and lowering k1 at one posture at least."""
    from redundancy.control.registry import law_names

    damped: set[str] = set()
    rate_limited: set[str] = set()
    with_damping: set[str] = set()
    with_rate_limit: set[str] = set()
    skipped: list[str] = []
    for name in law_names():
        spec = rd.control.LAWS[name]
        ran = 0
        for model in ["yoshikawa-fig3"] if name == "clearance" else MODELS:
            robot = rd.get_model(model)
            opts = _registry_options(name, robot)
            for feedback in (None, 3.0) if spec.takes("feedback") else (None,):
                try:
                    law = rd.make_controller(name, robot, feedback=feedback, **opts)  # type: ignore[arg-type]
                except ModelError as exc:  # the law is not for this model
                    skipped.append(f"{name} on {model}: {exc}")
                    break
                comp = law.composition
                assert comp is not None
                tol = 1e-8 if comp.method == "weighted" else 1e-9
                rng = np.random.default_rng(7)
                for q in _postures(robot, seed=5, count=3) + _near_singular(robot, seed=5):
                    T, v = _reference(robot, q, rng, offset=True)
                    ref = law.velocity(q, rd.Reference(T, v)).copy()
                    info = law.info
                    ours = comp.step(q, T, v, dt=DT)
                    err = np.abs(ours - ref).max() / max(1.0, np.abs(ref).max())
                    assert err <= tol, (name, model, feedback, q.tolist(), err)
                    if comp.damping is not None:
                        with_damping.add(name)
                        if info.damping > 0:
                            damped.add(name)
                    if comp.rate_limit is not None:
                        with_rate_limit.add(name)
                        if info.k1 < comp.k1:
                            rate_limited.add(name)
                ran += 1
        assert ran, f"{name} ran on no model: {skipped}"
    assert {"park-dls", "dynamic-manipulability"} <= with_damping
    assert {"park-rate-limit", "dynamic-manipulability"} <= with_rate_limit
    assert damped == with_damping and rate_limited == with_rate_limit, (
        with_damping - damped,
        with_rate_limit - rate_limited,
    )
    # only the laws that need inertia or velocity limits skip the planar arm
    assert all(s.split(" on ")[0] in {"dynamic-manipulability", "qp-dynamic-manipulability",
                                      "tasks-manipulability"} for s in skipped), skipped  # fmt: skip


def test_qp_with_obstacles_is_its_composition() -> None:
    """qp-manipulability with an obstacle near the Panda's links: the composition's
    ClearanceRows are the law's obstacle rows (the same joint rates to 1e-8)."""
    robot = rd.get_model("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    p = rd.tool_pose(robot, q)[:3, 3]
    obstacles = [Obstacle("ball", Sphere(p + np.array([0.0, 0.0, -0.15]), 0.05))]
    law = rd.make_controller("qp-manipulability", robot, obstacles=obstacles)
    comp = law.composition
    assert comp is not None and comp.obstacles
    rng = np.random.default_rng(2)
    active = 0
    for _ in range(4):
        qq = q + rng.uniform(-0.05, 0.05, robot.n)
        T, v = _reference(robot, qq, rng, offset=True)
        T[:3, 3] += np.array([0.0, 0.0, -0.05])  # towards the ball
        ref = law.velocity(qq, rd.Reference(T, v))
        ours = comp.step(qq, T, v, dt=DT)
        assert np.abs(ours - ref).max() <= 1e-8 * max(1.0, np.abs(ref).max())
        _, limits = comp.tasks(qq, T, v, DT)
        G, _ = limits[-1].constraint(KinematicState(robot, qq, ["tool"]), DT)
        active += G.shape[0] > 0
    assert active  # the rows were there


def test_clearance_rows_read_the_steps_state() -> None:
    """ClearanceRows reads the step's KinematicState (its joint poses; a state computed
    for no frame at all will do): the rows are the QP law's obstacle_rows from forward
    kinematics and the full Jacobian (to 1e-12); a state of another robot is refused."""
    from redundancy.control.compositions import ClearanceRows
    from redundancy.control.qp import QPParameters, obstacle_rows

    robot = rd.get_model("panda")
    q0 = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    p = rd.tool_pose(robot, q0)[:3, 3]
    obstacles = [Obstacle("ball", Sphere(p + np.array([0.0, 0.0, -0.15]), 0.05))]
    params = QPParameters()
    limit = ClearanceRows(robot, obstacles, params, "capsules")
    rng = np.random.default_rng(3)
    seen = 0
    for _ in range(4):
        q = q0 + rng.uniform(-0.05, 0.05, robot.n)
        G0, h0 = obstacle_rows(robot, rd.forward_kinematics(robot, q),
                               rd.jacobian(robot, q, full=True), obstacles, params)  # fmt: skip
        for frames in ((), ("tool",)):
            G, h = limit.constraint(KinematicState(robot, q, frames), DT)
            if G0 is None or h0 is None:
                assert G.shape == (0, robot.n) and h.shape == (0,)
                continue
            assert G.shape == G0.shape and np.abs(G - G0).max() <= 1e-12 * np.abs(G0).max()
            np.testing.assert_allclose(h, h0, rtol=1e-12, atol=1e-15)
            seen += 1
    assert seen  # pairs within the influence distance were there
    other = rd.get_model("yoshikawa-fig3")
    with pytest.raises(InputError, match=r"another robot \('yoshikawa-fig3'\)"):
        limit.constraint(KinematicState(other, np.zeros(other.n)), DT)


def _lookahead_reaches() -> tuple[rd.Robot, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """The benchmark's Panda and, from its seed-0 trials, the first reach whose plan is
    the reactive law and the first whose plan is a goal posture."""
    from redundancy.reaching.protocol import benchmark_robot, sample_trials

    robot = benchmark_robot("panda")
    starts, _, poses = sample_trials(robot, 60, seed=0)
    law = rd.make_controller("qp-lookahead", robot)
    found: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for q0, goal in zip(starts, poses, strict=True):
        law.prepare(q0, goal, rd.control.ReachSettings())
        found.setdefault(law.planned, (q0, goal))  # type: ignore[attr-defined]
        if len(found) == 2:
            break
    return robot, found


def test_qp_lookahead_is_a_composition_with_a_plan() -> None:
    """qp-lookahead's composition plans as the law does (both with one GoalPlanner, which
    holds no law) and then steps as the law to 1e-8, on a reach whose plan is the reactive
    law and on one whose plan is a goal posture (the PostureTask then in the QP): the
    composition prepared on its own, and the law's own .composition after law.prepare
    alone (it follows the plan the law made)."""
    from redundancy.control.planner import GoalPlan, GoalPlanner

    robot, found = _lookahead_reaches()
    assert set(found) == {"reactive", "posture"}
    rng = np.random.default_rng(11)
    for kind, (q0, goal) in found.items():
        law = rd.make_controller("qp-lookahead", robot)
        held = law.composition
        assert held is not None and held.plans_ahead and held.plan is not None
        assert isinstance(held.planner, GoalPlanner) and law.planner is held.planner  # type: ignore[attr-defined]
        assert not any(isinstance(v, rd.control.Controller) for v in vars(held.planner).values())
        assert held.plan.value is None and held.plan.kind == "reactive"  # no plan yet
        comp = rd.control.compose("qp-lookahead", robot)
        assert comp.plans_ahead
        settings = rd.control.ReachSettings()
        law.prepare(q0, goal, settings)
        made = law.goal_plan  # type: ignore[attr-defined]
        assert isinstance(made, GoalPlan) and made.kind == kind == law.planned  # type: ignore[attr-defined]
        assert held.plan.value is made  # the law's composition follows the law's plan
        comp.prepare(q0, goal, settings)
        assert comp.plan is not None and comp.plan.kind == kind
        if kind == "posture":
            assert comp.plan.q_goal is not None and made.q_goal is not None
            np.testing.assert_array_equal(comp.plan.q_goal, law.goal_posture_planned)  # type: ignore[attr-defined]
            np.testing.assert_array_equal(made.q_goal, comp.plan.q_goal)
        else:
            assert made.q_goal is None and comp.plan.q_goal is None
        for c in (comp, held):
            levels, _ = c.tasks(q0, goal, np.zeros(6), DT)
            assert any(isinstance(t, PostureTask) for t in levels[0]) == (kind == "posture")
        for _ in range(4):
            q = np.clip(q0 + rng.uniform(-0.1, 0.1, robot.n), robot.lower + 0.02,
                        robot.upper - 0.02)  # fmt: skip
            v = rng.uniform(-0.1, 0.1, 6)
            ref = law.velocity(q, rd.Reference(goal, v))
            for c in (comp, held):
                ours = c.step(q, goal, v, dt=DT)
                assert np.abs(ours - ref).max() <= 1e-8 * max(1.0, np.abs(ref).max()), kind


def test_a_goal_plan_is_an_immutable_value() -> None:
    """GoalPlan keeps read-only copies; its kind and q_goal must agree; the planner's plan
    does not touch the law's kinematic state or its q_dot_prev, and refuses bad input."""
    from redundancy.control.planner import GoalPlan, GoalPlanner

    robot, found = _lookahead_reaches()
    q0, goal = found["posture"]
    planner = GoalPlanner(robot)
    plan = planner.plan(q0, goal, rd.control.ReachSettings())
    assert plan.kind == "posture" and plan.q_goal is not None and plan.is_for(goal)
    for a in (plan.goal, plan.q_goal):
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 1.0
    with pytest.raises(AttributeError):
        plan.kind = "reactive"  # type: ignore[misc]
    with pytest.raises(InputError, match="kind is one of"):
        GoalPlan(goal, "sideways")
    with pytest.raises(InputError, match="posture plan has a goal posture"):
        GoalPlan(goal, "posture")
    from redundancy.control.compositions import LookaheadPlan

    held = LookaheadPlan(goal=goal, kind="posture", q_goal=plan.q_goal)  # the earlier keywords
    assert isinstance(held.value, GoalPlan) and held.kind == "posture" and held.value.is_for(goal)
    assert LookaheadPlan().kind == "reactive" and LookaheadPlan().q_goal is None
    with pytest.raises(InputError, match="change_bound"):
        planner.plan(q0, goal, rd.control.ReachSettings(), change_bound=np.zeros(robot.n))
    # the same plan again: deterministic, and the same as the law's
    again = planner.plan(q0, goal, rd.control.ReachSettings())
    np.testing.assert_array_equal(again.q_goal, plan.q_goal)  # type: ignore[arg-type]
    law = rd.make_controller("qp-lookahead", robot)
    law.limit_acceleration(5.0, 0.05, qdot_prev=np.full(robot.n, 0.1))
    law.prepare(q0, goal, rd.control.ReachSettings())
    np.testing.assert_array_equal(law.qdot_prev, np.full(robot.n, 0.1))  # untouched
    bounded = planner.plan(q0, goal, rd.control.ReachSettings(), qdot_prev=np.full(robot.n, 0.1),
                           change_bound=np.full(robot.n, 5.0 * 0.05))  # fmt: skip
    assert law.goal_plan.kind == bounded.kind  # type: ignore[attr-defined]


class _NumpyNullSpaceLaw(rd.control.Controller):
    """A user's own law, as a user would write it: (4.8) in numpy,
    q_dot = J+ r_dot* + k1 (I - J+ J) xi, read from a composition without feedback
    (its ``maker``: the class takes the composition)."""

    name = "numpy-null-space"

    def __init__(self, comp: rd.control.Composition) -> None:
        if comp.criterion is None or comp.feedback is not None:
            raise InputError("this law is (4.8) without feedback")
        self.robot = comp.robot
        self.criterion = comp.criterion
        self.k1 = comp.k1
        self._info = rd.control.ControlInfo(0.0, 0.0, self.k1, 0.0)

    def step(
        self, q: np.ndarray, pose: np.ndarray, velocity: np.ndarray, t: float = 0.0
    ) -> np.ndarray:
        J = rd.jacobian(self.robot, q)
        Jp = np.linalg.pinv(J)
        xi = np.asarray(self.criterion.gradient(self.robot, q), dtype=float)
        null = self.k1 * (xi - Jp @ (J @ xi))
        w = float(rd.manipulability(self.robot, q))
        self._info = rd.control.ControlInfo(w, float(self.criterion.value(self.robot, q)), self.k1,
                                    float(np.linalg.norm(null)))  # fmt: skip
        return np.asarray(Jp @ velocity[list(self.robot.task.rows)] + null)

    @property
    def info(self) -> rd.control.ControlInfo:
        return self._info


def test_a_users_law_is_registered_with_its_own_maker() -> None:
    """A law of one's own: a Controller class (numpy (4.8)) and a composition of the
    project's tasks (the frame task over the joint-limit criterion), registered with
    ``LawSpec(..., maker=...)`` without editing the project; make_controller makes the
    user's class from the composition, compose(...).law() makes the same, an alias
    presets it, and it steps as its composition (1e-9). Then it leaves the registry."""
    from redundancy.control.registry import LawSpec, alias, law_names, register, unregister

    name, other = "test-user-numpy-joint-limits", "test-user-numpy-joint-limits-k4"

    def compose_it(robot: rd.Robot, o: rd.control.LawOptions) -> rd.control.Composition:
        return rd.control.compositions.null_space_composition(
            robot, JointLimits(), 2.0 if o.k1 is None else o.k1
        )

    register(LawSpec(name=name, description="(4.8) with the joint-limit criterion, in numpy",
                     compose=compose_it, options=frozenset({"k1"}),
                     maker=_NumpyNullSpaceLaw))  # fmt: skip
    try:
        alias(other, name, "the same with k1 = 4", k1=4.0)
        robot = rd.get_model("panda")
        law = rd.make_controller(name, robot, k1=3.0)
        assert isinstance(law, _NumpyNullSpaceLaw) and law.name == name
        comp = law.composition
        assert comp is not None and comp.maker is _NumpyNullSpaceLaw and comp.k1 == 3.0
        assert type(rd.control.compose(name, robot).law()) is _NumpyNullSpaceLaw
        preset = rd.make_controller(other, robot)
        assert isinstance(preset, _NumpyNullSpaceLaw) and preset.k1 == 4.0
        with pytest.raises(InputError, match="does not take"):
            rd.make_controller(name, robot, feedback=3.0)  # an option the law does not read
        rng = np.random.default_rng(8)
        for q in _postures(robot, seed=9, count=4):
            T, v = _reference(robot, q, rng, offset=False)
            ref = law.velocity(q, rd.Reference(T, v))
            ours = comp.step(q, T, v, dt=DT)
            assert np.abs(ours - ref).max() <= 1e-9 * max(1.0, np.abs(ref).max())
            assert law.info.null_speed > 0  # the criterion term is there
        with pytest.raises(InputError, match="unregister them first"):
            unregister(name)  # the alias presets it
    finally:
        for k in (other, name):
            if k in rd.control.LAWS:
                unregister(k)
    assert name not in law_names() and other not in rd.control.LAWS
    with pytest.raises(InputError, match="no law named"):
        unregister(name)


def test_a_composition_with_a_maker_that_is_not_a_law_is_refused() -> None:
    """with_maker gives a composition whose law() calls the maker; a maker that returns no
    Controller is refused by name; with_maker(None) is the project's law again."""
    robot = rd.get_model("panda")
    comp = rd.control.compose("joint-limits", robot)
    mine = comp.with_maker(_NumpyNullSpaceLaw)
    assert type(mine.law()) is _NumpyNullSpaceLaw and mine.law().composition is mine
    assert comp.maker is None and type(comp.law()) is rd.GradientProjection
    with pytest.raises(InputError, match="not a Controller"):
        comp.with_maker(lambda c: "a law").law()  # type: ignore[arg-type,return-value]
    assert type(mine.with_maker(None).law()) is rd.GradientProjection
    with pytest.raises(InputError, match="lower case"):
        from redundancy.control.registry import LawSpec, register

        register(LawSpec("Mine", "bad name", lambda r, o: comp))


def test_a_composition_is_hashable_and_compared_by_identity() -> None:
    """A composition with one feedback gain per task component (an array) hashes and
    compares as itself (eq=False: == is identity, never an ambiguous array truth value);
    it keeps the gains as a tuple copy, and the law made from it steps bit for bit as the
    law built from the array."""
    robot = rd.get_model("panda")
    h1 = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    comp = rd.control.compose("manipulability", robot, feedback=h1)
    other = rd.control.compose("manipulability", robot, feedback=h1)
    assert isinstance(hash(comp), int) and hash(comp) == hash(comp)
    assert comp == comp and comp != other and len({comp, other, comp}) == 2
    assert {comp: 1}[comp] == 1
    assert comp.feedback == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    h1[0] = 100.0  # the caller's array changes: the composition does not
    assert comp.feedback == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    one = rd.control.compose("manipulability", robot, feedback=np.float64(3.0))
    assert one.feedback == 3.0 and isinstance(one.feedback, float)
    law = comp.law()
    direct = rd.GradientProjection(robot, Manipulability(), 1.0,
                                   feedback=np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]))  # fmt: skip
    rng = np.random.default_rng(12)
    for q in _postures(robot, seed=13, count=3):
        T, v = _reference(robot, q, rng, offset=True)
        a = law.step(q, T, v).copy()
        b = direct.step(q, T, v).copy()
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64))
    with pytest.raises(InputError, match="must be numbers"):
        rd.control.Composition(robot, "nullspace", feedback="fast")  # type: ignore[arg-type]
