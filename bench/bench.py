"""``make bench``: microseconds per frame of the whole pipeline, fast path against the reference.

For Guidance with the pattern method at 20 lines and all lines, and for both
histogram methods, times ``measure(rgb)`` (RGB frame in, Measurement out,
segmentation included) of :class:`rowlib.fastpath.FastGuidance` and of the
straightforward :class:`rowlib.guidance.Guidance`, in alternating passes over
the same frames in the same run, and prints the medians, the spread and their ratio, with the
machine they ran on. Every frame is also checked to give exactly the same
measurement in both; a mismatch is an error (exit status 1). The timing
targets are reported, never asserted.

    python bench/bench.py            # full run (about half a minute)
    python bench/bench.py --smoke    # CI: a few frames, to check that it runs
"""

from __future__ import annotations

import argparse
import sys
import time

import cv2
import pandas as pd

from rowlib.fastpath import ENGINES
from rowlib.study.results import atomic_write
from rowlib.study.timing import bench_table, machine_description

#: Targets of issue 4 at 240x320 (median per frame): (max fast us, min speedup).
TARGETS = {("Pattern", "20 Lines"): (150.0, 15.0), ("Pattern", "All Lines"): (1500.0, None)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="a few frames only, no meaningful numbers (CI)")
    parser.add_argument("--size", default="240x320", help="image size HxW (default 240x320)")
    parser.add_argument("--frames", type=int, default=16, help="distinct twin frames (default 16)")
    parser.add_argument("--repeats", type=int, default=20, help="timed passes over the frames (default 20)")
    parser.add_argument("--threads", type=int, default=None,
                        help="OpenCV threads for both implementations (default: OpenCV's own choice)")
    parser.add_argument("--engine", default="auto", choices=("auto",) + ENGINES,
                        help=f"the fast path's per-frame engine (default: auto, the first of {', '.join(ENGINES)})")
    parser.add_argument("--csv", default=None, help="also write the table to this CSV file")
    args = parser.parse_args(argv)
    try:
        h, w = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        parser.error(f"--size must look like 240x320, got {args.size!r}")
    n_frames, warmup, repeats = (3, 1, 1) if args.smoke else (args.frames, 10, args.repeats)
    if args.threads is not None:
        cv2.setNumThreads(args.threads)

    info = machine_description()
    print(f"machine: {info['cpu']}, {info['logical_cores']} logical cores ({info['usable_cores']} usable), "
          f"{info['platform']}, python {info['python']}, numpy {info['numpy']}, opencv {info['opencv']} "
          f"({info['opencv_threads']} threads), load {info['load_1min']}")
    print(f"size {h}x{w}, {n_frames} frames x {repeats} passes, warm-up {warmup}"
          + (" [smoke: numbers not meaningful]" if args.smoke else ""))
    t0 = time.perf_counter()
    table = bench_table(size=(h, w), n_frames=n_frames, warmup=warmup, repeats=repeats, engine=args.engine)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.1f}"))
    print(f"({time.perf_counter() - t0:.1f} s, load {machine_description()['load_1min']} at the end)")
    if not args.smoke and (h, w) == (240, 320):
        for (algo, variant), (max_us, min_ratio) in TARGETS.items():
            row = table[(table.algorithm == algo) & (table.variant == variant)].iloc[0]
            ok = row.fast_us <= max_us and (min_ratio is None or row.speedup >= min_ratio)
            goal = f"<= {max_us:.0f} us" + (f", >= {min_ratio:.0f}x" if min_ratio else "")
            print(f"target {algo} {variant}: {goal}: {'met' if ok else 'MISSED'} "
                  f"({row.fast_us:.0f} us, {row.speedup:.1f}x)")
    if args.csv:
        atomic_write(args.csv, lambda p: table.to_csv(p, index=False))
    if not table.exact.all():
        print("ERROR: the fast path differs from the reference on some frame", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
