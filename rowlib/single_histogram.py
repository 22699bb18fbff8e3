"""One vertical histogram after perspective correction (paper section 2.3.2, Eq. (1)).

Following Okamoto et al. (2001), the mask is warped to the ground plane with
the camera's ground homography (``cv2.warpPerspective``), where the rows are
parallel and every column has the same metric; one vertical histogram is
folded over the one sowing period (row spacing times the bird's-eye
resolution), the position of its top gives the offset (by default the phase
of its fundamental, or with ``peak="maximum"`` the bin of its maximum, as the
paper words it: :func:`~rowlib.measurement.fold_histogram`), and the
confidence is Eq. (1) on the folded histogram.

Columns of the bird's-eye view see different numbers of valid ground pixels
(the view is a trapezoid). The histogram is the column sums, and the fold adds
the columns of each phase bin as the paper adds the portions of the histogram:
each bin holds the fraction of plant pixels among all the valid bird's-eye
pixels of its columns, so every ground pixel counts once and the largest
possible value is 1, which is Eq. (1)'s normalisation.

With ``undistort=True`` the lens distortion is corrected before the warp
("No Dist."); otherwise the homography is applied to the distorted mask
("With Dist.").
"""

from __future__ import annotations

import cv2
import numpy as np

from ._validate import check_choice
from .camera import Camera
from .crop import Crop
from .measurement import NO_PATTERN, PEAKS, Measurement, check_algorithm_mask, fold_histogram

__all__ = ["SingleHistogram"]


class SingleHistogram:
    """Row offset from one folded histogram of the bird's-eye view (section 2.3.2).

    Parameters
    ----------
    camera : Camera
    crop : Crop
    undistort : bool
        Correct the lens distortion before the perspective warp.
    x_range_m : (float, float)
        Ground X covered by the bird's-eye view, metres.
    y_range_m : (float, float), optional
        Ground Y covered; by default that of :meth:`Camera.ground_homography`.
    px_per_m : float
        Resolution of the bird's-eye view.
    peak : {"fundamental", "maximum"}
        How the phase is read off the folded histogram
        (:func:`~rowlib.measurement.fold_histogram`): the phase of the folded
        histogram's fundamental (the default) or, as the paper says, of its maximum.

    Examples
    --------
    >>> sh = SingleHistogram(Camera.paper(), Crop.soybean())
    >>> round(sh.period_px, 1)
    45.0
    """

    def __init__(self, camera: Camera, crop: Crop, *, undistort: bool = False,
                 x_range_m=(-1.2, 1.2), y_range_m=None, px_per_m: float = 100.0,
                 peak: str = "fundamental"):
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a rowlib.Camera, got {type(camera).__name__}")
        if not isinstance(crop, Crop):
            raise TypeError(f"crop must be a rowlib.Crop, got {type(crop).__name__}")
        check_choice(peak, "peak", PEAKS)
        self.camera, self.crop, self.undistort, self.peak = camera, crop, bool(undistort), peak
        self.H, self.out_size = camera.ground_homography(x_range_m=x_range_m, y_range_m=y_range_m,
                                                         px_per_m=px_per_m)
        self.x0_m = float(x_range_m[0])
        self.px_per_m = float(px_per_m)
        self.period_px = crop.row_spacing_m * self.px_per_m
        self.ref_px = (crop.row_spacing_m / 2 - self.x0_m) * self.px_per_m
        ones = np.ones(camera.size, bool)
        self.valid = self._warp(ones)                  # fraction of valid pixels per bird's-eye pixel
        self.valid_per_column = self.valid.sum(axis=0)
        # each column weighs as many as its valid pixels: every ground pixel counts once
        self.weights = self.valid_per_column.astype(float)

    def _warp(self, mask):
        img = mask.view(np.uint8) * np.uint8(255)
        if self.undistort:
            img = self.camera.undistort(img)
        out = cv2.warpPerspective(img, self.H, self.out_size, flags=cv2.INTER_LINEAR,
                                  borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return out.astype(np.float32) * np.float32(1 / 255)

    def birdseye(self, mask) -> np.ndarray:
        """The mask on the ground plane, as fractions in [0, 1].

        Returns
        -------
        view : (H_b, W_b) float32 ndarray
            Far ground at the top row, ``x_range_m`` across.
        """
        return self._warp(check_algorithm_mask(mask, self.camera))

    def histogram(self, mask):
        """Fraction of plant pixels per bird's-eye column, and its fold.

        Returns
        -------
        hist : (W_b,) ndarray
        mean_hist : ndarray
        phase : float
        """
        view = self.birdseye(mask)
        with np.errstate(invalid="ignore", divide="ignore"):
            hist = np.where(self.valid_per_column > 0, view.sum(axis=0) / self.valid_per_column, 0.0)
        mean_hist, phase = fold_histogram(hist, self.period_px, self.ref_px, weights=self.weights, peak=self.peak)
        return hist, mean_hist, phase

    def measure(self, mask) -> Measurement:
        """Offset (position of the folded top) and confidence (Eq. (1))."""
        mask = check_algorithm_mask(mask, self.camera)
        n_on = np.count_nonzero(mask)
        if n_on == 0 or n_on == mask.size:
            return NO_PATTERN
        _, mean_hist, phase = self.histogram(mask)
        conf = float(np.nanmax(mean_hist) - np.nanmin(mean_hist))  # Eq. (1), max value 1
        return Measurement(float(phase * self.crop.row_spacing_m), conf)
