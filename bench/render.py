"""``python bench/render.py``: time the digital twin's render and print a hash of what it drew.

The sweeps of the tables spend most of their time rendering twin frames
(section 2.4), so a change meant to make the twin faster must keep its frames
byte for byte. This renders a fixed set of frames of both crops (light and
heavy weeds, many missing plants) and a short drive of the video twin, and
prints the SHA-1 of every image, mask and drawn parameter, with the render
time. Run it on two commits, one after the other on the same machine, and
compare: the hashes must be equal (on another machine they may differ:
``cv2.warpAffine``'s last bits depend on OpenCV's build and the processor's
instruction set, e.g. with ``cv2.setUseOptimized(False)``); the times are a ratio only when measured in the same minutes
(the machine is shared and noisy).

    python bench/render.py              # 24 frames and a 1 s drive; then ms per frame by crop and condition
    python bench/render.py --frames 2   # fewer frames per condition
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numpy as np

from rowlib import Camera, Crop
from rowlib.twin import FieldTwin
from rowlib.study.sweeps import Sweep

CONDITIONS = ("weed_5", "weed_60", "missing_60")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=4, help="frames per crop and condition (default 4)")
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error(f"--frames must be at least 1, got {args.frames}")
    digest, render_s, n = hashlib.sha1(), 0.0, 0
    per_condition = {}
    for crop in ("maize", "soybean"):
        for condition in CONDITIONS:
            # the twin of the sweeps' data set of this crop and condition
            twin = FieldTwin(Camera.paper(), Crop.by_name(crop), Sweep(crop, condition, (0.0,)).twin_config())
            digest.update(np.asarray(twin.crop_tint()).tobytes())
            condition_s = 0.0
            for index in range(args.frames):
                t0 = time.perf_counter()
                frame = twin.render(0.03 * index - 0.05, index=index)
                condition_s += time.perf_counter() - t0
                n += 1
                for array in (frame.rgb, frame.mask_crop, frame.mask_weed):
                    digest.update(array.tobytes())
                digest.update(repr(sorted(frame.params.items())).encode())
            render_s += condition_s
            per_condition[f"{crop} {condition}"] = 1000 * condition_s / args.frames
    twin = FieldTwin(Camera.paper(), Crop.soybean(), seed=3, weed_cover=0.3)
    t0 = time.perf_counter()
    drive = twin.drive(lambda t: 0.02 * t, 1.5, 10.0, 1.0)
    drive_s = time.perf_counter() - t0
    for frame in drive.frames:
        digest.update(frame.tobytes())
    print(f"sha1 {digest.hexdigest()}")
    print(f"{n} frames: {1000 * render_s / n:.1f} ms per frame; drive of {len(drive.frames)} frames: {drive_s:.2f} s")
    for name, ms in per_condition.items():
        print(f"  {name}: {ms:.1f} ms per frame")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
