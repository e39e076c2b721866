"""Locating the URDFs shipped by example-robot-data (a test extra)."""

from __future__ import annotations

import importlib.metadata


def erd_urdf(suffix: str) -> str:
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or []:
        if str(f).endswith(suffix):
            return str(dist.locate_file(f))
    raise FileNotFoundError(suffix)
