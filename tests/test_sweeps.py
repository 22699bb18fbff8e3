import dataclasses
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
from rowlib import Camera, Crop
from rowlib.study.sweeps import CONDITIONS, VARIANTS, Sweep, Variant, make_algorithm, offsets_for, run_sweeps
from rowlib.twin import TwinConfig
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
    (dict(offsets_m=()), "offsets_m"), (dict(twin=dict(plants="lying")), "plants"),
    (dict(twin=dict(vp_noise_deg=-1.0)), "vp_noise_deg"), (dict(twin=dict(vp_noise_deg=45.0)), "vp_noise_deg"),
    (dict(twin=dict(plant_dither_m=-0.001)), "plant_dither_m"),
    (dict(twin=dict(plant_dither_m=float("nan"))), "plant_dither_m"),
    (dict(twin=dict(plant_rotation_deg=90.0)), "plant_rotation_deg"),
    (dict(twin=dict(plant_rotation_deg=-1.0)), "plant_rotation_deg"),
    (dict(twin=dict(weed_diameter_m=(0.3, 0.1))), "weed_diameter_m"),
    (dict(twin=dict(weed_diameter_m=0.1)), "weed_diameter_m"),
    (dict(twin=dict(weed_cover=0.3)), "belong to the sweep"), (dict(twin=dict(seed=3)), "belong to the sweep"),
    (dict(plant_scale=0.0), "plant_scale"), (dict(plant_scale=2.0), "plant_scale=2.0 makes the maize plants too wide"),
])
def test_sweep_validation(kwargs, match):
    args = dict(crop="maize", condition="weed_5", offsets_m=(0.0,), per_offset=2) | kwargs
    with pytest.raises(ValueError, match=match):
        Sweep(**args)


def test_sweep_refuses_an_unknown_twin_setting():
    with pytest.raises(TypeError, match="plant_dither"):
        Sweep("maize", "weed_5", (0.0,), per_offset=2, twin=dict(plant_dither=0.0))


def test_variant_options_are_sorted_and_labelled():
    v = Variant("Pattern", "20 Lines").with_options(median=0, dilate=5)
    assert v.options == (("dilate", 5), ("median", 0))
    assert v.options_label == "dilate=5,median=0"
    assert Variant("Hist", "No Dist.").options_label == ""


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


def test_the_templates_do_not_follow_the_twins_plant_model():
    # the twin's plant model is one of its settings: the methods of every model are the same,
    # templates of the crop's nominal plant volume (they followed the model once: ground bands for flat plants)
    camera = Camera.paper()
    built = {model: ex.build_algorithms(Sweep("soybean", "weed_5", (0.0,), per_offset=2,
                                              twin=TwinConfig(plants=model)), camera, Crop.soybean())
             for model in rowlib.twin.PLANT_MODELS}
    soy = Crop.soybean()
    for model, pairs in built.items():
        for (v, algo), (_, ref) in zip(pairs, built["flat"]):
            if v.algorithm == "Pattern":
                assert (algo.plant_height_m, algo.plant_width_m) == (soy.plant_height_m, soy.plant_width_m)
                assert np.array_equal(algo.templates, ref.templates), (model, v)
    with pytest.raises(TypeError):
        make_algorithm(Variant("Pattern", "20 Lines"), camera, soy, "flat")     # no way to pass a plant model


def test_methods_see_only_the_camera_the_crop_and_their_options(monkeypatch):
    # a sweep's methods are built before its twin exists: no rendered frame, mask or measured width reaches
    # them; building them with the twin made unusable must still give every variant
    def refuse(*args, **kwargs):
        raise AssertionError("a method's construction reached the twin")

    for name in ("__init__", "render", "row_width_m", "crop_tint"):
        monkeypatch.setattr(rowlib.twin.FieldTwin, name, refuse)
    sweep = Sweep("maize", "weed_5", (0.0,), per_offset=2,
                  variants=VARIANTS + (Variant("Pattern", "All Lines").with_options(plant_size="auto"),))
    built = ex.build_algorithms(sweep, Camera.paper(), sweep.crop_model())
    assert [v for v, _ in built] == list(sweep.variants)
    with pytest.raises(AssertionError, match="reached the twin"):
        ex._setup.__wrapped__(sweep)          # the twin itself is refused: the check above could fail


@pytest.mark.parametrize("variant, match", [
    (Variant("Hist", "Some Dist."), "histogram variant"),
    (Variant("Pattern", "5 Lines"), "pattern variant"),
    (Variant("Hough", "All Lines"), "algorithm"),
])
def test_make_algorithm_rejects_unknown_rows(small_cam, variant, match):
    with pytest.raises(ValueError, match=match):
        make_algorithm(variant, small_cam, Crop.soybean())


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


