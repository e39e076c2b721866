"""Robot model builders (planar, DH, URDF) and the built-in catalog."""

from .catalog import CATALOG, ModelSpec, get_model, model_names
from .dh import DHRow, from_dh
from .planar import planar_arm
from .urdf import example_urdf, load_urdf

__all__ = [
    "CATALOG",
    "DHRow",
    "ModelSpec",
    "example_urdf",
    "from_dh",
    "get_model",
    "load_urdf",
    "model_names",
    "planar_arm",
]
