import math

import cv2
import numpy as np
import pytest

from rowlib import PAPER_DIST, Camera


@pytest.fixture(scope="module")
def cam():
    return Camera.paper()


def test_paper_camera_focal_lengths_from_fov(cam):
    assert cam.size == (240, 320)
    assert cam.fx == pytest.approx(160 / math.tan(math.radians(30)))
    assert cam.fy == pytest.approx(120 / math.tan(math.radians(22.5)))
    assert (cam.cx, cam.cy) == (159.5, 119.5)
    assert cam.dist == PAPER_DIST


def test_optical_axis_hits_ground_at_image_centre(cam):
    # tilt 45 deg from 1.1 m: the axis meets the ground 1.1 m ahead
    u, v = cam.ground_to_image(0.0, 1.1)
    assert (float(u), float(v)) == pytest.approx((159.5, 119.5), abs=1e-9)


def test_ground_to_image_matches_hand_pinhole():
    cam = Camera(1.0, 30.0, (40.0, 50.0), (100, 200))
    X, Y = 0.3, 2.0
    t = math.radians(30)
    # camera coordinates of the ground point (camera at height 1, tilted 30 deg)
    xc = X
    yc = -math.sin(t) * Y + math.cos(t) * 1.0
    zc = math.cos(t) * Y + math.sin(t) * 1.0
    u, v = cam.ground_to_image(X, Y, distorted=False)
    assert float(u) == pytest.approx(cam.cx + cam.fx * xc / zc)
    assert float(v) == pytest.approx(cam.cy + cam.fy * yc / zc)


def test_rows_right_of_camera_appear_right(cam):
    u_left, _ = cam.ground_to_image(-0.3, 1.0)
    u_right, _ = cam.ground_to_image(0.3, 1.0)
    assert u_left < cam.cx < u_right
    _, v_near = cam.ground_to_image(0.0, 0.6)
    _, v_far = cam.ground_to_image(0.0, 2.0)
    assert v_far < v_near  # far ground is higher in the image


@pytest.mark.parametrize("distorted", [True, False])
def test_round_trip_image_ground_image(cam, distorted):
    uu, vv = np.meshgrid(np.linspace(0, 319, 17), np.linspace(0, 239, 13))
    X, Y = cam.image_to_ground(uu, vv, distorted=distorted)
    u2, v2 = cam.ground_to_image(X, Y, distorted=distorted)
    assert np.max(np.hypot(u2 - uu, v2 - vv)) < 0.01


def test_round_trip_ground_image_ground(cam):
    X, Y = np.meshgrid(np.linspace(-0.6, 0.6, 7), np.linspace(0.5, 2.5, 9))
    u, v = cam.ground_to_image(X, Y)
    X2, Y2 = cam.image_to_ground(u, v)
    assert np.max(np.hypot(X2 - X, Y2 - Y)) < 1e-6


def test_points_behind_camera_are_nan(cam):
    u, v = cam.ground_to_image([0.0, 0.0], [1.0, -1.0], [0.0, 3.0])
    assert np.isfinite(u[0]) and np.isnan(u[1]) and np.isnan(v[1])


def test_rays_above_horizon_do_not_reach_ground():
    cam = Camera(1.0, 10.0, (60.0, 60.0), (100, 100))  # top of the view is above the horizon
    X, Y = cam.image_to_ground([50.0, 50.0], [0.0, 99.0], distorted=False)
    assert np.isnan(Y[0]) and np.isfinite(Y[1])


def test_barrel_distortion_pulls_corners_inwards(cam):
    u_d, v_d = cam.ground_to_image(-0.8, 2.4, distorted=True)
    u_i, v_i = cam.ground_to_image(-0.8, 2.4, distorted=False)
    r_d = math.hypot(u_d - cam.cx, v_d - cam.cy)
    r_i = math.hypot(u_i - cam.cx, v_i - cam.cy)
    assert r_d < r_i


def test_distort_then_undistort_is_identity_away_from_borders(cam):
    rng = np.random.default_rng(0)
    small = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    img = cv2.resize(small, (320, 240), interpolation=cv2.INTER_CUBIC)  # smooth test image
    back = cam.undistort(cam.distort(img))
    inner = (slice(30, 210), slice(40, 280))
    err = np.abs(back[inner].astype(int) - img[inner].astype(int))
    assert err.mean() < 2.0 and np.percentile(err, 99) < 12


def test_undistort_maps_are_cached(cam):
    assert cam._undistort_maps is cam._undistort_maps


def test_undistort_mask_stays_bool(cam):
    mask = np.zeros((240, 320), bool)
    mask[100:140, 150:170] = True
    out = cam.undistort(mask)
    assert out.dtype == bool and out.shape == mask.shape and 0 < out.sum()


