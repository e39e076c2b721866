"""Section 6 on the Panda: who hits the obstacle, robust to moving it by 2 cm."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

import redundancy as rd
from conftest import central_difference
from redundancy.cli.main import main
from redundancy.control import Clearance

SHIFTS = (
    [np.zeros(3)]
    + [s * 0.02 * e for e in np.eye(3) for s in (1, -1)]
    + [0.02 * np.array(v) / np.sqrt(3) for v in itertools.product((1, -1), repeat=3)]
)


@pytest.fixture(scope="module")
def scenario() -> rd.simulation.Scenario:
    return rd.get_scenario("yoshikawa-fig8")


@pytest.mark.parametrize("shift", range(len(SHIFTS)))
def test_pseudoinverse_hits_and_taught_posture_avoids(scenario, shift: int) -> None:  # type: ignore[no-untyped-def]
    sc = scenario.shifted(SHIFTS[shift])
    pinv = sc.run("pseudoinverse")
    taught = sc.run("reference-posture")
    assert pinv.collision is not None and pinv.min_clearance < 0
    assert taught.collision is None and taught.min_clearance > 0
    assert taught.tracking_error.max() < 1e-3
    assert pinv.clearance[0] > 0  # the obstacle is clear of the start posture


def test_clearance_law_avoids_without_a_taught_posture(scenario) -> None:  # type: ignore[no-untyped-def]
    r = scenario.run("clearance")
    assert r.collision is None and r.min_clearance > 0.01
    assert r.tracking_error.max() < 1e-3


def test_joint_limit_law_stays_inside_the_limits(scenario) -> None:  # type: ignore[no-untyped-def]
    r = scenario.run("joint-limits")
    robot = scenario.robot()
    assert not r.limit_hit.any()
    assert np.all(r.q >= robot.lower) and np.all(r.q <= robot.upper)
    assert r.tracking_error.max() < 1e-3


def test_stroboscopic_figure_marks_the_collision_and_the_closest_approach(scenario) -> None:  # type: ignore[no-untyped-def]
    from redundancy.plotting import plot_stroboscopic

    runs = [(law, scenario.run(law)) for law in ("pseudoinverse", "reference-posture")]
    fig = plot_stroboscopic(scenario.robot(), runs, every=1.0, obstacles=scenario.obstacles)
    hit, clear = (ax.get_title() for ax in fig.axes)
    t_hit = runs[0][1].collision["t"]  # type: ignore[index]
    assert f"hits ball at t = {t_hit:.2f} s" in hit
    assert f"closest {runs[1][1].min_clearance * 100:.1f} cm" in clear
    # one arm drawn in red: the posture at the first contact
    red = [ln for ln in fig.axes[0].get_lines() if ln.get_color() == "tab:red" and ln.get_lw() > 2]
    assert len(red) == 1


def test_clearance_gradient_matches_differences(scenario) -> None:  # type: ignore[no-untyped-def]
    robot = scenario.robot()
    c = Clearance(scenario.obstacles, influence=0.4)
    for q in (np.array(scenario.q0), np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])):
        g = c.gradient(robot, q)
        fd = central_difference(lambda x, c=c: c.value(robot, x), q)
        np.testing.assert_allclose(g, fd, atol=1e-7)


def test_simulate_json_reports_clearance(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["simulate", "yoshikawa-fig8", "--controller", "pseudoinverse", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    s = data["summary"]
    assert s["min_clearance"] < 0
    assert set(s["collision"]) >= {"t", "link", "obstacle"} and s["collision"]["obstacle"] == "ball"
    assert len(data["series"]["clearance"]) == len(data["series"]["t"])
    code = main(["simulate", "yoshikawa-fig3", "--json"])
    s = json.loads(capsys.readouterr().out)["summary"]
    assert s["min_clearance"] is None and s["collision"] is None
