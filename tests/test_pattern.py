import numpy as np
import pytest

from rowlib import Camera, Crop

from rowlib.twin import FieldTwin
from rowlib.measurement import NO_PATTERN
from rowlib import pattern
from rowlib.pattern import SIZE_FACTORS, PatternMatcher, VolumeFollower, template_offsets

from helpers import ground_rows


@pytest.fixture(scope="module")
def pm_all(cam, soy):
    """All image rows, no filtering: the templates are full images."""
    return PatternMatcher(cam, soy, lines=None)


@pytest.fixture(scope="module")
def pm10(cam, soy):
    return PatternMatcher(cam, soy, lines=10)


@pytest.fixture(scope="module")
def twin_frames(cam, soy):
    twin = FieldTwin(cam, soy, weed_cover=0.05, seed=7)
    return {off: twin.render(off, index=0) for off in (-0.1, 0.0, 0.1)}


def index_of(pm, offset_m):
    (k,) = np.flatnonzero(np.isclose(pm.offsets_m, offset_m, atol=1e-9))
    return int(k)


def vertex(pm, scores, k):
    """Offset of the vertex of the parabola through scores k-1, k, k+1."""
    a, b, c = (float(x) for x in scores[k - 1:k + 2])
    step = pm.offsets_m[k + 1] - pm.offsets_m[k]
    return pm.offsets_m[k] + 0.5 * (a - c) / (a - 2 * b + c) * step


# ---------------------------------------------------------------- template_offsets
def test_template_offsets_soybean():
    o = template_offsets(0.45)
    np.testing.assert_allclose(o, np.r_[np.arange(-20, 21) * 0.01, 0.225], atol=1e-12)


def test_template_offsets_maize_fine_inside_coarse_beyond():
    o = template_offsets(0.75)
    assert o.size == 54
    np.testing.assert_allclose(o[np.abs(o) <= 0.2 + 1e-9], np.arange(-20, 21) * 0.01, atol=1e-12)
    np.testing.assert_allclose(o[o > 0.2], [0.225, 0.25, 0.275, 0.3, 0.325, 0.35, 0.375], atol=1e-12)
    np.testing.assert_allclose(o[o < -0.2], [-0.35, -0.325, -0.3, -0.275, -0.25, -0.225], atol=1e-12)


@pytest.mark.parametrize("s", [0.45, 0.75, 0.46, 0.5, 0.41])
def test_template_offsets_cover_one_period_in_coarse_steps(s):
    o = template_offsets(s)
    assert np.all(np.diff(o) > 0)
    gaps = np.diff(np.r_[o, o[0] + s])  # including the wrap-around from +s/2 to the first offset
    assert gaps.max() <= 0.025 + 1e-9


@pytest.mark.parametrize("s", [0.45, 0.75, 0.46, 0.41,
                               0.40, 0.30, 0.39])
def test_template_offsets_hold_each_pattern_once_within_half_a_period(s):
    o = template_offsets(s)
    assert np.all(o > -s / 2 + 1e-9) and np.all(o <= s / 2 + 1e-9)
    assert o[-1] == pytest.approx(s / 2, abs=1e-12)  # +s/2 is kept, -s/2 (the same pattern) is not
    assert np.unique(np.round(o % s, 9)).size == o.size


# ---------------------------------------------------------------- templates
@pytest.mark.parametrize("offset_m", [-0.15, -0.05, 0.0, 0.07, 0.18])
def test_templates_contain_the_projected_sowing_lines(pm_all, cam, soy, offset_m):
    t = pm_all.templates[index_of(pm_all, offset_m)]
    s = soy.row_spacing_m
    h, w = cam.size
    on_line = midway = 0
    for y in (0.9, 1.3, 2.0, 3.0):
        for x in (offset_m - s / 2, offset_m + s / 2, offset_m - 1.5 * s, offset_m + 1.5 * s):
            u, v = cam.ground_to_image(x, y)  # the captured (distorted) pixel of the line
            iu, iv = int(round(float(u))), int(round(float(v)))
            if 0 <= iu < w and 0 <= iv < h:
                assert t[iv, iu], (x, y)
                on_line += 1
        u, v = cam.ground_to_image(offset_m, y)  # half-way between the two central rows
        iu, iv = int(round(float(u))), int(round(float(v)))
        if 0 <= iu < w and 0 <= iv < h:
            assert not t[iv, iu], (offset_m, y)
            midway += 1
    assert on_line >= 8 and midway >= 3


