"""The landing pad and rover body geometry that physics and perception share.

The simulation (``sim/world.py``) builds the rover and its pad from these numbers and
the rendered camera (``sensors/renderer.py``) draws the same shapes, so they live here,
below both packages: neither imports the other for them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: Thickness of the pad plate on the roof: the landing point is this far above the roof.
PAD_THICKNESS_M = 0.01
#: Height of the rover chassis box's bottom above the ground.
ROVER_CHASSIS_CLEARANCE_M = 0.15
#: Texture resolution of the committed pad asset: 8 texels per cell of the 5 cm tag.
PAD_TEXTURE_PX_PER_M = 1280.0
#: Where the committed pad assets (texture and mesh) live.
DEFAULT_ASSET_DIR = Path(__file__).resolve().parent / "assets"
PAD_TEXTURE_FILE = "pad_texture.png"
PAD_OBJ_FILE = "pad.obj"
PAD_MTL_FILE = "pad.mtl"


@dataclass(frozen=True)
class RoverGeometry:
    """Shapes of the rover body: roof footprint and height, pad footprint."""

    roof_size_m: tuple[float, float]
    roof_height_m: float
    pad_size_m: tuple[float, float]

    @property
    def landing_height_m(self) -> float:
        """Height of the pad's top surface (the landing point) above the ground."""
        return self.roof_height_m + PAD_THICKNESS_M
