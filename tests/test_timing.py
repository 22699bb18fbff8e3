"""rowlib.study.timing: the helpers and tables work; no timing assertions (times are not tested)."""

import math
import time

import numpy as np
import pytest

from rowlib import Camera, Crop
from rowlib.guidance import resolve_engine
from rowlib.study.paper import ALGORITHM_ORDER
from rowlib.study.timing import (
    OPS, VARIANT_GUIDANCE, FrameTiming, bench_table, compare_per_frame, exact_on, exactness_table, flop_per_frame,
    machine_description, time_per_frame, timing_table,
)


def test_time_per_frame_calls_warmup_then_every_frame_repeats_times():
    calls = []
    t = time_per_frame(calls.append, [1, 2, 3], warmup=2, repeats=2)
    assert calls == [1, 2] + [1, 2, 3] * 2
    assert isinstance(t, FrameTiming) and t.n == 6
    assert t.q05_s <= t.q25_s <= t.median_s <= t.q75_s <= t.q95_s
    assert FrameTiming.from_samples([1.0, 2.0, 6.0]).mean_s == 3.0


def test_compare_per_frame_alternates_passes():
    log = []
    fast = lambda f: log.append(("fast", f))        # noqa: E731
    ref = lambda f: log.append(("ref", f))          # noqa: E731
    tf, tr = compare_per_frame(fast, ref, ["a", "b"], warmup=0, repeats=2)
    # each pass opens with a call on the last frame, timed apart (cold_s), then times every frame
    assert log == [("fast", "b"), ("fast", "a"), ("fast", "b"), ("ref", "b"), ("ref", "a"), ("ref", "b"),
                   ("ref", "b"), ("ref", "a"), ("ref", "b"), ("fast", "b"), ("fast", "a"), ("fast", "b")]
    assert tf.n == tr.n == 4


def test_the_call_opening_a_pass_is_timed_apart(monkeypatch):
    # a simulated clock: every call costs 1 ms, and 20 ms more right after the other implementation ran
    state = {"now": 0.0, "last": None}
    monkeypatch.setattr(time, "perf_counter", lambda: state["now"])

    def make(name, cold_s):
        def fn(frame):
            state["now"] += 0.001 + (cold_s if state["last"] != name else 0.0)
            state["last"] = name
        return fn

    tf, tr = compare_per_frame(make("fast", 0.02), make("ref", 0.0), ["a", "b", "c"], warmup=0, repeats=4)
    assert tf.cold_s == pytest.approx(0.021) and tr.cold_s == pytest.approx(0.001)
    # the slow call is not in the pass: every timed call took 1 ms
    assert tf.pass_median_s == pytest.approx(0.001) and tf.q95_s == pytest.approx(0.001) and tf.n == 12
    assert np.isnan(time_per_frame(len, ["x"], warmup=0, repeats=1).cold_s)


def test_the_processor_time_leaves_out_the_waits_for_a_core(monkeypatch):
    # simulated clocks: each fast call runs 1 ms and, another program holding the core, waits 4 ms more
    state = {"wall": 0.0, "cpu": 0.0}
    monkeypatch.setattr(time, "perf_counter", lambda: state["wall"])
    monkeypatch.setattr(time, "process_time", lambda: state["cpu"])

    def make(run_s, wait_s):
        def fn(frame):
            state["cpu"] += run_s
            state["wall"] += run_s + wait_s
        return fn

    tf, tr = compare_per_frame(make(0.001, 0.004), make(0.002, 0.0), ["a", "b", "c"], warmup=0, repeats=4)
    assert tf.pass_median_s == pytest.approx(0.005) and tf.pass_cpu_s == pytest.approx(0.001)
    assert tr.pass_median_s == pytest.approx(0.002) and tr.pass_cpu_s == pytest.approx(0.002)
    assert np.isnan(time_per_frame(len, ["x"], warmup=0, repeats=1).pass_cpu_s)


@pytest.mark.parametrize("kwargs, match", [(dict(warmup=-1), "warmup"), (dict(repeats=0), "repeats"),
                                           (dict(repeats=True), "repeats")])
def test_timing_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        time_per_frame(len, ["x"], **kwargs)
    with pytest.raises(ValueError, match="frames"):
        time_per_frame(len, [])


def test_machine_description_names_cpu_and_cores():
    info = machine_description()
    assert info["cpu"] and info["platform"] and info["logical_cores"] >= 1
    assert {"usable_cores", "load_1min", "opencv_threads", "numpy", "opencv"} <= set(info)


def test_variant_table_is_the_papers_order():
    assert list(VARIANT_GUIDANCE) == ALGORITHM_ORDER