def test_sweep_groups_share_one_run_and_give_each_group_its_rows(tiny, tiny_rows):
    other = dataclasses.replace(tiny, seed=tiny.seed + 1)
    alone, pair, empty = ex.run_sweep_groups([[tiny], [tiny, other], []], workers=1, cache_dir=None,
                                             progress=False)
    pd.testing.assert_frame_equal(alone, tiny_rows)
    pd.testing.assert_frame_equal(pair, run_sweeps([tiny, other], workers=1, cache_dir=None, progress=False))
    assert len(pair) == 2 * len(tiny_rows) and list(empty.columns) == COLUMNS and empty.empty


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


def test_sweep_lens_reaches_the_twin_and_the_algorithms():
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


def test_sweep_plant_noise_reaches_the_twin():
    default = Sweep("maize", "weed_5", (0.0,), per_offset=2)
    twin = ex._setup(default)[0]
    assert (twin.plant_dither_m, twin.plant_rotation_deg, twin.mirrored_plants) == (
        rowlib.twin.PLANT_DITHER_M, rowlib.twin.PLANT_ROTATION_DEG, False)
    quiet = Sweep("maize", "weed_5", (0.0,), per_offset=2,
                  twin=dict(plant_dither_m=0, plant_rotation_deg=0, mirrored_plants=True))
    assert type(quiet.twin.plant_dither_m) is float and quiet.key(0.0) != default.key(0.0)
    # 0 and 0.0 are one sweep, with one cache key
    same = dataclasses.replace(quiet, twin=dataclasses.replace(quiet.twin, plant_dither_m=0.0, plant_rotation_deg=0.0))
    assert quiet.key(0.0) == same.key(0.0)
    twin = ex._setup(quiet)[0]
    assert (twin.plant_dither_m, twin.plant_rotation_deg, twin.mirrored_plants) == (0.0, 0.0, True)
    # without dither or rotation the plants sit on their sowing lines: the frames differ from the default's
    assert not np.array_equal(twin.render(0.0).mask_crop, ex._setup(default)[0].render(0.0).mask_crop)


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


@pytest.mark.parametrize("step_m", [0.0, -0.01, float("nan")])
def test_offsets_for_refuses_a_step_that_is_not_positive(step_m):
    with pytest.raises(ValueError, match="step_m"):
        offsets_for(Crop.soybean(), step_m=step_m)


@pytest.mark.parametrize("algorithm", ["Hists", "Hist"])
def test_histogram_variants_are_the_papers_words_and_take_our_estimators_as_options(algorithm):
    camera, crop = Camera.paper(), Crop.soybean()
    default = make_algorithm(Variant(algorithm, "No Dist."), camera, crop)
    assert default.peak == "maximum"
    assert (default.average == "plain") if algorithm == "Hists" else (default.window == "image")
    variant = Variant(algorithm, "No Dist.").with_options(peak="fundamental")
    assert make_algorithm(variant, camera, crop).peak == "fundamental"



def test_twin_plant_scale_scales_the_twins_plants_and_not_the_methods():
    base = Sweep("soybean", "weed_5", (0.0,), per_offset=2, variants=(Variant("Pattern", "20 Lines"),))
    big = dataclasses.replace(base, twin_plant_scale=1.3)
    twin, _, algorithms = ex._setup(big)
    soy = Crop.soybean()
    assert twin.crop.plant_width_m == pytest.approx(1.3 * soy.plant_width_m)
    assert twin.crop.plant_height_m == pytest.approx(1.3 * soy.plant_height_m)
    assert algorithms[0][1].plant_width_m == ex._setup(base)[2][0][1].plant_width_m
    assert big.key(0.0) != base.key(0.0)
    with pytest.raises(ValueError, match="twin_plant_scale"):
        dataclasses.replace(base, twin_plant_scale=-1.0)
    with pytest.raises(ValueError, match="twin_plant_scale"):
        dataclasses.replace(base, twin_plant_scale=3.0)     # plants wider than the rows are apart


def test_each_task_follows_the_plant_volume_from_its_own_first_frame():
    # plant_size="auto" is measured as Guidance measures it, a VolumeFollower over the task's frames;
    # a task must not inherit the volume of the task run before it in the same process (the cache
    # and the worker pool run tasks in any order)
    # (without the reset, the frames of offset 0.0 move the volume that offset 0.15 is then read with)
    sweep = Sweep("soybean", "weed_5", (0.0, 0.15), per_offset=4,
                  variants=(Variant("Pattern", "20 Lines").with_options(plant_size="auto"),))
    first = ex.run_task(sweep, 0.15)
    ex.run_task(sweep, 0.0)
    pd.testing.assert_frame_equal(ex.run_task(sweep, 0.15), first)
    _, _, [(_, follower)] = ex._setup(sweep)
    assert follower.size_factor is not None             # it followed the frames
