"""The video twin (rowlib.twin.drive): one field from frame to frame, render unchanged, anomalies, bad input."""

import hashlib

import cv2
import numpy as np
import pytest

from rowlib import Crop
from rowlib.twin import FieldTwin
from rowlib.twin.drive import Anomaly, ground_motion_map

# sha256 of rgb + mask_crop + mask_weed of render(offset, index=), computed on main (41f4432) before
# render was split into its drawing and painting parts; the two maize (flat plants) hashes recomputed
# when flat plants began to turn about their sowing point and again when the maize blades became a tenth
# as wide as long (issue 15), the standing soybean ones unchanged
RENDER_SHA256 = [
    (dict(crop="maize", weed_cover=0.2, seed=3), 0.0, 0, "1b5caae1664a4b732fa732447cfc816a4c51e652ae286152e296408cf7f36fd0"),
    (dict(crop="maize", weed_cover=0.2, seed=3), 0.05, 3, "512a0806d3b7ba32e11f337b9e2f3c29d601ce3bd3a8f0f149abff8cfabb945f"),
    (dict(crop="soybean", weed_cover=0.05, missing=0.1, double=0.05, seed=7, plants="standing"), 0.0, 0,
     "9d01f207026dfac7cc91a79fed2db45a5b67b4f08892435888de4ce85aa3d010"),
    (dict(crop="soybean", weed_cover=0.05, missing=0.1, double=0.05, seed=7, plants="standing"), 0.05, 3,
     "aee1e0ef8d66c1d9acdae021cebb6676da87d063582e6483ba11340905822cf3"),
]


@pytest.mark.parametrize("settings, offset_m, index, expected", RENDER_SHA256)
def test_render_gives_the_same_bytes_as_before(cam, settings, offset_m, index, expected):
    settings = dict(settings)
    twin = FieldTwin(cam, Crop.by_name(settings.pop("crop")), **settings)
    im = twin.render(offset_m, index=index)
    assert hashlib.sha256(im.rgb.tobytes() + im.mask_crop.tobytes() + im.mask_weed.tobytes()).hexdigest() == expected


@pytest.fixture(scope="module")
def flat_drive(cam):
    twin = FieldTwin(cam, Crop.maize(), weed_cover=0.05, seed=2, shading=False)
    return twin, twin.drive(lambda t: 0.02 + 0.1 * t, 1.5, 10, 0.3)


