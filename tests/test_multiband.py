import numpy as np
import pytest

from helpers import ground_rows
from rowlib import Camera, Crop
from rowlib.measurement import NO_PATTERN
from rowlib.multiband import MultiBandHistogram

OFFSETS = (-0.2, -0.15, -0.07, -0.02, 0.0, 0.03, 0.08, 0.15)


@pytest.fixture(scope="module")
def mb(ideal, soy):
    return MultiBandHistogram(ideal, soy)


@pytest.mark.parametrize("offset_m", OFFSETS)
def test_offset_of_ideal_rows_is_recovered(mb, ideal, soy, offset_m):
    m = mb.measure(ground_rows(ideal, soy.row_spacing_m, offset_m, distorted=False))
    assert m.offset_m == pytest.approx(offset_m, abs=0.005)


@pytest.mark.parametrize("offset_m", [-0.15, 0.03, 0.15])
def test_offset_of_ideal_maize_rows_is_recovered(ideal, offset_m):
    maize = Crop.maize()
    m = MultiBandHistogram(ideal, maize).measure(ground_rows(ideal, maize.row_spacing_m, offset_m, distorted=False))
    assert m.offset_m == pytest.approx(offset_m, abs=0.005)


@pytest.mark.parametrize("offset_m", [-0.15, -0.02, 0.08])
def test_undistort_recovers_the_offset_of_distorted_rows(soy, offset_m):
    cam = Camera.paper()
    mask = ground_rows(cam, soy.row_spacing_m, offset_m, distorted=True)
    m = MultiBandHistogram(cam, soy, undistort=True).measure(mask)
    assert m.offset_m == pytest.approx(offset_m, abs=0.005)


@pytest.mark.parametrize("peak", ["fundamental", "maximum"])
def test_mirrored_mask_gives_the_opposite_offset(ideal, soy, peak):
    # the maximum reads whole bins, which the mirror does not map onto bins: one bin of the coarsest band at most
    mb = MultiBandHistogram(ideal, soy, peak=peak)
    tolerance_m = 1e-3 if peak == "fundamental" else soy.row_spacing_m / np.round(mb.period_px).min()
    mask = ground_rows(ideal, soy.row_spacing_m, 0.08, distorted=False)
    assert mb.measure(mask[:, ::-1]).offset_m == pytest.approx(-mb.measure(mask).offset_m, abs=tolerance_m)


def test_confidence_of_perfect_rows_is_high_and_of_noise_low(mb, ideal, soy):
    rows = mb.measure(ground_rows(ideal, soy.row_spacing_m, 0.03, distorted=False))
    noise = mb.measure(np.random.default_rng(0).random(ideal.size) < 0.5)
    assert 0.95 < rows.confidence <= 1.0
    assert 0.0 <= noise.confidence < 0.35


def test_confidence_is_the_mean_of_eq1_over_the_bands(mb, ideal, soy):
    mask = ground_rows(ideal, soy.row_spacing_m, -0.07, distorted=False)
    _, folded, _ = mb.histograms(mask)
    heights = np.diff(mb.edges)
    expected = np.mean([(np.nanmax(f) - np.nanmin(f)) / hgt for f, hgt in zip(folded, heights)])
    assert mb.measure(mask).confidence == pytest.approx(expected, abs=1e-12)


def test_bands_cover_the_image_and_sum_the_mask(mb, ideal, soy):
    assert mb.edges[0] == 0 and mb.edges[-1] == ideal.height and np.all(np.diff(mb.edges) == 24)
    mask = ground_rows(ideal, soy.row_spacing_m, 0.0, distorted=False)
    hists, folded, phases = mb.histograms(mask)
    assert len(hists) == len(folded) == phases.size == 10
    for b, hist in enumerate(hists):
        assert hist.sum() == np.count_nonzero(mask[mb.edges[b]:mb.edges[b + 1]])


def test_period_grows_towards_the_bottom_of_the_image(mb):
    assert np.all(mb.period_px > 0) and np.all(np.diff(mb.period_px) > 0)


@pytest.mark.parametrize("fill", [False, True], ids=["empty", "full"])
def test_empty_and_full_masks_give_no_pattern(mb, ideal, fill):
    assert mb.measure(np.full(ideal.size, fill)) == NO_PATTERN


@pytest.mark.parametrize("bands", [0, 241, 2.5, True, "10"])
def test_bad_bands_raise_value_error(ideal, soy, bands):
    with pytest.raises(ValueError, match="bands"):
        MultiBandHistogram(ideal, soy, bands=bands)


def test_bands_above_the_horizon_raise_value_error(soy):
    looking_up = Camera(1.1, 10.0)  # the top of the image sees the sky
    with pytest.raises(ValueError, match="horizon"):
        MultiBandHistogram(looking_up, soy)


@pytest.mark.parametrize("mask", [np.zeros((240, 321), bool), np.zeros((240, 320), np.uint8),
                                  np.zeros((240, 320, 3), bool)], ids=["shape", "dtype", "ndim"])
def test_bad_mask_raises_value_error_naming_mask(mb, mask):
    with pytest.raises(ValueError, match="mask"):
        mb.measure(mask)


def test_camera_and_crop_must_have_their_types(ideal, soy):
    with pytest.raises(TypeError, match="camera"):
        MultiBandHistogram(None, soy)
    with pytest.raises(TypeError, match="crop"):
        MultiBandHistogram(ideal, None)


def test_band_phases_are_averaged_plainly_as_the_paper_says_or_on_the_circle(ideal, soy):
    # rows at +0.49 of a period in the near bands and -0.49 in the far ones (a yaw across half a period):
    # the plain mean is near 0, the circular one near half a period
    plain = MultiBandHistogram(ideal, soy)
    circular = MultiBandHistogram(ideal, soy, average="circular")
    assert plain.average == "plain" and plain.peak == "maximum"
    near = ground_rows(ideal, soy.row_spacing_m, 0.49 * soy.row_spacing_m, distorted=False)
    far = ground_rows(ideal, soy.row_spacing_m, -0.49 * soy.row_spacing_m, distorted=False)
    mask = np.vstack([far[:120], near[120:]])
    _, _, phases = plain.histograms(mask)
    assert phases[:5] == pytest.approx(-0.49, abs=0.03) and phases[5:] == pytest.approx(0.49, abs=0.03)
    assert abs(plain.measure(mask).offset_m) < 0.02 * soy.row_spacing_m
    assert abs(circular.measure(mask).offset_m) > 0.45 * soy.row_spacing_m
    with pytest.raises(ValueError, match="average"):
        MultiBandHistogram(ideal, soy, average="median")
