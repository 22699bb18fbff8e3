"""Tests of rowlib.mount: the camera's height and tilt measured from the rows (and Camera.from_rows)."""

import dataclasses
import math

import cv2
import numpy as np
import pytest

from helpers import ground_rows
from rowlib import Camera, Crop, PAPER_DIST, mount
from rowlib.twin import FieldTwin, TwinConfig


def band_frames(cam, spacing_m, offsets_m=(0.0, 0.1, -0.13)):
    return [ground_rows(cam, spacing_m, o, distorted=cam.has_distortion, half_width_m=0.06) for o in offsets_m]


@pytest.mark.parametrize("height_m, tilt_deg, dist", [(1.3, 50.0, (0.0,) * 5), (0.7, 25.0, PAPER_DIST),
                                                      (2.0, 62.0, PAPER_DIST)])
def test_drawn_ground_rows_give_back_the_mount(height_m, tilt_deg, dist):
    cam = Camera(height_m, tilt_deg, (45.0, 60.0), (240, 320), dist)
    fit = mount.fit_mount(band_frames(cam, 0.5), 0.5, dist=dist)
    assert fit.camera.tilt_deg == pytest.approx(tilt_deg, abs=0.3)
    assert fit.camera.height_m == pytest.approx(height_m, rel=0.02)
    assert fit.n_used == 3 and abs(fit.yaw_deg) < 0.5 and abs(fit.roll_deg) < 0.5
    assert fit.camera.dist == tuple(dist) and fit.camera.fov_deg == (45.0, 60.0) and fit.camera.size == (240, 320)


def test_the_yaw_of_the_rows_is_reported_and_does_not_move_height_or_tilt():
    cam = Camera(1.0, 40.0, (45.0, 60.0), (240, 320))
    h, w = cam.size
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    X, Y = cam.image_to_ground(uu, vv)
    yaw = math.radians(6.0)
    Xr = X * math.cos(yaw) - Y * math.sin(yaw)      # rows running 6 deg to the right of the optical axis
    d = np.abs((Xr / 0.45) % 1.0 - 0.5) * 0.45
    mask = np.isfinite(X) & (d <= 0.05)
    fit = mount.fit_mount([mask], 0.45)
    assert fit.yaw_deg == pytest.approx(6.0, abs=0.5)
    assert fit.camera.tilt_deg == pytest.approx(40.0, abs=0.3) and fit.camera.height_m == pytest.approx(1.0, rel=0.02)


def twin_frames(cam, crop, n, *, plants="top", seed=11):
    twin = FieldTwin(cam, crop, TwinConfig(plants=plants, seed=seed))
    return [twin.render(0.02 * i - 0.1, index=i).rgb for i in range(n)]


@pytest.mark.parametrize("height_m, tilt_deg, dist", [(0.9, 35.0, PAPER_DIST), (1.4, 52.0, (0.0,) * 5)])
def test_ten_twin_frames_of_an_unseen_camera_give_tilt_within_a_degree_and_height_within_5_percent(
        height_m, tilt_deg, dist):
    # plants drawn as top views, not the twin's default laid-flat views; a mount no default is built on
    cam = Camera(height_m, tilt_deg, (45.0, 60.0), (240, 320), dist)
    camera, report = Camera.from_rows(twin_frames(cam, Crop.soybean(), 10), Crop.soybean(), dist=dist)
    assert abs(camera.tilt_deg - tilt_deg) < 1.0
    assert abs(camera.height_m / height_m - 1) < 0.05
    assert report.n_used >= 8 and report.tilt_se_deg < 1.0 and report.height_se_m < 0.05 * height_m
    assert all(np.isfinite(f.residual_px) for f in report.frames if f.shows_rows)


def test_rows_seen_above_the_ground_give_the_height_above_the_ground_with_their_foliage_height():
    # rows on a plane z above the ground, seen from a camera H high, look as ground rows from H - z
    height_m, z_m = 1.3, 0.25
    frames = band_frames(Camera(height_m - z_m, 45.0, (45.0, 60.0), (240, 320)), 0.5)
    ground = mount.fit_mount(frames, 0.5)
    raised = mount.fit_mount(frames, 0.5, foliage_height_m=z_m)
    assert ground.camera.height_m == pytest.approx(height_m - z_m, rel=0.02)
    assert raised.camera.height_m == pytest.approx(height_m, rel=0.02)
    for a, b in zip(ground.frames, raised.frames):   # the plane moves the height only, not its error or the tilt
        assert b.height_m - a.height_m == pytest.approx(z_m, abs=1e-12)
        assert (b.tilt_deg, b.tilt_se_deg, b.height_se_m) == (a.tilt_deg, a.tilt_se_deg, a.height_se_m)
    assert raised.foliage_height_m == z_m and "taken 0.250 m above the ground" in raised.summary()
    with pytest.raises(ValueError, match=r"foliage_height_m must be >= 0, got foliage_height_m=-0.1"):
        mount.fit_mount(frames, 0.5, foliage_height_m=-0.1)