@pytest.mark.parametrize("offset_m", [-0.1, 0.0, 0.13])
def test_flat_template_is_the_ground_band_of_the_plant_width(cam, soy, offset_m):
    pm = PatternMatcher(cam, soy, plant_height_m=0.0)
    t = pm.templates[index_of(pm, offset_m)]
    h, w = cam.size
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    X, Y = cam.image_to_ground(uu, vv)          # ground point of every captured pixel
    d = soy.distance_to_rows_m(X, offset_m)
    margin = 0.01                                # pixels straddling the band's edge
    assert t[d < soy.plant_width_m / 2 - margin].all()
    assert not t[d > soy.plant_width_m / 2 + margin].any()
    # a standing plant volume reaches further out than its ground band
    assert PatternMatcher(cam, soy).templates[index_of(pm, offset_m)].sum() > t.sum()


def test_distance_to_rows_is_the_modulo_formula_bit_for_bit(soy):
    # Crop.distance_to_rows_m takes y - floor(y) for y % 1.0: the same doubles, whole multiples and -0.0 included
    rng = np.random.default_rng(3)
    X = np.concatenate([rng.normal(0, scale, 20000) for scale in (1e-3, 0.3, 3.0, 1e4)]
                       + [np.arange(-40, 41) * soy.row_spacing_m / 4, [-0.0, 0.0, 1e-300, -1e-300]])
    for offset_m in (0.0, 0.01, -0.2, 0.1234567):
        y = (X - offset_m) / soy.row_spacing_m
        expected = np.abs(y % 1.0 - 0.5) * soy.row_spacing_m
        assert np.array_equal(soy.distance_to_rows_m(X, offset_m).view(np.int64), expected.view(np.int64))


@pytest.mark.parametrize("profile", ["ellipse", "diamond"])
def test_templates_built_by_blocks_equal_the_whole_image_at_once(profile, monkeypatch):
    # the templates' definition in one go over every pixel and sampled height (the blocked build must equal it);
    # blocks of 8 rows of 80 pixels, the last one shorter
    monkeypatch.setattr(pattern, "_BLOCK_PX", 700)
    cam, crop = Camera.paper().resized((60, 80)), Crop.maize()
    pm = PatternMatcher(cam, crop, profile=profile, plant_size="auto", size_factors=(0.7, 1.3))
    uu, vv = np.meshgrid(np.arange(cam.width, dtype=float), pm.rows.astype(float))
    rays = cam.pixel_rays(uu, vv, distorted=True)
    down = rays[..., 2] < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        x_ground = np.where(down, -cam.height_m * rays[..., 0] / rays[..., 2], np.nan)
    expected = []
    for f in pm.size_factors:
        h_m, w_m = pm.plant_height_m * f, pm.plant_width_m * f
        z = (np.arange(pattern._N_HEIGHTS) + 0.5) / pattern._N_HEIGHTS * h_m
        half = pm._half_width(z, h_m, w_m)
        x_path = x_ground[..., None] * (1.0 - z / cam.height_m)
        for off in pm.offsets_m:
            expected.append(down & (crop.distance_to_rows_m(x_path, off) <= half).any(axis=-1))
    assert np.array_equal(pm.templates, np.array(expected))


def test_templates_shrink_from_box_to_ellipse_to_diamond(cam, soy):
    box, ell, dia = (PatternMatcher(cam, soy, lines=20, profile=p).templates for p in ("box", "ellipse", "diamond"))
    assert np.all(ell <= box) and np.all(dia <= ell)
    assert np.count_nonzero(box) > np.count_nonzero(ell) > np.count_nonzero(dia)


def test_analysed_rows_are_the_requested_lines(pm10, cam):
    assert pm10.templates.shape == (pm10.offsets_m.size, 10, cam.width)
    np.testing.assert_array_equal(pm10.rows, [12, 36, 60, 84, 108, 132, 156, 180, 204, 228])
    assert (pm10.median, pm10.dilate) == (7, 3)  # the few-lines defaults


# ---------------------------------------------------------------- measure
@pytest.mark.parametrize("offset_m", [-0.12, 0.05])
def test_measure_on_a_template_finds_its_offset(pm_all, offset_m):
    k = index_of(pm_all, offset_m)
    mask = pm_all.templates[k].copy()
    scores = pm_all.scores(mask)
    assert int(np.argmax(scores)) == k
    assert scores[k] == mask.size  # the template agrees with itself everywhere
    m = pm_all.measure(mask)
    # the parabola through the unequal neighbours moves the estimate by a few micrometres
    assert m.offset_m == pytest.approx(vertex(pm_all, scores, k), abs=1e-12)
    assert m.offset_m == pytest.approx(offset_m, abs=1e-4)
    lo, hi = float(scores.min()), float(scores.max())
    assert m.confidence == pytest.approx((hi - lo) / (hi + lo), abs=1e-12)  # Eq. (2)
    assert 0.0 < m.confidence < 1.0


