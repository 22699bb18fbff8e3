"""Inter-frame information for the video stream (paper section 3.6).

Section 3.6 proposes two uses of time, both here:

* :class:`MaskAverager`: "by averaging a certain number of frames, preferably
  after having segmented them, it is possible to obtain a blurred image in which
  the persistent structures are highlighted": a ring of the last ``k``
  segmented masks whose per-pixel vote (a pixel is plant when at least half of
  the masks say so, ``2 * count >= k``) is the bool mask every method of
  rowlib takes. The paper names the price: the average delays the
  measurement (about ``(k - 1) / 2`` frames for a steady motion, the age of the
  masks' middle) and must stay shorter than the fastest movement to follow.
* :class:`OffsetFilter`: "it may be necessary to filter these values in order
  to eliminate out-of-range measurements, which can be achieved with a
  low-coefficient IIR filter". Measurements below a confidence threshold (and,
  optionally, farther than ``gate_m`` from the prediction) are rejected; the
  others update either the paper's first-order IIR filter or a constant-velocity
  Kalman filter whose measurement noise grows as the confidence falls
  (``noise_m / confidence``). Through rejected frames the filter holds its
  last value, as section 2.3.4 asks of the controller ("interpret the
  confidence value in order to block the movement"), and says for how long.

:class:`TemporalGuidance` puts both around a :class:`rowlib.guidance.Guidance`.
Only numpy is used.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ._validate import (check_choice, check_finite, check_fraction, check_int, check_mask, check_non_negative,
                        check_positive)
from .guidance import Guidance
from .measurement import NO_PATTERN, Measurement

__all__ = ["MaskAverager", "OffsetFilter", "FilteredMeasurement", "TemporalGuidance", "FILTER_MODELS",
           "iir_ramp_lag_s"]

#: Models of :class:`OffsetFilter`.
FILTER_MODELS = ("kalman", "iir")


class MaskAverager:
    """The vote of the last ``k`` segmented masks (section 3.6).

    Parameters
    ----------
    k : int
        How many masks are averaged, >= 1 (1: the mask itself).

    Examples
    --------
    >>> avg = MaskAverager(3)
    >>> a, b = np.array([[True, False]]), np.array([[True, True]])
    >>> avg.push(a).tolist(), avg.push(b).tolist(), avg.push(a).tolist()
    ([[True, False]], [[True, True]], [[True, False]])
    """

    def __init__(self, k: int, *, name: str = "k"):
        self.k = check_int(k, name, 1)
        self._ring = None
        self._sum = None
        self._n = 0
        self._next = 0

    def reset(self):
        """Forget every mask."""
        self._ring = self._sum = None
        self._n = self._next = 0

    def __len__(self):
        return self._n

    def push(self, mask) -> np.ndarray:
        """Add one ``(H, W)`` bool mask and return the vote of the masks held (:meth:`vote`)."""
        mask = check_mask(mask, None if self._ring is None else self._ring.shape[1:], "mask")
        if self._ring is None:
            self._ring = np.zeros((self.k,) + mask.shape, bool)
            self._sum = np.zeros(mask.shape, np.int32)
        if self._n == self.k:
            self._sum -= self._ring[self._next]
        else:
            self._n += 1
        self._ring[self._next] = mask
        self._sum += mask
        self._next = (self._next + 1) % self.k
        return self.vote()

    def mean(self) -> np.ndarray:
        """Fraction of the held masks that are True at each pixel, (H, W) float."""
        if self._n == 0:
            raise ValueError("no mask pushed yet")
        return self._sum / self._n

    def vote(self) -> np.ndarray:
        """Pixels True in at least half of the held masks (``2 * count >= n``), (H, W) bool."""
        if self._n == 0:
            raise ValueError("no mask pushed yet")
        return 2 * self._sum >= self._n


class FilteredMeasurement(NamedTuple):
    """What :class:`OffsetFilter` gives the controller per frame.

    Attributes
    ----------
    offset_m : float
        Filtered offset of the rows, metres (held while ``holding``).
    rate_m_s : float
        Its rate of change, m/s (0 while holding).
    holding : bool
        The frame was rejected (or none was accepted yet): hold the tools.
    hold_s : float
        Time since the last accepted frame, seconds (0 on an accepted frame).
    measured_offset_m : float
        The frame's own measurement, metres.
    confidence : float
        The frame's confidence.
    """

    offset_m: float
    rate_m_s: float
    holding: bool
    hold_s: float
    measured_offset_m: float
    confidence: float


def iir_ramp_lag_s(alpha: float, dt_s: float) -> float:
    """Steady lag of the first-order IIR filter behind a ramp, seconds: ``dt (1 - alpha) / alpha``.

    With ``y[n] = y[n-1] + alpha (z[n] - y[n-1])`` and ``z[n] = r n dt``, the
    error ``e = z - y`` obeys ``e[n] = (1 - alpha) (e[n-1] + r dt)``, whose
    fixed point is ``e = r dt (1 - alpha) / alpha``: the output is the input
    that many seconds late.
    """
    alpha = check_positive(alpha, "alpha")
    return check_positive(dt_s, "dt_s") * (1.0 - alpha) / alpha


class OffsetFilter:
    """Confidence-gated filter of the offset measurements (section 3.6).

    Parameters
    ----------
    dt_s : float
        Time between frames, seconds (1 / fps), > 0; :meth:`update` may be told another.
    model : {"kalman", "iir"}
        ``"kalman"``: constant-velocity Kalman filter (state offset and rate,
        white acceleration noise of spectral density ``accel_m2_s3``,
        measurement noise ``noise_m / confidence``); it follows a ramp with no
        steady lag. ``"iir"``: the paper's low-coefficient IIR filter,
        ``y += alpha (z - y)``, which lags a ramp by :func:`iir_ramp_lag_s`.
    min_confidence : float
        Frames below this confidence are rejected, in [0, 1].
    noise_m : float
        Measurement noise (standard deviation) at confidence 1, metres, > 0 (kalman).
    accel_m2_s3 : float
        Spectral density of the offset's acceleration, m²/s³, > 0 (kalman):
        larger follows faster, smooths less.
    alpha : float
        Gain of the IIR filter, in (0, 1].
    gate_m : float, optional
        Also reject a measurement farther than this from the prediction, metres
        (the "out-of-range measurements" of section 3.6). A gate can lock the
        filter out after a real jump, so ``max_hold_s`` should be set with it.
    max_hold_s : float, optional
        After holding this long, the next accepted measurement restarts the
        filter (taken as it is), seconds.
    row_spacing_m : float, optional
        The crop's row spacing, metres: the physical range of the offsets. A
        measurement more than a row spacing from the last filtered offset
        (from 0, the reference position, before the first accepted frame)
        is an outlier, rejected as a frame below ``min_confidence`` is.

    Notes
    -----
    The state never overflows: a measurement that would make it infinite or
    not a number (an offset of 1e308 m, an interval of 1e300 s) is rejected,
    and a prediction whose uncertainty would overflow restarts the filter
    from the measurement.

    Examples
    --------
    >>> f = OffsetFilter(0.1, model="iir", alpha=0.5, min_confidence=0.3)
    >>> f.update(Measurement(0.02, 0.8)).offset_m
    0.02
    >>> f.update(Measurement(0.04, 0.8)).offset_m
    0.03
    >>> r = f.update(Measurement(0.30, 0.1)); r.offset_m, r.holding, round(r.hold_s, 3)
    (0.03, True, 0.1)
    """

    def __init__(self, dt_s: float, *, model: str = "kalman", min_confidence: float = 0.2, noise_m: float = 0.01,
                 accel_m2_s3: float = 0.01, alpha: float = 0.3, gate_m=None, max_hold_s=None,
                 row_spacing_m=None):
        self.dt_s = check_positive(dt_s, "dt_s")
        self.model = check_choice(model, "model", FILTER_MODELS)
        self.min_confidence = check_fraction(min_confidence, "min_confidence")
        self.noise_m = check_positive(noise_m, "noise_m")
        self.accel_m2_s3 = check_positive(accel_m2_s3, "accel_m2_s3")
        self.alpha = check_positive(alpha, "alpha")
        if self.alpha > 1:
            raise ValueError(f"alpha must be in (0, 1], got alpha={alpha!r}")
        self.gate_m = None if gate_m is None else check_positive(gate_m, "gate_m")
        self.max_hold_s = None if max_hold_s is None else check_non_negative(max_hold_s, "max_hold_s")
        self.row_spacing_m = None if row_spacing_m is None else check_positive(row_spacing_m, "row_spacing_m")
        self.reset()

    def reset(self):
        """Forget everything: the next accepted measurement starts the filter."""
        self._x = None  # (offset, rate)
        self._P = None
        self.hold_s = 0.0

    def _predict(self, dt):
        """State and covariance predicted ``dt`` seconds on; None when the covariance would overflow."""
        dt = np.float64(dt)  # a Python float's ** raises OverflowError; numpy's gives inf, refused below
        with np.errstate(over="ignore", invalid="ignore"):
            F = np.array([[1.0, dt], [0.0, 1.0]])
            q = self.accel_m2_s3
            Q = q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
            x, P = F @ self._x, F @ self._P @ F.T + Q
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            return None
        return x, P

    def update(self, measurement, confidence=None, *, dt_s=None) -> FilteredMeasurement:
        """Take one frame's measurement and return the filtered offset.

        Parameters
        ----------
        measurement : Measurement or float
            The frame's measurement, or its offset in metres with ``confidence``.
        confidence : float, optional
            Needed when ``measurement`` is a bare offset.
        dt_s : float, optional
            Time since the previous frame, seconds (default: the filter's ``dt_s``).
        """
        if isinstance(measurement, Measurement):
            if confidence is not None:
                raise ValueError("give confidence only with a bare offset, not with a Measurement")
            z, c = float(measurement.offset_m), float(measurement.confidence)
        else:
            if confidence is None:
                raise ValueError("confidence is needed with a bare offset")
            z, c = check_finite(measurement, "measurement"), confidence
        if not math.isfinite(z):
            raise ValueError(f"measurement offset must be finite, got {z!r}")
        c = check_fraction(c, "confidence")
        dt = self.dt_s if dt_s is None else check_positive(dt_s, "dt_s")

        if self._x is not None and self.max_hold_s is not None and self.hold_s + dt > self.max_hold_s + 1e-12:
            held_too_long = True
        else:
            held_too_long = False
        last = 0.0 if self._x is None else float(self._x[0])
        accept = c >= self.min_confidence and c > 0
        if accept and self.row_spacing_m is not None:  # beyond the physical range: an outlier
            accept = abs(z - last) <= self.row_spacing_m
        if accept and self._x is not None and not held_too_long and self.gate_m is not None:
            predicted = self._x[0] + (self._x[1] * dt if self.model == "kalman" else 0.0)
            accept = abs(z - predicted) <= self.gate_m
        new = self._updated(z, c, dt, held_too_long) if accept else None
        if new is None:  # rejected, or a state that would overflow
            if self._x is None:
                return FilteredMeasurement(0.0, 0.0, True, 0.0, z, c)
            self.hold_s += dt
            if self.model == "kalman":  # the offset is held, its uncertainty grows (until it would overflow)
                predicted = self._predict(dt)
                if predicted is not None:
                    self._P = predicted[1]
            return FilteredMeasurement(float(self._x[0]), 0.0, True, self.hold_s, z, c)
        self._x, self._P = new
        self.hold_s = 0.0
        return FilteredMeasurement(float(self._x[0]), float(self._x[1]), False, 0.0, z, c)

    def _start(self, z, c):
        with np.errstate(over="ignore"):
            r = np.float64(self.noise_m / c) ** 2  # numpy: inf (refused), not OverflowError
        return np.array([z, 0.0]), np.diag([r, 1.0])  # rate unknown: about 1 m/s

    def _updated(self, z, c, dt, restart):
        """The state and covariance after taking ``z``, or None when they would not be finite."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            if self._x is None or restart:
                x, P = self._start(z, c)
            elif self.model == "iir":
                step = self.alpha * (z - self._x[0])
                x, P = np.array([self._x[0] + step, step / dt]), self._P
            else:
                # a hold does not move the state: predict over this frame only
                predicted = self._predict(dt)
                if predicted is None:  # its uncertainty would overflow: start again from the measurement
                    x, P = self._start(z, c)
                else:
                    x, P = predicted
                    r = np.float64(self.noise_m / c) ** 2  # numpy: inf (refused), not OverflowError
                    K = P[:, 0] / (P[0, 0] + r)
                    x, P = x + K * (z - x[0]), P - np.outer(K, P[0, :])
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            return None
        return x, P


class TemporalGuidance:
    """A :class:`rowlib.guidance.Guidance` with mask averaging and an offset filter (section 3.6).

    Parameters
    ----------
    guidance : Guidance
        Its ``segment(rgb)`` gives the masks; its ``algorithm.measure(mask)``
        measures the averaged mask.
    mask_frames : int
        Masks averaged by :class:`MaskAverager` (1: none), >= 1.
    offset_filter : OffsetFilter, optional
        Filters the measurements; without one the measurement passes as it
        is (``holding`` False).

    Examples
    --------
    >>> from rowlib import Camera, Crop, Guidance
    >>> g = Guidance(Camera.paper(), Crop.maize(), target_ab=(-40.0, 40.0))
    >>> tg = TemporalGuidance(g, mask_frames=3, offset_filter=OffsetFilter(0.1))
    >>> tg.measure(np.zeros((240, 320, 3), np.uint8)).holding   # no plant: no pattern, hold
    True
    """

    def __init__(self, guidance, *, mask_frames: int = 1, offset_filter=None):
        if not isinstance(guidance, Guidance):
            raise TypeError(f"guidance must be a rowlib.Guidance, got {type(guidance).__name__}")
        self.guidance = guidance
        self.averager = MaskAverager(mask_frames, name="mask_frames")
        if offset_filter is not None and not isinstance(offset_filter, OffsetFilter):
            raise TypeError(f"offset_filter must be a rowlib.temporal.OffsetFilter, got {type(offset_filter).__name__}")
        self.offset_filter = offset_filter

    def reset(self):
        """Forget the held masks and the filter's state (e.g. at the end of a row)."""
        self.averager.reset()
        if self.offset_filter is not None:
            self.offset_filter.reset()

    def measure_mask(self, mask, *, dt_s=None) -> FilteredMeasurement:
        """Average one segmented mask with the previous ones, measure, filter."""
        m = self.guidance.algorithm.measure(self.averager.push(mask))
        return self.filter(m, dt_s=dt_s)

    def filter(self, measurement: Measurement, *, dt_s=None) -> FilteredMeasurement:
        """Pass one measurement through the offset filter (if any)."""
        if self.offset_filter is None:
            return FilteredMeasurement(float(measurement.offset_m), 0.0, False, 0.0, float(measurement.offset_m),
                                       float(measurement.confidence))
        return self.offset_filter.update(measurement, dt_s=dt_s)

    def measure(self, rgb, *, dt_s=None) -> FilteredMeasurement:
        """Filtered offset of one ``(H, W, 3)`` uint8 RGB frame of the stream."""
        if self.averager.k == 1:     # nothing to average: the guidance's own (fast) path
            return self.filter(self.guidance.measure(rgb), dt_s=dt_s)
        try:
            mask = self.guidance.segment(rgb)
        except ValueError:  # no vegetation to take a tint from: no pattern
            return self.filter(NO_PATTERN, dt_s=dt_s)
        return self.measure_mask(mask, dt_s=dt_s)
