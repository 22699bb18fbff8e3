import dataclasses
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
import pytest

import rowlib.camera
import rowlib.twin
import rowlib.study.sweeps as ex
from rowlib.study.crbd import DEFAULT_CRBD_DIR
from rowlib import Camera, Crop
from rowlib.twin import FieldTwin
from rowlib.study.sweeps import CONDITIONS, VARIANTS, Sweep, Variant, make_algorithm, offsets_for, run_sweeps
from rowlib.study.sensitivity import (CONFIDENCE_SETTINGS, band_cover, folded_profile, profile_shape, profile_summary,
                                row_profiles, ground_yaw_for_image_angle, hist_window_whatif, lens_whatif,
                                whatif_lenses, template_width_whatif, whatif_template_widths, combined_whatif,
                                pattern_confidence_ceiling, plant_noise_scatter, whatif_hist_windows, whatif_pivots,
                                whatif_yaw_ranges, yaw_pivot_whatif, yaw_range_whatif, yaw_sensitivity,
                                plant_noise_whatif, plant_size_whatif, weed_size_whatif)
from rowlib.multiband import MultiBandHistogram
from rowlib.pattern import PatternMatcher
from rowlib.single_histogram import SingleHistogram

COLUMNS = ["crop", "condition", "offset_m", "algorithm", "variant", "options", "index", "estimate_m", "confidence"]
TINY_VARIANTS = (Variant("Pattern", "20 Lines"), Variant("Hist", "No Dist."))


@pytest.fixture(scope="module")
def tiny():
    return Sweep("soybean", "weed_5", offsets_m=(-0.05, 0.05), per_offset=2, variants=TINY_VARIANTS)


@pytest.fixture(scope="module")
def tiny_rows(tiny):
    return run_sweeps([tiny], workers=1, cache_dir=None, progress=False)


@pytest.fixture(scope="module")
def small_cam():
    return Camera.paper().resized((24, 32))  # cheap templates for the all-lines variant


# ---------------------------------------------------------------- offsets and sweeps
def test_offsets_for_maize():
    o = offsets_for(Crop.maize())
    assert len(o) == 45 and o[0] == -0.22 and o[-1] == 0.22 and 0.0 in o
    assert o == tuple(round(k * 0.01, 6) for k in range(-22, 23))


def test_offsets_for_soybean():
    o = offsets_for(Crop.soybean())  # 30 % of 0.45 m = 0.135 m: whole centimetres up to 0.13
    assert len(o) == 27 and o[0] == -0.13 and o[-1] == 0.13


def test_conditions_follow_the_paper():
    assert CONDITIONS["missing_5"] == CONDITIONS["weed_20"]
    assert [CONDITIONS[f"weed_{w}"].weed_cover for w in (5, 20, 40, 60)] == [0.05, 0.2, 0.4, 0.6]
    assert [CONDITIONS[f"missing_{m}"].missing for m in (5, 40, 60)] == [0.05, 0.4, 0.6]


def test_sweep_stores_offsets_as_a_tuple_of_floats():
    sweep = Sweep("maize", "weed_5", offsets_m=np.array([0, 1]))
    assert sweep.offsets_m == (0.0, 1.0) and all(type(o) is float for o in sweep.offsets_m)
    assert sweep.tasks() == [(sweep, 0.0), (sweep, 1.0)]


@pytest.mark.parametrize("kwargs, match", [
    (dict(condition="weed_99"), "condition"),
    (dict(crop="wheat"), "crop"),
    (dict(per_offset=1), "per_offset"), (dict(per_offset=2.0), "per_offset"), (dict(per_offset=True), "per_offset"),
    (dict(offsets_m=()), "offsets_m"), (dict(plants="lying"), "plants"),
    (dict(vp_noise_deg=-1.0), "vp_noise_deg"), (dict(vp_noise_deg=45.0), "vp_noise_deg"),
    (dict(plant_dither_m=-0.001), "plant_dither_m"), (dict(plant_dither_m=float("nan")), "plant_dither_m"),
    (dict(plant_rotation_deg=90.0), "plant_rotation_deg"), (dict(plant_rotation_deg=-1.0), "plant_rotation_deg"),
    (dict(weed_diameter_m=(0.3, 0.1)), "weed_diameter_m"), (dict(weed_diameter_m=0.1), "weed_diameter_m"),
    (dict(plant_scale=0.0), "plant_scale"), (dict(plant_scale=2.0), "plant_scale=2.0 makes the maize plants too wide"),
])
def test_sweep_validation(kwargs, match):
    args = dict(crop="maize", condition="weed_5", offsets_m=(0.0,), per_offset=2) | kwargs
    with pytest.raises(ValueError, match=match):
        Sweep(**args)


