"""Guidance's fast engines give bit for bit the reference's masks, rows, scores and measurements."""

import numpy as np
import pytest

from rowlib import Camera, Crop, _kernels, segment_lab
from rowlib._colour_table import segment_lut, segmentation_lut
from rowlib.guidance import Guidance
from rowlib.measurement import NO_PATTERN
from rowlib.segmentation import WIDE_RADIUS_AB
from rowlib.study.sweeps import VARIANTS
from rowlib.study.timing import VARIANT_GUIDANCE
from rowlib.twin import FieldTwin

VARIANT_KWARGS = VARIANT_GUIDANCE  # the seven rows of the tables, as Guidance arguments
FAST_ENGINES = ("numba", "numpy") if _kernels.HAVE_NUMBA else ("numpy",)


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


@pytest.fixture(params=FAST_ENGINES)
def engine(request):
    """Each fast engine installed here (numba where it is, numpy always)."""
    return request.param


def test_variant_table_covers_the_papers_rows():
    assert set(VARIANT_KWARGS) == {(v.algorithm, v.variant) for v in VARIANTS}


def test_lut_equals_segment_lab_on_twin_frames(field_sets):
    for tint, frames in field_sets.values():
        lut = segmentation_lut(tint, WIDE_RADIUS_AB)
        for rgb in frames:
            assert np.array_equal(segment_lut(rgb, lut), segment_lab(rgb, target_ab=tint, radius_ab=WIDE_RADIUS_AB))


# ---------------------------------------------------------------------- measurements, fixed tint
@pytest.mark.parametrize("variant", list(VARIANT_KWARGS), ids=lambda v: f"{v[0]}-{v[1]}")
def test_fast_measure_equals_reference_for_every_variant(cam, field_sets, variant, engine):
    kwargs = VARIANT_KWARGS[variant]
    n_checked = 0
    for (crop_name, _, _), (tint, frames) in field_sets.items():
        fast = Guidance(cam, Crop.by_name(crop_name), target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine=engine,
                        **kwargs)
        ref = Guidance(cam, Crop.by_name(crop_name), target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine="reference",
                       **kwargs)
        assert fast.engine == engine and ref.engine == "reference" and fast.reference.engine == "reference"
        for rgb in frames:
            assert fast.measure(rgb) == ref.measure(rgb)     # exact: same floats
            assert fast.tint_ab == tuple(tint)
            n_checked += 1
    assert n_checked == 48


@pytest.mark.parametrize("lines", [None, 20])
def test_fast_measure_with_automatic_plant_size_equals_reference(cam, field_sets, lines, engine):
    (tint, frames) = field_sets[("maize", 0.05, 0.05)]
    kwargs = dict(method="pattern", lines=lines, plant_size="auto", target_ab=tint, radius_ab=WIDE_RADIUS_AB)
    fast = Guidance(cam, Crop.maize(), engine=engine, **kwargs)
    ref = Guidance(cam, Crop.maize(), engine="reference", **kwargs)
    for rgb in frames:
        assert fast.measure(rgb) == ref.measure(rgb)
        assert np.array_equal(fast.scores(rgb), ref.scores(rgb))
    assert fast.algorithm.templates.shape[0] == 11 * fast.algorithm.offsets_m.size


@pytest.mark.parametrize("lines", [None, 20])
def test_fast_per_frame_volume_choice_equals_the_matchers(cam, field_sets, lines, engine):
    # the fast path's own measure (numba: one compiled call) chooses the volume frame by frame as
    # PatternMatcher.measure does (contrast, then best score): the same offset and confidence, bit for bit
    (tint, frames) = field_sets[("maize", 0.05, 0.05)]
    fast = Guidance(cam, Crop.maize(), lines=lines, plant_size="auto", target_ab=tint, radius_ab=WIDE_RADIUS_AB,
                    engine=engine)
    for rgb in frames:
        assert fast._fast.measure(rgb) == fast.algorithm.measure(fast.reference.segment(rgb))


# ---------------------------------------------------------------------- measurements, automatic tint
@pytest.mark.parametrize("variant", list(VARIANT_KWARGS), ids=lambda v: f"{v[0]}-{v[1]}")
def test_auto_tint_measure_equals_reference_with_the_tint_used(cam, field_sets, variant, engine):
    kwargs = VARIANT_KWARGS[variant]
    for crop_name, weeds, missing in [("maize", 0.60, 0.05), ("soybean", 0.20, 0.60)]:
        crop = Crop.by_name(crop_name)
        _, frames = field_sets[(crop_name, weeds, missing)]
        fast = Guidance(cam, crop, radius_ab=WIDE_RADIUS_AB, engine=engine, **kwargs)
        references = {}
        for rgb in frames:
            m = fast.measure(rgb)
            tint = fast.tint_ab
            if tint not in references:
                references[tint] = Guidance(cam, crop, target_ab=tint, radius_ab=WIDE_RADIUS_AB,
                                            engine="reference", **kwargs)
            assert m == references[tint].measure(rgb)
        assert 1 <= len(references) < len(frames)            # the frames share tints, hence tables


