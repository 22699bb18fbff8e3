import numpy as np
import pytest
from skimage.color import rgb2lab

from rowlib import excess_green, modified_excess_green, rgb_to_lab, segment_index, segment_lab, target_tint
from rowlib.study.explore import SegmentationExplorer, overlay_mask

SOIL = (120, 90, 70)
CROP = (70, 150, 50)
WEED = (150, 170, 40)  # yellower green


def painted():
    """Soil with a painted crop square and a weed square; returns image and masks."""
    img = np.empty((40, 60, 3), np.uint8)
    img[:] = SOIL
    crop = np.zeros((40, 60), bool)
    crop[5:25, 5:25] = True
    weed = np.zeros((40, 60), bool)
    weed[10:30, 35:55] = True
    img[crop] = CROP
    img[weed] = WEED
    return img, crop, weed


def test_rgb_to_lab_matches_scikit_image_units():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)
    # OpenCV's float conversion approximates the sRGB curve (differences of a
    # few tenths); OpenCV's 8-bit encoding (a + 128) or BGR order would be off by tens
    assert np.abs(rgb_to_lab(img) - rgb2lab(img)).max() < 0.5


def test_segment_lab_recovers_painted_mask():
    img, crop, weed = painted()
    a, b = rgb_to_lab(np.array([[CROP]], np.uint8))[0, 0, 1:]
    mask = segment_lab(img, target_ab=(a, b), radius_ab=(8.0, 20.0))
    assert np.array_equal(mask, crop)


def test_wide_radius_accepts_weeds_too():
    img, crop, weed = painted()
    a, b = rgb_to_lab(np.array([[CROP]], np.uint8))[0, 0, 1:]
    mask = segment_lab(img, target_ab=(a, b), radius_ab=(40.0, 60.0))
    assert np.array_equal(mask, crop | weed)


def test_target_from_roi_is_the_mean_tint():
    img, crop, _ = painted()
    a, b = rgb_to_lab(np.array([[CROP]], np.uint8))[0, 0, 1:]
    assert target_tint(img, roi=(5, 25, 5, 25)) == pytest.approx((a, b), abs=1e-3)
    assert target_tint(img, roi=crop) == pytest.approx((a, b), abs=1e-3)
    # default: the tint of what excess green calls vegetation (crop and weed here)
    ta, tb = target_tint(img)
    assert ta < 0  # green, not the soil's positive a*


def test_excess_green_values():
    img = np.array([[[0, 255, 0], [255, 0, 0], [100, 100, 100], [0, 0, 0]]], np.uint8)
    assert excess_green(img)[0].tolist() == pytest.approx([2.0, -1.0, 0.0, 0.0])
    assert modified_excess_green(img)[0, 0] == pytest.approx(1.262)


def test_excess_green_equals_the_definition_bit_for_bit():
    # the indices are computed on channel planes for speed; they must be the
    # straightforward per-pixel definition, in float32, black pixels included
    def definition(img):
        f = img.astype(np.float32)
        total = f.sum(axis=2, keepdims=True)
        np.copyto(total, np.float32(1), where=total == 0)
        f /= total
        return f[..., 0], f[..., 1], f[..., 2]

    img = np.random.default_rng(1).integers(0, 256, (31, 47, 3), dtype=np.uint8)
    img[0, :5] = 0
    img[1, :3] = (0, 255, 0)
    img[2, :3] = (255, 255, 255)
    view = np.random.default_rng(2).integers(0, 256, (20, 60, 3), dtype=np.uint8)[:, ::2]   # non-contiguous
    for im in (img, view):
        r, g, b = definition(im)
        assert np.array_equal(excess_green(im), 2 * g - r - b)
        assert np.array_equal(modified_excess_green(im),
                              np.float32(1.262) * g - np.float32(0.884) * r - np.float32(0.311) * b)


def test_otsu_on_index_separates_plants_from_soil():
    img, crop, weed = painted()
    mask = segment_index(excess_green(img))
    assert np.array_equal(mask, crop | weed)


def test_segment_lab_does_not_modify_input():
    img, *_ = painted()
    before = img.copy()
    segment_lab(img, target_ab=(-40.0, 40.0))
    assert np.array_equal(img, before)


@pytest.mark.parametrize(
    "image, exc, match",
    [
        (np.zeros((10, 10), np.uint8), ValueError, r"\(H, W, 3\)"),
        (np.zeros((10, 10, 4), np.uint8), ValueError, r"\(H, W, 3\)"),
        (np.zeros((10, 10, 3), np.float32), TypeError, "uint8"),
        (np.zeros((0, 10, 3), np.uint8), ValueError, "empty"),
        ([[1, 2, 3]], TypeError, "ndarray"),
    ],
)
def test_bad_images_are_rejected(image, exc, match):
    with pytest.raises(exc, match=match):
        segment_lab(image, target_ab=(0.0, 0.0))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(target_ab=(float("nan"), 0.0)), "target_ab"),
        (dict(target_ab=(0.0,)), "target_ab"),
        (dict(target_ab=(0.0, 0.0), radius_ab=(0.0, 10.0)), "radius_ab"),
        (dict(target_ab=(0.0, 0.0), radius_ab=(5.0, -1.0)), "radius_ab"),
        (dict(roi=(0, 0, 0, 5)), "roi"),
        (dict(roi=(0, 50, 0, 5)), "roi"),
    ],
)
def test_bad_parameters_are_rejected(kwargs, match):
    img, *_ = painted()
    with pytest.raises(ValueError, match=match):
        segment_lab(img, **kwargs)


def test_otsu_rejects_nan_index():
    index = np.zeros((4, 4), np.float32)
    index[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        segment_index(index)


def test_overlay_paints_only_the_mask():
    img, crop, _ = painted()
    out = overlay_mask(img, crop)
    assert np.array_equal(out[~crop], img[~crop])
    assert not np.array_equal(out[crop], img[crop])


def test_explorer_sliders_drive_the_mask():
    pytest.importorskip("ipywidgets")
    img, crop, weed = painted()
    a, b = rgb_to_lab(np.array([[CROP]], np.uint8))[0, 0, 1:]
    ex = SegmentationExplorer(img, target_ab=(a, b), radius_ab=(8.0, 20.0))
    assert np.array_equal(ex.mask, crop)
    png_before = ex.image.value
    ex.sliders["radius_a"].value = 40.0
    ex.sliders["radius_b"].value = 60.0
    assert np.array_equal(ex.mask, crop | weed)
    assert ex.image.value != png_before  # the overlay was redrawn
    ex.sliders["a"].value = 60.0  # a magenta target: nothing green is inside any more
    ex.sliders["radius_a"].value = 5.0
    assert not ex.mask.any()
    assert ex.label.value == "plant pixels: 0.0%"
