import numpy as np
import pytest

from helpers import ground_rows
from rowlib import Camera, Crop
from rowlib.measurement import NO_PATTERN
from rowlib.single_histogram import MAX_DISTANCE_HEIGHTS, SingleHistogram, image_window_m

OFFSETS = (-0.2, -0.15, -0.07, -0.02, 0.0, 0.03, 0.08, 0.15)
#: The paper's estimator reads the bin of the folded maximum: within half a 1 cm bin, bound included.
HALF_BIN_M = 0.005 + 1e-12


@pytest.fixture(scope="module")
def sh(ideal, soy):
    return SingleHistogram(ideal, soy)


def test_period_and_reference_in_birdseye_pixels(sh, ideal, soy):
    assert sh.period_px == pytest.approx(45.0, abs=1e-12)  # 0.45 m at 100 px/m
    assert sh.ref_px == pytest.approx(174.895, abs=1e-3)  # X = s/2 seen from x0 = -1.524 m, the image's far corner
    assert sh.out_size == (305, 219)
    centred = SingleHistogram(ideal, soy, window="centre")
    assert centred.ref_px == pytest.approx(142.5, abs=1e-12)  # X = s/2 seen from x0 = -1.2 m
    assert centred.out_size[0] == 240


@pytest.mark.parametrize("tilt_deg, fov_deg", [(45.0, (45.0, 60.0)), (30.0, (40.0, 70.0)), (60.0, (50.0, 50.0))])
def test_whole_image_window_holds_the_ground_of_every_pixel_and_no_more(tilt_deg, fov_deg):
    # the window comes from the camera geometry alone: every pixel's ground point inside it, its edges touched
    cam = Camera(height_m=1.1, tilt_deg=tilt_deg, fov_deg=fov_deg, size=(60, 80), dist=(0.0,) * 5)
    (x0, x1), (y0, y1) = image_window_m(cam)
    uu, vv = np.meshgrid(np.arange(80.0), np.arange(60.0))
    X, Y = cam.image_to_ground(uu, vv, distorted=False)
    ok = np.isfinite(Y)
    assert ok.all()
    assert x0 <= X.min() + 1e-9 and X.max() <= x1 + 1e-9 and y0 <= Y.min() + 1e-9 and Y.max() <= y1 + 1e-9
    assert (X.max(), Y.min(), Y.max()) == pytest.approx((x1, y0, y1), abs=1e-9)
    # and the bird's-eye view's valid pixels are the ground the image sees (between its outer pixel centres)
    sh = SingleHistogram(cam, Crop.soybean())
    assert sh.valid.sum() == pytest.approx(sh.px_per_m ** 2 * _ground_area_m2(cam).sum(), rel=0.03)


def _ground_area_m2(cam):
    """Ground area (m^2) of each cell between four neighbouring pixel centres of an ideal camera."""
    uu, vv = np.meshgrid(np.arange(cam.size[1] + 0.0), np.arange(cam.size[0] + 0.0))
    X, Y = cam.image_to_ground(uu, vv, distorted=False)
    dx_u, dy_u = np.diff(X, axis=1)[:-1], np.diff(Y, axis=1)[:-1]
    dx_v, dy_v = np.diff(X, axis=0)[:, :-1], np.diff(Y, axis=0)[:, :-1]
    return np.abs(dx_u * dy_v - dy_u * dx_v)


def test_a_camera_that_sees_the_horizon_gets_a_window_to_a_fixed_distance(soy):
    cam = Camera(height_m=1.0, tilt_deg=10.0, fov_deg=(40.0, 60.0), size=(60, 80), dist=(0.0,) * 5)
    _, (y0, y1) = image_window_m(cam)
    assert y1 == pytest.approx(MAX_DISTANCE_HEIGHTS * 1.0) and 0 < y0 < y1
    assert SingleHistogram(cam, soy).out_size[1] == round((y1 - y0) * 100)


@pytest.mark.parametrize("offset_m", OFFSETS)
def test_offset_of_ideal_rows_is_recovered(sh, ideal, soy, offset_m):
    m = sh.measure(ground_rows(ideal, soy.row_spacing_m, offset_m, distorted=False))
    assert m.offset_m == pytest.approx(offset_m, abs=HALF_BIN_M)


@pytest.mark.parametrize("offset_m", [-0.15, 0.03, 0.15])
def test_offset_of_ideal_maize_rows_is_recovered(ideal, offset_m):
    maize = Crop.maize()
    m = SingleHistogram(ideal, maize).measure(ground_rows(ideal, maize.row_spacing_m, offset_m, distorted=False))
    assert m.offset_m == pytest.approx(offset_m, abs=HALF_BIN_M)


@pytest.mark.parametrize("offset_m", [-0.15, -0.02, 0.08])
def test_undistort_recovers_the_offset_of_distorted_rows(soy, offset_m):
    cam = Camera.paper()
    mask = ground_rows(cam, soy.row_spacing_m, offset_m, distorted=True)
    m = SingleHistogram(cam, soy, undistort=True).measure(mask)
    assert m.offset_m == pytest.approx(offset_m, abs=HALF_BIN_M)


@pytest.mark.parametrize("peak, tolerance_m", [("fundamental", 1e-3), ("maximum", 2 * HALF_BIN_M)])
def test_mirrored_mask_gives_the_opposite_offset(ideal, soy, peak, tolerance_m):
    # the maximum reads whole bins, which the mirror does not map onto bins: one bin apart at most
    sh = SingleHistogram(ideal, soy, peak=peak)
    mask = ground_rows(ideal, soy.row_spacing_m, 0.08, distorted=False)
    assert sh.measure(mask[:, ::-1]).offset_m == pytest.approx(-sh.measure(mask).offset_m, abs=tolerance_m)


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
    (dict(window="wide"), "window"), (dict(peak="top"), "peak"),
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