@pytest.mark.parametrize("offset_m", [0.2, 0.225])
def test_measure_is_not_refined_where_the_steps_change(pm_all, offset_m):
    # 0.19 | 0.20 | 0.225 and 0.20 | 0.225 | (wrap): no uniform neighbours, no parabola
    k = index_of(pm_all, offset_m)
    assert pm_all.measure(pm_all.templates[k].copy()).offset_m == pm_all.offsets_m[k]


def test_parabolic_refinement_falls_between_template_steps(pm_all, twin_frames):
    frame = twin_frames[-0.1]
    mask = frame.mask_crop | frame.mask_weed
    scores = pm_all.scores(mask)
    k = int(np.argmax(scores))
    m = pm_all.measure(mask)
    assert m.offset_m == pytest.approx(vertex(pm_all, scores, k), abs=1e-12)
    assert 0.0 < abs(m.offset_m - pm_all.offsets_m[k]) <= 0.005  # off the grid, within half a step


@pytest.mark.parametrize("offset_m", [-0.1, 0.0, 0.1])
def test_measure_on_twin_frames_is_within_2_cm(pm_all, twin_frames, offset_m):
    frame = twin_frames[offset_m]
    m = pm_all.measure(frame.mask_crop | frame.mask_weed)
    assert m.offset_m == pytest.approx(offset_m, abs=0.02)  # and so of the right sign
    assert m.confidence > 0.2


@pytest.mark.parametrize("fill", [False, True], ids=["empty", "full"])
@pytest.mark.parametrize("which", ["pm_all", "pm10"])
def test_empty_and_full_masks_give_no_pattern(request, cam, which, fill):
    pm = request.getfixturevalue(which)
    assert pm.measure(np.full(cam.size, fill)) == NO_PATTERN


# ---------------------------------------------------------------- bit-packed scores
def _random_masks(size, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.random(size) < p for p in (0.1, 0.5, 0.9)]


@pytest.mark.parametrize("lines, median, dilate", [
    (None, None, None), (None, 5, 3), (20, None, None), (20, 0, 0), (10, None, None), (10, 0, 3), (10, 5, 0),
])
def test_packed_scores_equal_reference(cam, soy, pm_all, twin_frames, lines, median, dilate):
    pm = pm_all if (lines, median, dilate) == (None, None, None) else PatternMatcher(
        cam, soy, lines=lines, median=median, dilate=dilate)
    masks = _random_masks(cam.size) + [f.mask_crop | f.mask_weed for f in twin_frames.values()]
    for mask in masks:
        np.testing.assert_array_equal(pm.scores(mask), pm.scores_reference(mask))


@pytest.mark.parametrize("lines", [None, 5])
def test_packed_scores_equal_reference_when_pixels_are_not_a_multiple_of_8(soy, lines):
    small = Camera.paper().resized((37, 45))  # 37 x 45 and 5 x 45 pixels: the last byte is padded
    pm = PatternMatcher(small, soy, lines=lines)
    for mask in _random_masks(small.size, seed=1):
        np.testing.assert_array_equal(pm.scores(mask), pm.scores_reference(mask))


def test_median_and_dilate_change_what_is_analysed(cam, soy, pm10):
    mask = np.zeros(cam.size, bool)
    mask[60, 100] = True  # one isolated pixel on an analysed row
    raw = PatternMatcher(cam, soy, lines=10, median=0, dilate=0)
    assert raw.analysed(mask)[2, 100] and np.count_nonzero(raw.analysed(mask)) == 1
    assert not pm10.analysed(mask).any()  # the median removes it
    dil = PatternMatcher(cam, soy, lines=10, median=0, dilate=3)
    assert np.count_nonzero(dil.analysed(mask)) == 3  # dilated to 3 columns on its row


def test_measure_does_not_modify_the_mask(pm10, twin_frames):
    mask = twin_frames[0.0].mask_crop.copy()
    before = mask.copy()
    pm10.measure(mask)
    np.testing.assert_array_equal(mask, before)


