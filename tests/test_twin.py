import math

import numpy as np
import pytest

from rowlib import Camera, Crop

from rowlib.twin import FieldTwin, _composite
from rowlib.twin import WEED_DIAMETER_M


@pytest.fixture(scope="module")
def cam():
    return Camera.paper()


def test_same_seed_gives_byte_identical_images(cam):
    a = FieldTwin(cam, Crop.maize(), weed_cover=0.2, seed=3).render(0.04, index=2)
    b = FieldTwin(cam, Crop.maize(), weed_cover=0.2, seed=3).render(0.04, index=2)
    assert a.rgb.tobytes() == b.rgb.tobytes()
    assert np.array_equal(a.mask_crop, b.mask_crop) and np.array_equal(a.mask_weed, b.mask_weed)
    assert a.params == b.params


@pytest.mark.skipif(not _composite.HAVE_NUMBA, reason="numba is not installed")
def test_compiled_paste_gives_the_numpy_frames_byte_for_byte(cam, monkeypatch):
    # weeds, shade and a lens: the weed-cover loop counts with the compiled paste, the view paints with it
    twin = FieldTwin(cam.with_distortion((-0.2, 0.05, 0.0, 0.0, 0.0)), Crop.soybean(), weed_cover=0.4, seed=5)
    compiled = [twin.render(off, index=i) for i, off in enumerate((-0.06, 0.0, 0.07))]
    monkeypatch.setattr(_composite, "HAVE_NUMBA", False)
    plain = [twin.render(off, index=i) for i, off in enumerate((-0.06, 0.0, 0.07))]
    for a, b in zip(compiled, plain):
        assert a.rgb.tobytes() == b.rgb.tobytes()
        assert np.array_equal(a.mask_crop, b.mask_crop) and np.array_equal(a.mask_weed, b.mask_weed)
        assert a.params == b.params and a.params["n_weeds"] > 0


def test_pinhole_projection_is_the_cameras_bit_for_bit(cam):
    # the twin projects its billboards without cv2.projectPoints: the same pixels, NaN behind the camera
    rng = np.random.default_rng(0)
    X, Y, Z = rng.uniform(-3, 3, 5000), rng.uniform(-1.0, 8.0, 5000), rng.uniform(0.0, 1.5, 5000)
    for camera in (cam, Camera.paper().with_distortion((-0.2, 0.05, 0.0, 0.0, 0.0))):
        u, v = _composite.pinhole_projection(camera)(X, Y, Z)
        u_ref, v_ref = camera.ground_to_image(X, Y, Z, distorted=False)
        assert np.isnan(u_ref).any() and np.isfinite(u_ref).any()
        assert np.array_equal(u, u_ref, equal_nan=True) and np.array_equal(v, v_ref, equal_nan=True)
    with pytest.raises(ValueError, match="finite"):
        _composite.pinhole_projection(cam)([0.0, np.nan], 1.0, 0.0)


def test_billboards_paste_far_to_near_and_in_order_at_equal_depth():
    # three 2 x 2 opaque squares on one spot: the farthest first, then the two at equal depth in list order
    src = [np.full((2, 2, 4), (10 * (k + 1), 0, 0, 255), np.uint8) for k in range(3)]
    M = np.tile(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), (3, 1, 1))
    box = np.array([[1, 1, 2, 2]] * 3)
    tints = np.ones((3, 3), np.float32)
    for depth, expected in (([1.0, 1.0, 5.0], 20), ([5.0, 1.0, 1.0], 30), ([1.0, 5.0, 1.0], 30)):
        billboards = _composite.Billboards.warp(src, M, box, depth, 2, tints, lambda patches: [
            (d, 2, None, 0, 0, 2, 2, 0, 0, False, t, 0.0, (1, 1, p)) for d, t, p in zip(depth, tints, patches)])
        assert len(billboards) == 3 and [it[0] for it in billboards] == depth
        rgb, label = np.zeros((4, 4, 3), np.float32), np.zeros((4, 4), np.uint8)
        _composite.paste_patches(rgb, label, billboards)
        assert rgb[1, 1, 0] == expected and rgb[0, 0, 0] == 0 and label[2, 2] == 2 and label[3, 3] == 0
        # a plain list of the same items paints the same
        rgb2, label2 = np.zeros((4, 4, 3), np.float32), np.zeros((4, 4), np.uint8)
        _composite.paste_patches(rgb2, label2, _composite.Billboards.of(list(billboards)))
        assert np.array_equal(rgb, rgb2) and np.array_equal(label, label2)