def test_flop_counts_follow_the_convention():
    cam, crop = Camera.paper(), Crop.maize()
    counts = {v: flop_per_frame(v, cam, crop) for v in VARIANT_GUIDANCE}
    px = 240 * 320
    for c in counts.values():
        assert c["total"] == c["segmentation"] + c["measurement"] > 0
    # whole-frame methods segment every pixel; the lines variants only the windows (20 x 9 rows, 10 x 9 rows)
    assert counts[("Hists", "With Dist.")]["segmented_px"] == px
    assert counts[("Pattern", "20 Lines")]["segmented_px"] == 20 * 9 * 320
    assert counts[("Pattern", "10 Lines")]["segmented_px"] == 10 * 9 * 320
    assert counts[("Pattern", "20 Lines")]["segmentation"] == OPS["segment_px"] * 20 * 9 * 320
    # undistortion adds its per-pixel cost; the XNOR count is 2 per pixel per template
    for algo in ("Hists", "Hist"):
        diff = counts[(algo, "No Dist.")]["measurement"] - counts[(algo, "With Dist.")]["measurement"]
        assert diff == OPS["undistort_px"] * px
    from rowlib.pattern import template_offsets
    n_t = template_offsets(crop.row_spacing_m).size
    assert counts[("Pattern", "All Lines")]["measurement"] == 2 * px * n_t + 2 * n_t + OPS["parabola"]
    ordered = [counts[("Pattern", v)]["total"] for v in ("All Lines", "20 Lines", "10 Lines")]
    assert ordered == sorted(ordered, reverse=True)


def test_flop_grow_with_the_image():
    crop = Crop.soybean()
    small = flop_per_frame(("Pattern", "20 Lines"), Camera.paper(), crop)
    large = flop_per_frame(("Pattern", "20 Lines"), Camera.paper().resized((480, 640)), crop)
    assert large["total"] > 1.9 * small["total"]
    with pytest.raises(ValueError, match="variant"):
        flop_per_frame(("Pattern", "5 Lines"), Camera.paper(), crop)


@pytest.mark.parametrize("tint", ["fixed", "auto"])
def test_timing_table_shape_and_exactness(tint):
    table = timing_table(sizes=[(120, 160)], variants=[("Pattern", "10 Lines"), ("Hist", "No Dist.")],
                         n_frames=2, warmup=0, repeats=1, tint=tint)
    assert len(table) == 4
    assert set(table.implementation) == {"reference", "fast"} and set(table.tint) == {tint}
    assert table.exact.all() and (table["n"] == 2).all()
    assert set(table["size"]) == {"120x160"}
    assert np.isfinite(table[["median_ms", "q25_ms", "q75_ms", "mean_ms", "flop"]].to_numpy(float)).all()
    with pytest.raises(ValueError, match="tint"):
        timing_table(sizes=[(120, 160)], tint="crop")


def test_bench_table_columns():
    table = bench_table(size=(120, 160), variants=[("Pattern", "20 Lines")], n_frames=2, warmup=0, repeats=1)
    assert list(table.columns) == ["tint", "algorithm", "variant", "engine", "fast_us", "fast_q25_us",
                                   "fast_q75_us", "fast_mean_us", "fast_cold_us", "fast_cpu_us", "reference_us",
                                   "speedup",
                                   "tints", "exact", "n"]
    assert list(table.tint) == ["fixed", "auto"]
    assert table.exact.all() and (table.speedup > 0).all() and (table.tints >= 1).all()
    assert (table.engine == resolve_engine("auto")).all()
    numpy_engine = bench_table(size=(120, 160), variants=[("Pattern", "20 Lines")], tints=["auto"], n_frames=2,
                               warmup=0, repeats=1, engine="numpy")
    assert list(numpy_engine.engine) == ["numpy"] and numpy_engine.exact.all()


def test_exact_on_catches_a_fast_path_that_differs(monkeypatch):
    from rowlib import Crop
    from rowlib.guidance import Guidance
    from rowlib.measurement import Measurement
    from rowlib.study.timing import timing_frames
    cam = Camera.paper().resized((120, 160))
    frames, tint = timing_frames(cam, Crop.maize(), n_frames=2)
    for target_ab in (tint, None):
        g = Guidance(cam, Crop.maize(), target_ab=target_ab)
        exact, tints = exact_on(g, frames)
        assert exact and len(tints) == 2 and g.tint_ab == (None if target_ab is None else tuple(tint))
        real = g._fast.measure
        monkeypatch.setattr(g._fast, "measure", lambda rgb: Measurement(real(rgb).offset_m + 1e-12, 0.5))
        assert not exact_on(g, frames)[0]


def test_exactness_table_checks_every_engine_installed():
    from rowlib import _kernels
    table = exactness_table(size=(120, 160), variants=[("Pattern", "20 Lines"), ("Hist", "With Dist.")], n_frames=2)
    engines = ["numba", "numpy"] if _kernels.HAVE_NUMBA else ["numpy"]
    assert len(table) == 2 * 2 * len(engines) and sorted(set(table.engine)) == engines
    assert table.exact.all() and (table.frames == 2).all() and (table.tints >= 1).all()


def test_pass_median_counts_work_done_every_few_frames_at_its_share():
    # a pass of four frames with one slow frame (the tint's estimate): single calls hide it, passes do not
    samples = [1.0, 1.0, 1.0, 5.0] * 3 + [1.0, 1.0, 1.0, 9.0]
    t = FrameTiming.from_samples(samples, per_pass=4)
    assert t.median_s == 1.0 and t.pass_median_s == 2.0 and t.mean_s == pytest.approx(2.25)
    assert math.isnan(FrameTiming.from_samples(samples).pass_median_s)
    with pytest.raises(ValueError, match="per_pass"):
        FrameTiming.from_samples(samples, per_pass=3)
