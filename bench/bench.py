"""``make bench``: microseconds per frame of the whole pipeline, Guidance's fast path against the reference.

For Guidance with the pattern method at 20 lines and all lines, and for both
histogram methods, at 240x320 and 480x640, times ``measure(rgb)`` (RGB frame
in, Measurement out, segmentation included) of :class:`rowlib.guidance.Guidance`
on its default, fast path and of ``Guidance(..., engine="reference")``, the
straightforward implementation, in alternating passes over the same twin
frames in the same run, and prints the time per frame (the median over passes
of a pass's mean: work done every few frames, as the automatic tint's
estimate, counts at its share), the spread of single calls, the mean, the
call that opens each pass (``fast_cold_us``: right after the reference's pass,
with the caches full of its data, timed apart from the pass), the fast path's
processor time per frame (``fast_cpu_us``: the wall-clock time leaves in the
time the process waited for a core while another program ran, the processor
time leaves it out) and the ratio, with the machine they ran on. Both with the
automatic tint (the default: the reference takes every frame's tint anew, the
fast path follows it) and with the twin's crop tint fixed. Then every fast engine installed
(numba, numpy) is checked to give, on every frame, exactly the reference's
measurement with the tint it used; a mismatch is an error (exit status 1).
The timing targets are reported, never asserted, on the wall-clock time; a
target's line says when that time is well over the processor time (the machine
was busy). The machine is shared and noisy: run it twice, and compare ratios.

Then the default path as a user meets it, ``Guidance(camera, crop).measure``
(pattern method, 20 lines, automatic tint) and the same with a fixed tint, at
240x320 on three streams: a twin drive video of maize and one of soybean
(``FieldTwin(...).drive``, consecutive frames of one field) and a folder of
unrelated photographs (the CRBD images of ``--photos``, resized to 320x240 in
memory; where there is no such folder, twin stills of random unrelated fields,
crops, weeds, light and offsets). Each stream and tint is timed against the
reference in alternating passes, as above, and checked exact frame by frame;
``auto_over_fixed`` is the automatic tint's time over the fixed tint's, and
``first_pass_us`` the time per frame of one pass over the stream with no
table cached yet (the tables that the automatic tint moves to are built then,
about 10 ms each: on a long drive that is most of the time). With
``--baseline DIR`` (another checkout's repo root, e.g. ``git worktree add
/tmp/base main``) the default path of that checkout and of this one are timed
on the same frames in alternating child processes, and ``baseline_over_this``
is their ratio (more than 1: this checkout is faster), of the wall-clock time
and (``cpu_baseline_over_this``) of the processor time, the steadier one on a
busy machine.

    python bench/bench.py            # full run (about two minutes)
    python bench/bench.py --smoke    # CI: a few frames, to check that it runs and is exact
    python bench/bench.py --size 240x320 --baseline /tmp/base   # this checkout against another
    python bench/bench.py --stages   # where a default-path frame's time goes (numba engine)

``--stages`` times, on each stream, the pieces of a default-path frame (the
best of several passes each, the floor the code reaches on this machine): the
compiled kernel alone (``kernel``), the table look-up of the analysed rows'
windows alone (``lookup``, :func:`rowlib._kernels.segment_rgb` on those frame
rows), the rest of the kernel (``filter_score``: median, dilation, packing,
XOR popcount, offset), the Python around it (``python``: fixed-tint measure
minus kernel), the automatic tint's estimate (``estimate``, once every
``ESTIMATE_EVERY`` frames) and its cost per frame in the pipeline
(``auto_extra``: automatic minus fixed tint).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from rowlib import Camera, Crop, _colour_table
from rowlib.guidance import ENGINES, Guidance, resolve_engine
from rowlib.sources import MIN_SIZE_PX
from rowlib._args import existing_folder, int_at_least, output_file
from rowlib.study.crbd import CrbdError, resolve_crbd_dir
from rowlib.study.results import atomic_write
from rowlib.study.timing import TINTS, bench_table, compare_per_frame, exact_on, machine_description
from rowlib.study.timing import exactness_table
from rowlib.twin import FieldTwin

#: Targets (time per frame, median over passes): (size, tint, algorithm, variant) -> (max fast us, min speedup or None).
TARGETS = {
    ("240x320", "auto", "Pattern", "20 Lines"): (150.0, None),
    ("480x640", "auto", "Pattern", "20 Lines"): (400.0, None),
    ("240x320", "fixed", "Pattern", "20 Lines"): (150.0, 15.0),
    ("240x320", "fixed", "Pattern", "All Lines"): (1500.0, None),
}
#: A target's line says the machine was busy when its wall-clock time exceeds the processor time by this share.
WAIT_NOTE = 0.25
#: The default path's goal on every stream, automatic tint (issue 29: toward 60 us at 240x320).
STREAM_TARGET_US = 60.0
#: The streams' frame size (H, W).
STREAM_SIZE = (240, 320)

# The default path timed in a child process (``--baseline``): only the public API that every checkout
# has (Camera, Crop, Guidance), on frames written by the parent; prints one JSON object.
_CHILD = r"""
import json, sys, time
import numpy as np
from rowlib import Camera, Crop, _colour_table
from rowlib.guidance import Guidance
data = np.load(sys.argv[1])
spec = json.loads(open(sys.argv[2]).read())
camera = Camera.paper().resized(tuple(spec["size"]))
out = {}
for name, crop_name, tint in spec["streams"]:
    frames = list(data[name])
    crop = getattr(Crop, crop_name)()
    for mode in ("auto", "fixed"):
        g = Guidance(camera, crop, target_ab=None if mode == "auto" else tuple(tint))
        for f in frames[:spec["warmup"]]:
            g.measure(f)
        passes = []
        for _ in range(spec["repeats"]):
            t0, c0 = time.perf_counter(), time.process_time()
            for f in frames:
                g.measure(f)
            passes.append(((time.perf_counter() - t0) / len(frames), (time.process_time() - c0) / len(frames)))
        out[name + "/" + mode] = passes