# ---------------------------------------------------------------- errors
@pytest.mark.parametrize("mask", [
    np.zeros((240, 321), bool), np.zeros((120, 160), bool), np.zeros((240, 320), np.uint8),
    np.zeros((240, 320), float), np.zeros((240, 320, 3), bool),
])
def test_bad_mask_raises_value_error_naming_mask(pm10, mask):
    with pytest.raises(ValueError, match="mask"):
        pm10.measure(mask)


def test_mask_must_be_an_array(pm10):
    with pytest.raises(TypeError, match="mask"):
        pm10.measure(np.zeros((240, 320), bool).tolist())


@pytest.mark.parametrize("kwargs, name", [
    (dict(lines=0), "lines"), (dict(lines=241), "lines"), (dict(lines=2.5), "lines"),
    (dict(lines=True), "lines"), (dict(lines="20"), "lines"),
    (dict(median=-1), "median"), (dict(median=4), "median"), (dict(median=3.0), "median"),
    (dict(median=True), "median"),
    (dict(dilate=-1), "dilate"), (dict(dilate=1.5), "dilate"), (dict(dilate=True), "dilate"),
    (dict(profile="circle"), "profile"),
    (dict(plant_height_m=-0.1), "plant_height_m"), (dict(plant_height_m=1.1), "plant_height_m"),
    (dict(plant_height_m=float("nan")), "plant_height_m"),
    (dict(plant_width_m=0.0), "plant_width_m"), (dict(plant_width_m=0.45), "plant_width_m"),
    (dict(offsets_m=[0.0, 0.01]), "offsets_m"), (dict(offsets_m=[0.0, np.nan, 0.01]), "offsets_m"),
])
def test_bad_parameters_raise_value_error_naming_them(cam, soy, kwargs, name):
    with pytest.raises(ValueError, match=name):
        PatternMatcher(cam, soy, **kwargs)


def test_camera_and_crop_must_have_their_types(cam, soy):
    with pytest.raises(TypeError, match="camera"):
        PatternMatcher("paper", soy)
    with pytest.raises(TypeError, match="crop"):
        PatternMatcher(cam, "soybean")


# ---------------------------------------------------------------- plant_size="auto"
def test_auto_stacks_one_bank_of_templates_per_size_factor(cam, soy):
    auto = PatternMatcher(cam, soy, lines=10, plant_height_m=0.0, plant_size="auto", size_factors=(0.5, 1.0))
    nominal = PatternMatcher(cam, soy, lines=10, plant_height_m=0.0)
    half = PatternMatcher(cam, soy, lines=10, plant_height_m=0.0, plant_width_m=0.5 * soy.plant_width_m)
    n = nominal.offsets_m.size
    assert auto.templates.shape == (2 * n,) + nominal.templates.shape[1:]
    assert np.array_equal(auto.templates[:n], half.templates)
    assert np.array_equal(auto.templates[n:], nominal.templates)


@pytest.mark.parametrize("true_factor", [0.5, 1.2])
def test_auto_reads_rows_narrower_or_wider_than_nominal_with_their_own_width(ideal, soy, true_factor):
    # rows that fill ground bands 0.5 or 1.2 times the crop's plant width: the nominal template
    # scores best with the band of the true width, and measures the offset as well as it
    mask = ground_rows(ideal, soy.row_spacing_m, 0.05, distorted=False,
                       half_width_m=true_factor * soy.plant_width_m / 2)
    factors = (0.5, 0.8, 1.0, 1.2)
    auto = PatternMatcher(ideal, soy, plant_height_m=0.0, plant_size="auto", size_factors=factors)
    assert auto.size_factors[auto.best_bank(auto.scores(mask))] == true_factor
    true = PatternMatcher(ideal, soy, plant_height_m=0.0, plant_width_m=true_factor * soy.plant_width_m)
    assert auto.measure(mask) == true.measure(mask)
    assert auto.measure(mask).offset_m == pytest.approx(0.05, abs=0.003)


