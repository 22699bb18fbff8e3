"""Time of calibrating one 320x240 frame (``rowlib.mount.fit_frame``) beside the row search it starts from.

In alternating passes over the same frames in the same run, times
``fit_frame(mask, optics, row_spacing_m)`` (the mount of one frame: the row
search of ``rowlib.selfcal.fit_rows``, the edges, the straight-row fit, the
roll) and ``fit_rows(mask)`` alone, and prints the median over passes of each
pass's mean wall-clock and processor time per frame, and their ratio. Frames:
twin frames of soybean (0.9 m, 35 deg, the paper's field of view and lens) and,
where the benchmark is found, CRBD's photographs segmented as notebook 08 does.
The issue's target (< 100 ms per photograph) is reported, never asserted; on a
shared machine the wall-clock time includes waiting for a core: compare the
processor time, and ratios.

    python bench/calibrate.py            # about a minute
    python bench/calibrate.py --smoke    # a few frames, to check that it runs
"""

from __future__ import annotations

import argparse
import statistics
import time

from rowlib import PAPER_DIST, Camera, Crop, mount
from rowlib.selfcal import fit_rows
from rowlib.study import crbd
from rowlib.twin import FieldTwin, TwinConfig


def frames(n: int):
    cam = Camera(0.9, 35.0, (45.0, 60.0), (240, 320), PAPER_DIST)
    twin = FieldTwin(cam, Crop.soybean(), TwinConfig(plants="top", seed=3))
    out = {"twin": ([mount.frame_mask(twin.render(0.0, index=i).rgb) for i in range(n)], cam, 0.45)}
    root = crbd.available()
    if root is not None:
        images = list(crbd.list_images(root / "Images").values())[:n]
        out["crbd"] = ([crbd.segment_crbd(crbd.read_image(p)) for p in images],
                       Camera(1.0, 45.0, crbd.NOMINAL_FOV_DEG, (240, 320)), crbd.NOMINAL_CROP.row_spacing_m)
    return out


def timed(fn, masks):
    w0, c0 = time.perf_counter(), time.process_time()
    for m in masks:
        fn(m)
    return (time.perf_counter() - w0) / len(masks), (time.process_time() - c0) / len(masks)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--smoke", action="store_true", help="a few frames and passes")
    args = parser.parse_args(argv)
    n, passes = (3, 2) if args.smoke else (12, 5)
    print("frames  calibrate_ms  calibrate_cpu_ms  fit_rows_ms  fit_rows_cpu_ms  ratio_cpu")
    for name, (masks, optics, spacing) in frames(n).items():
        calibrate = lambda m: mount.fit_frame(m, optics, spacing)  # noqa: E731
        calibrate(masks[0])  # the search's plans are cached per image size: built once, untimed
        runs = {"cal": [], "rows": []}
        for _ in range(passes):
            runs["cal"].append(timed(calibrate, masks))
            runs["rows"].append(timed(fit_rows, masks))
        cal_w, cal_c = (statistics.median(x[i] for x in runs["cal"]) for i in (0, 1))
        row_w, row_c = (statistics.median(x[i] for x in runs["rows"]) for i in (0, 1))
        print(f"{name:6s}  {1000 * cal_w:12.1f}  {1000 * cal_c:16.1f}  {1000 * row_w:11.1f}  {1000 * row_c:15.1f}"
              f"  {cal_c / row_c:9.2f}")
        print(f"        target < 100 ms per photograph: {'met' if cal_c < 0.1 else 'NOT met'} on processor time"
              + (" (wall clock well over it: a busy machine)" if cal_w > 1.5 * cal_c else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
