"""Signed distances against coal (an independent collision library), on random placements."""

from __future__ import annotations

import numpy as np
import pytest

import redundancy as rd
from redundancy.geometry import Box, Capsule, Obstacle, Sphere, signed_distance

coal = pytest.importorskip("coal")


def _rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1
    return Q


def _coal(shape: Sphere | Capsule | Box) -> tuple[object, object]:
    if isinstance(shape, Sphere):
        return coal.Sphere(shape.radius), coal.Transform3s(np.eye(3), np.asarray(shape.center))
    if isinstance(shape, Box):
        return (coal.Box(*(2 * np.asarray(shape.half_extents))),
                coal.Transform3s(np.asarray(shape.rotation), np.asarray(shape.center)))  # fmt: skip
    a, b = np.asarray(shape.a), np.asarray(shape.b)
    z = (b - a) / np.linalg.norm(b - a)
    x = np.cross(z, [1.0, 0, 0]) if abs(z[0]) < 0.9 else np.cross(z, [0, 1.0, 0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    return coal.Capsule(shape.radius, float(np.linalg.norm(b - a))), coal.Transform3s(
        R, (a + b) / 2
    )


def _reference(a: Sphere | Capsule | Box, b: Sphere | Capsule | Box) -> float:
    ga, ta = _coal(a)
    gb, tb = _coal(b)
    return float(coal.distance(ga, ta, gb, tb, coal.DistanceRequest(), coal.DistanceResult()))


def _random(kind: str, rng: np.random.Generator) -> Sphere | Capsule | Box:
    if kind == "sphere":
        return Sphere(rng.uniform(-0.4, 0.4, 3), rng.uniform(0.02, 0.3))
    if kind == "capsule":
        a = rng.uniform(-0.5, 0.5, 3)
        return Capsule(a, a + rng.uniform(-0.6, 0.6, 3), rng.uniform(0.01, 0.2))
    return Box(rng.uniform(-0.3, 0.3, 3), rng.uniform(0.05, 0.4, 3), _rotation(rng))


@pytest.mark.parametrize("pair", [("sphere", "sphere"), ("sphere", "capsule"), ("capsule", "capsule"),
                                  ("sphere", "box"), ("capsule", "box")])  # fmt: skip
def test_distances_agree_with_coal(pair: tuple[str, str]) -> None:
    rng = np.random.default_rng(hash(pair) % 2**32)
    overlapping = 0
    for _ in range(400):
        a, b = _random(pair[0], rng), _random(pair[1], rng)
        mine = signed_distance(a, b)
        ref = _reference(a, b)
        assert mine.distance == pytest.approx(ref, abs=1e-6)
        overlapping += ref < 0
        if ref > 1e-9:  # witnesses realize the distance
            assert np.linalg.norm(mine.point_a - mine.point_b) == pytest.approx(ref, abs=1e-6)
    assert 20 < overlapping < 380  # both separated and overlapping placements were tried


def test_touching_shapes_have_zero_distance() -> None:
    box = Box((0, 0, 0), (0.5, 0.2, 0.1))
    assert signed_distance(Sphere((0, 0, 0.3), 0.2), box).distance == pytest.approx(0.0, abs=1e-12)
    cap = Capsule((-1, 0, 0.15), (1, 0, 0.15), 0.05)
    assert signed_distance(cap, box).distance == pytest.approx(0.0, abs=1e-12)
    assert _reference(cap, box) == pytest.approx(0.0, abs=1e-9)
    c2 = Capsule((0, -1, 0.25), (0, 1, 0.25), 0.05)
    assert signed_distance(cap, c2).distance == pytest.approx(0.0, abs=1e-12)


def test_bad_shapes() -> None:
    with pytest.raises(rd.InputError, match="radius"):
        Sphere((0, 0, 0), -0.1)
    with pytest.raises(rd.InputError, match="half extents"):
        Box((0, 0, 0), (0.1, -0.1, 0.1))
    with pytest.raises(rd.InputError, match="finite"):
        Capsule((0, 0, np.nan), (0, 0, 1), 0.1)
    with pytest.raises(rd.InputError, match="box-box"):
        signed_distance(Box((0, 0, 0), (1, 1, 1)), Box((3, 0, 0), (1, 1, 1)))
    ob = Obstacle("b", Sphere((0, 0, 0), 0.1)).shifted((0.02, 0, 0))
    assert isinstance(ob.shape, Sphere)
    np.testing.assert_allclose(ob.shape.center, (0.02, 0, 0))
