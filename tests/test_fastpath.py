"""The fast path gives bit for bit the reference's masks, rows, scores and measurements."""

import numpy as np
import pytest

from rowlib import Camera, Crop, segment_lab

from rowlib.twin import FieldTwin
from rowlib.study.sweeps import VARIANTS
from rowlib.fastpath import ENGINES, LUT_SIZE, FastGuidance, segment_lut, segmentation_lut
from rowlib.guidance import Guidance
from rowlib.measurement import NO_PATTERN
from rowlib.segmentation import WIDE_RADIUS_AB
from rowlib.study.timing import VARIANT_GUIDANCE

VARIANT_KWARGS = VARIANT_GUIDANCE  # the seven rows of the tables, as Guidance arguments


def _twin_frames(camera, crop_name, weed_cover, missing, offsets, per_offset, seed):
    twin = FieldTwin(camera, Crop.by_name(crop_name), weed_cover=weed_cover, missing=missing, seed=seed)
    frames = [twin.render(off, index=i).rgb for off in offsets for i in range(per_offset)]
    return twin.crop_tint(), frames


@pytest.fixture(scope="module")
def field_sets(cam):
    """Twin frames of both crops, few and many weeds, many missing plants: 48 frames."""
    offsets = (-0.21, -0.08, 0.0, 0.03, 0.12, 0.2)
    return {
        ("maize", 0.05, 0.05): _twin_frames(cam, "maize", 0.05, 0.05, offsets, 2, seed=1),
        ("maize", 0.60, 0.05): _twin_frames(cam, "maize", 0.60, 0.05, offsets, 2, seed=2),
        ("soybean", 0.20, 0.60): _twin_frames(cam, "soybean", 0.20, 0.60, offsets, 2, seed=3),
        ("soybean", 0.40, 0.05): _twin_frames(cam, "soybean", 0.40, 0.05, offsets, 2, seed=4),
    }


@pytest.fixture(params=ENGINES)
def engine(request):
    """Each per-frame engine installed here (numba where it is, numpy always)."""
    return request.param


def test_variant_table_covers_the_papers_rows():
    assert set(VARIANT_KWARGS) == {(v.algorithm, v.variant) for v in VARIANTS}


# ---------------------------------------------------------------------- segmentation table
def test_lut_equals_segment_lab_on_twin_frames(field_sets):
    for (_, _, _), (tint, frames) in field_sets.items():
        lut = segmentation_lut(tint, WIDE_RADIUS_AB)
        for rgb in frames:
            assert np.array_equal(segment_lut(rgb, lut), segment_lab(rgb, target_ab=tint, radius_ab=WIDE_RADIUS_AB))


def test_lut_equals_segment_lab_on_random_colours_in_odd_layouts():
    rng = np.random.default_rng(0)
    target, radius = (-30.0, 35.0), (25.0, 60.0)
    lut = segmentation_lut(target, radius)
    colours = rng.integers(0, 256, (60_000, 3), dtype=np.uint8)
    for width in (1, 3, 7, 320, 60_000):
        n = colours.shape[0] // width * width
        img = colours[:n].reshape(-1, width, 3)
        assert np.array_equal(segment_lut(img, lut), segment_lab(img, target_ab=target, radius_ab=radius))


def test_lut_index_order_and_read_only():
    lut = segmentation_lut((-50.0, 45.0), (15.0, 40.0))
    assert lut.shape == (LUT_SIZE,) and lut.dtype == np.bool_ and not lut.flags.writeable
    rgb = np.array([[[40, 160, 40]]], np.uint8)
    assert lut[40 | 160 << 8 | 40 << 16] == segment_lab(rgb, target_ab=(-50.0, 45.0), radius_ab=(15.0, 40.0))[0, 0]
    assert segmentation_lut((-50, 45), [15, 40]) is lut       # cached per (tint, radii)


