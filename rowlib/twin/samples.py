"""The sample photographs shipped under ``data/samples/``, rendered by the twin (for the README's quick start).

``python -m rowlib.twin.samples data/samples`` (``make samples``) writes one
frame of a maize field as the paper's camera sees it (standing plants, what
:class:`~rowlib.guidance.Guidance` assumes), with the rows 50 mm to
the right of the reference and 5 % weeds (section 2.4), and one of soybean
with 20 % weeds and the rows 40 mm to the left. The same seed gives the same
bytes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2

from .._io import atomic_write
from ..camera import Camera
from ..crop import Crop
from .field import FieldTwin

__all__ = ["SAMPLES", "write_samples"]

#: File name -> (crop, weed cover, true offset in metres, seed).
SAMPLES = {
    "maize_offset_+50mm.png": ("maize", 0.05, 0.05, 1),
    "soybean_offset_-40mm.png": ("soybean", 0.20, -0.04, 2),
}


def write_samples(folder) -> list[Path]:
    """Render :data:`SAMPLES` into ``folder`` (PNG, written atomically); return the paths."""
    folder = Path(folder)
    paths = []
    for name, (crop, weed_cover, offset_m, seed) in SAMPLES.items():
        frame = FieldTwin(Camera.paper(), Crop.by_name(crop), weed_cover=weed_cover, plants="standing",
                          seed=seed).render(offset_m)
        ok, png = cv2.imencode(".png", cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
        if not ok:
            raise OSError(f"OpenCV could not encode {name}")
        paths.append(atomic_write(folder / name, lambda p, data=png.tobytes(): p.write_bytes(data)))
    return paths


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rowlib.twin.samples", description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="where to write the PNG files (the repo's data/samples)")
    args = parser.parse_args(argv)
    for path in write_samples(args.folder):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