def test_engines_follow_the_same_tints_and_a_reset_replays_them(cam, field_sets):
    _, frames = field_sets[("maize", 0.05, 0.05)]
    runs = []
    for engine in FAST_ENGINES + FAST_ENGINES[:1]:
        g = Guidance(cam, Crop.maize(), engine=engine)
        runs.append([(g.measure(rgb), g.tint_ab) for rgb in frames])
        g.reset()
        assert g.tint_ab is None
        assert [(g.measure(rgb), g.tint_ab) for rgb in frames] == runs[-1]
    assert all(run == runs[0] for run in runs)


def test_auto_tint_masks_and_rows_equal_reference_with_the_tint_used(cam, field_sets, engine):
    _, frames = field_sets[("soybean", 0.40, 0.05)]
    fast = Guidance(cam, Crop.soybean(), radius_ab=WIDE_RADIUS_AB, engine=engine)
    for rgb in frames[:4]:
        rows = fast.analysed(rgb)
        ref = Guidance(cam, Crop.soybean(), target_ab=fast.tint_ab, radius_ab=WIDE_RADIUS_AB, engine="reference")
        mask = segment_lab(rgb, target_ab=fast.tint_ab, radius_ab=WIDE_RADIUS_AB)
        assert np.array_equal(rows, ref.algorithm.analysed(mask))
        assert np.array_equal(fast.segment(rgb), segment_lab(rgb, target_ab=fast.tint_ab, radius_ab=WIDE_RADIUS_AB))


def test_auto_tint_without_vegetation_gives_no_pattern_until_there_is_some(cam, field_sets, engine):
    _, frames = field_sets[("maize", 0.05, 0.05)]
    grey = np.full((240, 320, 3), 128, np.uint8)
    for kwargs in (dict(method="pattern", lines=20), dict(method="single")):
        fast = Guidance(cam, Crop.maize(), radius_ab=WIDE_RADIUS_AB, engine=engine, **kwargs)
        ref = Guidance(cam, Crop.maize(), radius_ab=WIDE_RADIUS_AB, engine="reference", **kwargs)
        assert fast.measure(grey) == ref.measure(grey) == NO_PATTERN
        assert fast.tint_ab is None and ref.tint_ab is None
        with pytest.raises(ValueError, match="no tint yet"):
            fast.segment(grey)
        fast.measure(frames[0])
        tint = fast.tint_ab
        assert tint is not None
        assert fast.measure(grey) == NO_PATTERN and fast.tint_ab == tint     # the tint stays


# ---------------------------------------------------------------------- rows, scores, edge cases
@pytest.mark.parametrize("size", [(480, 640), (600, 800)])
@pytest.mark.parametrize("lines", [None, 20, 10])
def test_fast_pattern_equals_reference_at_larger_sizes(size, lines, engine):
    cam = Camera.paper().resized(size)
    tint, frames = _twin_frames(cam, "maize", 0.2, 0.05, (-0.1, 0.06), 1, seed=5)
    fast = Guidance(cam, Crop.maize(), lines=lines, target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine=engine)
    for rgb in frames:
        assert fast.measure(rgb) == fast.reference.measure(rgb)
    auto = Guidance(cam, Crop.maize(), lines=lines, radius_ab=WIDE_RADIUS_AB, engine=engine)
    for rgb in frames:
        m = auto.measure(rgb)
        ref = Guidance(cam, Crop.maize(), lines=lines, target_ab=auto.tint_ab, radius_ab=WIDE_RADIUS_AB,
                       engine="reference")
        assert m == ref.measure(rgb)