def test_place_refuses_a_canvas_of_another_shape(cam):
    twin = FieldTwin(cam, Crop.maize(), seed=0)
    plants = twin._plant_items(twin.rng_for(0.0), 0.0, 0.0)[0]
    item = max((it for it in plants if it[12] is not None), key=lambda it: it[12][2].size)
    x0, y0, patch = twin._place(item, twin._canvas_size)
    assert (x0, y0) == item[12][:2] and (patch[..., 3] > 127).any()
    with pytest.raises(ValueError, match="canvas size"):
        twin._place(item, (10, 10))


def test_images_do_not_depend_on_order(cam):
    twin = FieldTwin(cam, Crop.soybean(), seed=1)
    later = list(twin.dataset([0.0, 0.05], per_offset=2))[3]
    alone = FieldTwin(cam, Crop.soybean(), seed=1).render(0.05, index=1)
    assert later.rgb.tobytes() == alone.rgb.tobytes()


def test_different_seeds_and_indices_differ(cam):
    twin = FieldTwin(cam, Crop.maize(), seed=0)
    a, b = twin.render(0.0, index=0), twin.render(0.0, index=1)
    c = FieldTwin(cam, Crop.maize(), seed=1).render(0.0, index=0)
    assert not np.array_equal(a.rgb, b.rgb) and not np.array_equal(a.rgb, c.rgb)


def test_output_types_and_disjoint_masks(cam):
    img = FieldTwin(cam, Crop.maize(), weed_cover=0.4, seed=0).render(-0.1)
    assert img.rgb.shape == (240, 320, 3) and img.rgb.dtype == np.uint8
    assert img.mask_crop.dtype == bool and img.mask_weed.shape == (240, 320)
    assert not (img.mask_crop & img.mask_weed).any()
    assert img.mask_crop.any() and img.mask_weed.any()
    assert img.offset_m == -0.1


@pytest.mark.parametrize("crop", [Crop.maize(), Crop.soybean()], ids=lambda c: c.name)
@pytest.mark.parametrize("offset_m", [-0.2, -0.08, 0.0, 0.12, 0.2])
def test_vegetation_lies_on_the_projected_rows(cam, crop, offset_m):
    """Pins the sign convention: positive offsets move the rows to the right."""
    twin = FieldTwin(cam, crop, weed_cover=0.0, missing=0.0, vp_noise_deg=0.0, shading=False, seed=5)
    masks = [twin.render(offset_m, index=i).mask_crop for i in range(6)]
    band = slice(200, 240)  # near the bottom: plant bases, little occlusion
    hist = np.mean([m[band].mean(axis=0) for m in masks], axis=0)
    v = 220.0
    X, Y = cam.image_to_ground(cam.cx, v)
    s = crop.row_spacing_m
    on_row, off_row = [], []
    for k in range(-3, 3):
        u_row, _ = cam.ground_to_image(offset_m + (k + 0.5) * s, Y)
        u_mid, _ = cam.ground_to_image(offset_m + (k + 1.0) * s, Y)  # half-way between rows
        for u, out in ((u_row, on_row), (u_mid, off_row)):
            if 40 <= u <= 280:  # the central part: at the borders leaning plants cover the inter-row
                c = int(round(float(u)))
                out.append(hist[c - 4:c + 5].mean())
    assert on_row and off_row
    assert min(on_row) > 2.5 * max(off_row) + 0.05, (on_row, off_row)


