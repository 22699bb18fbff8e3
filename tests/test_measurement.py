import numpy as np
import pytest

from helpers import ground_rows
from rowlib import Camera, Crop, MultiBandHistogram, PatternMatcher, SingleHistogram
from rowlib.measurement import (
    NO_PATTERN,
    Measurement,
    check_algorithm_mask,
    circular_mean_phase,
    fold_histogram,
    wrap_phase,
)


def test_no_pattern_is_offset_zero_confidence_zero():
    assert NO_PATTERN == Measurement(0.0, 0.0)
    assert (NO_PATTERN.offset_m, NO_PATTERN.confidence) == (0.0, 0.0)


@pytest.mark.parametrize("phase, wrapped", [
    (0.0, 0.0), (0.25, 0.25), (-0.25, -0.25), (0.5, -0.5), (-0.5, -0.5),
    (0.75, -0.25), (1.25, 0.25), (-0.75, 0.25), (3.0, 0.0),
])
def test_wrap_phase_maps_to_half_open_interval(phase, wrapped):
    assert float(wrap_phase(phase)) == wrapped


def test_wrap_phase_works_elementwise():
    np.testing.assert_array_equal(wrap_phase([0.5, 0.75, -1.25]), [-0.5, -0.25, -0.25])


def test_circular_mean_of_phases_on_one_side():
    assert circular_mean_phase([0.125, 0.125]) == pytest.approx(0.125, abs=1e-12)
    assert circular_mean_phase([0.1, 0.2]) == pytest.approx(0.15, abs=1e-12)


def test_circular_mean_across_the_wrap_around():
    # the arithmetic means would be 0.0 and 0.05: on the circle both sit near +-0.5
    assert circular_mean_phase([0.45, -0.45]) == -0.5
    assert circular_mean_phase([0.45, -0.35]) == pytest.approx(-0.45, abs=1e-12)


def test_fold_histogram_bins_and_phase_of_the_maximum():
    hist = np.array([0, 0, 3, 0] * 3, float)  # period 4, peak in the column of phase 2/4
    mean_hist, phase = fold_histogram(hist, 4.0, 0.0)
    np.testing.assert_array_equal(mean_hist, [0.0, 0.0, 3.0, 0.0])
    assert phase == pytest.approx(-0.5, abs=1e-12)  # column 2 of 4: half a period, wrapped


def test_fold_histogram_phase_is_relative_to_the_reference_column():
    hist = np.array([0, 0, 3, 0] * 3, float)
    mean_hist, phase = fold_histogram(hist, 4.0, 1.0)  # column 2 is one column right of the reference
    np.testing.assert_array_equal(mean_hist, [0.0, 3.0, 0.0, 0.0])
    assert phase == pytest.approx(1 / 4, abs=1e-12)


def test_fold_histogram_bins_hold_the_mean_of_their_columns():
    hist = np.array([0, 0, 3, 0, 0, 0, 1, 0, 0, 0, 2, 0], float)
    mean_hist, _ = fold_histogram(hist, 4.0, 0.0)
    assert mean_hist[2] == 2.0


def test_fold_histogram_weights_leave_columns_out():
    hist = np.array([0, 0, 3, 0, 0, 0, 1, 0, 0, 0, 2, 0], float)
    weights = np.ones(12)
    weights[6] = 0.0
    mean_hist, _ = fold_histogram(hist, 4.0, 0.0, weights=weights)
    assert mean_hist[2] == 2.5


def test_fold_histogram_bins_without_columns_are_nan():
    mean_hist, phase = fold_histogram([0.0, 5.0], 4.0, 0.0)
    assert mean_hist.shape == (4,)
    np.testing.assert_array_equal(np.isnan(mean_hist), [False, False, True, True])
    assert phase == pytest.approx(1 / 4, abs=1e-12)  # column 1; empty bins do not pull the phase


def test_fold_histogram_bin_count_is_the_rounded_period():
    assert fold_histogram(np.zeros(20), 4.4, 0.0)[0].shape == (4,)
    assert fold_histogram(np.zeros(20), 4.6, 0.0)[0].shape == (5,)
    assert fold_histogram(np.zeros(20), 1.2, 0.0)[0].shape == (2,)  # at least two bins


def test_fold_histogram_with_no_weighted_column_gives_phase_zero():
    mean_hist, phase = fold_histogram(np.ones(8), 4.0, 0.0, weights=np.zeros(8))
    assert np.isnan(mean_hist).all() and phase == 0.0


@pytest.mark.parametrize("plateau, centre_bin", [((2, 3, 4), 3), ((6, 7, 0), 7)])
def test_fold_histogram_phase_of_a_flat_maximum_is_its_centre(plateau, centre_bin):
    hist = np.zeros(24)
    for b in plateau:
        hist[b::8] = 1.0
    _, phase = fold_histogram(hist, 8.0, 0.0)
    # not the first of the tied bins (2, or 0 when the plateau wraps) but the middle one, at its column
    assert phase == pytest.approx(float(wrap_phase(centre_bin / 8)), abs=1e-12)


