"""rowlib._tint: the automatic tint of the fast engines (estimate, filter, snap)."""

import numpy as np
import pytest

from rowlib import Camera, Crop, _kernels, rgb_to_lab, target_tint
from rowlib._tint import ESTIMATE_EVERY, GRID_PX, SMOOTHING, STEP, TintFollower, grid_step, vegetation
from rowlib.twin import FieldTwin

NUMBA = (False, True) if _kernels.HAVE_NUMBA else (False,)
SOIL, GREEN, OTHER_GREEN = (120, 90, 60), (60, 150, 40), (90, 170, 60)


def _frame(green, *, shape=(240, 320), seed=0):
    """Soil with about 30 % of the pixels ``green``."""
    rng = np.random.default_rng(seed)
    rgb = np.empty(shape + (3,), np.uint8)
    rgb[:] = SOIL
    rgb[rng.random(shape) < 0.3] = green
    return rgb


def _lab_ab(colour):
    lab = rgb_to_lab(np.array([[colour]], np.uint8))[0, 0]
    return float(lab[1]), float(lab[2])


@pytest.fixture(scope="module")
def twin_frames(cam):
    frames = []
    for name, weeds, seed in (("maize", 0.05, 1), ("maize", 0.6, 2), ("soybean", 0.2, 3)):
        twin = FieldTwin(cam, Crop.by_name(name), weed_cover=weeds, seed=seed)
        frames += [twin.render(off, index=i).rgb for i, off in enumerate((-0.2, -0.05, 0.0, 0.1, 0.18))]
    return frames


def test_grid_has_about_grid_px_pixels_at_every_size():
    for shape in ((240, 320), (480, 640), (600, 800), (1080, 1920)):
        f = TintFollower(shape, (14.0, 40.0), numba=False)
        assert GRID_PX <= f.grid_px <= 4 * GRID_PX
        assert f.step == grid_step(shape)
    assert grid_step((30, 5)) == 1


@pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba is not installed")
def test_numba_and_numpy_select_the_same_vegetation(twin_frames):
    rng = np.random.default_rng(3)
    grids = [f[4::8, 4::8] for f in twin_frames]
    grids += [rng.integers(0, 256, (30, 40, 3), dtype=np.uint8), np.zeros((5, 7, 3), np.uint8),
              _frame(GREEN)[::8, ::8], rng.integers(0, 3, (9, 11, 3), dtype=np.uint8)]
    for grid in grids:
        out = np.empty((grid.shape[0] * grid.shape[1], 3), np.uint8)
        n = _kernels.vegetation(grid, out)
        assert np.array_equal(out[:n], vegetation(grid))


def test_vegetation_is_the_green_pixels_and_nothing_on_a_uniform_grid():
    grid = _frame(GREEN)[4::8, 4::8]
    green = vegetation(grid)
    assert 0 < len(green) == np.count_nonzero((grid == GREEN).all(axis=-1))
    assert (green == GREEN).all()
    assert vegetation(np.full((6, 6, 3), 77, np.uint8)).shape == (0, 3)
    assert vegetation(np.zeros((6, 6, 3), np.uint8)).shape == (0, 3)


@pytest.mark.parametrize("numba", NUMBA)
def test_estimate_is_close_to_target_tint_of_the_whole_frame(twin_frames, numba):
    f = TintFollower((240, 320), (25.0, 60.0), numba=numba)
    diffs = np.array([np.subtract(f.estimate(rgb), target_tint(rgb)) for rgb in twin_frames])
    assert np.abs(diffs).max() < 1.0      # CIE units; the ellipse's radii are 14-25 (a*) and 40-60 (b*)


@pytest.mark.parametrize("numba", NUMBA)
def test_first_frame_gets_its_own_estimate_on_the_grid(numba):
    radius = (14.0, 40.0)
    f = TintFollower((240, 320), radius, numba=numba)
    assert f.tint_ab is None
    est = f.estimate(_frame(GREEN))
    assert est == pytest.approx(_lab_ab(GREEN), abs=1e-5)
    tint = f.update(_frame(GREEN))
    steps = (radius[0] * STEP, radius[1] * STEP)
    assert f.filtered_ab == est
    for t, e, s in zip(tint, est, steps):
        assert abs(t - e) <= s / 2 and t / s == pytest.approx(round(t / s))