def test_weed_cover_is_controlled(cam):
    for cover in (0.05, 0.2, 0.6):
        img = FieldTwin(cam, Crop.maize(), weed_cover=cover, seed=2).render(0.0)
        assert img.params["weed_cover"] == pytest.approx(cover, abs=0.04)
    none = FieldTwin(cam, Crop.maize(), weed_cover=0.0, seed=2).render(0.0)
    assert not none.mask_weed.any() and none.params["n_weeds"] == 0


def test_weed_diameter_sets_the_size_of_the_weeds_not_their_cover(cam):
    default = FieldTwin(cam, Crop.maize(), weed_cover=0.4, seed=3)
    explicit = FieldTwin(cam, Crop.maize(), weed_cover=0.4, seed=3, weed_diameter_m=WEED_DIAMETER_M)
    assert np.array_equal(default.render(0.02).rgb, explicit.render(0.02).rgb)
    small = FieldTwin(cam, Crop.maize(), weed_cover=0.4, seed=3, weed_diameter_m=(0.03, 0.06)).render(0.02)
    large = FieldTwin(cam, Crop.maize(), weed_cover=0.4, seed=3, weed_diameter_m=(0.25, 0.35)).render(0.02)
    for img in (small, large):
        assert img.params["weed_cover"] == pytest.approx(0.4, abs=0.04)
    # the same cover takes many more small weeds than large ones
    assert small.params["n_weeds"] > 10 * large.params["n_weeds"]


@pytest.mark.parametrize("bad", [(0.0, 0.1), (0.2, 0.1), (float("nan"), 0.1), (0.1,), 0.1, (0.05, -0.3)])
def test_weed_diameter_rejects_bad_values(cam, bad):
    with pytest.raises(ValueError, match="weed_diameter_m"):
        FieldTwin(cam, Crop.maize(), weed_diameter_m=bad)


def test_missing_and_double_plants(cam):
    twin = FieldTwin(cam, Crop.soybean(), missing=0.4, double=0.1, seed=0)
    p = twin.render(0.0).params
    assert p["n_missing"] / p["n_positions"] == pytest.approx(0.4, abs=0.05)
    assert p["n_double"] > 0
    full = FieldTwin(cam, Crop.soybean(), missing=0.0, seed=0).render(0.0)
    assert full.params["n_missing"] == 0 and full.mask_crop.sum() > twin.render(0.0).mask_crop.sum()


def test_vp_noise_rotates_the_rows(cam):
    yaws = [FieldTwin(cam, Crop.maize(), vp_noise_deg=5.0, seed=0).render(0.0, index=i).params["yaw_deg"]
            for i in range(20)]
    assert max(abs(y) for y in yaws) <= 5.0 and np.std(yaws) > 1.0
    assert FieldTwin(cam, Crop.maize(), vp_noise_deg=0.0).render(0.0).params["yaw_deg"] == 0.0


def test_yaw_pivot_is_where_the_yawed_rows_keep_their_offset(cam):
    centre_y = float(cam.image_to_ground(cam.cx, cam.cy, distorted=False)[1])
    default = FieldTwin(cam, Crop.maize(), seed=0)
    explicit = FieldTwin(cam, Crop.maize(), seed=0, yaw_pivot_m=centre_y)
    assert np.array_equal(default.render(0.03, index=2).rgb, explicit.render(0.03, index=2).rgb)
    s = Crop.maize().row_spacing_m
    for twin, pivot in ((default, centre_y), (FieldTwin(cam, Crop.maize(), seed=0, yaw_pivot_m=0.0), 0.0),
                        (FieldTwin(cam, Crop.maize(), seed=0, yaw_pivot_m=2.0), 2.0)):
        for line in twin.row_lines(0.05, 5.0):
            X, Y = cam.image_to_ground(line[:, 0], line[:, 1], distorted=True)
            slope, icpt = np.polyfit(Y, X, 1)
            assert slope == pytest.approx(np.tan(np.radians(5.0)), abs=1e-3)
            x_at_pivot = icpt + slope * pivot - 0.05           # on a sowing line (k + 1/2) s there
            assert (x_at_pivot / s - 0.5) == pytest.approx(round(x_at_pivot / s - 0.5), abs=2e-3)


