"""The automatic target tint of :class:`~rowlib.guidance.Guidance`'s fast engines (section 2.1).

Without ``target_ab`` the reference takes the tint of every frame anew
(:func:`~rowlib.segmentation.target_tint`: the mean (a*, b*) of the pixels
that excess green with Otsu's threshold calls vegetation, over the whole
frame), which costs milliseconds and leaves no segmentation table to reuse.
:class:`TintFollower` gives the fast engines a tint per frame for about 20-30
microseconds (numba) every :data:`ESTIMATE_EVERY` frames, and a tint that
changes seldom, so that the exact segmentation table of
:mod:`rowlib._colour_table` is rebuilt only then:

1. *Estimate* (every :data:`ESTIMATE_EVERY` frames, and every frame until
   there is a tint): the same rule as ``target_tint`` on a grid of
   at least :data:`GRID_PX` pixels spread over the whole frame (every s-th row
   and column): vegetation is the pixels above Otsu's threshold of chromatic
   green ``g = G / (R + G + B)`` (excess green is ``3 g - 1``, the same
   ordering), taken in 256 integer levels so that the numba and numpy
   engines find exactly the same pixels; the estimate is the mean (a*, b*)
   of those pixels, by :func:`~rowlib.segmentation.rgb_to_lab`.
2. *Filter*: an exponential mean of the estimates, weight :data:`SMOOTHING`
   for the new one; the first estimate is taken as it is. With an estimate
   every 4 frames its half-life is 4 x 5.2 = 21 frames, 0.7 s at 30 frames
   per second: light changes (a cloud, a shadow) take seconds.
3. *Snap*: the tint in use is the filtered tint rounded to a grid of steps
   ``STEP * radius_ab`` (1/16 of each radius of the ellipse), and it moves
   only when the filtered tint is more than one step away from it along a*
   or b*. So the ellipse is never off the filtered tint by more than 1/16 of
   its size, the frames share a handful of tints, and each of those tints is
   one cached table.

A frame whose grid has no vegetation (all pixels at one green level: a black
or uniform frame) leaves the tint as it is; before any estimate there is no
tint, and the measurement is :data:`~rowlib.measurement.NO_PATTERN`, as the
reference gives for a frame without vegetation.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from . import _kernels

__all__ = ["GRID_PX", "SMOOTHING", "STEP", "ESTIMATE_EVERY", "grid_step", "vegetation", "TintFollower"]

#: Pixels of the estimation grid (at least; every s-th row and column, see :func:`grid_step`).
#: On the twin's frames the grid's estimate is within 0.42 CIE units of the whole frame's tint
#: (rms 0.2); with 512 pixels that error grows to 0.67-1.19 (rms 0.3-0.45): 512 would take the
#: estimate from about 30 to 16 microseconds at the price of its accuracy.
GRID_PX = 1024
#: Weight of a frame's estimate in the filtered tint (half-life ln 2 / -ln(1 - SMOOTHING) = 5.2 frames).
SMOOTHING = 1 / 8
#: The tint's grid step and dead band, as a fraction of each radius of the ellipse.
STEP = 1 / 16
#: Frames per estimate once there is a tint: the estimate is most of what the follower costs a frame,
#: and the tint it feeds moves over tens of frames (the filter's half-life), so a quarter of the frames do.
ESTIMATE_EVERY = 4


def grid_step(shape) -> int:
    """Row and column step of the estimation grid of a frame of ``shape`` (H, W): the largest that
    leaves at least :data:`GRID_PX` pixels on the grid (every pixel of a smaller frame)."""
    h, w = shape[:2]
    step = max(1, math.isqrt(h * w // GRID_PX))
    # the grid starts at step // 2 in both directions: make sure it holds GRID_PX pixels after all
    while step > 1 and len(range(step // 2, h, step)) * len(range(step // 2, w, step)) < GRID_PX:
        step -= 1
    return step


def vegetation(grid) -> np.ndarray:
    """The pixels of ``grid`` above Otsu's threshold of chromatic green (numpy).

    Parameters
    ----------
    grid : (ny, nx, 3) uint8 ndarray
        RGB pixels (any strides).

    Returns
    -------
    pixels : (n, 3) uint8 ndarray
        Row-major; empty when every pixel has the same green level. The same
        pixels as :func:`rowlib._kernels.vegetation`.
    """
    rgb = np.ascontiguousarray(grid).reshape(-1, 3)
    c = rgb.astype(np.int64)
    s = c.sum(axis=1)
    levels = np.where(s == 0, 85, np.minimum(256 * c[:, 1] // np.maximum(s, 1), 255))
    hist = np.bincount(levels, minlength=256)
    n = levels.size
    # Otsu on integer levels: between-class variance (s1 n - S w1)**2 / (w1 (n - w1)) / n**2
    w1 = np.cumsum(hist)[:-1]
    s1 = np.cumsum(hist * np.arange(256))[:-1]
    valid = (w1 > 0) & (w1 < n)
    if not valid.any():
        return rgb[:0]
    num = (s1 * n - int(hist @ np.arange(256)) * w1).astype(np.float64)
    var = np.full(w1.shape, -1.0)
    var[valid] = num[valid] * num[valid] / (w1[valid] * (n - w1[valid])).astype(np.float64)
    return rgb[levels > int(np.argmax(var))]


class TintFollower:
    """The tint policy of the module docstring, for frames of one size and one ellipse.

    Parameters
    ----------
    shape : (int, int)
        Frame size (H, W).
    radius_ab : (float, float)
        Radii of the ellipse (they set the grid of tints).
    numba : bool
        Select the vegetation with the compiled kernel (the same pixels).
    every : int
        Frames per estimate once there is a tint (:data:`ESTIMATE_EVERY`; 1:
        every frame).

    Attributes
    ----------
    estimate_ab : (float, float) or None
        The last estimate (None when that frame's grid had no vegetation).
    filtered_ab : (float, float) or None
        The exponential mean of the estimates.
    tint_ab : (float, float) or None
        The tint in use, on the grid; None before the first estimate.
    """

    def __init__(self, shape, radius_ab, *, numba: bool, every: int = ESTIMATE_EVERY):
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every must be an integer >= 1, got every={every!r}")
        self.every = every
        self.step = grid_step(shape)
        h, w = shape[:2]
        self.grid_px = len(range(self.step // 2, h, self.step)) * len(range(self.step // 2, w, self.step))
        self.step_ab = (float(radius_ab[0]) * STEP, float(radius_ab[1]) * STEP)
        self.numba = numba
        self._out = np.empty((self.grid_px, 3), np.uint8)
        # the vegetation's colours in [0, 1] and in Lab, as rgb_to_lab converts them (the same float32
        # operations and OpenCV call, without a new array and a check per estimate)
        self._unit = np.empty((1, self.grid_px, 3), np.float32)
        self._lab = np.empty((1, self.grid_px, 3), np.float32)
        self.reset()

    def reset(self):
        """Forget every frame seen: the next frame starts the tint anew."""
        self.estimate_ab = self.filtered_ab = self.tint_ab = None
        self._skipped = 0               # frames since the last estimate

    def estimate(self, rgb):
        """The frame's own tint from its grid, (a*, b*), or None without vegetation."""
        o = self.step // 2
        grid = rgb[o::self.step, o::self.step]
        if self.numba:
            pixels = self._out[:_kernels.vegetation(grid, self._out)]
        else:
            pixels = vegetation(grid)
        n = pixels.shape[0]
        if n == 0:
            return None
        # rgb_to_lab(pixels[None]): uint8 -> float32 times float32(1/255), then OpenCV's RGB -> Lab
        unit, lab = self._unit[:, :n], self._lab[:, :n]
        np.multiply(pixels[None], np.float32(1 / 255), out=unit)
        cv2.cvtColor(unit, cv2.COLOR_RGB2Lab, dst=lab)
        _, sum_a, sum_b, _ = cv2.sumElems(lab)    # float64 sums per channel
        return sum_a / n, sum_b / n

    def update(self, rgb):
        """Take one frame; return the tint in use for it (None before the first estimate)."""
        if self.tint_ab is not None and self._skipped < self.every - 1:
            self._skipped += 1
            return self.tint_ab
        self._skipped = 0
        est = self.estimate_ab = self.estimate(rgb)
        if est is None:
            return self.tint_ab
        if self.filtered_ab is None:
            self.filtered_ab = est
        else:
            fa, fb = self.filtered_ab
            self.filtered_ab = (fa + SMOOTHING * (est[0] - fa), fb + SMOOTHING * (est[1] - fb))
        fa, fb = self.filtered_ab
        (sa, sb), tint = self.step_ab, self.tint_ab
        if tint is None or abs(fa - tint[0]) > sa or abs(fb - tint[1]) > sb:
            self.tint_ab = (round(fa / sa) * sa, round(fb / sb) * sb)
        return self.tint_ab
