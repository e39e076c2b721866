"""Locating the URDFs shipped by example-robot-data (a test extra)."""

from __future__ import annotations

from redundancy.models import example_urdf


def erd_urdf(suffix: str) -> str:
    return str(example_urdf(suffix))
