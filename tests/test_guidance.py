import numpy as np
import pytest

from rowlib import Camera, Crop, segment_lab

from rowlib.twin import FieldTwin
from rowlib.guidance import METHODS, Guidance
from rowlib.measurement import NO_PATTERN, Measurement
from rowlib.multiband import MultiBandHistogram
from rowlib.pattern import PatternMatcher, VolumeFollower
from rowlib.single_histogram import SingleHistogram


@pytest.fixture(scope="module")
def twin(cam, soy):
    return FieldTwin(cam, soy, weed_cover=0.05, seed=2)


@pytest.fixture(scope="module")
def tint(twin):
    return twin.crop_tint()


@pytest.fixture(scope="module")
def frames(twin):
    return {off: twin.render(off, index=0) for off in (-0.1, 0.1)}


def test_method_names():
    assert METHODS == ("pattern", "single", "multiband")


@pytest.mark.parametrize("method, cls", [("pattern", PatternMatcher), ("single", SingleHistogram),
                                         ("multiband", MultiBandHistogram)])
def test_each_method_builds_its_algorithm(cam, soy, method, cls):
    assert type(Guidance(cam, soy, method=method).algorithm) is cls


def test_pattern_defaults_to_20_lines_and_passes_options(cam, soy):
    assert Guidance(cam, soy).algorithm.lines == 20
    g = Guidance(cam, soy, lines=10, median=0, dilate=5)
    assert (g.algorithm.lines, g.algorithm.median, g.algorithm.dilate) == (10, 0, 5)


def test_histogram_methods_take_undistort_and_options(cam, soy):
    g = Guidance(cam, soy, method="multiband", undistort=True, bands=5)
    assert g.algorithm.undistort and g.algorithm.bands == 5
    assert Guidance(cam, soy, method="single", undistort=True).algorithm.undistort


def test_unknown_method_raises_value_error(cam, soy):
    with pytest.raises(ValueError, match="method"):
        Guidance(cam, soy, method="hough")


def test_undistort_with_the_pattern_method_raises_value_error(cam, soy):
    with pytest.raises(ValueError, match="undistort"):
        Guidance(cam, soy, method="pattern", undistort=True)


def test_guidance_names_a_camera_or_crop_of_the_wrong_kind(cam, soy):
    for args, name in (((None, soy), "camera must be a rowlib.Camera, got NoneType"),
                       ((soy, cam), "camera must be a rowlib.Camera, got Crop"),
                       ((cam, "soybean"), "crop must be a rowlib.Crop, got str")):
        with pytest.raises(TypeError, match=name):
            Guidance(*args)


@pytest.mark.parametrize("method", ["single", "multiband"])
def test_histogram_methods_refuse_lines_and_a_non_bool_undistort(cam, soy, method):
    # lines="abc" was dropped in silence, and undistort="False" counted as True
    for lines in ("abc", -5, 20):
        with pytest.raises(ValueError, match=f"lines is for the pattern method: method='{method}'"):
            Guidance(cam, soy, method=method, lines=lines)
    with pytest.raises(TypeError, match="undistort must be True or False, got undistort='False'"):
        Guidance(cam, soy, method=method, undistort="False")
    assert Guidance(cam, soy, method=method, lines=None).options == {"undistort": False}
    assert Guidance(cam, soy).options == {"lines": 20}


def test_read_only_frames_find_the_kernels_compiled(cam, soy):
    # np.asarray of a PIL image is read-only: a numba type of its own, compiled on the first such frame (9 s);
    # in a process of its own, so that no other test has compiled that type before
    pytest.importorskip("numba")
    code = """
import numpy as np
from numba import typeof
from rowlib import Camera, Crop, Guidance, _kernels
g = Guidance(Camera.paper(), Crop.soybean(), target_ab=(-40.0, 40.0))
frame = np.zeros((240, 320, 3), np.uint8)
frame.flags.writeable = False
compiled = [sig[0] for sig in _kernels.window_measure.signatures]
bits = [sig[2] for sig in _kernels.window_measure.signatures]
print(typeof(frame) in compiled, typeof(np.zeros((240, 320, 3), np.uint8)) in compiled, typeof(g._fast._bits) in bits)
"""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert done.stdout.split() == ["True", "True", "True"], done.stderr


@pytest.mark.parametrize("radius_ab", [(0.0, 40.0), (14.0,)])
def test_bad_segmentation_parameters_raise_at_construction(cam, soy, radius_ab):
    with pytest.raises(ValueError, match="radius_ab"):
        Guidance(cam, soy, radius_ab=radius_ab)


