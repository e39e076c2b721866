"""Robot model builders (planar, DH) and the built-in catalog."""

from .catalog import CATALOG, ModelSpec, get_model, model_names
from .dh import DHRow, from_dh
from .planar import planar_arm

__all__ = ["CATALOG", "DHRow", "ModelSpec", "from_dh", "get_model", "model_names", "planar_arm"]
from .urdf import load_urdf

__all__ += ["load_urdf"]