def test_undistort_wrong_size_raises(cam):
    with pytest.raises(ValueError, match="camera's size"):
        cam.undistort(np.zeros((100, 100), np.uint8))


def test_from_opencv_reproduces_projection(cam):
    other = Camera.from_opencv(cam.K, cam.dist_coeffs, cam.size, cam.height_m, cam.tilt_deg)
    assert other.fov_deg == pytest.approx(cam.fov_deg)
    u1, v1 = cam.ground_to_image(0.2, 1.5)
    u2, v2 = other.ground_to_image(0.2, 1.5)
    assert (float(u2), float(v2)) == pytest.approx((float(u1), float(v1)))


def test_from_opencv_rejects_rational_terms(cam):
    with pytest.raises(ValueError, match="k1, k2, p1, p2, k3"):
        Camera.from_opencv(cam.K, [0.1, 0, 0, 0, 0, 0.3, 0, 0], cam.size, 1.1, 45)


def test_resized_keeps_the_optics(cam):
    big = cam.resized((480, 640))
    assert big.size == (480, 640) and big.dist == cam.dist
    u1, v1 = cam.ground_to_image(0.3, 1.7)
    u2, v2 = big.ground_to_image(0.3, 1.7)
    # the same ground point lands on the same relative position (pixel centres scale about -0.5)
    assert (u2 + 0.5) / 640 == pytest.approx((u1 + 0.5) / 320, abs=1e-9)
    assert (v2 + 0.5) / 480 == pytest.approx((v1 + 0.5) / 240, abs=1e-9)


def test_period_px_shrinks_with_distance(cam):
    p = cam.period_px([239, 120, 0], 0.75)
    assert p[0] > p[1] > p[2] > 0


def test_ground_homography_maps_ground_grid():
    cam = Camera.paper(distorted=False)
    H, (w, h) = cam.ground_homography(x_range_m=(-1.0, 1.0), y_range_m=(0.5, 2.0), px_per_m=100)
    assert (w, h) == (200, 150)
    X, Y = np.array([-0.5, 0.0, 0.4]), np.array([0.7, 1.2, 1.9])
    u, v = cam.ground_to_image(X, Y, distorted=False)
    dst = cv2.perspectiveTransform(np.stack([u, v], 1).reshape(-1, 1, 2), H).reshape(-1, 2)
    assert dst[:, 0] == pytest.approx((X + 1.0) * 100, abs=1e-3)
    assert dst[:, 1] == pytest.approx((2.0 - Y) * 100, abs=1e-3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(height_m=1.1, tilt_deg=0.0), "tilt_deg"),
        (dict(height_m=1.1, tilt_deg=90.0), "tilt_deg"),
        (dict(height_m=-1.0, tilt_deg=45.0), "height_m"),
        (dict(height_m=float("nan"), tilt_deg=45.0), "height_m"),
        (dict(height_m=1.1, tilt_deg=45.0, fov_deg=(0.0, 60.0)), "fov_deg"),
        (dict(height_m=1.1, tilt_deg=45.0, fov_deg=(45.0, 180.0)), "fov_deg"),
        (dict(height_m=1.1, tilt_deg=45.0, fov_deg=(4.9, 60.0)), r"fov_deg\[0\] \(vertical\) must be in \[5, 170\]"),
        (dict(height_m=1.1, tilt_deg=45.0, fov_deg=(45.0, 170.5)), r"fov_deg\[1\] \(horizontal\) must be in \[5, 170\]"),
        (dict(height_m=1.1, tilt_deg=45.0, size=(0, 320)), "size"),
        (dict(height_m=1.1, tilt_deg=45.0, size=(240,)), "size"),
        (dict(height_m=1.1, tilt_deg=45.0, dist=(0.1, 0.0)), "dist"),
        (dict(height_m=1.1, tilt_deg=45.0, dist=(float("inf"), 0, 0, 0, 0)), "dist"),
    ],
)
def test_bad_camera_raises_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Camera(**kwargs)


def test_camera_is_frozen(cam):
    with pytest.raises(AttributeError):
        cam.height_m = 2.0


def test_field_of_view_limits_are_inclusive():
    assert Camera(1.1, 45.0, (5.0, 170.0)).fov_deg == (5.0, 170.0)


def test_calibrated_focal_length_of_an_impossible_field_of_view_is_refused():
    K = np.array([[2.0, 0.0, 159.5], [0.0, 289.7, 119.5], [0.0, 0.0, 1.0]])  # fx = 2 px: 175 deg across
    with pytest.raises(ValueError, match="horizontal"):
        Camera.from_opencv(K, np.zeros(5), (240, 320), 1.1, 45.0)
    with pytest.raises(ValueError, match="intrinsics give a horizontal field of view"):
        Camera(1.1, 45.0, intrinsics=(2.0, 289.7, 159.5, 119.5))