@pytest.mark.parametrize("bad", [-0.5, float("nan"), "far"])
def test_yaw_pivot_rejects_bad_values(cam, bad):
    with pytest.raises((ValueError, TypeError), match="yaw_pivot_m"):
        FieldTwin(cam, Crop.maize(), yaw_pivot_m=bad)


def test_a_yaw_pivot_beyond_the_view_is_refused(cam):
    # a pivot kilometres ahead turned the rows out of the frame: an empty frame, no error
    far_m = FieldTwin(cam, Crop.maize())._y_far
    FieldTwin(cam, Crop.maize(), yaw_pivot_m=far_m)
    with pytest.raises(ValueError, match="yaw_pivot_m=1000.0 lies beyond the farthest ground"):
        FieldTwin(cam, Crop.maize(), yaw_pivot_m=1000.0)


def test_a_field_wider_than_the_weeds_drawn_holds_them_all(cam):
    # fields of 14 rows or more drew their weeds far outside the view (none in the frame at 20 rows)
    crop = Crop.maize()
    everywhere = FieldTwin(cam, crop, weed_cover=0.4, seed=1).render(0.05)
    assert everywhere.mask_weed.any()
    for n_rows in (14, 20, 100):
        wide = FieldTwin(cam, crop, weed_cover=0.4, seed=1, n_rows=n_rows).render(0.05)
        assert np.array_equal(wide.rgb, everywhere.rgb) and np.array_equal(wide.mask_weed, everywhere.mask_weed)
    narrow = FieldTwin(cam, crop, weed_cover=0.4, seed=1, n_rows=4).render(0.05)
    assert narrow.mask_weed.any()


def test_offsets_beyond_a_hundred_row_spacings_are_refused(cam):
    # the twin drew every row out to the offset ones: 1e12 m never returned
    twin = FieldTwin(cam, Crop.maize())
    assert twin.render(75.0).rgb.shape == (240, 320, 3)
    for call in (lambda: twin.render(-75.01), lambda: twin.row_lines(1e12)):
        with pytest.raises(ValueError, match=r"offset_m must be within \+-75 m"):
            call()
    with pytest.raises(ValueError, match="n_points"):
        twin.row_lines(0.0, n_points=1)
    with pytest.raises(ValueError, match="yaw_deg"):
        twin.row_lines(0.0, yaw_deg=float("nan"))


def test_crop_tint_of_a_field_without_crop_says_so(cam):
    with pytest.raises(ValueError, match="shows no crop plant.*missing=1.0"):
        FieldTwin(cam, Crop.maize(), missing=1.0).crop_tint()


@pytest.mark.parametrize("kwargs", [dict(plant_dither_m=-0.01), dict(plant_dither_m=float("nan")),
                                    dict(plant_rotation_deg=95.0), dict(plant_rotation_deg=-1.0)])
def test_plant_noise_switches_reject_bad_values(cam, kwargs):
    (name,) = kwargs
    with pytest.raises(ValueError, match=name):
        FieldTwin(cam, Crop.maize(), **kwargs)


