import numpy as np
import pytest

from rowlib.study.analyses import (CONFIDENCE_SETTINGS, band_cover, pattern_confidence_ceiling, plant_noise_scatter,
                                    yaw_sensitivity)
from rowlib.study.sweeps import Variant



def test_yaw_sensitivity_finds_where_a_method_measures():
    table = yaw_sensitivity("soybean", n_frames=10, variants=(Variant("Hist", "No Dist."),
                                                                 Variant("Pattern", "20 Lines")))
    assert list(table.index) == [("Hist", "No Dist."), ("Pattern", "20 Lines")]
    assert np.isfinite(table.to_numpy()).all()
    assert (table.sd_without_yaw_mm <= table.sd_mm + 1e-9).all()
    # each reads the rows somewhere within the view: between the ground seen at the image bottom and at its top
    from rowlib import Camera
    from rowlib.study.whatif import centre_column_y
    cam = Camera.paper()
    pivot_m = centre_column_y(cam, cam.cy)
    near_m, far_m = centre_column_y(cam, cam.size[0] - 1) - pivot_m, centre_column_y(cam, 0) - pivot_m
    assert ((table.slope_m > near_m) & (table.slope_m < far_m)).all()
    # the whole warped image weighs the far ground: the single histogram reads the rows beyond the pivot
    assert table.loc[("Hist", "No Dist."), "slope_m"] > 0.0


@pytest.mark.parametrize("n_frames", [0, 2, 2.5, True])
def test_yaw_sensitivity_rejects_too_few_frames(n_frames):
    with pytest.raises(ValueError, match="n_frames"):
        yaw_sensitivity("soybean", n_frames=n_frames)


def test_plant_noise_scatter_table_and_errors():
    table = plant_noise_scatter("soybean", n_frames=3, variants=(Variant("Pattern", "All Lines"),),
                                settings={"as drawn": {}, "exact": dict(plant_dither_m=0.0, plant_rotation_deg=0.0)})
    assert list(table.index) == [("as drawn", "Pattern", "All Lines"), ("exact", "Pattern", "All Lines")]
    assert np.isfinite(table.to_numpy()).all() and (table["sd_mm"] > 0).all()
    with pytest.raises(ValueError, match="n_frames"):
        plant_noise_scatter("soybean", n_frames=1)
    with pytest.raises(ValueError, match="settings"):
        plant_noise_scatter("soybean", n_frames=3, settings={})


def test_band_cover_measures_fill_and_spill():
    band = np.zeros((4, 8), bool)
    band[:, 2:5] = True
    assert band_cover(band, band) == (1.0, 0.0)
    assert band_cover(~band, band) == (0.0, 1.0)
    half = band.copy()
    half[:2] = False                                   # half the band, and one spilled pixel
    half[0, 7] = True
    assert band_cover(half, band) == (0.5, 1 / 20)
    with pytest.raises(ValueError, match="band"):
        band_cover(band[:, :4], band)
    with pytest.raises(ValueError, match="band"):
        band_cover(band.astype(np.uint8), band)
    with pytest.raises(ValueError, match="on and"):
        band_cover(band, np.ones_like(band))


def test_pattern_confidence_ceiling_table_and_errors():
    table = pattern_confidence_ceiling("soybean", n_frames=2,
                                       settings={"as drawn": {}, "clean rows": CONFIDENCE_SETTINGS["clean rows"]})
    assert list(table.index) == ["as drawn", "clean rows"]
    assert list(table.columns) == ["confidence", "confidence_exact_mask", "band_fill", "crop_outside", "ceiling"]
    assert ((table.to_numpy() > 0) & (table.to_numpy() < 1)).all()
    assert table["ceiling"].nunique() == 1                       # one template, whatever renders the frames
    # weeds, yaw and shade cost confidence, and no frame reaches rows that fill their band exactly
    assert table.loc["as drawn", "confidence"] < table.loc["clean rows", "confidence"] < table["ceiling"].iloc[0]
    with pytest.raises(ValueError, match="n_frames"):
        pattern_confidence_ceiling("soybean", n_frames=0)
    with pytest.raises(ValueError, match="settings"):
        pattern_confidence_ceiling("soybean", n_frames=1, settings={})