def _radial(r, k1, k2, k3=0.0):
    return r * (1 + k1 * r**2 + k2 * r**4 + k3 * r**6)


@pytest.mark.parametrize("dist", [(-0.5, 0.1, 0, 0, 0), (-0.5, 0, 0, 0, 0), (-0.3, 0.0, 0, 0, -0.2)])
def test_lens_that_folds_before_the_corners_is_refused(cam, dist):
    # these radial maps turn back before the corner of the paper's image: check that by hand
    r = np.linspace(0, 2, 20001)
    rd = _radial(r, dist[0], dist[1], dist[4])
    corner = math.hypot(159.5 / cam.fx, 119.5 / cam.fy)
    turn = np.argmax(np.diff(rd) <= 0)
    assert turn > 0 and rd[turn] < corner
    with pytest.raises(ValueError, match=r"k1=-0.*k2=.*k3=.*\) folds the image back"):
        cam.with_distortion(dist)


def test_lens_that_folds_only_beyond_the_corners_is_kept(cam):
    # k1 = -0.3: r_d stops increasing at r = 1.054 (r_d = 0.703), just inside the corner radius 0.708 of
    # the paper's 240 x 320 image: refused there, but a narrower view (its corner nearer the centre) is fine
    dist = (-0.3, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="folds"):
        cam.with_distortion(dist)
    narrow = Camera(1.1, 45.0, (40.0, 55.0), (240, 320), dist)
    assert math.hypot(159.5 / narrow.fx, 119.5 / narrow.fy) < _radial(1 / math.sqrt(0.9), -0.3, 0.0)
    # every corner pixel has a ray that projects back onto it
    u, v = np.array([0.0, 319.0, 0.0, 319.0]), np.array([0.0, 0.0, 239.0, 239.0])
    X, Y = narrow.image_to_ground(u, v)
    u2, v2 = narrow.ground_to_image(X, Y)
    assert np.max(np.hypot(u2 - u, v2 - v)) < 0.01


@pytest.mark.parametrize("dist", [PAPER_DIST, (0.3, 0.0, 0.0, 0.0, 0.0), (0.0,) * 5, (-0.25, 0.05, 0.01, -0.01, 0.0)])
def test_usual_lenses_still_construct(cam, dist):
    assert cam.with_distortion(dist).dist == tuple(float(d) for d in dist)


@pytest.mark.parametrize("where, value, match", [
    ((0, 1), 2.0, r"skew K\[0, 1\]=2.0"),
    ((1, 0), 0.5, r"K\[1, 0\] must be 0"),
    ((2, 0), 1e-3, r"bottom row must be \[0, 0, 1\]"),
    ((2, 2), 2.0, r"bottom row must be \[0, 0, 1\]"),
])
def test_from_opencv_refuses_a_matrix_that_is_not_opencvs_pinhole(cam, where, value, match):
    K = cam.K
    K[where] = value
    with pytest.raises(ValueError, match=match):
        Camera.from_opencv(K, cam.dist, cam.size, 1.1, 45)


@pytest.mark.parametrize("n", [0, 1, 3, 6, 7, 9, 13, 15])
def test_from_opencv_refuses_a_dist_of_a_length_opencv_does_not_define(cam, n):
    with pytest.raises(ValueError, match=f"4, 5, 8, 12 or 14 coefficients.*got {n}"):
        Camera.from_opencv(cam.K, np.zeros(n), cam.size, 1.1, 45)


@pytest.mark.parametrize("n", [4, 5, 8, 12, 14])
def test_from_opencv_takes_every_length_opencv_defines(cam, n):
    d = np.zeros(n)
    d[:2] = PAPER_DIST[:2]
    assert Camera.from_opencv(cam.K, d, cam.size, 1.1, 45).dist == PAPER_DIST


def test_a_principal_point_outside_the_image_is_refused(cam):
    # the principal point far below the image: every pixel would look 60 degrees above the optical axis, 15
    # above the horizon at a 45 degree tilt
    K = cam.K
    K[1, 2] = 119.5 + 1.732 * cam.fy
    with pytest.raises(ValueError, match=r"the principal point \(cx, cy\) = \(159.5, 621.27\) must lie in the 320x240"):
        Camera.from_opencv(K, cam.dist, cam.size, 1.1, 45)
    for cx, cy in ((1e6, 120.0), (-0.6, 120.0), (159.5, 239.6)):
        with pytest.raises(ValueError, match="principal point"):
            Camera(1.1, 45, intrinsics=(277.0, 289.0, cx, cy))
    # on the image's edges (pixel centres at 0 .. W - 1): allowed, and so is the camera resized
    edge = Camera(1.1, 45, intrinsics=(277.0, 289.0, -0.5, 239.5))
    assert edge.resized((120, 160)).intrinsics[2:] == (-0.5, 119.5)


