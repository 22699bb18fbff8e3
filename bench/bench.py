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

    python bench/bench.py            # full run (about a minute)
    python bench/bench.py --smoke    # CI: a few frames, to check that it runs and is exact
"""

from __future__ import annotations

import argparse
import sys
import time

import cv2
import pandas as pd

from rowlib.guidance import ENGINES, resolve_engine
from rowlib.study.results import atomic_write
from rowlib.study.timing import TINTS, bench_table, exactness_table, machine_description

#: Targets (time per frame, median over passes): (size, tint, algorithm, variant) -> (max fast us, min speedup or None).
TARGETS = {
    ("240x320", "auto", "Pattern", "20 Lines"): (150.0, None),
    ("480x640", "auto", "Pattern", "20 Lines"): (400.0, None),
    ("240x320", "fixed", "Pattern", "20 Lines"): (150.0, 15.0),
    ("240x320", "fixed", "Pattern", "All Lines"): (1500.0, None),
}
#: A target's line says the machine was busy when its wall-clock time exceeds the processor time by this share.
WAIT_NOTE = 0.25


def _size(text):
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"sizes must look like 240x320, got {text!r}") from None
    return h, w


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="a few frames only, no meaningful numbers (CI)")
    parser.add_argument("--size", default="240x320,480x640",
                        help="image sizes HxW, comma-separated (default 240x320,480x640)")
    parser.add_argument("--tint", default=",".join(TINTS),
                        help=f"tints, comma-separated, of {', '.join(TINTS)} (default both)")
    parser.add_argument("--frames", type=int, default=16, help="distinct twin frames (default 16)")
    parser.add_argument("--repeats", type=int, default=20, help="timed passes over the frames (default 20)")
    parser.add_argument("--threads", type=int, default=None,
                        help="OpenCV threads for both implementations (default: OpenCV's own choice)")
    fast_engines = tuple(e for e in ENGINES if e != "reference")
    parser.add_argument("--engine", default="auto", choices=fast_engines,
                        help="the fast path's engine (default: auto, numba where it is installed)")
    parser.add_argument("--csv", default=None, help="also write the table to this CSV file")
    args = parser.parse_args(argv)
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
        table = bench_table(size=(h, w), tints=tints, n_frames=n_frames, warmup=warmup, repeats=repeats,
                            engine=args.engine)
        table.insert(0, "size", f"{h}x{w}")
        parts.append(table)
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
    if not (table.exact.all() and check.exact.all()):
        print("ERROR: a fast engine differs from the reference on some frame", file=sys.stderr)
        print(check[~check.exact].to_string(index=False), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
