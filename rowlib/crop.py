"""The crop: sowing geometry and plant size (paper section 2.4).

The two crops of the paper are maize (rows 0.75 m apart, plants every 0.20 m,
about 0.50 m tall) and soybean (0.45 m, 0.04 m, about 0.30 m). The plant width
is the mean width of a plant across the row. The digital twin draws every plant
with the crop's height and width (each sprite keeps its own shape: a sprite
wider than the average of its set gives a wider plant). The widths of the
presets (0.40 m for maize, 0.25 m for soybean) are our choice for young plants
of the paper's heights: the paper gives heights, not widths. Maize about 0.50 m
tall is at its V6 stage (V5 maize is usually 25-36 cm tall, V6 36-51 cm: E.
Larson, "How to determine corn vegetative growth stages", Mississippi State
University Extension, 2024). Soybean about 0.30 m tall carries its unifoliolate
pair and several trifoliolate leaves (the staging of Iowa State University's
"Soybean Growth and Development", PM 1945, which the twin's sprites follow); its
width of 0.25 m gives rows as wide as CRBD's photographs of soybean rows at that
stage (notebook 02: a band 0.27 row spacings wide holds half of the twin's row,
0.27-0.34 in the four real profiles).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ._validate import check_positive

__all__ = ["Crop"]


@dataclasses.dataclass(frozen=True)
class Crop:
    """Sowing geometry and plant size of a row crop.

    Parameters
    ----------
    name : str
        Crop name, also the sprite folder under ``data/plants/``.
    row_spacing_m : float
        Distance between adjacent rows (inter-row), metres.
    plant_spacing_m : float
        Distance between plants along a row (in-row), metres.
    plant_height_m : float
        Mean plant height, metres.
    plant_width_m : float
        Mean width of a plant across the row, metres.

    Examples
    --------
    >>> Crop.maize().row_spacing_m
    0.75
    """

    name: str
    row_spacing_m: float
    plant_spacing_m: float
    plant_height_m: float
    plant_width_m: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got name={self.name!r}")
        for field in ("row_spacing_m", "plant_spacing_m", "plant_height_m", "plant_width_m"):
            object.__setattr__(self, field, check_positive(getattr(self, field), field))
        if self.plant_width_m >= self.row_spacing_m:
            raise ValueError(
                f"plant_width_m must be smaller than row_spacing_m={self.row_spacing_m}, "
                f"got plant_width_m={self.plant_width_m}"
            )

    @classmethod
    def maize(cls) -> "Crop":
        """Maize as in the paper: 0.75 m rows, 0.20 m in-row, 0.50 m tall."""
        return cls("maize", 0.75, 0.20, 0.50, MAIZE_WIDTH_M)

    @classmethod
    def soybean(cls) -> "Crop":
        """Soybean as in the paper: 0.45 m rows, 0.04 m in-row, 0.30 m tall."""
        return cls("soybean", 0.45, 0.04, 0.30, SOYBEAN_WIDTH_M)

    def distance_to_rows_m(self, X_m, offset_m=0.0):
        """Distance across the rows from ground X to the nearest sowing line, metres.

        The sowing lines are at ``X = offset_m + (k + 1/2) * row_spacing_m``
        (the package's convention: at offset 0 the camera is centred between
        two rows), so the result is in [0, row_spacing_m / 2].

        Examples
        --------
        >>> Crop.maize().distance_to_rows_m([0.375, 0.0, 0.5])
        array([0.   , 0.375, 0.125])
        """
        s = self.row_spacing_m
        y = (np.asarray(X_m) - offset_m) / s
        # y - floor(y) is y % 1.0 bit for bit (both are the one rounding of the same exact value,
        # and 0.0 where y is whole), and several times faster than the fmod behind %
        return np.abs((y - np.floor(y)) - 0.5) * s

    @classmethod
    def by_name(cls, name: str) -> "Crop":
        """The preset called ``name`` ("maize" or "soybean")."""
        presets = {"maize": cls.maize, "soybean": cls.soybean}
        if name not in presets:
            raise ValueError(f"unknown crop {name!r}; choose one of {sorted(presets)}")
        return presets[name]()


#: Mean plant widths of the presets, metres (see the module docstring).
MAIZE_WIDTH_M = 0.40
SOYBEAN_WIDTH_M = 0.25
