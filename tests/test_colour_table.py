"""rowlib._colour_table: the segmentation table is segment_lab's own bit for every colour."""

import numpy as np
import pytest

from rowlib import _kernels, segment_lab
from rowlib._colour_table import (LUT_SIZE, clear_tables, codes_to_rgb, colour_cells, segment_lut, segmentation_bits,
                                  segmentation_lut)

needs_numba = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba is not installed")


def _oracle(target_ab, radius_ab):
    """segment_lab on all 2**24 colours, one 256 x 256 image per blue level."""
    level = np.arange(256, dtype=np.uint8)
    img = np.empty((256, 256, 3), np.uint8)
    img[..., 0], img[..., 1] = level[None, :], level[:, None]
    lut = np.empty(LUT_SIZE, bool)
    for b in range(256):
        img[..., 2] = b
        lut[b << 16:(b + 1) << 16] = segment_lab(img, target_ab=target_ab, radius_ab=radius_ab).ravel()
    return lut


# tints and radii: the wide threshold, the default, a tiny ellipse, one holding every colour, a far tint
TABLES = [((-30.0, 35.0), (25.0, 60.0)), ((-50.0, 45.0), (14.0, 40.0)), ((3.3, -70.1), (0.7, 1.3)),
          ((0.0, 0.0), (300.0, 300.0)), ((90.0, 90.0), (20.0, 20.0))]


@pytest.mark.parametrize("target_ab, radius_ab", TABLES)
def test_whole_table_equals_segment_lab_colour_by_colour(target_ab, radius_ab):
    want = _oracle(target_ab, radius_ab)
    assert np.array_equal(segmentation_lut(target_ab, radius_ab), want)
    if _kernels.HAVE_NUMBA:
        assert np.array_equal(segmentation_bits(target_ab, radius_ab), np.packbits(want, bitorder="little"))


def test_colour_cells_hold_every_colour_once():
    cells, counts = colour_cells()
    assert cells.shape == (LUT_SIZE,) and cells.dtype == np.uint16 and not cells.flags.writeable
    assert counts.sum() == LUT_SIZE
    # white is a* = b* = 0: cell (0 + 128, 0 + 128) or the one below, by float rounding
    assert cells[0xFFFFFF] >> 8 in (127, 128) and cells[0xFFFFFF] & 255 in (127, 128)


def test_codes_to_rgb_is_the_code_order():
    assert codes_to_rgb([40 | 160 << 8 | 7 << 16, 0]).tolist() == [[[40, 160, 7], [0, 0, 0]]]


def test_lut_equals_segment_lab_on_random_colours_in_odd_layouts():
    rng = np.random.default_rng(0)
    target, radius = (-30.0, 35.0), (25.0, 60.0)
    lut = segmentation_lut(target, radius)
    colours = rng.integers(0, 256, (60_000, 3), dtype=np.uint8)
    for width in (1, 3, 7, 320, 60_000):
        n = colours.shape[0] // width * width
        img = colours[:n].reshape(-1, width, 3)
        assert np.array_equal(segment_lut(img, lut), segment_lab(img, target_ab=target, radius_ab=radius))


def test_lut_index_order_read_only_and_cached():
    lut = segmentation_lut((-50.0, 45.0), (15.0, 40.0))
    assert lut.shape == (LUT_SIZE,) and lut.dtype == np.bool_ and not lut.flags.writeable
    rgb = np.array([[[40, 160, 40]]], np.uint8)
    assert lut[40 | 160 << 8 | 40 << 16] == segment_lab(rgb, target_ab=(-50.0, 45.0), radius_ab=(15.0, 40.0))[0, 0]
    assert segmentation_lut((-50, 45), [15, 40]) is lut       # cached per (tint, radii)


@needs_numba
def test_bits_are_read_only_and_cached():
    bits = segmentation_bits((-50.0, 45.0), (15.0, 40.0))
    assert bits.shape == (LUT_SIZE // 8,) and bits.dtype == np.uint8 and not bits.flags.writeable
    assert segmentation_bits(np.array([-50.0, 45.0]), (15, 40)) is bits


def test_tables_reject_bad_parameters():
    with pytest.raises(ValueError, match="radius_ab"):
        segmentation_lut((0.0, 0.0), (0.0, 40.0))
    with pytest.raises(ValueError, match="target_ab"):
        segmentation_lut((0.0,), (10.0, 40.0))
    with pytest.raises(ValueError, match="target_ab"):
        segmentation_bits((float("nan"), 0.0), (10.0, 40.0))
    with pytest.raises(ValueError, match="lut must be"):
        segment_lut(np.zeros((2, 2, 3), np.uint8), np.zeros(10, bool))


@needs_numba
def test_a_table_built_from_a_cached_neighbour_is_segment_lab_colour_by_colour():
    # after the table of one tint, the tables of the same radii are built from the nearest cached one:
    # a step of the automatic tint, a jump across the plane, and back near the first
    clear_tables()
    radius = (14.0, 40.0)
    first = segmentation_bits((-50.0, 45.0), radius)
    for tint in ((-49.1, 46.3), (10.0, -20.0), (-50.4, 44.2)):
        want = np.packbits(_oracle(tint, radius), bitorder="little")
        assert np.array_equal(segmentation_bits(tint, radius), want), tint
    assert segmentation_bits((-50.0, 45.0), radius) is first      # still cached, not rebuilt


@needs_numba
def test_the_table_benchmark_runs_against_a_baseline(capsys):
    # bench/tables.py times the builds of a walk of tints in child processes; against itself the ratio is printed
    import importlib.util
    from pathlib import Path

    root = Path(__file__).parents[1]
    spec = importlib.util.spec_from_file_location("tables_bench", root / "bench" / "tables.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--rounds", "1", "--baseline", str(root)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("round 1: this ") and "baseline / this " in line
    with pytest.raises(SystemExit):
        bench.main(["--baseline", str(root / "tests")])       # not a repo root