@pytest.mark.parametrize("numba", NUMBA)
def test_tint_follows_a_change_of_light_slowly_and_within_one_step(numba):
    radius = (14.0, 40.0)
    steps = np.array(radius) * STEP
    f = TintFollower((240, 320), radius, numba=numba, every=1)        # the filter, an estimate every frame
    frames = [_frame(GREEN, seed=i) for i in range(5)] + [_frame(OTHER_GREEN, seed=i) for i in range(60)]
    new = np.array(_lab_ab(OTHER_GREEN))
    tints, filtered = [], []
    for rgb in frames:
        before = f.tint_ab
        tints.append(f.update(rgb))
        filtered.append(f.filtered_ab)
        offset = np.abs(np.subtract(f.filtered_ab, tints[-1]))
        assert (offset <= steps + 1e-9).all()                  # never more than a step off the mean
        if before is not None and tints[-1] != before:         # moved only when the mean left the band
            assert (np.abs(np.subtract(f.filtered_ab, before)) > steps).any()
    assert len(set(tints[:5])) == 1                           # a steady light: one tint, one table
    # the mean moves 1/8 of the way per frame: after one frame of the new light it is far from it ...
    gap = np.abs(np.array(_lab_ab(GREEN)) - new)
    assert np.abs(np.subtract(filtered[5], new)) == pytest.approx(gap * (1 - SMOOTHING), rel=1e-6)
    # ... within a step of it once (7/8)**n * gap is below a step, so the tint within two steps ...
    n = int(np.ceil(np.max(np.log(steps / gap) / np.log(1 - SMOOTHING))))
    assert (np.abs(np.subtract(filtered[5 + n], new)) <= steps).all()
    assert (np.abs(np.subtract(tints[5 + n], new)) <= 2 * steps).all()
    assert (np.abs(np.subtract(tints[5], new)) >= gap * (1 - SMOOTHING) - steps).all()   # not at once
    # ... and at the end the tint sits within a step of the new light, after a few tints on the way
    assert (np.abs(np.subtract(tints[-1], new)) <= steps + 1e-9).all()
    assert len(set(tints)) < 12


@pytest.mark.parametrize("numba", NUMBA)
def test_frames_without_vegetation_keep_the_tint(numba):
    f = TintFollower((240, 320), (14.0, 40.0), numba=numba)
    grey = np.full((240, 320, 3), 128, np.uint8)
    assert f.update(grey) is None and f.estimate_ab is None
    tint = f.update(_frame(GREEN))
    assert tint is not None
    assert f.update(grey) == tint and f.update(np.zeros_like(grey)) == tint
    f.reset()
    assert f.tint_ab is None and f.filtered_ab is None and f.update(grey) is None


@pytest.mark.parametrize("numba", NUMBA)
def test_estimates_every_few_frames_once_there_is_a_tint(numba):
    f = TintFollower((240, 320), (14.0, 40.0), numba=numba)
    assert f.every == ESTIMATE_EVERY > 1
    grey = np.full((240, 320, 3), 128, np.uint8)
    assert f.update(grey) is None and f.update(grey) is None            # no tint yet: try every frame
    frames = [_frame(GREEN, seed=0)] + [_frame(OTHER_GREEN, seed=i) for i in range(1, 13)]
    filtered = []
    for rgb in frames:
        f.update(rgb)
        filtered.append(f.filtered_ab)
    assert filtered[0] == pytest.approx(_lab_ab(GREEN), abs=1e-5)        # the first green frame at once
    # then frames 4, 8, 12 only: the mean moves there and stays between
    moved = [i for i in range(1, len(filtered)) if filtered[i] != filtered[i - 1]]
    assert moved == list(range(ESTIMATE_EVERY, len(frames), ESTIMATE_EVERY))
    # the same sequence as a follower that sees only the frames estimated
    g = TintFollower((240, 320), (14.0, 40.0), numba=numba, every=1)
    for rgb in frames[::ESTIMATE_EVERY]:
        g.update(rgb)
    assert g.filtered_ab == f.filtered_ab and g.tint_ab == f.tint_ab
    f.reset()
    assert f.update(_frame(OTHER_GREEN, seed=3)) is not None and f.estimate_ab is not None


@pytest.mark.parametrize("every", [0, -1, 1.5, True])
def test_every_must_be_a_positive_integer(every):
    with pytest.raises(ValueError, match="every"):
        TintFollower((240, 320), (14.0, 40.0), numba=False, every=every)


def test_reciprocal_levels_are_the_integer_floor_division():
    # the numba estimate takes 256 g // s as (256 g * _RECIPROCAL[s]) >> 32: exact for every channel sum
    g = np.arange(256, dtype=np.int64)[:, None]
    s = np.arange(1, 766, dtype=np.int64)[None, :]
    ok = g <= s                                   # g is one of the three channels of s = r + g + b
    got = (256 * g * _kernels._RECIPROCAL[s]) >> 32
    assert np.array_equal(got[ok], (256 * g // s)[ok])
    assert _kernels._RECIPROCAL[0] == 0