def test_plant_noise_switches_put_plants_on_their_lines(cam):
    crop = Crop.soybean()
    exact = FieldTwin(cam, crop, vp_noise_deg=0.0, plant_dither_m=0.0, plant_rotation_deg=0.0, seed=0)
    items, _ = exact._plant_items(np.random.default_rng(0), 0.07, 0.0)
    mx, my = exact._margin
    # a flat plant's base point is the ground point (x, y - h/2) of its sowing position
    u = np.array([it[3] for it in items]) - mx
    v = np.array([it[4] for it in items]) - my
    X, _ = cam.image_to_ground(u, v, distorted=False)
    assert np.abs(crop.distance_to_rows_m(X, 0.07)).max() < 1e-6
    assert all(it[8] == 0.0 for it in items)                    # no rotation
    drawn, _ = FieldTwin(cam, crop, vp_noise_deg=0.0, seed=0)._plant_items(np.random.default_rng(0), 0.07, 0.0)
    u = np.array([it[3] for it in drawn]) - mx
    X, _ = cam.image_to_ground(u, np.array([it[4] for it in drawn]) - my, distorted=False)
    assert np.abs(crop.distance_to_rows_m(X, 0.07)).std() > 0.005   # the default dither moves them


def test_mirrored_plants_are_symmetric_and_keep_their_pixels(cam):
    plain = FieldTwin(cam, Crop.maize(), seed=0)
    mirrored = FieldTwin(cam, Crop.maize(), mirrored_plants=True, seed=0)
    for a, b in zip(plain._plants, mirrored._plants):
        alpha_a, alpha_b = a.levels[0][..., 3] > 127, b.levels[0][..., 3] > 127
        assert np.array_equal(alpha_b, alpha_b[:, ::-1])
        assert (alpha_a <= alpha_b).all() and alpha_b.sum() > alpha_a.sum()
        assert np.array_equal(b.levels[0][alpha_a], a.levels[0][alpha_a])


def test_distortion_bends_the_rows(cam):
    def straightness_px(line):  # largest distance from the best straight line u = a v + b
        coef = np.polyfit(line[:, 1], line[:, 0], 1)
        return np.abs(np.polyval(coef, line[:, 1]) - line[:, 0]).max()

    ideal = FieldTwin(cam, Crop.maize(), distorted=False, seed=0).row_lines(0.0)
    bent = FieldTwin(cam, Crop.maize(), distorted=True, seed=0).row_lines(0.0)
    assert max(straightness_px(line) for line in ideal) < 1e-6
    assert max(straightness_px(line) for line in bent) > 1.0


def test_dataset_order_and_count(cam):
    twin = FieldTwin(cam, Crop.maize(), seed=0)
    items = list(twin.dataset([0.1, -0.1], per_offset=2))
    assert [i.offset_m for i in items] == [0.1, 0.1, -0.1, -0.1]
    assert [i.params["index"] for i in items] == [0, 1, 0, 1]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(weed_cover=1.5), "weed_cover"),
        (dict(weed_cover=-0.1), "weed_cover"),
        (dict(missing=float("nan")), "missing"),
        (dict(double=2.0), "double"),
        (dict(vp_noise_deg=-1.0), "vp_noise_deg"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(plants="lying"), "plants"),
        (dict(weed_cover_basis="soil"), "weed_cover_basis"),
        (dict(vp_noise_dist="cauchy"), "vp_noise_dist"),
        (dict(n_rows=3), "n_rows"),
        (dict(n_rows=0), "n_rows"),
        (dict(n_rows=4.0), "n_rows"),
        (dict(shading_strength=-0.1), "shading_strength"),
        (dict(shading_strength=float("nan")), "shading_strength"),
    ],
)
def test_bad_parameters_are_rejected(cam, kwargs, match):
    with pytest.raises(ValueError, match=match):
        FieldTwin(cam, Crop.maize(), **kwargs)


def test_bad_types_and_offsets_are_rejected(cam):
    with pytest.raises(TypeError, match="camera"):
        FieldTwin("camera", Crop.maize())
    twin = FieldTwin(cam, Crop.maize())
    with pytest.raises(ValueError, match="offset_m"):
        twin.render(float("nan"))
    with pytest.raises(ValueError, match="index"):
        twin.render(0.0, index=-1)
    with pytest.raises(ValueError, match="per_offset"):
        list(twin.dataset([0.0], per_offset=0))


