"""Shared fixtures: random chains for property tests, finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from redundancy import Joint, JointType, Robot, Task
from redundancy.transforms import from_rpy


def random_robot(
    seed: int, *, n: int | None = None, task: str | None = None, prismatic: bool = True
) -> Robot:
    """A random serial chain: random origins, axes, joint types, tool and task."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 8)) if n is None else n
    joints = []
    for i in range(n):
        kind = JointType.PRISMATIC if prismatic and rng.random() < 0.25 else JointType.REVOLUTE
        joints.append(
            Joint(
                name=f"j{i}",
                type=kind,
                origin=from_rpy(rng.uniform(-0.4, 0.4, 3), rng.uniform(-np.pi, np.pi, 3)),
                axis=rng.normal(size=3),
            )
        )
    if task is None:
        k = int(rng.integers(1, min(n, 6) + 1))
        comps = tuple(sorted(rng.choice(6, size=k, replace=False)))
        task_obj = Task(tuple(("x", "y", "z", "rx", "ry", "rz")[c] for c in comps))
    else:
        task_obj = Task.parse(task)
    return Robot(
        name=f"random-{seed}",
        joints=tuple(joints),
        task=task_obj,
        tool=from_rpy(rng.uniform(-0.3, 0.3, 3), rng.uniform(-np.pi, np.pi, 3)),
        base=from_rpy(rng.uniform(-0.2, 0.2, 3), rng.uniform(-np.pi, np.pi, 3)),
    )


def central_difference(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d f / d q by central differences; result has shape f(q).shape + (n,)."""
    cols = []
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = h
        cols.append((np.asarray(f(q + e)) - np.asarray(f(q - e))) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
