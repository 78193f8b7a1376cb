"""The shipped fit of the geometric tag model, read without the calibration machinery.

``configs/perception/geometric_tag_model.yaml`` holds the parameters
:mod:`uav_land_env.sensors.calibration` fitted against the rendered detector. Every
config load needs them (they are the ``tag_model`` defaults), so reading them lives here,
apart from the fitting code and its OpenCV and SciPy imports: ``import uav_land_env``
stays fast.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from uav_land_env.sensors.geometric_tags import GeometricTagModelConfig

FITTED_MODEL_FILE = (
    Path(__file__).resolve().parent.parent.parent / "configs" / "perception"
    / "geometric_tag_model.yaml"
)


def fitted_tag_model() -> GeometricTagModelConfig:
    """The shipped fit (``configs/perception/geometric_tag_model.yaml``), else the guesses."""
    path = FITTED_MODEL_FILE
    if not path.is_file():
        installed = Path(__file__).resolve().parent.parent / "configs" / "perception"
        path = installed / FITTED_MODEL_FILE.name
    if not path.is_file():
        return GeometricTagModelConfig()
    data = yaml.safe_load(path.read_text()) or {}
    return GeometricTagModelConfig(**{k: tuple(v) if isinstance(v, list) else v
                                      for k, v in data.items()})
