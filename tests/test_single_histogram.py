import numpy as np
import pytest

from helpers import ground_rows
from rowlib import Camera, Crop
from rowlib.measurement import NO_PATTERN
from rowlib.single_histogram import SingleHistogram

OFFSETS = (-0.2, -0.15, -0.07, -0.02, 0.0, 0.03, 0.08, 0.15)


@pytest.fixture(scope="module")
def sh(ideal, soy):
    return SingleHistogram(ideal, soy)


def test_period_and_reference_in_birdseye_pixels(sh):
    assert sh.period_px == pytest.approx(45.0, abs=1e-12)  # 0.45 m at 100 px/m
    assert sh.ref_px == pytest.approx(142.5, abs=1e-12)  # X = s/2 seen from x0 = -1.2 m
    assert sh.out_size[0] == 240


@pytest.mark.parametrize("offset_m", OFFSETS)
def test_offset_of_ideal_rows_is_recovered(sh, ideal, soy, offset_m):
    m = sh.measure(ground_rows(ideal, soy.row_spacing_m, offset_m, distorted=False))
    assert m.offset_m == pytest.approx(offset_m, abs=0.005)  # half a 1 cm bin


@pytest.mark.parametrize("offset_m", [-0.15, 0.03, 0.15])
def test_offset_of_ideal_maize_rows_is_recovered(ideal, offset_m):
    maize = Crop.maize()
    m = SingleHistogram(ideal, maize).measure(ground_rows(ideal, maize.row_spacing_m, offset_m, distorted=False))
    assert m.offset_m == pytest.approx(offset_m, abs=0.005)


@pytest.mark.parametrize("offset_m", [-0.15, -0.02, 0.08])
def test_undistort_recovers_the_offset_of_distorted_rows(soy, offset_m):
    cam = Camera.paper()
    mask = ground_rows(cam, soy.row_spacing_m, offset_m, distorted=True)
    m = SingleHistogram(cam, soy, undistort=True).measure(mask)
    assert m.offset_m == pytest.approx(offset_m, abs=0.005)


def test_mirrored_mask_gives_the_opposite_offset(sh, ideal, soy):
    mask = ground_rows(ideal, soy.row_spacing_m, 0.08, distorted=False)
    assert sh.measure(mask[:, ::-1]).offset_m == pytest.approx(-sh.measure(mask).offset_m, abs=1e-3)


def test_folded_histogram_of_perfect_rows_goes_from_0_to_1(sh, ideal, soy):
    mask = ground_rows(ideal, soy.row_spacing_m, 0.03, distorted=False)
    hist, mean_hist, _ = sh.histogram(mask)
    assert np.all((hist >= 0) & (hist <= 1 + 1e-6))
    assert np.nanmax(mean_hist) == pytest.approx(1.0, abs=1e-6)
    assert np.nanmin(mean_hist) == pytest.approx(0.0, abs=1e-6)
    assert sh.measure(mask).confidence == pytest.approx(1.0, abs=1e-6)  # Eq. (1)


def test_confidence_of_a_uniform_random_mask_is_low(sh, ideal):
    m = sh.measure(np.random.default_rng(0).random(ideal.size) < 0.5)
    assert 0.0 <= m.confidence < 0.15


def test_birdseye_of_a_full_mask_is_the_valid_area(sh, ideal):
    view = sh.birdseye(np.ones(ideal.size, bool))
    np.testing.assert_array_equal(view, sh.valid)
    assert view.shape == (sh.out_size[1], sh.out_size[0]) and view.max() == 1.0


@pytest.mark.parametrize("fill", [False, True], ids=["empty", "full"])
def test_empty_and_full_masks_give_no_pattern(sh, ideal, fill):
    assert sh.measure(np.full(ideal.size, fill)) == NO_PATTERN


@pytest.mark.parametrize("kwargs, name", [
    (dict(px_per_m=0.0), "px_per_m"), (dict(px_per_m=-5.0), "px_per_m"),
    (dict(x_range_m=(1.0, -1.0)), "x_range_m"), (dict(y_range_m=(2.0, 1.0)), "y_range_m"),
])
def test_bad_view_parameters_raise_value_error(ideal, soy, kwargs, name):
    with pytest.raises(ValueError, match=name):
        SingleHistogram(ideal, soy, **kwargs)


@pytest.mark.parametrize("mask", [np.zeros((240, 321), bool), np.zeros((240, 320), np.uint8),
                                  np.zeros((240, 320, 3), bool)], ids=["shape", "dtype", "ndim"])
def test_bad_mask_raises_value_error_naming_mask(sh, mask):
    with pytest.raises(ValueError, match="mask"):
        sh.measure(mask)


def test_camera_and_crop_must_have_their_types(ideal, soy):
    with pytest.raises(TypeError, match="camera"):
        SingleHistogram(None, soy)
    with pytest.raises(TypeError, match="crop"):
        SingleHistogram(ideal, None)