def test_missing_sprite_folder_is_a_clear_error(cam, tmp_path):
    with pytest.raises((FileNotFoundError, ValueError), match="maize"):
        FieldTwin(cam, Crop.maize(), plants_dir=tmp_path)


@pytest.mark.parametrize("crop", [Crop.maize(), Crop.soybean()], ids=lambda c: c.name)
def test_flat_plants_stay_on_their_ground_band_and_standing_ones_reach_into_the_inter_row(cam, crop):
    """Plants on the ground (flat, or seen from above) keep the inter-row free in a ground view."""
    h, w = cam.size
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    X, _ = cam.image_to_ground(uu, vv)
    d = crop.distance_to_rows_m(X)
    outside = {}
    for plants in ("flat", "top", "standing"):
        twin = FieldTwin(cam, crop, weed_cover=0.0, missing=0.0, vp_noise_deg=0.0, shading=False,
                         plants=plants, seed=4)
        masks = [twin.render(0.0, index=i).mask_crop for i in range(4)]
        # crop pixels whose ground point lies beyond 0.7 of the plant width from the sowing line
        outside[plants] = np.mean([(m & (d > 0.7 * crop.plant_width_m)).sum() / max(m.sum(), 1) for m in masks])
    assert outside["flat"] < 0.05 and outside["top"] < 0.05, outside
    assert outside["standing"] > 2 * outside["flat"], outside


@pytest.mark.parametrize("crop", [Crop.maize(), Crop.soybean()], ids=lambda c: c.name)
def test_row_width_is_the_xnor_best_template_width(cam, crop):
    """A ground-band template of the measured row width agrees with weed-free frames better than wider or narrower ones."""
    from rowlib.pattern import PatternMatcher

    twin = FieldTwin(cam, crop, weed_cover=0.0, missing=0.05, seed=8)
    width = twin.row_width_m()
    assert 0.3 * crop.plant_width_m < width <= crop.row_spacing_m
    masks = [twin.render(0.0, index=i).mask_crop for i in range(4)]

    def agreement(w_m):
        pm = PatternMatcher(cam, crop, plant_height_m=0.0, plant_width_m=w_m, offsets_m=[-0.01, 0.0, 0.01])
        return sum(int(pm.scores(m)[1]) for m in masks)

    best = agreement(width)
    assert best > agreement(0.75 * width) and best > agreement(min(1.3 * width, 0.95 * crop.row_spacing_m))


@pytest.mark.parametrize("n_frames", [0, -1, 1.5, True])
def test_row_width_rejects_bad_frame_counts(cam, n_frames):
    with pytest.raises(ValueError, match="n_frames"):
        FieldTwin(cam, Crop.soybean()).row_width_m(n_frames=n_frames)


@pytest.mark.parametrize("distorted", [False, True])
def test_row_phase_is_zero_on_the_drawn_rows_and_half_between(cam, distorted):
    twin = FieldTwin(cam if distorted else cam.without_distortion(), Crop.soybean(), distorted=distorted, seed=0)
    phase = twin.row_phase(0.07, -4.0)
    assert phase.shape == (240, 320) and np.isfinite(phase).all()
    assert (phase >= -0.5).all() and (phase < 0.5).all()
    for line in twin.row_lines(0.07, -4.0):
        u, v = line[:, 0], line[:, 1]
        # bilinear sampling of the phase at the line's sub-pixel points (away from the wrap at +-0.5)
        u0, v0 = np.floor(u).astype(int).clip(0, 318), np.floor(v).astype(int).clip(0, 238)
        fu, fv = u - u0, v - v0
        sample = ((1 - fu) * (1 - fv) * phase[v0, u0] + fu * (1 - fv) * phase[v0, u0 + 1]
                  + (1 - fu) * fv * phase[v0 + 1, u0] + fu * fv * phase[v0 + 1, u0 + 1])
        assert np.abs(sample).max() < 0.01
    # the crop lies around phase 0 and the inter-row centres at -0.5 carry none of it
    frame = FieldTwin(twin.camera, Crop.soybean(), distorted=distorted, weed_cover=0.0, vp_noise_deg=0.0, seed=0).render(0.07)
    assert np.abs(phase[frame.mask_crop]).mean() < 0.2 < np.abs(phase[~frame.mask_crop]).mean()
    with pytest.raises(ValueError, match="yaw_deg"):
        twin.row_phase(0.0, float("nan"))