print(json.dumps(out))
"""


def _size(text):
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"sizes must look like 240x320, got {text!r}") from None
    if h < MIN_SIZE_PX[0] or w < MIN_SIZE_PX[1]:
        raise argparse.ArgumentTypeError(f"sizes must be at least {MIN_SIZE_PX[0]}x{MIN_SIZE_PX[1]}, got {text!r}")
    return h, w


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="a few frames only, no meaningful numbers (CI)")
    parser.add_argument("--size", default="240x320,480x640",
                        help="image sizes HxW, comma-separated (default 240x320,480x640)")
    parser.add_argument("--tint", default=",".join(TINTS),
                        help=f"tints, comma-separated, of {', '.join(TINTS)} (default both)")
    parser.add_argument("--frames", type=int_at_least(1), default=16, help="distinct twin frames (default 16)")
    parser.add_argument("--repeats", type=int_at_least(1), default=20, help="timed passes over the frames (default 20)")
    parser.add_argument("--threads", type=int_at_least(1), default=None,
                        help="OpenCV threads for both implementations (default: OpenCV's own choice)")
    fast_engines = tuple(e for e in ENGINES if e != "reference")
    parser.add_argument("--engine", default="auto", choices=fast_engines,
                        help="the fast path's engine (default: auto, numba where it is installed)")
    parser.add_argument("--csv", default=None, help="also write the table to this CSV file")
    parser.add_argument("--photos", type=existing_folder, default=None,
                        help="folder of the unrelated photographs (default: the CRBD images of "
                             "rowlib.study.crbd.resolve_crbd_dir; twin stills where there are none)")
    parser.add_argument("--video-frames", type=int_at_least(1), default=60,
                        help="frames of each twin drive video (default 60)")
    parser.add_argument("--baseline", default=None,
                        help="repo root of another checkout: time its default path against this one's")
    parser.add_argument("--baseline-rounds", type=int_at_least(1), default=6,
                        help="alternating child processes per checkout with --baseline (default 6)")
    parser.add_argument("--stages", action="store_true",
                        help="only where a default-path frame's time goes, stage by stage (numba engine)")
    args = parser.parse_args(argv)
    if args.csv is not None:
        try:    # before the bench, not after it
            output_file(args.csv, "--csv")
        except ValueError as err:
            parser.error(str(err))
    if args.stages:
        return stages(stream_frames(n_video=args.video_frames, photos=args.photos, n_photos=3 if args.smoke else None),
                      batches=3 if args.smoke else 15)
    if args.baseline is not None and not (Path(args.baseline) / "rowlib" / "guidance.py").is_file():
        parser.error(f"--baseline must be a repo root holding rowlib/guidance.py, got {args.baseline!r}")
    try:
        sizes = [_size(part) for part in args.size.split(",")]
    except argparse.ArgumentTypeError as err:
        parser.error(str(err))
    tints = tuple(args.tint.split(","))
    if not set(tints) <= set(TINTS):
        parser.error(f"--tint must name some of {', '.join(TINTS)}, got {args.tint!r}")
    try:
        resolve_engine(args.engine)
    except ValueError as err:
        parser.error(str(err))
    n_frames, warmup, repeats = (3, 1, 1) if args.smoke else (args.frames, 10, args.repeats)
    if args.threads is not None:
        cv2.setNumThreads(args.threads)

    info = machine_description()
    print(f"machine: {info['cpu']}, {info['logical_cores']} logical cores ({info['usable_cores']} usable), "
          f"{info['platform']}, python {info['python']}, numpy {info['numpy']}, opencv {info['opencv']} "
          f"({info['opencv_threads']} threads), load {info['load_1min']}")
    print(f"{n_frames} frames x {repeats} passes, warm-up {warmup}"
          + (" [smoke: numbers not meaningful]" if args.smoke else ""))
    t0 = time.perf_counter()
    parts = []
    for h, w in sizes:
        if args.baseline is not None:
            break                       # --baseline: the default path's comparison only
        table = bench_table(size=(h, w), tints=tints, n_frames=n_frames, warmup=warmup, repeats=repeats,
                            engine=args.engine)
        table.insert(0, "size", f"{h}x{w}")
        parts.append(table)
    streams = stream_frames(n_video=3 if args.smoke else args.video_frames, photos=args.photos,
                            n_photos=3 if args.smoke else None)
    if args.baseline is not None:
        return compare_baseline(streams, args.baseline, rounds=1 if args.smoke else args.baseline_rounds,
                                warmup=warmup, repeats=max(repeats // 4, 1))
    table = pd.concat(parts, ignore_index=True)
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    print(f"({time.perf_counter() - t0:.1f} s, load {machine_description()['load_1min']} at the end)")
    if not args.smoke:
        for (size, tint, algo, variant), (max_us, min_ratio) in TARGETS.items():
            sel = table[(table["size"] == size) & (table.tint == tint) & (table.algorithm == algo)
                        & (table.variant == variant)]
            if sel.empty:
                continue
            row = sel.iloc[0]
            ok = row.fast_us <= max_us and (min_ratio is None or row.speedup >= min_ratio)
            goal = f"<= {max_us:.0f} us" + (f", >= {min_ratio:.0f}x" if min_ratio else "")
            # the verdict is on the wall-clock time; the processor time says whether the process waited for a core
            waited = row.fast_us / row.fast_cpu_us - 1
            busy = (f"; the wall-clock time is {waited:.0%} over it: the process waited for a core while another "
                    "program ran, run again on a quiet machine") if waited > WAIT_NOTE else ""
            print(f"target {size} {tint} tint {algo} {variant}: {goal}: {'met' if ok else 'MISSED'} "
                  f"({row.fast_us:.0f} us, {row.speedup:.1f}x; processor time {row.fast_cpu_us:.0f} us{busy})")
    default = default_path_table(streams, warmup=warmup, repeats=max(repeats // 2, 1), engine=args.engine)
    print("the default path, Guidance(camera, crop).measure at 240x320 (20 lines), on three streams:")
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(default.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    if not args.smoke:
        for row in default[default.tint == "auto"].itertuples():
            print(f"target {row.stream} auto tint: <= {STREAM_TARGET_US:.0f} us: "
                  f"{'met' if row.fast_us <= STREAM_TARGET_US else 'MISSED'} ({row.fast_us:.0f} us, "
                  f"processor time {row.fast_cpu_us:.0f} us)")
    if args.csv:
        atomic_write(args.csv, lambda p: table.to_csv(p, index=False))
    checks = []
    for h, w in sizes:
        check = exactness_table(size=(h, w), tints=tints, n_frames=n_frames)
        check.insert(0, "size", f"{h}x{w}")
        checks.append(check)
    check = pd.concat(checks, ignore_index=True)
    summary = check.groupby(["size", "tint", "engine"], sort=False).agg(
        variants=("exact", "size"), exact=("exact", "sum"), frames=("frames", "first"), tints=("tints", "max"))
    print("every engine against the reference, frame by frame (exact: variants exact on every frame):")
    print(summary.reset_index().to_string(index=False))
    if not (table.exact.all() and check.exact.all() and default.exact.all()):
        print("ERROR: a fast engine differs from the reference on some frame", file=sys.stderr)
        print(check[~check.exact].to_string(index=False), file=sys.stderr)
        return 1
    return 0


def stream_frames(*, n_video: int, photos=None, n_photos=None, seed: int = 0) -> list:
    """The default path's streams at :data:`STREAM_SIZE`: ``[(name, crop name, frames, fixed tint)]``.

    Two twin drive videos (maize and soybean, ``n_video`` consecutive frames at
    30 frames per second, the rows swaying by a few centimetres) and the
    unrelated photographs: the images of ``photos`` (else CRBD's, where it is
    found) resized to 320x240, or, without any, twin stills of random unrelated
    settings. The fixed tint of a stream is its twin's crop tint (the maize
    twin's for the photographs: one tint a user picked once).
    """
    h, w = STREAM_SIZE
    camera = Camera.paper().resized(STREAM_SIZE)
    out = []
    tints = {}
    for crop_name in ("maize", "soybean"):
        twin = FieldTwin(camera, getattr(Crop, crop_name)(), seed=seed)
        drive = twin.drive(lambda t: 0.04 * np.sin(1.3 * t), 1.5, 30.0, n_video / 30.0)
        tints[crop_name] = tuple(float(v) for v in twin.crop_tint())
        out.append((f"video {crop_name}", crop_name, list(drive.frames), tints[crop_name]))
    paths = []
    try:
        folder = Path(photos) if photos is not None else resolve_crbd_dir() / "Images"
        paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
    except (OSError, CrbdError):
        if photos is not None:
            raise
    frames = []
    for p in paths[:n_photos]:
        bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if bgr is not None:
            frames.append(np.ascontiguousarray(cv2.resize(bgr, (w, h), interpolation=cv2.INTER_AREA)[..., ::-1]))
    name = "photos crbd"
    if not frames:                      # no photographs here: twin stills of unrelated fields
        rng = np.random.default_rng(seed)
        name = "photos twin"
        for i in range(n_photos or 56):
            crop = Crop.maize() if i % 2 == 0 else Crop.soybean()
            twin = FieldTwin(camera, crop, weed_cover=float(rng.uniform(0, 0.4)),
                             missing=float(rng.uniform(0, 0.3)), seed=int(rng.integers(1 << 30)))
            frames.append(twin.render(float(rng.uniform(-0.3, 0.3)) * crop.row_spacing_m, index=i).rgb)
    out.append((name, "maize", frames, tints["maize"]))
    return out


def default_path_table(streams, *, warmup: int, repeats: int, engine: str = "auto") -> pd.DataFrame:
    """The default path per stream and tint, against the reference in alternating passes, and exact.

    Columns: ``stream``, ``tint``, ``frames``, ``fast_us`` (median over passes of a pass's mean, the tint
    estimate and table switches at their share), ``fast_cpu_us``, ``reference_us``, ``speedup``
    (reference / fast), ``auto_over_fixed`` (the automatic tint's ``fast_us`` over the fixed tint's),
    ``first_pass_us`` (the stream's frames once, in order, with no table cached in the process: what a
    run over the stream pays, every segmentation table its tints need built once; with a fixed tint the
    construction builds it, untimed), ``first_pass_tints`` (the tints of that pass) and ``exact``
    (:func:`rowlib.study.timing.exact_on`).
    """
    camera = Camera.paper().resized(STREAM_SIZE)
    rows = []
    for name, crop_name, frames, tint in streams:
        crop = getattr(Crop, crop_name)()
        for mode in ("auto", "fixed"):
            target_ab = None if mode == "auto" else tint
            _colour_table.clear_tables()       # no table of an earlier stream or pass
            fast = Guidance(camera, crop, target_ab=target_ab, engine=engine)
            used = set()
            t0 = time.perf_counter()
            for f in frames:
                fast.measure(f)
                used.add(fast.tint_ab)
            first_pass = (time.perf_counter() - t0) / len(frames)
            exact, _ = exact_on(fast, frames)
            ref = Guidance(camera, crop, target_ab=target_ab, engine="reference")
            t_fast, t_ref = compare_per_frame(fast.measure, ref.measure, frames, warmup=warmup, repeats=repeats)
            rows.append(dict(stream=name, tint=mode, frames=len(frames), fast_us=t_fast.pass_median_s * 1e6,
                             fast_cpu_us=t_fast.pass_cpu_s * 1e6, reference_us=t_ref.pass_median_s * 1e6,
                             speedup=t_ref.pass_median_s / t_fast.pass_median_s, first_pass_us=first_pass * 1e6,
                             first_pass_tints=len(used), exact=exact))
    table = pd.DataFrame(rows)
    fixed = table[table.tint == "fixed"].set_index("stream").fast_us
    table.insert(7, "auto_over_fixed", table.fast_us / table.stream.map(fixed))
    return table


def compare_baseline(streams, baseline, *, rounds: int, warmup: int, repeats: int) -> int:
    """Time the default path of checkout ``baseline`` and of this one, alternating child processes.

    Each round runs one child per checkout (the order alternates), each timing ``repeats`` passes of
    every stream and tint; the table holds the median pass of each, and ``baseline_over_this``.
    """
    here = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp:
        data, spec = Path(tmp) / "frames.npz", Path(tmp) / "spec.json"
        np.savez(data, **{name: np.stack(frames) for name, _, frames, _ in streams})
        spec.write_text(json.dumps(dict(size=STREAM_SIZE, warmup=warmup, repeats=repeats,
                                        streams=[(name, crop, list(tint)) for name, crop, _, tint in streams])))
        passes = {"baseline": {}, "this": {}}
        for r in range(rounds):
            for side in (("baseline", "this") if r % 2 == 0 else ("this", "baseline")):
                root = Path(baseline).resolve() if side == "baseline" else here
                env = dict(os.environ, PYTHONPATH=str(root))
                done = subprocess.run([sys.executable, "-c", _CHILD, str(data), str(spec)], env=env, cwd=str(root),
                                      capture_output=True, text=True)
                if done.returncode:
                    print(done.stderr, file=sys.stderr)
                    return 1
                for key, values in json.loads(done.stdout.strip().splitlines()[-1]).items():
                    passes[side].setdefault(key, []).extend(values)
    rows = []
    for key in passes["this"]:
        stream, mode = key.rsplit("/", 1)
        # median pass of the wall-clock time and of the processor time (which leaves out the waits for a
        # core while another program ran: the steadier of the two on a shared machine)
        base, this = np.median(passes["baseline"][key], axis=0), np.median(passes["this"][key], axis=0)
        rows.append(dict(stream=stream, tint=mode, baseline_us=base[0] * 1e6, this_us=this[0] * 1e6,
                         baseline_over_this=base[0] / this[0], baseline_cpu_us=base[1] * 1e6,
                         this_cpu_us=this[1] * 1e6, cpu_baseline_over_this=base[1] / this[1],
                         passes=len(passes["this"][key])))
    print(f"the default path, {baseline} (baseline) against {here} (this), alternating child processes:")
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    return 0


def stages(streams, *, batches: int) -> int:
    """Print the floor (best pass of ``batches``) of each stage of a default-path frame, per stream."""
    from rowlib import _kernels
    from rowlib._tint import ESTIMATE_EVERY

    if not _kernels.HAVE_NUMBA:
        print("--stages times the numba engine, which is not installed here", file=sys.stderr)
        return 1

    def best(fn, items):
        times = []
        for _ in range(batches):
            t0 = time.perf_counter()
            for item in items:
                fn(item)
            times.append((time.perf_counter() - t0) / len(items))
        return min(times) * 1e6

    camera = Camera.paper().resized(STREAM_SIZE)
    rows = []
    for name, crop_name, frames, tint in streams:
        crop = getattr(Crop, crop_name)()
        auto, fixed = Guidance(camera, crop), Guidance(camera, crop, target_ab=tint)
        for f in frames:
            auto.measure(f)
        fast = fixed._fast
        args = fast._measure_args
        win = [np.ascontiguousarray(f[fast._window_rows.ravel()]) for f in frames]   # the windows' rows
        out = np.empty(win[0].shape[0] * win[0].shape[1], np.uint8)
        kernel = best(lambda f: _kernels.window_measure(f, *args), frames)
        lookup = best(lambda w: _kernels.segment_rgb(w, fast._bits, out), win)
        measure_fixed, measure_auto = best(fixed.measure, frames), best(auto.measure, frames)
        estimate = best(auto._follower.estimate, frames)
        rows.append(dict(stream=name, lookup_px=out.size, lookup_us=lookup, filter_score_us=kernel - lookup,
                         kernel_us=kernel, python_us=measure_fixed - kernel, fixed_us=measure_fixed,
                         estimate_us=estimate, estimate_per_frame_us=estimate / ESTIMATE_EVERY,
                         auto_extra_us=measure_auto - measure_fixed, auto_us=measure_auto))
    print(f"where a default-path frame's time goes (best of {batches} passes, microseconds):")
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