def test_a_distortion_without_inverse_at_the_bottom_names_dist():
    with pytest.raises(ValueError, match=r"the lens distortion dist=\(0.0, 0.0, 10.0"):
        Camera(1.1, 45, dist=(0, 0, 10, 0, 0))


def test_from_opencv_without_dist_says_none(cam):
    with pytest.raises(ValueError, match="dist is None"):
        Camera.from_opencv(cam.K, None, cam.size, 1.1, 45)


@pytest.mark.parametrize("image, why", [(np.zeros((240, 320), np.int64), "dtype int64"),
                                        (np.zeros((240, 320, 600), np.uint8), "1 to 128 channels")])
def test_undistort_names_an_image_opencv_cannot_remap(cam, image, why):
    for call in (cam.undistort, cam.distort):
        with pytest.raises(ValueError, match=why):
            call(image)


def test_period_px_refuses_a_spacing_that_is_not_positive(cam):
    for bad in (-0.75, 0.0):
        with pytest.raises(ValueError, match="row_spacing_m must be > 0"):
            cam.period_px(200, bad)


def test_from_rows_names_a_crop_or_frames_of_the_wrong_kind(cam):
    from rowlib import Crop
    frame = np.zeros((240, 320, 3), np.uint8)
    with pytest.raises(TypeError, match="crop must be a rowlib.Crop, got str"):
        Camera.from_rows([frame], "maize")
    with pytest.raises(ValueError, match=r"got one array of shape \(240, 320, 3\): pass \[frame\]"):
        Camera.from_rows(frame, Crop.maize())
    with pytest.raises(ValueError, match=r"got one array of shape \(240, 320\)"):
        Camera.from_rows(np.zeros((240, 320), bool), Crop.maize())
    with pytest.raises(ValueError, match="no rows"):       # a stack of frames is a sequence of them
        Camera.from_rows(np.stack([frame, frame]), Crop.maize())


# ---------------------------------------------------------------- property-based: a Camera or a ValueError
from hypothesis import given, settings          # noqa: E402
from hypothesis import strategies as st         # noqa: E402

_NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                    st.floats(-200.0, 200.0), st.booleans(), st.none(), st.text(max_size=3))
_SEQUENCE = st.one_of(st.lists(_NUMBER, max_size=6).map(tuple), _NUMBER)
_SIZE = st.one_of(st.tuples(st.integers(-5, 2000), st.integers(-5, 2000)), _SEQUENCE)


@settings(max_examples=300, deadline=None)
@given(height_m=_NUMBER, tilt_deg=st.one_of(st.floats(-10.0, 100.0), _NUMBER),
       fov_deg=st.one_of(st.tuples(st.floats(0.0, 200.0), st.floats(0.0, 200.0)), _SEQUENCE),
       size=_SIZE, dist=st.one_of(st.tuples(*[st.floats(-2.0, 2.0)] * 5), _SEQUENCE))
def test_random_values_give_a_camera_or_a_value_error(height_m, tilt_deg, fov_deg, size, dist):
    try:
        camera = Camera(height_m, tilt_deg, fov_deg, size, dist)
    except ValueError:
        return
    # a camera that constructs sees the ground at the bottom of its image
    X, Y = camera.image_to_ground((camera.width - 1) / 2, camera.height - 1)
    assert np.isfinite([X, Y]).all() and Y > 0


_ENTRY = st.one_of(st.floats(-1e4, 1e4), st.sampled_from([0.0, 1.0]), st.floats(allow_nan=True, allow_infinity=True))


@settings(max_examples=300, deadline=None)
@given(K=st.one_of(st.lists(st.lists(_ENTRY, min_size=3, max_size=3), min_size=3, max_size=3),
                   st.builds(lambda fx, fy, cx, cy: [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]],
                             st.floats(1.0, 5000.0), st.floats(1.0, 5000.0), st.floats(-500.0, 800.0),
                             st.floats(-500.0, 800.0)),
                   st.lists(_ENTRY, max_size=10), st.text(max_size=3)),
       dist=st.one_of(st.lists(st.floats(-2.0, 2.0), max_size=15), st.lists(_ENTRY, max_size=15), _NUMBER),
       size=_SIZE, height_m=_NUMBER, tilt_deg=st.one_of(st.floats(0.0, 90.0), _NUMBER))
def test_random_calibrations_give_a_camera_or_a_value_error(K, dist, size, height_m, tilt_deg):
    try:
        camera = Camera.from_opencv(K, dist, size, height_m, tilt_deg)
    except ValueError:
        return
    assert np.array_equal(camera.K, np.asarray(K, dtype=float))
