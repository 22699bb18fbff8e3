"""One vertical histogram after perspective correction (paper section 2.3.2, Eq. (1)).

Following Okamoto et al. (2001), the mask is warped to the ground plane with
the camera's ground homography (``cv2.warpPerspective``), where the rows are
parallel and every column has the same metric; one vertical histogram is
folded over the one sowing period (row spacing times the bird's-eye
resolution), the position of its top gives the offset, and the confidence is
Eq. (1) on the folded histogram.

As the paper words it (the defaults): the whole acquired image is warped
(``window="image"``: the ground seen between the bottom and the top image
rows, as wide as the image's far corners reach) and the phase is that of the
folded histogram's maximum (``peak="maximum"``). Our own estimators stay as
options: ``peak="fundamental"``, the phase of the fold's fundamental (the
middle of a flat top, :func:`~rowlib.measurement.fold_histogram`), and
``window="centre"``, a window 2.4 m wide whose far edge lies as far beyond
the ground point at the image centre as its near edge lies before it.
Either window comes from the camera geometry alone.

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

from ._validate import check_bool, check_choice, check_view
from .camera import Camera
from .crop import Crop
from .measurement import NO_PATTERN, PEAKS, Measurement, check_algorithm_mask, fold_histogram

__all__ = ["SingleHistogram", "WINDOWS", "MAX_DISTANCE_HEIGHTS", "image_window_m"]

#: The bird's-eye windows of :class:`SingleHistogram` (``window``).
WINDOWS = ("image", "centre")

#: The farthest ground the ``"image"`` window reaches, in camera heights (a
#: camera that sees the horizon would otherwise warp ground at any distance).
MAX_DISTANCE_HEIGHTS = 6.0


def image_window_m(camera: Camera):
    """The ground the whole acquired image sees (ideal lens), as bird's-eye ranges.

    Ground Y from the bottom image row to the top one (at most
    :data:`MAX_DISTANCE_HEIGHTS` camera heights), ground X as wide as the
    image's far corners reach: the camera geometry alone, nothing of the field.

    Returns
    -------
    x_range_m, y_range_m : (float, float)

    Examples
    --------
    >>> x, y = image_window_m(Camera.paper())
    >>> [round(v, 3) for v in x + y]
    [-1.524, 1.524, 0.458, 2.645]
    """
    h, w = camera.size
    y_near = float(camera.image_to_ground(camera.cx, h - 1, distorted=False)[1])
    if not np.isfinite(y_near):
        raise ValueError(f"the bottom image row must see the ground; camera {camera!r} does not")
    y_far = float(camera.image_to_ground(camera.cx, 0, distorted=False)[1])
    y_cap = MAX_DISTANCE_HEIGHTS * camera.height_m
    y_far = y_cap if not np.isfinite(y_far) or y_far > y_cap else y_far
    if not y_far > y_near:
        raise ValueError(f"the image sees no ground depth: nearest {y_near:.3f} m, farthest {y_far:.3f} m")
    # the far edge's image row (top row or the capped distance), then its corners' ground X
    _, v_far = camera.ground_to_image(0.0, y_far, distorted=False)
    x_left, _ = camera.image_to_ground(0.0, float(v_far), distorted=False)
    x_right, _ = camera.image_to_ground(w - 1.0, float(v_far), distorted=False)
    half = float(max(abs(x_left), abs(x_right)))
    return (-half, half), (y_near, y_far)


class SingleHistogram:
    """Row offset from one folded histogram of the bird's-eye view (section 2.3.2).

    Parameters
    ----------
    camera : Camera
    crop : Crop
    undistort : bool
        Correct the lens distortion before the perspective warp.
    window : {"image", "centre"}
        The ground the bird's-eye view covers when ``x_range_m`` or
        ``y_range_m`` is not given: the whole acquired image (the default, the
        paper's words; :func:`image_window_m`) or the window centred on the
        image centre's ground point (:meth:`Camera.ground_homography`'s
        default, 2.4 m wide).
    x_range_m : (float, float), optional
        Ground X covered by the bird's-eye view, metres (overrides ``window``).
    y_range_m : (float, float), optional
        Ground Y covered, metres (overrides ``window``).
    px_per_m : float
        Resolution of the bird's-eye view.
    peak : {"maximum", "fundamental"}
        How the phase is read off the folded histogram
        (:func:`~rowlib.measurement.fold_histogram`): as the paper says, at its
        maximum (the default), or at the phase of its fundamental.

    Examples
    --------
    >>> sh = SingleHistogram(Camera.paper(), Crop.soybean())
    >>> round(sh.period_px, 1), sh.out_size          # (width, height) of the bird's-eye view
    (45.0, (305, 219))
    """

    def __init__(self, camera: Camera, crop: Crop, *, undistort: bool = False, window: str = "image",
                 x_range_m=None, y_range_m=None, px_per_m: float = 100.0, peak: str = "maximum"):
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a rowlib.Camera, got {type(camera).__name__}")
        if not isinstance(crop, Crop):
            raise TypeError(f"crop must be a rowlib.Crop, got {type(crop).__name__}")
        check_view(camera, crop)          # rows the frame shows and resolves
        check_choice(peak, "peak", PEAKS)
        check_choice(window, "window", WINDOWS)
        self.camera, self.crop, self.undistort, self.peak, self.window = camera, crop, check_bool(undistort, "undistort"), peak, window
        if window == "image":
            x_image, y_image = image_window_m(camera)
            x_range_m = x_image if x_range_m is None else x_range_m
            y_range_m = y_image if y_range_m is None else y_range_m
        elif x_range_m is None:
            x_range_m = (-1.2, 1.2)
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