def test_lut_rejects_bad_parameters():
    with pytest.raises(ValueError, match="radius_ab"):
        segmentation_lut((0.0, 0.0), (0.0, 40.0))
    with pytest.raises(ValueError, match="target_ab"):
        segmentation_lut((0.0,), (10.0, 40.0))
    with pytest.raises(ValueError, match="lut must be"):
        segment_lut(np.zeros((2, 2, 3), np.uint8), np.zeros(10, bool))


# ---------------------------------------------------------------------- measurements
@pytest.mark.parametrize("variant", list(VARIANT_KWARGS), ids=lambda v: f"{v[0]}-{v[1]}")
def test_fast_measure_equals_reference_for_every_variant(cam, field_sets, variant, engine):
    kwargs = VARIANT_KWARGS[variant]
    n_checked = 0
    for (crop_name, _, _), (tint, frames) in field_sets.items():
        fast = FastGuidance(cam, Crop.by_name(crop_name), target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine=engine,
                           **kwargs)
        ref = Guidance(cam, Crop.by_name(crop_name), target_ab=tint, radius_ab=WIDE_RADIUS_AB, **kwargs)
        for rgb in frames:
            assert fast.measure(rgb) == ref.measure(rgb)     # exact: same floats
            n_checked += 1
    assert n_checked == 48


@pytest.mark.parametrize("size", [(480, 640), (600, 800)])
@pytest.mark.parametrize("lines", [None, 20, 10])
def test_fast_pattern_equals_reference_at_larger_sizes(size, lines, engine):
    cam = Camera.paper().resized(size)
    tint, frames = _twin_frames(cam, "maize", 0.2, 0.05, (-0.1, 0.06), 1, seed=5)
    fast = FastGuidance(cam, Crop.maize(), lines=lines, target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine=engine)
    for rgb in frames:
        assert fast.measure(rgb) == fast.reference.measure(rgb)


@pytest.mark.parametrize("lines, median, dilate", [
    (20, 5, 0), (20, 0, 3), (13, 3, 2), (20, 7, 1), (7, 9, 4), (1, 7, 3), (35, 7, 3), (20, 0, 0), (None, 7, 3),
    (240, None, None), (24, 17, 3),
])
def test_analysed_rows_and_scores_equal_reference_for_filter_options(cam, field_sets, lines, median, dilate, engine):
    tint, frames = field_sets[("maize", 0.60, 0.05)]
    opts = {} if median is None else dict(median=median, dilate=dilate)
    fast = FastGuidance(cam, Crop.maize(), lines=lines, target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine=engine,
                        **opts)
    pm = fast.reference.algorithm
    for rgb in frames[:4]:
        mask = fast.reference.segment(rgb)
        assert np.array_equal(fast.analysed(rgb), pm.analysed(mask))
        assert np.array_equal(fast.scores(rgb), pm.scores_reference(mask))
        assert fast.measure(rgb) == fast.reference.measure(rgb)


def test_segment_equals_reference(cam, field_sets, engine):
    tint, frames = field_sets[("soybean", 0.40, 0.05)]
    for method in ("pattern", "single"):
        fast = FastGuidance(cam, Crop.soybean(), method=method, lines=None, target_ab=tint, radius_ab=WIDE_RADIUS_AB,
                            engine=engine)
        assert np.array_equal(fast.segment(frames[0]), fast.reference.segment(frames[0]))


def test_empty_and_full_masks_give_no_pattern(cam, engine):
    plant = np.zeros((240, 320, 3), np.uint8)
    plant[:] = (40, 160, 40)
    target = (-50.0, 45.0)
    for kwargs in VARIANT_KWARGS.values():
        fast = FastGuidance(cam, Crop.maize(), target_ab=target, radius_ab=(15.0, 40.0), engine=engine, **kwargs)
        for rgb in (np.zeros((240, 320, 3), np.uint8), plant):
            assert fast.measure(rgb) == fast.reference.measure(rgb) == NO_PATTERN


