"""The calls whose numbers the kernel speed-ups must leave unchanged (tests/test_benchmarks.py).

``python tests/golden_kernels.py`` rewrites tests/data/golden_kernels.json; it was written
before the speed-ups of issue 15 (see the file's ``commit``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

import redundancy as rd
from redundancy.models.dh import DHRow, from_dh

PATH = Path(__file__).with_name("data") / "golden_kernels.json"


def chain(n: int) -> rd.Robot:
    rows = [DHRow(a=0.3 / n**0.5, alpha=(1 if i % 2 else -1) * np.pi / 2, d=0.05) for i in range(n)]
    return from_dh(f"chain-{n}", rows)


def compute() -> dict[str, Any]:
    out: dict[str, Any] = {}
    panda = rd.get_model("panda")
    q = np.array([0.2, -0.5, 0.3, -2.0, 0.1, 1.6, 0.4])
    rng = np.random.default_rng(0)
    cases = {
        "panda": (panda, q, {}),
        "panda-feedback-damped": (
            panda,
            q,
            {"feedback": 2.0, "damping": rd.Damping(threshold=0.5, max_damping=0.1)},
        ),
        "fig3": (rd.get_model("yoshikawa-fig3"), np.radians([-30.0, 120.0, 40.0]), {}),
        "chain-50": (chain(50), rng.uniform(-1, 1, 50), {}),
    }
    for name, (robot, qq, opts) in cases.items():
        pose = rd.tool_pose(robot, qq).copy()
        pose[:3, 3] += 0.01
        v6 = np.array([0.05, -0.02, 0.01, 0.1, 0.0, -0.1])
        law = rd.GradientProjection(robot, rd.Manipulability(), k1=1.0, **opts)
        out[f"step/{name}"] = law.step(qq, pose, v6).tolist()
        out[f"info/{name}"] = [law.info.w, law.info.p, law.info.k1, law.info.null_speed]
    Q = np.random.default_rng(1).uniform(panda.lower, panda.upper, size=(20, 7))
    W, G = rd.manipulability_and_gradient(panda, Q)
    out["batch/panda/w"] = W.tolist()
    out["batch/panda/grad"] = G.tolist()
    return out


if __name__ == "__main__":
    data = {"commit": sys.argv[1] if len(sys.argv) > 1 else "", **compute()}
    PATH.write_text(json.dumps(data, indent=1) + "\n")