def test_variant_options_are_sorted_and_labelled():
    v = Variant("Pattern", "20 Lines").with_options(median=0, dilate=5)
    assert v.options == (("dilate", 5), ("median", 0))
    assert v.options_label == "dilate=5,median=0"
    assert Variant("Hist", "No Dist.").options_label == ""


# ---------------------------------------------------------------- make_algorithm
@pytest.mark.parametrize("variant, cls, attr, value", [
    (Variant("Hists", "With Dist."), MultiBandHistogram, "undistort", False),
    (Variant("Hists", "No Dist."), MultiBandHistogram, "undistort", True),
    (Variant("Hist", "With Dist."), SingleHistogram, "undistort", False),
    (Variant("Hist", "No Dist."), SingleHistogram, "undistort", True),
    (Variant("Pattern", "All Lines"), PatternMatcher, "lines", None),
    (Variant("Pattern", "20 Lines"), PatternMatcher, "lines", 20),
    (Variant("Pattern", "10 Lines"), PatternMatcher, "lines", 10),
])
def test_make_algorithm_builds_each_table_row(small_cam, variant, cls, attr, value):
    algo = make_algorithm(variant, small_cam, Crop.soybean())
    assert type(algo) is cls and getattr(algo, attr) == value


def test_variants_are_the_seven_table_rows_in_the_papers_order():
    assert [(v.algorithm, v.variant) for v in VARIANTS] == [
        ("Hists", "With Dist."), ("Hists", "No Dist."), ("Hist", "With Dist."), ("Hist", "No Dist."),
        ("Pattern", "All Lines"), ("Pattern", "20 Lines"), ("Pattern", "10 Lines")]


def test_make_algorithm_passes_options(small_cam):
    algo = make_algorithm(Variant("Pattern", "10 Lines").with_options(median=0), Camera.paper(), Crop.soybean())
    assert algo.median == 0 and algo.dilate == 3
    algo = make_algorithm(Variant("Hists", "No Dist.").with_options(bands=4), small_cam, Crop.soybean())
    assert algo.bands == 4


def test_make_algorithm_scales_the_template_plants(small_cam):
    soy = Crop.soybean()
    v = Variant("Pattern", "All Lines").with_options(plant_height_factor=0.5, plant_width_factor=1.2)
    algo = make_algorithm(v, small_cam, soy)
    assert algo.plant_height_m == pytest.approx(0.5 * soy.plant_height_m, abs=1e-12)
    assert algo.plant_width_m == pytest.approx(1.2 * soy.plant_width_m, abs=1e-12)


def test_make_algorithm_matches_the_templates_to_the_twins_plants(small_cam):
    soy = Crop.soybean()
    v = Variant("Pattern", "20 Lines")
    flat = make_algorithm(v, small_cam, soy, "flat", row_width_m=0.2)
    assert flat.plant_height_m == 0.0 and flat.plant_width_m == 0.2
    assert make_algorithm(v, small_cam, soy, "flat").plant_width_m == soy.plant_width_m
    wide = make_algorithm(v.with_options(plant_width_factor=1.5), small_cam, soy, "flat", row_width_m=0.2)
    assert wide.plant_width_m == pytest.approx(0.3, abs=1e-12)
    assert make_algorithm(v, small_cam, soy, "standing").plant_height_m == soy.plant_height_m
    assert make_algorithm(v, small_cam, soy).plant_height_m == soy.plant_height_m
    with pytest.raises(ValueError, match="plants"):
        make_algorithm(v, small_cam, soy, "lying")


@pytest.mark.parametrize("variant, match", [
    (Variant("Hist", "Some Dist."), "histogram variant"),
    (Variant("Pattern", "5 Lines"), "pattern variant"),
    (Variant("Hough", "All Lines"), "algorithm"),
])
def test_make_algorithm_rejects_unknown_rows(small_cam, variant, match):
    with pytest.raises(ValueError, match=match):
        make_algorithm(variant, small_cam, Crop.soybean())


