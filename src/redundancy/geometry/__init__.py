"""Shapes, obstacles and signed distances."""

from .distance import Proximity, segment_segment, signed_distance
from .shapes import Box, Capsule, Obstacle, Shape, Sphere

__all__ = [
    "Box",
    "Capsule",
    "Obstacle",
    "Proximity",
    "Shape",
    "Sphere",
    "segment_segment",
    "signed_distance",
]