def test_fold_histogram_of_a_flat_histogram_has_phase_zero():
    mean_hist, phase = fold_histogram(np.full(12, 2.0), 4.0, 0.0)
    np.testing.assert_array_equal(mean_hist, [2.0] * 4)
    assert phase == 0.0


def test_check_algorithm_mask_accepts_the_camera_size():
    cam = Camera.paper()
    mask = np.zeros(cam.size, bool)
    assert check_algorithm_mask(mask, cam) is mask


@pytest.mark.parametrize("mask", [
    np.zeros((240, 321), bool), np.zeros((240, 320), np.uint8), np.zeros((240, 320, 1), bool),
], ids=["shape", "dtype", "ndim"])
def test_check_algorithm_mask_rejects_bad_masks(mask):
    with pytest.raises(ValueError, match="mask"):
        check_algorithm_mask(mask, Camera.paper())


def test_fold_histogram_maximum_and_fundamental_differ_on_a_skewed_row():
    hist = np.array([0, 4, 2, 2, 0] * 4, float)        # the row's peak at bin 1, its mass leaning right
    _, at_max = fold_histogram(hist, 5.0, 0.0, peak="maximum")
    _, centroid = fold_histogram(hist, 5.0, 0.0, peak="fundamental")
    assert at_max == pytest.approx(1 / 5, abs=1e-12)     # column 1, where the peak is
    assert 1 / 5 < centroid < 2 / 5                      # pulled towards columns 2 and 3


@pytest.mark.parametrize("ref_px", [0.0, 0.3, 0.5, 0.77])
def test_fold_histogram_places_rows_where_its_columns_saw_them(ref_px):
    # a whole period of 10 columns puts every column of a bin at one phase, anywhere in the bin: a row
    # centred on column 23 must be read there, whatever the reference's fraction of a column
    hist = np.zeros(60)
    hist[22:25] = [1.0, 2.0, 1.0]
    hist[32:35] = [1.0, 2.0, 1.0]
    for peak in ("maximum", "fundamental"):
        _, phase = fold_histogram(hist, 10.0, ref_px, peak=peak)
        assert (ref_px + 10.0 * phase) % 10.0 == pytest.approx(3.0, abs=1e-9)


def test_fold_histogram_ties_at_the_maximum_average_on_the_circle():
    hist = np.array([2, 0, 0, 0, 2] * 3, float)         # a flat top over bins 4 and 0, across the wrap
    _, phase = fold_histogram(hist, 5.0, -0.5, peak="maximum")   # columns mid-bin, off the bin edges
    assert phase == pytest.approx(0.0, abs=1e-12)        # between them, not half a period away


def test_fold_histogram_rejects_an_unknown_peak():
    with pytest.raises(ValueError, match="peak"):
        fold_histogram(np.ones(8), 4.0, 0.0, peak="argmax")


@pytest.mark.parametrize("peak", ["fundamental", "maximum"])
@pytest.mark.parametrize("algorithm", [MultiBandHistogram, SingleHistogram])
def test_both_peaks_recover_the_offset_of_ideal_rows(ideal, soy, algorithm, peak):
    method = algorithm(ideal, soy, peak=peak)
    for offset_m in (-0.15, 0.03, 0.15):
        m = method.measure(ground_rows(ideal, soy.row_spacing_m, offset_m, distorted=False))
        assert m.offset_m == pytest.approx(offset_m, abs=0.005 + 1e-12)   # half a 1 cm bin, bound included


@pytest.mark.parametrize("algorithm", [MultiBandHistogram, SingleHistogram])
def test_unknown_peak_raises_value_error_naming_peak(ideal, soy, algorithm):
    with pytest.raises(ValueError, match="peak"):
        algorithm(ideal, soy, peak="centroid")


# the three methods share one check of what the camera can see (rowlib._validate.check_view)
@pytest.mark.parametrize("build", [
    lambda crop: MultiBandHistogram(Camera.paper(), crop),
    lambda crop: SingleHistogram(Camera.paper(), crop),
    lambda crop: PatternMatcher(Camera.paper(), crop, lines=10, plant_height_m=0.0),
], ids=["multiband", "single", "pattern"])
@pytest.mark.parametrize("row_spacing_m, match", [
    (0.007, "row_spacing_m=0.007 is too small"),       # 1.7 pixels a period at the bottom of the frame
    (2.5, "row_spacing_m=2.5 is too large"),           # the widest ground line, 4.1 m, shows 1.6 rows
])
def test_a_row_spacing_the_camera_cannot_see_is_refused(build, row_spacing_m, match):
    with pytest.raises(ValueError, match=match):
        build(Crop("x", row_spacing_m, 0.1, 0.3, 0.4 * row_spacing_m))