def test_target_tint_may_be_an_array(cam, soy, frames, tint):
    as_tuple = Guidance(cam, soy, target_ab=tint)
    as_array = Guidance(cam, soy, target_ab=np.array(tint))
    rgb = frames[0.1].rgb
    assert as_array.measure(rgb) == as_tuple.measure(rgb)


@pytest.mark.parametrize("offset_m", [-0.1, 0.1])
def test_measure_on_twin_frames_is_close_to_the_truth(cam, soy, twin, frames, tint, offset_m):
    # a precision claim, so over several frames: one frame's plants can pull a reading 30 mm away
    guidance = Guidance(cam, soy, target_ab=tint)
    m = guidance.measure(frames[offset_m].rgb)
    assert isinstance(m, Measurement)
    assert 0.2 < m.confidence <= 1.0
    errors_m = [guidance.measure(twin.render(offset_m, index=i).rgb).offset_m - offset_m for i in range(8)]
    assert np.mean(np.abs(errors_m)) < 0.02


@pytest.mark.parametrize("engine", ["auto", "reference"])
@pytest.mark.parametrize("method", METHODS)
def test_measure_is_segmentation_then_algorithm(cam, soy, frames, tint, method, engine):
    g = Guidance(cam, soy, method=method, target_ab=tint, radius_ab=(20.0, 50.0), engine=engine)
    rgb = frames[-0.1].rgb
    mask = segment_lab(rgb, target_ab=tint, radius_ab=(20.0, 50.0))
    np.testing.assert_array_equal(g.segment(rgb), mask)
    assert g.measure(rgb) == g.algorithm.measure(mask)


@pytest.mark.parametrize("engine", ["auto", "reference"])
def test_measure_without_a_target_tint_takes_it_from_the_frame(cam, soy, frames, engine):
    m = Guidance(cam, soy, engine=engine).measure(frames[0.1].rgb)
    assert m.offset_m == pytest.approx(0.1, abs=0.02)


@pytest.mark.parametrize("engine", ["auto", "reference"])
@pytest.mark.parametrize("target_ab", [None, (-40.0, 40.0)], ids=["tint from frame", "given tint"])
def test_black_frame_gives_no_pattern(cam, soy, target_ab, engine):
    g = Guidance(cam, soy, target_ab=target_ab, engine=engine)
    assert g.measure(np.zeros((240, 320, 3), np.uint8)) == NO_PATTERN


@pytest.mark.parametrize("shape", [(120, 160, 3), (240, 320), (240, 320, 4)])
def test_rgb_of_the_wrong_shape_raises_value_error(cam, soy, shape):
    with pytest.raises(ValueError, match="rgb"):
        Guidance(cam, soy, target_ab=(-40.0, 40.0)).measure(np.zeros(shape, np.uint8))


def test_rgb_must_be_uint8(cam, soy):
    with pytest.raises(TypeError, match="rgb"):
        Guidance(cam, soy, target_ab=(-40.0, 40.0)).measure(np.zeros((240, 320, 3), float))


# ---------------------------------------------------------------------- engines
def test_engine_auto_is_numba_where_installed(cam, soy):
    from rowlib import _kernels
    g = Guidance(cam, soy, target_ab=(-40.0, 40.0))
    assert g.engine == ("numba" if _kernels.HAVE_NUMBA else "numpy")
    assert g.reference.engine == "reference" and g.reference.algorithm is g.algorithm
    ref = Guidance(cam, soy, engine="reference")
    assert ref.reference is ref


@pytest.mark.parametrize("engine", ["cuda", "Numba", "", None])
def test_unknown_engine_is_refused_by_name(cam, soy, engine):
    with pytest.raises(ValueError, match=f"engine must be one of .*got engine={engine!r}"):
        Guidance(cam, soy, engine=engine)


def test_without_numba_auto_falls_back_to_numpy(cam, soy, frames, tint, monkeypatch):
    from rowlib import _kernels
    monkeypatch.setattr(_kernels, "HAVE_NUMBA", False)
    g = Guidance(cam, soy, target_ab=tint)
    assert g.engine == "numpy"
    rgb = frames[0.1].rgb
    assert g.measure(rgb) == Guidance(cam, soy, target_ab=tint, engine="reference").measure(rgb)
    auto = Guidance(cam, soy)
    assert auto.engine == "numpy" and auto.measure(rgb) == Guidance(
        cam, soy, target_ab=auto.tint_ab, engine="reference").measure(rgb)
    with pytest.raises(ValueError, match="numba.*not installed"):
        Guidance(cam, soy, engine="numba")