def _within_a_pixel(a, b):
    """The share of ``a``'s pixels within one pixel (8-neighbourhood) of one of ``b``'s."""
    near_b = cv2.dilate(b.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    return np.count_nonzero(a & near_b) / np.count_nonzero(a)


def test_plants_are_found_again_moved_by_the_ground_motion(cam, flat_drive):
    twin, d = flat_drive
    h, w = cam.size
    for i in (0, 1):
        mu, mv = ground_motion_map(twin, d, i, i + 1)
        ok = np.isfinite(mu) & (mu >= 0) & (mu <= w - 1) & (mv >= 0) & (mv <= h - 1)
        moved = cv2.remap(d.mask_crop[i].astype(np.uint8), np.nan_to_num(mu, nan=-1.0), np.nan_to_num(mv, nan=-1.0),
                          cv2.INTER_NEAREST).astype(bool)
        # flat plants lie on the ground: frame i moved by speed / fps (and the new offset and yaw) is frame i + 1,
        # to within a pixel (a maize blade is a few pixels wide, so a pixel's rounding weighs on an overlap)
        now, after = moved & ok, d.mask_crop[i + 1] & ok
        assert _within_a_pixel(now, after) > 0.98 and _within_a_pixel(after, now) > 0.98
        # the plants did move: the masks as they are lie much farther apart
        before = d.mask_crop[i] & ok
        assert _within_a_pixel(before, after) < 0.8 and _within_a_pixel(after, before) < 0.8


def test_drive_truth_and_determinism(cam, flat_drive):
    twin, d = flat_drive
    assert d.frames.shape == (3, *cam.size, 3) and d.frames.dtype == np.uint8
    np.testing.assert_allclose(d.t_s, [0.0, 0.1, 0.2])
    np.testing.assert_allclose(d.offset_m, [0.02, 0.03, 0.04])
    np.testing.assert_allclose(d.distance_m, [0.0, 0.15, 0.30])
    again = twin.drive(np.array([0.02, 0.03, 0.04]), 1.5, 10, 0.3)
    assert again.frames.tobytes() == d.frames.tobytes()
    other = twin.drive(np.array([0.02, 0.03, 0.04]), 1.5, 10, 0.3, index=1)
    assert other.frames.tobytes() != d.frames.tobytes()


def test_anomalies_are_in_the_field(cam):
    twin = FieldTwin(cam, Crop.soybean(), weed_cover=0.05, missing=0.0, seed=4)
    gap, headland, rotated = Anomaly("gap", 2.0, 1.0), Anomaly("headland", 4.0, 4.0), Anomaly("rotated", 9.0, 2.0)
    d = twin.drive(np.zeros(8), 1.2, 1.0, 8.0, anomalies=[gap, headland, rotated])
    x, y = d.plants_m.T
    assert not np.any((y >= gap.start_m) & (y < gap.end_m))
    assert not np.any((y >= headland.start_m) & (y < headland.end_m))
    near_line = twin.crop.distance_to_rows_m(x) < 0.03
    in_rot = (y >= rotated.start_m) & (y < rotated.end_m)
    assert in_rot.sum() > 100
    # sown rows: (nearly) every plant on a sowing line; rotated rows cross them: about 0.06 / s of the plants
    assert near_line[(y > 1.0) & (y < 2.0)].mean() > 0.9
    assert near_line[in_rot].mean() < 0.4
    # frames are labelled by what lies under the pivot (1.1 m ahead): t = 3 s and 4 s (3.6 m, 4.8 m) in the headland
    assert list(d.anomaly[[3, 4]]) == ["headland", "headland"]
    assert d.anomaly[0] == ""
    # the view at 4.8 m (ground from 5.2 m to 8.0 m): no crop, grass everywhere
    assert d.mask_crop[4].mean() < 0.01 and d.mask_weed[4].mean() > 0.3


def test_mp4_is_written(tmp_path, flat_drive):
    _, d = flat_drive
    path = d.write_mp4(tmp_path / "drive.mp4")
    cap = cv2.VideoCapture(str(path))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    assert n == len(d)
    assert [p.name for p in tmp_path.iterdir()] == ["drive.mp4"]


@pytest.mark.parametrize("kwargs, name", [
    (dict(speed_m_s=-1.0), "speed_m_s"), (dict(fps=0), "fps"), (dict(seconds=0.0), "seconds"),
    (dict(lateral_m=lambda t: float("nan")), "lateral_m"), (dict(lateral_m=np.zeros(5)), "lateral_m"),
    (dict(fps=1.0, seconds=0.2), "at least one frame"),
])
def test_bad_arguments_are_refused_by_name(cam, kwargs, name):
    twin = FieldTwin(cam, Crop.maize(), seed=0)
    args = dict(lateral_m=np.zeros(2), speed_m_s=1.0, fps=10.0, seconds=0.2) | kwargs
    with pytest.raises(ValueError, match=name):
        twin.drive(args.pop("lateral_m"), args.pop("speed_m_s"), args.pop("fps"), args.pop("seconds"))


def test_bad_anomaly_is_refused():
    with pytest.raises(ValueError, match="kind"):
        Anomaly("river", 1.0, 1.0)
    with pytest.raises(ValueError, match="length_m"):
        Anomaly("gap", 1.0, 0.0)


@pytest.mark.parametrize("seed", [2, 3])   # a drive with a flare (2), one with shade (3)
def test_the_drives_light_is_coherent_in_time(cam, seed):
    # the same drive with and without its light: the same field and the same sensor noise, so their
    # difference is the light alone. From one frame to the next (1/15 s) it changes far less than over a
    # second: the shade moves with the ground, the flare drifts; a light drawn anew every frame changes
    # as much from one frame to the next as over a second
    fps = 15
    lit, dark = (FieldTwin(cam, Crop.maize(), weed_cover=0.05, seed=seed, shading=shading)
                 .drive(lambda t: 0.02, 1.5, fps, 2.0).frames.astype(np.float32) for shading in (True, False))
    light = lit - dark
    assert np.abs(light).mean() > 3.0                      # there is a light to follow
    step = np.abs(np.diff(light, axis=0)).mean()
    second = np.abs(light[fps:] - light[:-fps]).mean()
    assert step < 0.25 * second, (step, second)