@pytest.mark.parametrize("lines, median, dilate", [
    (20, 5, 0), (20, 0, 3), (13, 3, 2), (20, 7, 1), (7, 9, 4), (1, 7, 3), (35, 7, 3), (20, 0, 0), (None, 7, 3),
    (240, None, None), (24, 17, 3),
])
def test_analysed_rows_and_scores_equal_reference_for_filter_options(cam, field_sets, lines, median, dilate, engine):
    tint, frames = field_sets[("maize", 0.60, 0.05)]
    opts = {} if median is None else dict(median=median, dilate=dilate)
    fast = Guidance(cam, Crop.maize(), lines=lines, target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine=engine,
                    **opts)
    ref = fast.reference
    pm = ref.algorithm
    for rgb in frames[:4]:
        mask = ref.segment(rgb)
        assert np.array_equal(fast.analysed(rgb), pm.analysed(mask))
        assert np.array_equal(fast.scores(rgb), pm.scores_reference(mask))
        assert np.array_equal(ref.scores(rgb), pm.scores_reference(mask))
        assert fast.measure(rgb) == ref.measure(rgb)


def test_segment_equals_reference(cam, field_sets, engine):
    tint, frames = field_sets[("soybean", 0.40, 0.05)]
    for method in ("pattern", "single"):
        fast = Guidance(cam, Crop.soybean(), method=method, lines=None, target_ab=tint, radius_ab=WIDE_RADIUS_AB,
                        engine=engine)
        assert np.array_equal(fast.segment(frames[0]), fast.reference.segment(frames[0]))


def test_empty_and_full_masks_give_no_pattern(cam, engine):
    plant = np.zeros((240, 320, 3), np.uint8)
    plant[:] = (40, 160, 40)
    target = (-50.0, 45.0)
    for kwargs in VARIANT_KWARGS.values():
        fast = Guidance(cam, Crop.maize(), target_ab=target, radius_ab=(15.0, 40.0), engine=engine, **kwargs)
        for rgb in (np.zeros((240, 320, 3), np.uint8), plant):
            assert fast.measure(rgb) == fast.reference.measure(rgb) == NO_PATTERN


def test_non_contiguous_frame_gives_the_same_measurement(cam, field_sets, engine):
    tint, frames = field_sets[("maize", 0.05, 0.05)]
    rgb = frames[3]
    wide = np.zeros((240, 330, 3), np.uint8)
    wide[:, 5:325] = rgb
    view = wide[:, 5:325]
    assert not view.flags.c_contiguous
    fast = Guidance(cam, Crop.maize(), lines=20, target_ab=tint, radius_ab=WIDE_RADIUS_AB, engine=engine)
    assert fast.measure(view) == fast.measure(rgb) == fast.reference.measure(rgb)
    auto = [Guidance(cam, Crop.maize(), lines=20, radius_ab=WIDE_RADIUS_AB, engine=engine) for _ in range(2)]
    assert auto[0].measure(view) == auto[1].measure(rgb) and auto[0].tint_ab == auto[1].tint_ab


class _Sub(np.ndarray):
    """A frame type of a caller's own (np.memmap is one)."""


def test_rejects_bad_frames_and_options(cam, engine):
    fast = Guidance(cam, Crop.maize(), target_ab=(-40.0, 40.0), engine=engine)
    with pytest.raises(ValueError, match="camera's size"):
        fast.measure(np.zeros((120, 160, 3), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        fast.measure(np.zeros((240, 320, 3), np.float32))
    with pytest.raises(TypeError, match="ndarray"):
        fast.measure(np.zeros((240, 320, 3), np.uint8).tolist())
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        fast.measure(np.zeros((240, 320, 4), np.uint8))
    frame = np.zeros((240, 320, 3), np.uint8)
    frame[:, ::40] = (40, 160, 40)
    # an ndarray subclass takes the full check, and the same path
    assert fast.measure(frame.view(_Sub)) == fast.measure(frame)
    with pytest.raises(ValueError, match="method"):
        Guidance(cam, Crop.maize(), method="hough", target_ab=(-40.0, 40.0), engine=engine)
    with pytest.raises(ValueError, match="pattern method"):
        Guidance(cam, Crop.maize(), method="single", target_ab=(-40.0, 40.0), engine=engine).analysed(
            np.zeros((240, 320, 3), np.uint8))
    with pytest.raises(ValueError, match="median must be <= 255"):   # its window sums would overflow
        Guidance(cam, Crop.maize(), lines=20, median=257, target_ab=(-40.0, 40.0), engine=engine)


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
    fast = Guidance(cam, Crop.maize(), lines=lines, median=median, dilate=dilate, target_ab=target,
                    radius_ab=WIDE_RADIUS_AB, engine=engine)
    pm = fast.algorithm
    mask = fast.reference.segment(rgb)
    assert 0 < mask.sum() < mask.size
    assert np.array_equal(fast.analysed(rgb), pm.analysed(mask))
    assert np.array_equal(fast.scores(rgb), pm.scores_reference(mask))
    assert fast.measure(rgb) == fast.reference.measure(rgb)
