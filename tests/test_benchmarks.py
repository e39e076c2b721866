"""The benchmark's peers compute our numbers, and the kernel speed-ups leave them unchanged."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import redundancy as rd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the benchmarks package
from benchmarks.peers import PinocchioArm

from golden_kernels import PATH, compute


def test_speed_ups_leave_the_numbers_unchanged() -> None:
    """Step q_dot and info (Panda, with feedback and damping, the planar arm, a 50-joint chain)
    and the batch w, dw/dq equal those computed before the speed-ups, to 1e-12."""
    golden = json.loads(PATH.read_text())
    now = compute()
    assert now.keys() == {k for k in golden if k != "commit"}
    for key, value in now.items():
        np.testing.assert_allclose(value, golden[key], rtol=1e-12, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("which", ["panda", "yoshikawa-fig3"])
def test_pinocchio_peer_computes_our_step(which: str) -> None:
    robot = rd.get_model("panda").with_tool(np.eye(4)) if which == "panda" else rd.get_model(which)
    q = (
        np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
        if which == "panda"
        else np.radians([-30.0, 120.0, 40.0])
    )
    peer = PinocchioArm("panda" if which == "panda" else "fig3")
    v = np.zeros(robot.m)
    v[0] = 0.05
    v6 = np.zeros(6)
    v6[list(robot.task.rows)] = v
    law = rd.GradientProjection(robot, rd.Manipulability(), k1=1.0)
    qd = law.step(q, rd.tool_pose(robot, q).copy(), v6)
    w, g = rd.manipulability_and_gradient(robot, q)
    w2, g2 = peer.w_and_gradient(q)
    assert w2 == pytest.approx(w, rel=1e-12)
    np.testing.assert_allclose(g2, g, atol=1e-12)
    np.testing.assert_allclose(peer.step(q, v, 1.0), qd, atol=1e-12)
