"""What a controller calls per frame: segmentation plus one algorithm (paper Fig. 8).

``Guidance(camera, crop).measure(rgb)`` runs the Lab segmentation of section
2.1 and then the chosen measurement of section 2.3, and returns a
:class:`~rowlib.measurement.Measurement`. The controller should reject a
measurement whose confidence is below its threshold (section 3.3).
"""

from __future__ import annotations

import numpy as np

from ._validate import check_choice, check_rgb
from .camera import Camera
from .crop import Crop
from .measurement import NO_PATTERN, Measurement
from .multiband import MultiBandHistogram
from .pattern import PatternMatcher
from .segmentation import DEFAULT_RADIUS_AB, segment_lab
from .single_histogram import SingleHistogram

__all__ = ["Guidance", "METHODS"]

#: Method names accepted by :class:`Guidance`.
METHODS = ("pattern", "single", "multiband")


class Guidance:
    """Per-frame row offset: segmentation then measurement.

    Parameters
    ----------
    camera : Camera
    crop : Crop
    method : {"pattern", "single", "multiband"}
        XNOR template matching (2.3.3), the single histogram after perspective
        correction (2.3.2) or the multiple-band histograms (2.3.1).
    lines : int or None
        Analysed image rows of the pattern method (None = all rows).
    undistort : bool
        Correct the lens distortion first (histogram methods only; the pattern
        method's templates already contain it).
    target_ab : (float, float), optional
        Target tint (a*, b*) of the crop, CIE units. When omitted it is
        computed on every frame by :func:`~rowlib.segmentation.target_tint`.
    radius_ab : (float, float)
        Radii of the Lab ellipse, CIE units.
    **options
        Passed to the algorithm (e.g. ``median``, ``dilate``, ``bands``).

    Examples
    --------
    >>> import numpy as np
    >>> g = Guidance(Camera.paper(), Crop.maize(), target_ab=(-40.0, 40.0))
    >>> g.measure(np.zeros((240, 320, 3), np.uint8))   # no plant: no pattern
    Measurement(offset_m=0.0, confidence=0.0)
    """

    def __init__(self, camera: Camera, crop: Crop, *, method: str = "pattern", lines=20,
                 undistort: bool = False, target_ab=None, radius_ab=DEFAULT_RADIUS_AB, **options):
        check_choice(method, "method", METHODS)
        self.camera, self.crop, self.method = camera, crop, method
        self.target_ab, self.radius_ab = target_ab, radius_ab
        if method == "pattern":
            if undistort:
                raise ValueError("undistort=True is for the histogram methods; the pattern method's "
                                 "templates already include the lens distortion")
            self.algorithm = PatternMatcher(camera, crop, lines=lines, **options)
        elif method == "single":
            self.algorithm = SingleHistogram(camera, crop, undistort=undistort, **options)
        else:
            self.algorithm = MultiBandHistogram(camera, crop, undistort=undistort, **options)
        # validate the segmentation parameters now, not on the first frame
        segment_lab(np.zeros((1, 1, 3), np.uint8), target_ab=(0.0, 0.0) if target_ab is None else target_ab,
                    radius_ab=radius_ab)

    def segment(self, rgb):
        """The plant mask of one RGB frame (section 2.1)."""
        return segment_lab(rgb, target_ab=self.target_ab, radius_ab=self.radius_ab)

    def measure(self, rgb) -> Measurement:
        """Offset and confidence of one ``(H, W, 3)`` uint8 RGB frame."""
        check_rgb(rgb)
        if rgb.shape[:2] != self.camera.size:
            raise ValueError(f"rgb must have the camera's size {self.camera.size}, got shape {rgb.shape}")
        if self.target_ab is None:
            try:
                mask = self.segment(rgb)
            except ValueError:  # no vegetation at all to take a tint from
                return NO_PATTERN
        else:
            mask = self.segment(rgb)
        return self.algorithm.measure(mask)
