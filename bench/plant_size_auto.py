"""plant_size="auto" against the nominal templates on twins whose plants are larger than the crop's.

The twin's plants are scaled by ``--scale`` (height and width) while Guidance keeps the crop's nominal
numbers (Crop.soybean() by default); each displacement's frames are measured in sequence (the automatic
tint and, with plant_size="auto", the followed plant volume), then Guidance is reset. Prints, for each
template, the precision (2 x mean std of the estimates per displacement, mm, as rowlib.study.metrics),
the mean absolute error (mm), the mean confidence and the share of frames rejected by the CLI's default
threshold (pattern, 20 lines: 0.15).

    .venv/bin/python bench/plant_size_auto.py --crop soybean --scale 1.5
"""

import argparse
import dataclasses
import warnings

import numpy as np

from rowlib import Camera, Crop, Guidance
from rowlib._args import fraction, int_at_least, positive_float
from rowlib.twin import FieldTwin

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--crop", default="soybean", choices=("maize", "soybean"))
parser.add_argument("--scale", type=positive_float, default=1.5, help="the twin's plants, times the crop's")
parser.add_argument("--per-offset", type=int_at_least(2), default=8, help="frames per displacement")
parser.add_argument("--step-m", type=positive_float, default=0.03, help="displacement step, metres")
parser.add_argument("--threshold", type=fraction, default=0.15, help="the rejection threshold of the confidence")
args = parser.parse_args()
if args.step_m >= 0.5 * Crop.by_name(args.crop).row_spacing_m:
    parser.error(f"--step-m {args.step_m:g}: no displacement fits within half a row spacing")

camera, crop = Camera.paper(), Crop.by_name(args.crop)
big = dataclasses.replace(crop, plant_height_m=crop.plant_height_m * args.scale,
                          plant_width_m=crop.plant_width_m * args.scale)
twin = FieldTwin(camera, big, weed_cover=0.05, seed=0)
half = 0.5 * crop.row_spacing_m
offsets = np.arange(-half + args.step_m, half - args.step_m / 2, args.step_m)
frames = {float(o): [twin.render(float(o), index=i).rgb for i in range(args.per_offset)] for o in offsets}
for label, options in (("nominal", {}), ("auto", {"plant_size": "auto"})):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        g = Guidance(camera, crop, lines=20, **options)
    errors, stds, conf = [], [], []
    for o, rgbs in frames.items():
        g.reset()
        est = []
        for rgb in rgbs:
            m = g.measure(rgb)
            # the offset is defined modulo the row spacing: the error is the nearest one
            err = (m.offset_m - o + half) % crop.row_spacing_m - half
            est.append(o + err)
            errors.append(err)
            conf.append(m.confidence)
        stds.append(np.std(est, ddof=1))
    conf = np.array(conf)
    print(f"{args.crop} plants x{args.scale:g}, {label:7s}: precision {2000 * np.mean(stds):5.1f} mm, "
          f"MAE {1000 * np.mean(np.abs(errors)):5.1f} mm, confidence {conf.mean():.3f}, "
          f"rejected {np.mean(conf < args.threshold):.0%}"
          + (f", factors {g.algorithm.size_factors[0]:g}-{g.algorithm.size_factors[-1]:g}"
             if label == "auto" else "")
          + "".join(f"\n    warning: {w.message}" for w in caught))
