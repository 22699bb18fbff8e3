"""The field digital twin (paper section 2.4): synthetic frames with their ground truth.

:mod:`rowlib.twin.field` renders the frames (:class:`FieldTwin`),
:mod:`rowlib.twin.sprites` draws the procedural plant and weed sprites of
``data/plants/`` (``python -m rowlib.twin.sprites data/plants``). The per-frame
core of rowlib never imports this package: a method sees only the frames.
"""

from .field import (PLANT_DITHER_M, PLANT_MODELS, PLANT_ROTATION_DEG, PLANTS_DIR, WEED_DIAMETER_M, FieldTwin, TwinConfig,
                    TwinImage, check_weed_diameter, load_sprite_set)

__all__ = ["FieldTwin", "TwinConfig", "TwinImage", "PLANTS_DIR", "PLANT_MODELS", "PLANT_DITHER_M", "PLANT_ROTATION_DEG",
           "WEED_DIAMETER_M", "check_weed_diameter", "load_sprite_set"]