def test_reference_takes_the_whole_frames_tint_every_frame(cam, soy, frames):
    from rowlib import target_tint
    g = Guidance(cam, soy, engine="reference")
    for frame in frames.values():
        m = g.measure(frame.rgb)
        assert g.tint_ab == target_tint(frame.rgb)
        assert m == Guidance(cam, soy, target_ab=g.tint_ab, engine="reference").measure(frame.rgb)


def test_options_rebuild_the_same_configuration(cam, soy):
    g = Guidance(cam, soy, method="multiband", undistort=True, bands=5)
    assert g.options == dict(undistort=True, bands=5)
    again = Guidance(cam, soy, method=g.method, **g.options)
    assert again.algorithm.undistort and again.algorithm.bands == 5
    assert Guidance(cam, soy, lines=10, median=3).options == dict(lines=10, median=3)


@pytest.mark.parametrize("engine", ["auto", "numpy", "reference"])
def test_automatic_plant_size_follows_the_volume_over_the_frames_and_reset_forgets_it(cam, soy, frames, tint, engine):
    # Guidance measures plant_size="auto" as a VolumeFollower over the frames it is given, engine by engine
    g = Guidance(cam, soy, target_ab=tint, plant_size="auto", engine=engine)
    follower = VolumeFollower(PatternMatcher(cam, soy, lines=20, plant_size="auto"))
    sequence = [frames[k].rgb for k in sorted(frames)] * 2
    got = [g.measure(rgb) for rgb in sequence]
    assert got == [follower.measure(segment_lab(rgb, target_ab=tint)) for rgb in sequence]
    # ... which is not the per-frame choice on these frames (so the check above can fail)
    assert got != [g.algorithm.measure(segment_lab(rgb, target_ab=tint)) for rgb in sequence]
    g.reset()
    follower.reset()
    assert [g.measure(rgb) for rgb in sequence[::-1]] == [follower.measure(segment_lab(rgb, target_ab=tint))
                                                          for rgb in sequence[::-1]]


@pytest.fixture(scope="module")
def large_soybean_frames(cam, soy):
    # soybean plants 1.5 times the crop's (height and width): rows that fill most of the ground
    big = Crop("soybean", soy.row_spacing_m, soy.plant_spacing_m, 1.5 * soy.plant_height_m, 1.5 * soy.plant_width_m)
    twin = FieldTwin(cam, big, weed_cover=0.05, seed=0)
    offsets = np.arange(-0.18, 0.19, 0.06)
    return twin.crop_tint(), [(float(o), [twin.render(float(o), index=i).rgb for i in range(4)]) for o in offsets]


def _errors_and_confidences(g, sets, spacing_m):
    errors, conf = [], []
    for offset_m, rgbs in sets:
        g.reset()
        for rgb in rgbs:
            m = g.measure(rgb)
            errors.append(abs((m.offset_m - offset_m + spacing_m / 2) % spacing_m - spacing_m / 2))
            conf.append(m.confidence)
    return np.array(errors), np.array(conf)


def test_automatic_plant_size_on_plants_larger_than_nominal_is_no_worse_than_the_nominal_template(
        cam, soy, large_soybean_frames):
    # before: the volume of the best score was the largest, nearly all plant, so that every frame's confidence
    # fell below the pattern method's threshold (0.15) and its error above the nominal template's
    tint, sets = large_soybean_frames
    nominal = _errors_and_confidences(Guidance(cam, soy, target_ab=tint), sets, soy.row_spacing_m)
    auto = _errors_and_confidences(Guidance(cam, soy, target_ab=tint, plant_size="auto"), sets, soy.row_spacing_m)
    assert auto[0].mean() <= nominal[0].mean()
    assert np.mean(auto[1] >= 0.15) >= 0.5


@pytest.mark.parametrize("lines", [20, None])
def test_automatic_plant_size_on_large_plants_is_the_same_on_every_engine(cam, soy, large_soybean_frames, lines):
    tint, sets = large_soybean_frames
    rgbs = [rgb for _, frames in sets[:3] for rgb in frames]
    results = {engine: [g.measure(rgb) for rgb in rgbs]
               for engine in ("reference", "numpy", "numba")
               for g in [Guidance(cam, soy, lines=lines, target_ab=tint, plant_size="auto", engine=engine)]}
    assert results["numpy"] == results["reference"] == results["numba"]
