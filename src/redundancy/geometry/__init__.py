"""Shapes, obstacles and signed distances."""

from .distance import Proximity, segment_segment, signed_distance
from .shapes import Box, Capsule, Mesh, Obstacle, Shape, Sphere

__all__ = [
    "Box",
    "Capsule",
    "Mesh",
    "Obstacle",
    "Proximity",
    "Shape",
    "Sphere",
    "segment_segment",
    "signed_distance",
]