# ---------------------------------------------------------------- run_sweeps
def test_run_sweeps_gives_one_row_per_frame_and_variant(tiny, tiny_rows):
    assert list(tiny_rows.columns) == COLUMNS
    assert len(tiny_rows) == 2 * 2 * 2  # offsets x per_offset x variants
    assert tiny_rows.groupby(["offset_m", "algorithm", "variant"]).size().tolist() == [2] * 4
    assert set(tiny_rows["offset_m"]) == {-0.05, 0.05} and set(tiny_rows["index"]) == {0, 1}
    assert (tiny_rows["crop"] == "soybean").all() and (tiny_rows["condition"] == "weed_5").all()


def test_run_sweeps_measures_the_twin(tiny_rows):
    pattern = tiny_rows[tiny_rows["algorithm"] == "Pattern"]
    np.testing.assert_allclose(pattern["estimate_m"], pattern["offset_m"], atol=0.03)


def test_run_sweeps_of_nothing_is_an_empty_frame():
    assert list(run_sweeps([], workers=1, cache_dir=None, progress=False).columns) == COLUMNS


def test_run_sweeps_does_not_depend_on_scheduling(tiny, tiny_rows):
    # two worker processes, tasks finishing in any order (spawned: see the fork test below)
    with ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn")) as pool:
        parallel = run_sweeps([tiny], executor=pool, cache_dir=None, progress=False)
    pd.testing.assert_frame_equal(parallel, tiny_rows)