def test_render_bench_hashes_what_it_drew(capsys):
    # bench/render.py: the hash is what a faster twin must keep; one frame per condition is enough to run it
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("render_bench", Path(__file__).parents[1] / "bench" / "render.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--frames", "1"]) == 0
    first = capsys.readouterr().out.splitlines()
    assert first[0].startswith("sha1 ") and len(first[0]) == 45 and first[1].startswith("6 frames: ")
    assert bench.main(["--frames", "1"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == first[0]      # the same seed draws the same bytes
    with pytest.raises(SystemExit):
        bench.main(["--frames", "0"])
    assert "--frames must be at least 1, got 0" in capsys.readouterr().err


@pytest.mark.parametrize("plants", ["flat", "standing"])
def test_a_plant_turns_about_its_sowing_point(plants):
    # the "slight random rotation" of section 2.4 keeps each plant on its place: the middle of a flat
    # plant stays put, and a standing one turns about its base; the middle of a standing plant moves
    cam = Camera.paper(distorted=False)
    twin = FieldTwin(cam, Crop.maize(), plants=plants)
    one = np.array([0.0])

    def centre_px(angle_deg):
        (item,) = twin._billboards(one, np.array([1.1]), np.array([0.5]), np.array([0.4]), twin._plants,
                                   np.array([0]), 1, np.array([angle_deg]), np.array([False]), np.ones((1, 3)))
        x0, y0, patch = twin._place(item, twin._canvas_size)
        rows, cols = np.nonzero(patch[..., 3])
        return x0 + cols.mean(), y0 + rows.mean(), item

    u0, v0, item = centre_px(0.0)
    u1, v1, _ = centre_px(15.0)
    h_px = item[6]
    moved = math.hypot(u1 - u0, v1 - v0)
    if plants == "flat":
        assert moved < 0.05 * h_px
    else:
        assert moved > 0.1 * h_px


def test_top_plants_are_the_top_sprites_at_one_scale(cam):
    maize = Crop.maize()
    twin = FieldTwin(cam, maize, plants="top", seed=3)
    assert twin._plants is not FieldTwin(cam, maize, seed=3)._plants            # maize_top/, not maize/
    rng = np.random.default_rng(0)
    xs, ys, h_m, w_m, idx, _ = twin._plant_layout(rng, 0.0, 0.0, 1.0, 3.0, 2)
    # one scale for every plant: metres per sprite pixel the same up to the plant's size factor (0.85-1.15)
    spans_px = np.array([max(twin._plants[i].levels[0].shape[:2]) for i in idx])
    m_per_px = np.maximum(h_m, w_m) / spans_px
    assert m_per_px.max() / m_per_px.min() < 1.15 / 0.85 + 1e-9
    aspect = np.array([twin._plants[i].aspect for i in idx])
    np.testing.assert_allclose(w_m / h_m, aspect)                               # each keeps its own shape
    # the set's mean span is the crop's plant width (within the size factor's spread)
    assert np.mean(np.maximum(h_m, w_m)) == pytest.approx(maize.plant_width_m, rel=0.1)


@pytest.mark.parametrize("crop", [Crop.maize(), Crop.soybean()], ids=lambda c: c.name)
def test_weed_cover_basis_sets_what_the_cover_is_a_fraction_of(cam, crop):
    frames = {basis: FieldTwin(cam, crop, weed_cover=0.2, seed=4, weed_cover_basis=basis).render(0.01)
              for basis in ("inter_row", "frame", "crop")}
    # the cover is reached in its own basis ...
    for frame in frames.values():
        assert frame.params["weed_cover"] == pytest.approx(0.2, abs=0.04)
    # ... and weeds a fifth of the crop's pixels are far fewer than a fifth of the whole frame
    crop_frame = frames["crop"]
    assert crop_frame.mask_weed.sum() == pytest.approx(0.2 * crop_frame.mask_crop.sum(), rel=0.35)
    assert frames["frame"].mask_weed.mean() == pytest.approx(0.2, abs=0.05)
    assert crop_frame.mask_weed.sum() < 0.8 * frames["frame"].mask_weed.sum()


def test_a_cover_the_inter_row_cannot_hold_stops_at_its_reach(cam):
    # 60 % of the whole frame, weeds in the inter-row only: reached as far as it goes, in bounded time
    frame = FieldTwin(cam, Crop.maize(), weed_cover=0.6, seed=1, weed_cover_basis="frame").render(0.0)
    assert 0.4 < frame.params["weed_cover"] <= 0.62


def test_a_finite_field_holds_its_rows_and_nothing_beyond(cam):
    crop = Crop.maize()
    twin = FieldTwin(cam, crop, weed_cover=0.2, seed=2, n_rows=2, vp_noise_deg=0.0, distorted=False)
    frame = twin.render(0.0)
    phase = twin.row_phase(0.0)
    X, _ = twin._captured_ground
    beyond = np.abs(X) > crop.row_spacing_m + crop.plant_width_m      # beyond the two rows at +-s/2
    vegetation = frame.mask_crop | frame.mask_weed
    assert vegetation[beyond].mean() < 0.01
    everywhere = FieldTwin(cam, crop, weed_cover=0.2, seed=2, vp_noise_deg=0.0, distorted=False).render(0.0)
    assert (everywhere.mask_crop | everywhere.mask_weed)[beyond].mean() > 0.1
    # the two rows themselves are drawn
    assert frame.mask_crop[np.abs(phase) < 0.1].mean() > 0.2


def test_normal_yaw_stays_within_its_bound_and_is_narrower(cam):
    uniform = [FieldTwin(cam, Crop.maize(), seed=0).render(0.0, index=i).params["yaw_deg"] for i in range(60)]
    normal = [FieldTwin(cam, Crop.maize(), seed=0, vp_noise_dist="normal").render(0.0, index=i).params["yaw_deg"]
              for i in range(60)]
    assert max(abs(y) for y in normal) <= 5.0
    assert np.std(normal) < 0.85 * np.std(uniform)


def test_shading_strength_scales_the_shadow(cam):
    def spread(strength):
        twin = FieldTwin(cam, Crop.soybean(), seed=5, weed_cover=0.0, shading_strength=strength)
        frames = [twin.render(0.0, index=i) for i in range(6)]
        return float(np.mean([f.rgb.astype(float).mean(axis=2).std() for f in frames if f.params["shade"]]))

    assert spread(0.0) < spread(1.0) < spread(1.5)
    default = FieldTwin(cam, Crop.soybean(), seed=5).render(0.0, index=1).rgb
    assert np.array_equal(default, FieldTwin(cam, Crop.soybean(), seed=5, shading_strength=1.0).render(0.0, index=1).rgb)


def test_the_video_twin_refuses_settings_it_does_not_draw(cam):
    with pytest.raises(ValueError, match="n_rows"):
        FieldTwin(cam, Crop.maize(), n_rows=4).drive(0.0, 1.0, 5.0, 0.4)
