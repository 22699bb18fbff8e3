import numpy as np
import pytest

from rowlib.study import crbd
from rowlib.study.profiles import (CALIBRATION_MARGIN, _calibration_table, folded_profile, profile_shape,
                                   profile_summary, profiles_at_stage, row_calibration, row_fill, row_profiles,
                                   stage_sensitivity)



def test_folded_profile_bins_the_cover_by_phase():
    phase = np.tile(np.linspace(-0.5, 0.5, 40, endpoint=False), (3, 1))
    mask = np.abs(phase) < 0.1
    profile = folded_profile(mask, phase, n_bins=10)
    assert profile.tolist() == [0, 0, 0, 0, 1, 1, 0, 0, 0, 0]
    phase[0] = np.nan                                   # ignored pixels
    assert np.array_equal(folded_profile(~mask, phase, n_bins=10), 1 - profile)
    with pytest.raises(ValueError, match="n_bins must be even"):
        folded_profile(mask, phase, n_bins=9)
    with pytest.raises(ValueError, match="bins hold no pixel"):
        folded_profile(mask, phase, n_bins=80)
    with pytest.raises(ValueError, match="mask must be a bool"):
        folded_profile(mask.astype(np.uint8), phase)
    with pytest.raises(ValueError, match="no finite value"):
        folded_profile(mask, np.full(phase.shape, np.nan))
    with pytest.raises(ValueError, match=r"\[-0.5, 0.5\)"):
        folded_profile(mask, phase + 0.6, n_bins=10)


def test_profile_shape_tells_a_sharp_band_from_a_spread_crop():
    centres = (np.arange(200) + 0.5) / 200 - 0.5
    box = (np.abs(centres) < 0.1).astype(float)
    sharp = profile_shape(0.2 + 0.5 * box)              # a floor and a half-filled band: the same widths
    assert sharp["width50"] == pytest.approx(0.1) and sharp["tail_ratio"] == pytest.approx(1.8)
    assert sharp["floor_cover"] == pytest.approx(0.2) and sharp["line_cover"] == pytest.approx(0.7)
    spread = profile_shape(np.exp(-0.5 * (centres / 0.05) ** 2))
    assert spread["width50"] == pytest.approx(2 * 0.6745 * 0.05, rel=0.02)
    assert spread["tail_ratio"] == pytest.approx(1.6449 / 0.6745, rel=0.02)
    with pytest.raises(ValueError, match="flat"):
        profile_shape(np.full(10, 0.3))
    with pytest.raises(ValueError, match="even number"):
        profile_shape(np.ones(5))


@pytest.mark.skipif(crbd.available() is None, reason=f"needs the CRBD tuning split: {crbd.missing_reason()}")
def test_row_profiles_of_real_and_twin_rows():
    profiles = row_profiles(n_frames=2, n_bins=50)
    assert set(profiles) == {("CRBD", "ExG above local mean"), ("CRBD", "ExG Otsu"), ("twin maize", "segmented"),
                             ("twin maize", "crop mask"), ("twin soybean", "segmented"), ("twin soybean", "crop mask")}
    assert profiles[("CRBD", "ExG Otsu")].shape == (56, 50) and profiles[("twin maize", "segmented")].shape == (2, 50)
    table = profile_summary(profiles)
    assert list(table.columns) == ["n_images", "line_cover", "floor_cover", "width50", "width90", "tail_ratio",
                                   "tail_ratio_q25", "tail_ratio_q75"]
    # the twin's exact crop mask fills its rows and leaves the midway between them nearly bare
    exact = profiles[("twin soybean", "crop mask")]
    assert exact[:, 24:26].min() > 0.9 and exact[:, [0, -1]].max() < 0.05
    with pytest.raises(ValueError, match="at least one"):
        profile_summary({})



def test_row_fill_counts_the_lines_whose_row_line_is_half_covered():
    phase = np.tile(np.linspace(-0.5, 0.5, 40, endpoint=False), (10, 1))
    mask = np.zeros(phase.shape, bool)
    mask[:4] = np.abs(phase[:4]) < 0.1            # four full lines
    mask[4:7, 20] = True                          # three lines with one of the four row-line pixels
    assert row_fill(mask, phase) == pytest.approx(0.4)
    with pytest.raises(ValueError, match="row line"):
        row_fill(mask, np.full(phase.shape, 0.3))
    with pytest.raises(ValueError, match="bool"):
        row_fill(mask.astype(np.uint8), phase)