def test_non_contiguous_frame_gives_the_same_measurement(cam, field_sets, engine):
    tint, frames = field_sets[("maize", 0.05, 0.05)]
    fast = FastGuidance(cam, Crop.maize(), lines=20, target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine=engine)
    rgb = frames[3]
    wide = np.zeros((240, 330, 3), np.uint8)
    wide[:, 5:325] = rgb
    view = wide[:, 5:325]
    assert not view.flags.c_contiguous
    assert fast.measure(view) == fast.measure(rgb) == fast.reference.measure(rgb)


def test_per_frame_tint_falls_back_to_the_reference(cam, field_sets):
    _, frames = field_sets[("maize", 0.05, 0.05)]
    for kwargs in (dict(method="pattern", lines=20), dict(method="single")):
        fast = FastGuidance(cam, Crop.maize(), radius_ab=WIDE_RADIUS_AB, **kwargs)
        assert fast.lut is None
        for rgb in frames[:2] + [np.full((240, 320, 3), 128, np.uint8)]:   # grey: no vegetation
            assert fast.measure(rgb) == fast.reference.measure(rgb)


def test_rejects_bad_frames_and_options(cam):
    fast = FastGuidance(cam, Crop.maize(), target_ab=(-40.0, 40.0))
    with pytest.raises(ValueError, match="camera's size"):
        fast.measure(np.zeros((120, 160, 3), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        fast.measure(np.zeros((240, 320, 3), np.float32))
    with pytest.raises(ValueError, match="method"):
        FastGuidance(cam, Crop.maize(), method="hough", target_ab=(-40.0, 40.0))
    with pytest.raises(ValueError, match="pattern method"):
        FastGuidance(cam, Crop.maize(), method="single", target_ab=(-40.0, 40.0)).analysed(
            np.zeros((240, 320, 3), np.uint8))
    with pytest.raises(ValueError, match="median must be <= 255"):   # its window sums would overflow
        FastGuidance(cam, Crop.maize(), lines=20, median=257, target_ab=(-40.0, 40.0))


@pytest.mark.parametrize("size", [(30, 5), (41, 9), (60, 67)])
@pytest.mark.parametrize("lines, median, dilate", [(6, 7, 3), (5, 5, 2), (None, 0, 0), (7, 0, 3)])
def test_narrow_frames_and_edge_columns_equal_reference(size, lines, median, dilate, engine):
    # frames narrower than the filters and widths that are not a multiple of 64 bits:
    # every column is an edge column and the packed rows end inside a word
    cam = Camera.paper().resized(size)
    rng = np.random.default_rng(size[1])
    target = (-30.0, 35.0)
    plant = rng.random(size) < 0.4
    rgb = np.where(plant[..., None], np.array([40, 160, 40], np.uint8), np.array([120, 90, 60], np.uint8))
    rgb = (rgb + rng.integers(0, 12, rgb.shape)).astype(np.uint8)
    fast = FastGuidance(cam, Crop.maize(), lines=lines, median=median, dilate=dilate, target_ab=target,
                        radius_ab=WIDE_RADIUS_AB, engine=engine)
    pm = fast.reference.algorithm
    mask = fast.reference.segment(rgb)
    assert 0 < mask.sum() < mask.size
    assert np.array_equal(fast.analysed(rgb), pm.analysed(mask))
    assert np.array_equal(fast.scores(rgb), pm.scores_reference(mask))
    assert fast.measure(rgb) == fast.reference.measure(rgb)


def test_engine_choice_is_checked(cam):
    fast = FastGuidance(cam, Crop.maize(), target_ab=(-40.0, 40.0))
    assert fast.engine == ENGINES[0]
    assert FastGuidance(cam, Crop.maize(), target_ab=(-40.0, 40.0), engine="numpy").engine == "numpy"
    with pytest.raises(ValueError, match="engine must be"):
        FastGuidance(cam, Crop.maize(), target_ab=(-40.0, 40.0), engine="cuda")