def test_default_worker_pool_survives_opencv_in_the_parent():
    script = textwrap.dedent("""
        import cv2, numpy as np
        cv2.setNumThreads(4)
        cv2.warpPerspective(np.zeros((240, 320), np.uint8), np.eye(3), (320, 240))
        from rowlib.study.sweeps import Sweep, Variant, run_sweeps
        sweep = Sweep("soybean", "weed_5", offsets_m=(-0.05, 0.05), per_offset=2,
                      variants=(Variant("Hist", "No Dist."),))
        print(len(run_sweeps([sweep], workers=2, cache_dir=None, progress=False)))
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=15)  # about 3 s when it works
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the script and its hung workers
        proc.communicate()
        pytest.fail("run_sweeps(workers=2) hung after OpenCV was used in the parent process")
    assert proc.returncode == 0, err
    assert out.strip() == "4"


def test_cache_is_read_on_a_second_run(tiny, tiny_rows, tmp_path, monkeypatch):
    first = run_sweeps([tiny], workers=1, cache_dir=tmp_path, progress=False)
    assert sorted(p.name for p in tmp_path.glob("*.csv")) == sorted(f"{tiny.key(o)}.csv" for o in tiny.offsets_m)
    pd.testing.assert_frame_equal(first, tiny_rows, check_exact=False, rtol=1e-8, atol=0)  # written at 9 digits

    def no_rendering(*args, **kwargs):
        raise AssertionError("a cached task was recomputed")

    monkeypatch.setattr(ex, "run_task", no_rendering)
    second = run_sweeps([tiny], workers=1, cache_dir=tmp_path, progress=False)
    pd.testing.assert_frame_equal(second, first)


def test_cache_key_follows_the_task(tiny):
    key = tiny.key(0.05)
    assert key == tiny.key(0.05) and key != tiny.key(-0.05)
    assert dataclasses.replace(tiny, seed=1).key(0.05) != key
    assert dataclasses.replace(tiny, per_offset=3).key(0.05) != key
    assert dataclasses.replace(tiny, variants=TINY_VARIANTS[:1]).key(0.05) != key
    # the other displacements of the sweep are not part of a task
    assert dataclasses.replace(tiny, offsets_m=(0.05, 0.1)).key(0.05) == key


def test_yaw_sensitivity_finds_where_a_method_measures():
    table = yaw_sensitivity("soybean", n_frames=10, variants=(Variant("Hist", "No Dist."),
                                                                 Variant("Pattern", "20 Lines")))
    assert list(table.index) == [("Hist", "No Dist."), ("Pattern", "20 Lines")]
    assert np.isfinite(table.to_numpy()).all()
    assert (table.sd_without_yaw_mm <= table.sd_mm + 1e-9).all()
    # both look beyond the pivot, less than the far edge of the view (2.7 m) beyond it
    assert ((table.slope_m > 0.0) & (table.slope_m < 1.6)).all()


@pytest.mark.parametrize("n_frames", [0, 2, 2.5, True])
def test_yaw_sensitivity_rejects_too_few_frames(n_frames):
    with pytest.raises(ValueError, match="n_frames"):
        yaw_sensitivity("soybean", n_frames=n_frames)


def test_whatif_pivots_run_from_the_camera_to_the_image_top():
    pivots = whatif_pivots()
    assert pivots["image centre (default)"] is None
    ys = [pivots[k] for k in ("camera foot", "image bottom", "0.2 m beyond the centre", "image top")]
    assert ys[0] == 0.0 and ys == sorted(ys) and len(set(ys)) == 4
    with pytest.raises(ValueError, match="pivots"):
        yaw_pivot_whatif({})


def test_plant_noise_scatter_table_and_errors():
    table = plant_noise_scatter("soybean", n_frames=3, variants=(Variant("Pattern", "All Lines"),),
                                settings={"as drawn": {}, "exact": dict(plant_dither_m=0.0, plant_rotation_deg=0.0)})
    assert list(table.index) == [("as drawn", "Pattern", "All Lines"), ("exact", "Pattern", "All Lines")]
    assert np.isfinite(table.to_numpy()).all() and (table["sd_mm"] > 0).all()
    with pytest.raises(ValueError, match="n_frames"):
        plant_noise_scatter("soybean", n_frames=1)
    with pytest.raises(ValueError, match="settings"):
        plant_noise_scatter("soybean", n_frames=3, settings={})


def test_band_cover_measures_fill_and_spill():
    band = np.zeros((4, 8), bool)
    band[:, 2:5] = True
    assert band_cover(band, band) == (1.0, 0.0)
    assert band_cover(~band, band) == (0.0, 1.0)
    half = band.copy()
    half[:2] = False                                   # half the band, and one spilled pixel
    half[0, 7] = True
    assert band_cover(half, band) == (0.5, 1 / 20)
    with pytest.raises(ValueError, match="band"):
        band_cover(band[:, :4], band)
    with pytest.raises(ValueError, match="band"):
        band_cover(band.astype(np.uint8), band)
    with pytest.raises(ValueError, match="on and"):
        band_cover(band, np.ones_like(band))


def test_pattern_confidence_ceiling_table_and_errors():
    table = pattern_confidence_ceiling("soybean", n_frames=2,
                                       settings={"as drawn": {}, "clean rows": CONFIDENCE_SETTINGS["clean rows"]})
    assert list(table.index) == ["as drawn", "clean rows"]
    assert list(table.columns) == ["confidence", "confidence_exact_mask", "band_fill", "crop_outside", "ceiling"]
    assert ((table.to_numpy() > 0) & (table.to_numpy() < 1)).all()
    assert table["ceiling"].nunique() == 1                       # one template, whatever renders the frames
    # weeds, yaw and shade cost confidence, and no frame reaches rows that fill their band exactly
    assert table.loc["as drawn", "confidence"] < table.loc["clean rows", "confidence"] < table["ceiling"].iloc[0]
    with pytest.raises(ValueError, match="n_frames"):
        pattern_confidence_ceiling("soybean", n_frames=0)
    with pytest.raises(ValueError, match="settings"):
        pattern_confidence_ceiling("soybean", n_frames=1, settings={})


def test_folded_profile_bins_the_cover_by_phase():
    phase = np.tile(np.linspace(-0.5, 0.5, 40, endpoint=False), (3, 1))
    mask = np.abs(phase) < 0.1
    profile = folded_profile(mask, phase, n_bins=10)
    assert profile.tolist() == [0, 0, 0, 0, 1, 1, 0, 0, 0, 0]
    phase[0] = np.nan                                   # ignored pixels
    assert np.array_equal(folded_profile(~mask, phase, n_bins=10), 1 - profile)
    with pytest.raises(ValueError, match="n_bins must be even"):
        folded_profile(mask, phase, n_bins=9)
    with pytest.raises(ValueError, match="bins hold no pixel"):
        folded_profile(mask, phase, n_bins=80)
    with pytest.raises(ValueError, match="mask must be a bool"):
        folded_profile(mask.astype(np.uint8), phase)
    with pytest.raises(ValueError, match="no finite value"):
        folded_profile(mask, np.full(phase.shape, np.nan))
    with pytest.raises(ValueError, match=r"\[-0.5, 0.5\)"):
        folded_profile(mask, phase + 0.6, n_bins=10)


def test_profile_shape_tells_a_sharp_band_from_a_spread_crop():
    centres = (np.arange(200) + 0.5) / 200 - 0.5
    box = (np.abs(centres) < 0.1).astype(float)
    sharp = profile_shape(0.2 + 0.5 * box)              # a floor and a half-filled band: the same widths
    assert sharp["width50"] == pytest.approx(0.1) and sharp["tail_ratio"] == pytest.approx(1.8)
    assert sharp["floor_cover"] == pytest.approx(0.2) and sharp["line_cover"] == pytest.approx(0.7)
    spread = profile_shape(np.exp(-0.5 * (centres / 0.05) ** 2))
    assert spread["width50"] == pytest.approx(2 * 0.6745 * 0.05, rel=0.02)
    assert spread["tail_ratio"] == pytest.approx(1.6449 / 0.6745, rel=0.02)
    with pytest.raises(ValueError, match="flat"):
        profile_shape(np.full(10, 0.3))
    with pytest.raises(ValueError, match="even number"):
        profile_shape(np.ones(5))


@pytest.mark.skipif(not (DEFAULT_CRBD_DIR / "Images").is_dir(),
                    reason=f"CRBD tuning split not found at {DEFAULT_CRBD_DIR} (not bundled with rowlib)")
def test_row_profiles_of_real_and_twin_rows():
    profiles = row_profiles(n_frames=2, n_bins=50)
    assert set(profiles) == {("CRBD", "ExG above local mean"), ("CRBD", "ExG Otsu"), ("twin maize", "segmented"),
                             ("twin maize", "crop mask"), ("twin soybean", "segmented"), ("twin soybean", "crop mask")}
    assert profiles[("CRBD", "ExG Otsu")].shape == (56, 50) and profiles[("twin maize", "segmented")].shape == (2, 50)
    table = profile_summary(profiles)
    assert list(table.columns) == ["n_images", "line_cover", "floor_cover", "width50", "width90", "tail_ratio",
                                   "tail_ratio_q25", "tail_ratio_q75"]
    # the twin's exact crop mask fills its rows and leaves the midway between them nearly bare
    exact = profiles[("twin soybean", "crop mask")]
    assert exact[:, 24:26].min() > 0.9 and exact[:, [0, -1]].max() < 0.05
    with pytest.raises(ValueError, match="at least one"):
        profile_summary({})


@pytest.mark.parametrize("image_angle_deg", [2.0, 5.0, 12.0])
def test_ground_yaw_turns_the_row_image_by_the_image_angle(image_angle_deg):
    camera = Camera.paper(distorted=False)
    yaw_deg = ground_yaw_for_image_angle(camera, image_angle_deg)
    assert 0.0 < yaw_deg < image_angle_deg                       # the 45 deg view stretches the yaw
    twin = FieldTwin(camera, Crop.soybean(), distorted=False)
    # the row the offset puts through the pivot (the image centre's ground point), drawn by the twin
    (line,) = [p for p in twin.row_lines(-0.225, yaw_deg) if np.abs(p[:, 0] - camera.cx).min() < 5]
    du, dv = np.polyfit(line[:, 1], line[:, 0], 1)[0], 1.0
    assert math.degrees(math.atan2(-du, dv)) == pytest.approx(image_angle_deg, abs=1e-6)
    assert ground_yaw_for_image_angle(camera, 0.0) == 0.0
    with pytest.raises(ValueError, match="image_angle_deg"):
        ground_yaw_for_image_angle(camera, 50.0)


def test_whatif_yaw_ranges_bracket_the_default():
    ranges = whatif_yaw_ranges()
    assert ranges["5 deg on the ground (default)"] is None
    values = [v for v in ranges.values() if v is not None]
    assert values == sorted(values) and values[0] == 0.0 and values[-1] < 5.0
    with pytest.raises(ValueError, match="ranges"):
        yaw_range_whatif({})


def test_whatif_hist_windows_reach_farther_than_the_default():
    windows = whatif_hist_windows()
    assert windows["centred on the pivot (default)"] is None
    camera = Camera.paper()
    default = SingleHistogram(camera, Crop.soybean())
    default_far_m = default.out_size[1] / default.px_per_m + camera.image_to_ground(camera.cx, camera.height - 1,
                                                                                    distorted=False)[1]
    fars = [v for v in windows.values() if v is not None]
    assert fars == sorted(fars) and fars[0] > default_far_m
    # the window's option reaches the single histogram
    y_near = float(camera.image_to_ground(camera.cx, camera.height - 1, distorted=False)[1])
    hist = make_algorithm(Variant("Hist", "No Dist.").with_options(y_range_m=(y_near, fars[-1])), camera,
                          Crop.soybean())
    assert hist.out_size[1] == round((fars[-1] - y_near) * hist.px_per_m)
    with pytest.raises(ValueError, match="windows"):
        hist_window_whatif({})
    with pytest.raises(ValueError, match="y_far_m"):
        hist_window_whatif({"too near": 0.3})


def test_sweep_lens_reaches_the_twin_and_the_algorithms():
    lenses = whatif_lenses()
    assert lenses["default"] is None and lenses["ideal lens"] == (0.0,) * 5
    assert lenses["twice the default"][:2] == tuple(2 * k for k in rowlib.camera.PAPER_DIST[:2])
    ideal = Sweep("soybean", "weed_5", (0.0,), per_offset=2, lens_dist=[0, 0, 0, 0, 0])
    assert ideal.lens_dist == (0.0,) * 5                       # normalised: the cache key does not see a list
    default = Sweep("soybean", "weed_5", (0.0,), per_offset=2)
    assert ideal.key(0.0) != default.key(0.0)
    twin, _, algorithms = ex._setup(ideal)
    assert twin.camera.dist == (0.0,) * 5 and all(a.camera.dist == (0.0,) * 5 for _, a in algorithms)
    assert ex._setup(default)[0].camera.dist == rowlib.camera.PAPER_DIST
    # the rows the ideal lens draws are straight, the default's bend at the borders
    def bend_px(line):
        return np.abs(np.polyval(np.polyfit(line[:, 1], line[:, 0], 1), line[:, 1]) - line[:, 0]).max()
    assert max(bend_px(line) for line in twin.row_lines(0.0)) < 1e-6
    assert max(bend_px(line) for line in ex._setup(default)[0].row_lines(0.0)) > 1.0
    with pytest.raises(ValueError, match="dist"):
        Sweep("soybean", "weed_5", (0.0,), per_offset=2, lens_dist=(0.1, float("nan"), 0, 0, 0))
    with pytest.raises(ValueError, match="dist"):
        Sweep("soybean", "weed_5", (0.0,), per_offset=2, lens_dist=(0.1, 0.0))
    with pytest.raises(ValueError, match="lenses"):
        lens_whatif({})


@pytest.fixture
def whatif_cases(monkeypatch):
    """The cases a what-if hands to the reduced check (which is not run), filled when it is called.

    The fake check's table holds a row per case: its label and value.
    """
    seen = {}

    def fake_check(label, parameter, cases, **run):
        seen.update(cases)
        return pd.DataFrame({label: list(cases), parameter: [v for v, _ in cases.values()]})

    monkeypatch.setattr(rowlib.study.sensitivity, "_check_whatif", fake_check)
    return seen


def test_sweep_plant_noise_reaches_the_twin():
    default = Sweep("maize", "weed_5", (0.0,), per_offset=2)
    twin = ex._setup(default)[0]
    assert (twin.plant_dither_m, twin.plant_rotation_deg, twin.mirrored_plants) == (
        rowlib.twin.PLANT_DITHER_M, rowlib.twin.PLANT_ROTATION_DEG, False)
    quiet = Sweep("maize", "weed_5", (0.0,), per_offset=2, plant_dither_m=0, plant_rotation_deg=0,
                  mirrored_plants=True)
    assert type(quiet.plant_dither_m) is float and quiet.key(0.0) != default.key(0.0)
    # 0 and 0.0 are one sweep, with one cache key
    assert quiet.key(0.0) == dataclasses.replace(quiet, plant_dither_m=0.0, plant_rotation_deg=0.0).key(0.0)
    twin = ex._setup(quiet)[0]
    assert (twin.plant_dither_m, twin.plant_rotation_deg, twin.mirrored_plants) == (0.0, 0.0, True)
    # without dither or rotation the plants sit on their sowing lines: the frames differ from the default's
    assert not np.array_equal(twin.render(0.0).mask_crop, ex._setup(default)[0].render(0.0).mask_crop)


def test_weed_size_whatif_gives_each_case_its_weeds(whatif_cases):
    table = weed_size_whatif()
    assert list(table.columns[:3]) == ["weeds", "weed_diameter_min_m", "weed_diameter_max_m"]
    assert tuple(table.iloc[0, 1:3]) == rowlib.twin.WEED_DIAMETER_M
    for row, (label, (low, changes)) in zip(table.itertuples(index=False), whatif_cases.items()):
        sizes = changes["weed_diameter_m"]
        assert (row.weed_diameter_min_m, row.weed_diameter_max_m) == (sizes or rowlib.twin.WEED_DIAMETER_M)
    assert whatif_cases["0.05-0.30 m (default)"][1] == dict(weed_diameter_m=None)   # the twin as it is
    sweep = Sweep("maize", "weed_40", (0.0,), per_offset=2, weed_diameter_m=[0.02, 0.1])
    assert sweep.weed_diameter_m == (0.02, 0.1) and ex._setup(sweep)[0].weed_diameter_m == (0.02, 0.1)
    with pytest.raises(ValueError, match="weed_diameter_m"):
        weed_size_whatif({"inverted": (0.3, 0.1)})
    with pytest.raises(ValueError, match="sizes"):
        weed_size_whatif({})


def test_plant_scale_reaches_the_twin_and_the_templates():
    default = Sweep("soybean", "weed_5", (0.0,), per_offset=2)
    larger = Sweep("soybean", "weed_5", (0.0,), per_offset=2, plant_scale=1.25)
    assert default.crop_model() == Crop.soybean()
    crop = larger.crop_model()
    assert (crop.plant_height_m, crop.plant_width_m) == pytest.approx((1.25 * 0.30, 1.25 * 0.25))
    assert crop.row_spacing_m == Crop.soybean().row_spacing_m
    twin, _, algorithms = ex._setup(larger)
    assert twin.crop == crop
    # the templates follow the wider rows the larger plants make
    def pattern_width(algs):
        return next(a for v, a in algs if v.algorithm == "Pattern").plant_width_m
    assert pattern_width(algorithms) > pattern_width(ex._setup(default)[2])


def test_plant_size_whatif_scales_the_plants_of_each_case(whatif_cases):
    table = plant_size_whatif()
    assert list(table.columns[:2]) == ["plants", "plant_scale"]
    assert table["plant_scale"].tolist() == [1.0, 0.75, 1.25]
    assert [c for _, c in whatif_cases.values()] == [dict(plant_scale=None), dict(plant_scale=0.75),
                                                     dict(plant_scale=1.25)]
    with pytest.raises(ValueError, match="plant_scale"):
        plant_size_whatif({"none": 0.0})
    with pytest.raises(ValueError, match="sizes"):
        plant_size_whatif({})


def test_plant_noise_whatif_runs_the_check_on_quieter_twins(whatif_cases):
    seen = whatif_cases
    table = plant_noise_whatif()
    assert list(table.columns[:5]) == ["case", "plant_dither_m", "plant_rotation_deg", "mirrored_plants",
                                       "vp_noise_deg"]
    first = table.iloc[0]
    assert (first["plant_dither_m"], first["plant_rotation_deg"], first["mirrored_plants"], first["vp_noise_deg"]) == (
        rowlib.twin.PLANT_DITHER_M, rowlib.twin.PLANT_ROTATION_DEG, False, 5.0)
    assert seen["as drawn (default)"] == (rowlib.twin.PLANT_DITHER_M, {})    # the default runs the twin as it is
    # each case's columns say what its sweeps get
    for row, (_, options) in zip(table.itertuples(index=False), seen.values()):
        for name, value in options.items():
            assert getattr(row, name) == value
    assert table["vp_noise_deg"].tolist() == [5.0, 5.0, 5.0, 5.0, 0.0]
    with pytest.raises(ValueError, match="unknown options"):
        plant_noise_whatif({"typo": dict(plant_dither=0.0)})
    with pytest.raises(ValueError, match="cases"):
        plant_noise_whatif({})


@pytest.mark.parametrize("step_m", [0.0, -0.01, float("nan")])
def test_offsets_for_refuses_a_step_that_is_not_positive(step_m):
    with pytest.raises(ValueError, match="step_m"):
        offsets_for(Crop.soybean(), step_m=step_m)


def test_template_width_whatif_narrows_only_the_pattern_templates(whatif_cases, small_cam):
    widths = whatif_template_widths()
    assert widths["as the rows measure (default)"] is None
    factors = [f for f in widths.values() if f is not None]
    assert factors == sorted(factors, reverse=True) and factors[0] < 1.0
    seen = whatif_cases
    template_width_whatif({"default": None, "narrow": 0.5})
    assert seen["default"] == (1.0, dict(variants=None))
    factor, changes = seen["narrow"]
    assert factor == 0.5 and len(changes["variants"]) == len(ex.VARIANTS)
    soy = Crop.soybean()
    for default, narrowed in zip(ex.VARIANTS, changes["variants"]):
        if default.algorithm != "Pattern":
            assert narrowed == default
            continue
        full = make_algorithm(default, small_cam, soy, "flat", row_width_m=0.2)
        assert make_algorithm(narrowed, small_cam, soy, "flat", row_width_m=0.2).plant_width_m == pytest.approx(
            0.5 * full.plant_width_m, abs=1e-12)
    with pytest.raises(ValueError, match="widths"):
        template_width_whatif({})
    for bad in (0.0, -0.5, float("nan")):
        with pytest.raises(ValueError, match="factor"):
            template_width_whatif({"bad": bad})


def test_combined_whatif_joins_the_pivot_and_the_template_width(whatif_cases):
    seen = whatif_cases
    table = combined_whatif()
    assert seen["default"] == (1.0, dict(variants=None))
    beyond_m = whatif_pivots()["0.2 m beyond the centre"]
    joined = {label: c for label, (_, c) in seen.items() if "pivot" in label}
    assert len(joined) == 2 and all(c["yaw_pivot_m"] == beyond_m for c in joined.values())
    for factor, changes in seen.values():
        for default, variant in zip(ex.VARIANTS, changes["variants"] or ex.VARIANTS):
            expected = dict(default.options)
            if default.algorithm == "Pattern" and factor != 1.0:
                expected["plant_width_factor"] = factor
            assert dict(variant.options) == expected
    camera = Camera.paper()
    centre_m = float(camera.image_to_ground(camera.cx, camera.cy, distorted=False)[1])
    assert table["yaw_pivot_m"].iloc[0] == pytest.approx(centre_m) and table["vp_noise_deg"].iloc[0] == 5.0
    assert list(table.columns[:4]) == ["case", "factor", "yaw_pivot_m", "vp_noise_deg"]
    assert table.loc[table["case"].str.startswith("no yaw"), "vp_noise_deg"].tolist() == [0.0]


@pytest.mark.parametrize("argv, name", [(["--only", "width", "--per-offset", "0"], "per_offset"),
                                        (["--only", "plants", "--frames", "1"], "frames")])
def test_sensitivity_command_line_refuses_a_bad_option_before_running(tmp_path, capsys, argv, name):
    assert rowlib.study.sensitivity.main(argv + ["--out", str(tmp_path)]) == 2
    assert f"error: {name} must" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("algorithm", ["Hists", "Hist"])
def test_histogram_variants_take_the_peak_option(algorithm):
    camera, crop = Camera.paper(), Crop.soybean()
    assert make_algorithm(Variant(algorithm, "No Dist."), camera, crop).peak == "fundamental"
    variant = Variant(algorithm, "No Dist.").with_options(peak="maximum")
    assert make_algorithm(variant, camera, crop).peak == "maximum"