@pytest.mark.skipif(crbd.available() is None, reason=f"needs the CRBD tuning split: {crbd.missing_reason()}")
def test_row_calibration_holds_the_twin_against_crbd():
    table = row_calibration(n_frames=8, plants=("flat", "standing"))
    band = table.loc["CRBD band"]
    real = table.loc["CRBD"]
    for name, margin in CALIBRATION_MARGIN.items():
        assert band.loc["low", name] == pytest.approx(real[name].min() - margin)
        assert band.loc["high", name] == pytest.approx(real[name].max() + margin)
    # the default twin's maize rows are like real ones at their stage in every number (notebook 02), and
    # its soybean rows in the cover on the line, the tails and the fill
    assert table.loc[("twin maize", "segmented"), "within"]
    soybean = table.loc[("twin soybean", "segmented")]
    assert all(soybean[f"{name}_ok"] for name in ("line_cover", "tail_ratio", "fill")), soybean
    # against every photograph, most of them of rows just emerged, the soybean's line is too full
    assert not soybean["within_all_images"]
    # standing plants 0.5 m tall spread their rows over the inter-row: a floor real rows do not have
    assert not table.loc[("twin maize (standing plants)", "segmented"), "floor_cover_ok"]


def _shape_rows(source, mask, stages, **numbers):
    base = dict(line_cover=0.8, floor_cover=0.05, width50=0.15, tail_ratio=3.0, fill=0.9)
    base.update(numbers)
    return [dict(source=source, mask=mask, stage=stage, **base) for stage in stages]


def test_the_calibration_band_holds_only_the_photographs_at_the_twins_stage():
    import pandas as pd
    shapes = pd.DataFrame(
        _shape_rows("CRBD", "ExG Otsu", [0.10, 0.12], width50=0.10)            # rows just emerged
        + _shape_rows("CRBD", "ExG Otsu", [0.50], width50=0.30)                 # grown rows
        + _shape_rows("CRBD", "ExG above local mean", [0.11], width50=0.10)
        + _shape_rows("CRBD", "ExG above local mean", [0.55], width50=0.32)
        + _shape_rows("twin soybean", "segmented", [0.52, 0.54], width50=0.31))
    table = _calibration_table(shapes, 1.25)
    staged = table.loc["CRBD at the stage of twin soybean"]
    assert staged["n_images"].to_dict() == {"ExG Otsu": 1, "ExG above local mean": 1}
    band = table.loc["CRBD band at the stage of twin soybean"]
    assert band.loc["low", "width50"] == pytest.approx(0.30 - CALIBRATION_MARGIN["width50"])
    assert band.loc["high", "width50"] == pytest.approx(0.32 + CALIBRATION_MARGIN["width50"])
    twin = table.loc[("twin soybean", "segmented")]
    assert twin["within"] and twin["width50_ok"]
    # against all five photographs (medians 0.10 and 0.21) the grown rows are too wide
    assert not twin["within_all_images"]
    everything = _calibration_table(shapes, None)
    assert everything.loc[("CRBD band", "high"), "width50"] == pytest.approx(0.21 + CALIBRATION_MARGIN["width50"])
    assert not everything.loc[("twin soybean", "segmented"), "width50_ok"]
    assert "CRBD at the stage of twin soybean" not in everything.index.get_level_values(0)
    with pytest.raises(ValueError, match="no CRBD photograph"):
        _calibration_table(shapes[~((shapes.source == "CRBD") & (shapes.stage > 0.3))], 1.25)
    for bad in (1.0, 0.5, float("nan"), "1.5", True):
        with pytest.raises(ValueError, match="stage_factor"):
            row_calibration(stage_factor=bad)
        with pytest.raises(ValueError, match="stage_factor"):
            stage_sensitivity(factors=(None, bad))


def test_profiles_at_stage_selects_the_crbd_profiles_near_the_twins_mean_cover():
    low, high = np.full((3, 4), 0.1), np.full((2, 4), 0.5)
    profiles = {("CRBD", "ExG Otsu"): np.vstack([low, high]), ("CRBD", "ExG above local mean"): low,
                ("twin soybean", "segmented"): np.full((4, 4), 0.55)}
    staged = profiles_at_stage(profiles, "twin soybean")
    assert list(staged) == [("CRBD at the stage of twin soybean", "ExG Otsu")]
    assert np.array_equal(staged[("CRBD at the stage of twin soybean", "ExG Otsu")], high)
    with pytest.raises(ValueError, match="twin maize"):
        profiles_at_stage(profiles, "twin maize")
    for bad in (None, 1.0, 0.8, float("inf"), "2"):
        with pytest.raises(ValueError, match="stage_factor must be a finite number above 1, got"):
            profiles_at_stage(profiles, "twin soybean", stage_factor=bad)
