"""rowlib: crop-row guidance by XNOR template matching, with a field digital twin.

A reproduction of L. De Bortoli, S. Marsi, F. Marinello, P. Gallina,
"Cost-efficient algorithm for autonomous cultivators: Implementing template
matching with field digital twins for precision agriculture", Computers and
Electronics in Agriculture.

Conventions, used everywhere in the package
-------------------------------------------
- Ground frame: X to the right, Y forward along the rows, Z up, origin on the
  ground below the camera. Lengths in metres (names end in ``_m``).
- Images are ``(H, W, 3)`` uint8 arrays in **RGB** order (``cv2.imread`` gives
  BGR: convert first); masks are ``(H, W)`` bool arrays. Pixel u to the right,
  v down, pixel centres at integer coordinates.
- ``tilt_deg`` is the angle of the optical axis below the horizontal. Focal
  lengths come from the field of view, ``fx = (W/2)/tan(fov_h/2)``,
  ``fy = (H/2)/tan(fov_v/2)``, principal point at ``((W-1)/2, (H-1)/2)``; lens
  distortion is OpenCV's model, ``dist = (k1, k2, p1, p2, k3)``.
- ``offset_m`` is the lateral offset of the crop rows from the reference
  pattern (camera centred between two rows), positive when the rows appear to
  the right in the image.
- Lab colours are true CIE L*a*b* units (D65), not OpenCV's 8-bit encoding.
- Randomness enters through a ``seed``; the same seed gives the same images.

Layout
------
The top-level modules are the per-frame core, what a cultivator runs: camera
(2.2, 2.3.3 geometry), crop (2.4), segmentation (2.1), measurement, multiband
(2.3.1), single_histogram (2.3.2), pattern (2.3.3-2.3.4), guidance (Fig. 8),
selfcal (real images, beyond the paper), mount (the camera's height and tilt
measured from the rows), temporal (3.6: mask averaging and the
offset filter); private modules hold the fast path of 3.4 (_fast,
_colour_table, _tint, _kernels). The command line (cli, sources) reads
photos, videos, cameras and ROS bags. They import numpy, OpenCV and scipy
only. :mod:`rowlib.twin` holds the digital twin (2.4) and
:mod:`rowlib.study` what evaluates (the experiments, the paper's tables and
the check, timing, the real-image benchmark); the core never imports them.
"""

from .camera import PAPER_DIST, Camera
from .crop import Crop
from .segmentation import (
    excess_green,
    modified_excess_green,
    rgb_to_lab,
    segment_index,
    segment_lab,
    target_tint,
    threshold_otsu,
)
from .guidance import Guidance
from .measurement import NO_PATTERN, Measurement
from .multiband import MultiBandHistogram
from .pattern import PatternMatcher
from .selfcal import RowFit, fit_rows
from .single_histogram import SingleHistogram

__all__ = [
    "Camera",
    "PAPER_DIST",
    "Crop",
    "segment_lab",
    "target_tint",
    "rgb_to_lab",
    "excess_green",
    "modified_excess_green",
    "threshold_otsu",
    "segment_index",
    "Measurement",
    "NO_PATTERN",
    "MultiBandHistogram",
    "SingleHistogram",
    "PatternMatcher",
    "Guidance",
    "fit_rows",
    "RowFit",
]

__version__ = "0.1.0"