def test_upright_plants_read_a_lower_camera_unless_half_their_height_is_given():
    # upright soybean of half the nominal height seen from the side: their green lies about half their height up
    crop = dataclasses.replace(Crop.soybean(), plant_height_m=0.15)
    cam = Camera(1.3, 50.0, (45.0, 60.0), (240, 320), PAPER_DIST)
    frames = twin_frames(cam, crop, 10, plants="standing")
    ground, _ = Camera.from_rows(frames, crop, dist=PAPER_DIST)
    raised, report = Camera.from_rows(frames, crop, dist=PAPER_DIST, foliage_height_m=crop.plant_height_m / 2)
    assert ground.height_m / 1.3 - 1 < -0.03                  # on the ground, the fit reads the camera low
    assert abs(raised.height_m / 1.3 - 1) < 0.05 and abs(raised.tilt_deg - 50.0) < 1.0 and report.n_used >= 8


def test_an_outlier_frame_is_rejected_and_counted():
    cam = Camera(1.2, 45.0, (45.0, 60.0), (240, 320))
    other = Camera(1.2, 70.0, (45.0, 60.0), (240, 320))
    frames = band_frames(cam, 0.5, (0.0, 0.05, 0.1, 0.15, -0.1)) + band_frames(other, 0.5, (0.0,))
    fit = mount.fit_mount(frames, 0.5, names=[f"f{i}" for i in range(6)])
    assert fit.n_used == 5 and [f.frame for f in fit.rejected] == ["f5"] and fit.rejected[0].status == "outlier"
    assert fit.camera.tilt_deg == pytest.approx(45.0, abs=0.3)
    assert "rejected f5: outlier" in fit.summary()


def rotated(mask, angle_deg):
    m = cv2.getRotationMatrix2D(((mask.shape[1] - 1) / 2, (mask.shape[0] - 1) / 2), angle_deg, 1.0)
    return cv2.warpAffine(mask.view(np.uint8), m, mask.shape[::-1], flags=cv2.INTER_NEAREST,
                          borderMode=cv2.BORDER_REFLECT_101).astype(bool)


def test_frames_without_rows_are_refused_by_name():
    cam = Camera(1.2, 45.0, (45.0, 60.0), (240, 320))
    rows = band_frames(cam, 0.5, (0.0,))[0]
    bare = np.full((240, 320, 3), (120, 90, 70), np.uint8)                # bare soil: no plant at all
    short = np.zeros_like(rows)
    short[-16:] = rows[-16:]                                             # rows on the last 16 lines only
    frames = {"bare": bare, "rotated 20": rotated(rows, 20), "rotated 60": rotated(rows, 60),
              "crossed 90": rows | rotated(rows, 90), "crossed 30": rows | rotated(rows, 30), "short": short}
    with pytest.raises(ValueError, match="no frame shows rows: " + ".*".join(f"frame {n}: no rows" for n in frames)):
        mount.fit_mount(list(frames.values()), 0.5, names=list(frames))
    fit = mount.fit_mount([rows, bare], 0.5, names=["good", "bare"])      # one good frame is enough
    assert fit.n_used == 1 and fit.rejected[0].frame == "bare" and fit.rejected[0].status.startswith("no rows")


def test_an_impossible_geometry_is_refused_by_name():
    cam = Camera(1.2, 45.0, (45.0, 60.0), (240, 320))
    frames = band_frames(cam, 0.5, (0.0, 0.1))
    with pytest.raises(ValueError, match=r"no frame gives a possible mount: frame 0: impossible geometry: tilt "
                                         r"45\.\d deg, height 2[0-9]\.\d+ m"):
        mount.fit_mount(frames, 10.0)                         # a 10 m row spacing puts the camera 24 m high
    steep = Camera(1.2, 88.0, (45.0, 60.0), (240, 320))      # looking straight down: the rows hardly converge
    with pytest.raises(ValueError, match="impossible geometry"):
        mount.fit_mount(band_frames(steep, 0.5, (0.0,)), 0.5)


def test_bad_inputs_are_refused_by_name():
    cam = Camera(1.2, 45.0, (45.0, 60.0), (240, 320))
    frames = band_frames(cam, 0.5, (0.0,))
    with pytest.raises(ValueError, match="frames must hold at least one frame"):
        mount.fit_mount([], 0.5)
    with pytest.raises(ValueError, match="row_spacing_m"):
        mount.fit_mount(frames, -0.5)
    with pytest.raises(ValueError, match=r"frame 1: its size 120x160 \(HxW\) differs from the camera's size=\(240, 320\)"):
        mount.fit_mount(frames + [frames[0][::2, ::2].copy()], 0.5)
    with pytest.raises(ValueError, match="names must name every frame"):
        mount.fit_mount(frames, 0.5, names=["a", "b"])