def test_the_volume_follower_keeps_the_volume_through_a_frame_that_prefers_another(ideal, soy):
    # rows 0.5 times the nominal width for five frames, then one frame of rows 1.2 times as wide:
    # the per-frame choice jumps to 1.2, the follower stays with 0.5 until the mean moves
    factors = (0.5, 0.8, 1.0, 1.2)
    auto = PatternMatcher(ideal, soy, plant_height_m=0.0, plant_size="auto", size_factors=factors)
    narrow, wide = (ground_rows(ideal, soy.row_spacing_m, 0.05, distorted=False, half_width_m=f * soy.plant_width_m / 2)
                    for f in (0.5, 1.2))
    follower = VolumeFollower(auto)
    assert follower.size_factor is None
    for _ in range(5):
        assert follower.measure(narrow) == auto.measure(narrow)
    assert follower.size_factor == 0.5
    assert auto.size_factors[auto.best_bank(auto.scores(wide))] == 1.2
    half = PatternMatcher(ideal, soy, plant_height_m=0.0, plant_width_m=0.5 * soy.plant_width_m)
    assert follower.measure(wide) == half.measure(wide) != auto.measure(wide)
    assert follower.size_factor == 0.5
    for _ in range(20):
        follower.measure(wide)
    assert follower.size_factor == 1.2                      # the mean has moved
    follower.reset()
    assert follower.size_factor is None
    assert follower.measure(np.zeros_like(narrow)) is NO_PATTERN and follower.size_factor is None
    # smoothing=1 is the per-frame choice
    per_frame = VolumeFollower(auto, smoothing=1.0)
    for mask in (narrow, wide, narrow):
        assert per_frame.measure(mask) == auto.measure(mask)


@pytest.mark.parametrize("kwargs, match", [
    (dict(smoothing=0.0), "smoothing"), (dict(smoothing=1.5), "smoothing"), (dict(smoothing=True), "smoothing"),
])
def test_volume_follower_rejects_bad_smoothing(cam, soy, kwargs, match):
    auto = PatternMatcher(cam, soy, lines=10, plant_size="auto", size_factors=(0.5, 1.0))
    with pytest.raises(ValueError, match=match):
        VolumeFollower(auto, **kwargs)
    with pytest.raises(ValueError, match="plant_size='auto'"):
        VolumeFollower(PatternMatcher(cam, soy, lines=10))


@pytest.mark.parametrize("kwargs, name", [
    (dict(plant_size="big"), "plant_size"),
    (dict(plant_size="auto", size_factors=()), "size_factors"),
    (dict(plant_size="auto", size_factors=(1.0, -0.5)), "size_factors"),
    (dict(plant_size="auto", size_factors="wide"), "size_factors"),
    (dict(size_factors=(1.0, 2.0)), "size_factors"),
])
def test_bad_plant_size_options_raise_value_error_naming_them(cam, soy, kwargs, name):
    with pytest.raises(ValueError, match=name):
        PatternMatcher(cam, soy, lines=10, **kwargs)


def test_auto_never_refuses_plants_larger_than_nominal_it_stops_at_the_frames_edge(cam):
    # soybean plants 1.5 times the preset's: 1.6 times that is wider than the rows; the search stops where
    # the frame still sees soil between rows, with one warning, instead of refusing the crop
    soy = Crop.soybean()
    big = Crop("soybean", soy.row_spacing_m, soy.plant_spacing_m, 1.5 * soy.plant_height_m, 1.5 * soy.plant_width_m)
    with pytest.warns(UserWarning, match="the search stops at the frame's edge") as record:
        auto = PatternMatcher(cam, big, lines=10, plant_size="auto")
    assert len(record) == 1
    edge = auto.size_factors[-1]
    assert auto.size_factors[:-1] == tuple(f for f in SIZE_FACTORS if f < edge)
    assert auto._fits(edge) and not auto._fits(edge + 0.002)
    assert auto.templates.shape[0] == len(auto.size_factors) * auto.offsets_m.size


@pytest.mark.parametrize("kwargs, match", [
    (dict(plant_width_m=0.44, plant_height_m=0.5), "plant_width_m=0.44 and plant_height_m=0.5 are too large"),
    (dict(plant_width_m=0.4, plant_height_m=0.9), "plant_width_m=0.4 and plant_height_m=0.9 are too large"),
])
def test_plants_that_leave_no_soil_between_rows_are_refused(cam, soy, kwargs, match):
    # tall or wide plant volumes seen from 1.1 m: no offset at which a row below the camera and the next
    # are apart (flat plants of the same width are fine: they are only wider than the gap when w >= s)
    with pytest.raises(ValueError, match=match):
        PatternMatcher(cam, soy, lines=10, **kwargs)
    PatternMatcher(cam, soy, lines=10, plant_width_m=0.44, plant_height_m=0.0)


def test_a_spacing_that_leaves_too_few_template_offsets_names_the_spacing():
    # 0.02 m rows seen close enough to resolve (a narrow field of view), but the 1 cm bank leaves 2 offsets
    cam = Camera(1.1, 45.0, (10.0, 12.0), (240, 320))
    with pytest.raises(ValueError, match="row_spacing_m=0.02 is too small for the template bank"):
        PatternMatcher(cam, Crop("x", 0.02, 0.1, 0.01, 0.008), lines=10)
