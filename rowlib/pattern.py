"""The proposed method: XNOR template matching (paper sections 2.3.3 and 2.3.4, Eq. (2)).

From the camera (height, tilt, field of view, lens distortion) and the crop
(row spacing, plant height and width) a bank of binary templates is computed
once, one per candidate lateral offset: a pixel of a template is True when its
ray crosses the volume that the plants occupy around a sowing line (a slab of
the plant width, from the ground to the plant height; for flat plants,
``plant_height_m=0``, the ground band of the plant width), so perspective and
lens distortion are both in the template and the frame needs no correction.

Per frame, the score of a template is the number of analysed pixels where
XNOR(template, mask) is 1 (section 2.3.4); the offset is that of the best
template, refined to a fraction of a step by a parabola through the best score
and its two neighbours where the candidate steps are uniform (this refinement
is ours: it removes the 1 cm quantisation of the bank). The confidence is
Eq. (2): (max - min) / (max + min) of the scores over the offsets.

Robust to the plant-size guess (beyond the paper): with ``plant_size="auto"``
the bank holds the templates of several plant volumes, the crop's scaled by
each of :data:`SIZE_FACTORS`, and each frame is read with the volume whose
templates tell the offsets apart (nearly) best and, of those, whose best
template agrees with the most pixels (:meth:`PatternMatcher.choose_bank`).
The contrast is the best score minus the worst over the offsets. On clean
rows of width ``w`` (period ``s``) a band template of width ``t`` has the
contrast ``2 min(t, w, s - max(t, w))`` per period: it grows up to the rows'
own width and then stays or falls, while the best score peaks at ``t = w``.
The best score alone favours templates that are nearly all plant once the
plants fill most of the ground (every offset of such a template agrees with
most pixels); their contrast is small, and the contrast rules them out. The volumes
searched stop where the frame cannot tell a row from the next any more
(:func:`~rowlib._validate.plants_leave_soil`): factors beyond that edge are
replaced by the edge itself, with a warning. Over a sequence of frames
:class:`VolumeFollower` follows the volume (an exponential mean of each
volume's contrast) instead of choosing it anew on every frame, as
:class:`~rowlib.guidance.Guidance` measures.

To save work the analysis can be limited to ``lines`` equally spaced image
rows; the mask is then median filtered and dilated only around those rows
(section 2.3.4), so that the analysed rows carry information from the rows in
between.

Two implementations give identical scores: :meth:`PatternMatcher.scores`
packs the analysed pixels into bits and counts XOR with ``numpy.bitwise_count``;
:meth:`PatternMatcher.scores_reference` is the straightforward boolean XNOR
count, kept as the reference the fast path is tested against.
"""

from __future__ import annotations

import math
import warnings

import cv2
import numpy as np

from ._validate import check_choice, check_view, plants_leave_soil
from .camera import Camera
from .crop import Crop
from .measurement import NO_PATTERN, Measurement, check_algorithm_mask

__all__ = ["PatternMatcher", "VolumeFollower", "template_offsets", "PROFILES", "PLANT_SIZES", "SIZE_FACTORS",
           "VOLUME_SMOOTHING", "CONTRAST_TOLERANCE"]

#: Cross-sections of the plant volume around a sowing line.
PROFILES = ("ellipse", "box", "diamond")
#: How :class:`PatternMatcher` takes the plant volume (``plant_size``).
PLANT_SIZES = ("nominal", "auto")
#: Factors on the nominal plant volume (height and width) of ``plant_size="auto"``:
#: 0.4 to 1.6 in steps of 15 %, around the crop's nominal size.
SIZE_FACTORS = tuple(round(0.4 * 1.15 ** k, 3) for k in range(11))
#: Weight of a frame in :class:`VolumeFollower`'s mean of each volume's contrast: half-life
#: ln 2 / -ln(1 - 1/8) = 5.2 frames, the tint's (:data:`rowlib._tint.SMOOTHING`).
VOLUME_SMOOTHING = 1 / 8
#: How near the largest contrast a plant volume of ``plant_size="auto"`` must be to be chosen
#: (:meth:`PatternMatcher.choose_bank`): within 5 %, chosen on the twin's soybean and maize plants 0.6-1.5
#: times the crop's (``bench/plant_size_auto.py``).
CONTRAST_TOLERANCE = 0.05
#: Heights sampled along each ray through the plant layer when building templates.
_N_HEIGHTS = 16
#: Pixels per block of image rows when building templates (a few arrays of them fit in the cache).
_BLOCK_PX = 32768


def template_offsets(row_spacing_m: float, *, fine_step_m=0.01, fine_range_m=0.20, coarse_step_m=0.025):
    """Candidate offsets of the template bank, metres (section 2.3.3).

    Steps of ``fine_step_m`` up to ``+-fine_range_m`` (where precision matters),
    then ``coarse_step_m`` beyond, covering one full period ``[-s/2, s/2]``.

    Examples
    --------
    >>> o = template_offsets(0.45)
    >>> len(o), round(float(o[0]), 3), round(float(o[-1]), 3)
    (42, -0.2, 0.225)
    """
    half = row_spacing_m / 2
    n_fine = int(np.floor(min(fine_range_m, half) / fine_step_m + 1e-9))
    fine = np.arange(-n_fine, n_fine + 1) * fine_step_m
    coarse = np.arange(fine[-1] + coarse_step_m, half + 1e-9, coarse_step_m)
    if half - (coarse[-1] if coarse.size else fine[-1]) > 1e-9:
        coarse = np.append(coarse, half)  # the grid always reaches +s/2
    offsets = np.concatenate([-coarse[::-1], fine, coarse])
    # -s/2 and +s/2 are the same pattern: keep +s/2 only
    return offsets[offsets > -half + 1e-9]


class PatternMatcher:
    """Lateral offset of the rows by XNOR template matching (section 2.3.3).

    Parameters
    ----------
    camera : Camera
        The camera; the templates include its perspective and lens distortion.
    crop : Crop
        Row spacing and the plant volume (height and width) of the templates.
    lines : int, optional
        Analyse only this many equally spaced image rows (the paper uses 20
        and 10); ``None`` analyses every row.
    median : int, optional
        Aperture of the median filter (odd, 0 = off) applied around the
        analysed rows. ``None``: 7 when ``lines`` is set, off otherwise (the
        paper finds it helps only the few-lines variants, section 3.2).
    dilate : int, optional
        Size of the square dilation after the median (0 = off). ``None``: 3
        when ``lines`` is set, off otherwise.
    plant_height_m, plant_width_m : float, optional
        Plant volume of the templates, if different from the crop's (to study
        a wrong guess of the plants). ``plant_height_m=0`` is a flat plant
        layer: the template is the ground band of the plant width around each
        sowing line (the plants of :class:`~rowlib.twin.FieldTwin` with
        ``plants="flat"``).
    offsets_m : array_like, optional
        Candidate offsets; by default :func:`template_offsets`.
    plant_size : {"nominal", "auto"}
        ``"nominal"`` (the paper): the templates of the plant volume above.
        ``"auto"`` (beyond the paper): templates of that volume scaled by
        each of ``size_factors``, and each frame read with the volume whose
        templates have the largest contrast (module docstring); :attr:`templates`
        then stacks the banks, one per factor.
    size_factors : sequence of float, optional
        The factors of ``plant_size="auto"``; :data:`SIZE_FACTORS` by default.
        Factors whose plants the frame cannot tell from the next row are
        replaced by the largest that it can, with a warning (never an error).

    Examples
    --------
    >>> pm = PatternMatcher(Camera.paper(), Crop.maize(), lines=20)
    >>> pm.templates.shape[0] == pm.offsets_m.size
    True
    """

    def __init__(self, camera: Camera, crop: Crop, *, lines=None, median=None, dilate=None,
                 plant_height_m=None, plant_width_m=None, offsets_m=None, profile="ellipse",
                 plant_size="nominal", size_factors=None):
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a rowlib.Camera, got {type(camera).__name__}")
        if not isinstance(crop, Crop):
            raise TypeError(f"crop must be a rowlib.Crop, got {type(crop).__name__}")
        h, w = camera.size
        if lines is not None:
            if isinstance(lines, bool) or not isinstance(lines, (int, np.integer)) or not 1 <= lines <= h:
                raise ValueError(f"lines must be None or an int in [1, {h}], got lines={lines!r}")
            lines = int(lines)
        median = (7 if lines is not None else 0) if median is None else median
        dilate = (3 if lines is not None else 0) if dilate is None else dilate
        for name, val in (("median", median), ("dilate", dilate)):
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 0:
                raise ValueError(f"{name} must be a non-negative int, got {name}={val!r}")
        if median and median % 2 == 0:
            raise ValueError(f"median must be odd (or 0 for off), got median={median!r}")
        check_choice(profile, "profile", PROFILES)
        check_choice(plant_size, "plant_size", PLANT_SIZES)
        self.profile, self.plant_size = profile, plant_size
        self.camera, self.crop = camera, crop
        self.lines, self.median, self.dilate = lines, int(median), int(dilate)
        self.plant_height_m = crop.plant_height_m if plant_height_m is None else float(plant_height_m)
        self.plant_width_m = crop.plant_width_m if plant_width_m is None else float(plant_width_m)
        if not 0 <= self.plant_height_m < camera.height_m:
            raise ValueError(
                f"plant_height_m must be in [0, camera height {camera.height_m} m), got {self.plant_height_m!r}"
            )
        if not 0 < self.plant_width_m < crop.row_spacing_m:
            raise ValueError(
                f"plant_width_m must be in (0, row spacing {crop.row_spacing_m} m), got {self.plant_width_m!r}"
            )
        check_view(camera, crop, plant_height_m=self.plant_height_m, plant_width_m=self.plant_width_m,
                   half_width=self._half_width)
        if offsets_m is None:
            self.offsets_m = template_offsets(crop.row_spacing_m)
            if self.offsets_m.size < 3:
                raise ValueError(f"row_spacing_m={crop.row_spacing_m!r} is too small for the template bank's "
                                 f"1 cm steps: it leaves {self.offsets_m.size} candidate offsets, fewer than 3")
        else:
            self.offsets_m = np.asarray(offsets_m, dtype=float).ravel()
        if self.offsets_m.size < 3 or not np.isfinite(self.offsets_m).all():
            raise ValueError("offsets_m must hold at least 3 finite offsets")
        self.rows = (np.arange(h) if lines is None
                     else np.floor((np.arange(lines) + 0.5) * h / lines).astype(np.intp))
        if plant_size == "nominal":
            if size_factors is not None:
                raise ValueError("size_factors is for plant_size='auto' only")
            self.size_factors = (1.0,)
        else:
            factors = SIZE_FACTORS if size_factors is None else size_factors
            try:
                factors = tuple(float(f) for f in factors)
            except (TypeError, ValueError):
                raise ValueError(f"size_factors must be a sequence of numbers, "
                                 f"got size_factors={size_factors!r}") from None
            if not factors or not all(np.isfinite(f) and f > 0 for f in factors):
                raise ValueError(f"size_factors must hold positive finite factors, got size_factors={size_factors!r}")
            self.size_factors = self._clip_factors(factors)
        # (n_banks * n_offsets, n_rows, W) bool: one bank of offsets per plant volume
        self.templates = np.concatenate([self._build_templates(self.plant_height_m * f, self.plant_width_m * f)
                                         for f in self.size_factors])
        flat = self.templates.reshape(self.templates.shape[0], -1)
        self._n_pixels = flat.shape[1]
        self._packed = np.packbits(flat, axis=1)           # bits, built once
        steps = np.diff(self.offsets_m)
        self._uniform = np.zeros(self.offsets_m.size, bool)  # where a parabola is valid
        self._uniform[1:-1] = np.isclose(steps[:-1], steps[1:])
        self._offsets_list = self.offsets_m.tolist()
        r = self.median // 2 + self.dilate // 2
        self._pad = r
        self._kernel = (np.ones((self.dilate, self.dilate), np.uint8) if self.dilate > 1 else None)

    def _fits(self, factor: float) -> bool:
        """Whether the plant volume scaled by ``factor`` is one the frame can tell from the next row."""
        h_m, w_m = self.plant_height_m * factor, self.plant_width_m * factor
        if not (h_m < self.camera.height_m and w_m < self.crop.row_spacing_m):
            return False
        if h_m == 0:
            return plants_leave_soil(self.camera, self.crop.row_spacing_m, [0.0], [w_m / 2])
        z = np.linspace(0.0, h_m, 65)
        return plants_leave_soil(self.camera, self.crop.row_spacing_m, z, self._half_width(z, h_m, w_m))

    def _clip_factors(self, factors) -> tuple:
        """The factors of ``plant_size="auto"`` that the frame allows; those beyond its edge become the edge.

        The largest factor that fits (:meth:`_fits`, found by bisection between the nominal volume,
        which fits, and the first that does not) replaces the factors above it, and a warning says so.
        """
        too_big = [f for f in factors if not self._fits(f)]
        if not too_big:
            return factors
        lo, hi = 1.0, min(too_big)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self._fits(mid) else (lo, mid)
        edge = round(math.floor(lo * 1000) / 1000, 3)          # a factor that fits, three decimals
        kept = tuple(sorted({f for f in factors if self._fits(f)} | {edge}))
        warnings.warn(
            f"plant_size='auto': size factors {too_big} make the plants {self.plant_width_m:g} m x {self.plant_height_m:g} m "
            f"(width x height) too large for row_spacing_m={self.crop.row_spacing_m!r} seen from "
            f"{self.camera.height_m:g} m; the search stops at the frame's edge, factor {edge:g}",
            stacklevel=3)
        return kept

    # ------------------------------------------------------------------ templates
    def _build_templates(self, h_m, w_m):
        cam = self.camera
        uu, vv = np.meshgrid(np.arange(cam.width, dtype=float), self.rows.astype(float))
        rays = cam.pixel_rays(uu, vv, distorted=True)
        down = rays[..., 2] < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            x_ground = np.where(down, -cam.height_m * rays[..., 0] / rays[..., 2], np.nan)
        out = np.zeros((self.offsets_m.size,) + uu.shape, bool)
        if h_m == 0:
            # flat plants: the ground band of the plant width around each sowing line
            for i, off in enumerate(self.offsets_m):
                out[i] = down & (self.crop.distance_to_rows_m(x_ground, off) <= w_m / 2)
            return out
        # Sample each ray's path through the plant layer 0 <= Z <= h: X grows
        # linearly from the camera (X = 0 at Z = H) to the ground point. A pixel
        # belongs to the template when its path comes within the volume's
        # half-width of a sowing line at some sampled height. The image rows go
        # by blocks small enough to stay in the processor's cache.
        z = (np.arange(_N_HEIGHTS) + 0.5) / _N_HEIGHTS * h_m
        half = self._half_width(z, h_m, w_m)
        along = 1.0 - z / cam.height_m
        n_rows, width = x_ground.shape
        block = max(1, _BLOCK_PX // width)
        for r0 in range(0, n_rows, block):
            paths = [x_ground[r0:r0 + block] * a for a in along]      # X at each sampled height
            for i, off in enumerate(self.offsets_m):
                hit = out[i, r0:r0 + block]
                for x_path, half_z in zip(paths, half):
                    hit |= self.crop.distance_to_rows_m(x_path, off) <= half_z
                hit &= down[r0:r0 + block]
        return out

    def _half_width(self, z, h_m, w_m):
        """Half-width of the plant volume's cross-section at heights ``z``."""
        if self.profile == "box":
            return np.full_like(z, w_m / 2)
        if self.profile == "ellipse":
            return (w_m / 2) * np.sqrt(np.clip(1.0 - ((z - h_m / 2) / (h_m / 2)) ** 2, 0.0, 1.0))
        return (w_m / 2) * (1.0 - np.abs(2.0 * z / h_m - 1.0))  # diamond

    # ------------------------------------------------------------------ per frame
    def analysed(self, mask) -> np.ndarray:
        """The analysed rows of ``mask`` after median filter and dilation.

        Returns
        -------
        rows : (n_rows, W) bool ndarray
        """
        mask = check_algorithm_mask(mask, self.camera)
        if not self.median and self._kernel is None:
            return mask[self.rows]
        img = mask.view(np.uint8)
        r = self._pad
        if self.lines is None:
            out = img
            if self.median:
                out = cv2.medianBlur(out, self.median)
            if self._kernel is not None:
                out = cv2.dilate(out, self._kernel)
            return out.astype(bool)
        padded = cv2.copyMakeBorder(img, r, r, 0, 0, cv2.BORDER_REPLICATE)
        rows = np.empty((self.rows.size, img.shape[1]), bool)
        for i, v in enumerate(self.rows):
            strip = padded[v:v + 2 * r + 1]  # rows v - r .. v + r of the mask
            if self.median:
                strip = cv2.medianBlur(np.ascontiguousarray(strip), self.median)
            if self._kernel is not None:
                strip = cv2.dilate(strip, self._kernel, borderType=cv2.BORDER_REPLICATE)
            rows[i] = strip[r] != 0
        return rows

    def scores(self, mask) -> np.ndarray:
        """XNOR scores of every template: pixels where template and mask agree.

        Bit-packed XOR and popcount; equal to :meth:`scores_reference`.

        Returns
        -------
        scores : (n_templates,) int64 ndarray
            One per offset, bank after bank with ``plant_size="auto"``.
        """
        return self._packed_scores(self.analysed(mask))

    def _packed_scores(self, rows):
        packed = np.packbits(rows.ravel())
        xor = np.bitwise_count(np.bitwise_xor(self._packed, packed[None, :]))
        return self._n_pixels - xor.sum(axis=1, dtype=np.int64)

    def scores_reference(self, mask) -> np.ndarray:
        """Straightforward boolean XNOR count (the reference implementation)."""
        rows = self.analysed(mask)
        return np.array([np.count_nonzero(t == rows) for t in self.templates], dtype=np.int64)

    def measure(self, mask) -> Measurement:
        """Offset and confidence of one segmented frame.

        Parameters
        ----------
        mask : (H, W) bool ndarray
            Plant mask of the camera's size.

        Returns
        -------
        Measurement
            :data:`~rowlib.measurement.NO_PATTERN` on an empty or full mask.
        """
        return self._read(self.analysed(mask), self._from_scores)

    def _read(self, rows, from_scores) -> Measurement:
        """NO_PATTERN for empty or full analysed rows, else ``from_scores`` of their scores."""
        n_on = np.count_nonzero(rows)
        if n_on == 0 or n_on == rows.size:
            return NO_PATTERN
        return from_scores(self._packed_scores(rows))

    def bank_scores(self, scores) -> np.ndarray:
        """Each plant volume's best score and contrast (best minus worst score over the offsets).

        Returns
        -------
        stats : (n_banks, 2) float64 ndarray
            One row per factor of :attr:`size_factors`: (best score, contrast).
        """
        banks = np.asarray(scores).reshape(len(self.size_factors), -1)
        hi = banks.max(axis=1)
        return np.stack([hi, hi - banks.min(axis=1)], axis=1).astype(np.float64)

    @staticmethod
    def choose_bank(stats) -> int:
        """The volume to read a frame with, from :meth:`bank_scores` (or a mean of them).

        Of the volumes whose contrast is within :data:`CONTRAST_TOLERANCE` of the largest, the one with
        the best score (the first on a tie): the contrast rules out templates that are nearly all plant,
        the best score picks, among the volumes that tell the offsets apart as well, the one whose
        rows have the plants' own width (a narrower or wider band fits the rows over a range of offsets).
        """
        stats = np.asarray(stats)
        hi, contrast = stats[:, 0], stats[:, 1]
        ok = contrast >= (1.0 - CONTRAST_TOLERANCE) * contrast.max()
        return int(np.argmax(np.where(ok, hi, -np.inf)))

    def best_bank(self, scores) -> int:
        """Index in :attr:`size_factors` of the plant volume a frame of these scores is read with
        (:meth:`choose_bank`)."""
        if len(self.size_factors) == 1:
            return 0
        return self.choose_bank(self.bank_scores(scores))

    def _from_scores(self, scores, bank=None) -> Measurement:
        # rowlib._kernels._offset_confidence repeats these float64 operations, in this order, for the
        # numba fast path: a change here must be made there too (the fast-path tests compare the two)
        scores = np.asarray(scores)
        if len(self.size_factors) > 1:
            n = self.offsets_m.size
            b = self.best_bank(scores) if bank is None else bank       # bank: VolumeFollower's choice
            scores = scores[b * n:(b + 1) * n]
        # Python floats from here on: the same IEEE arithmetic as numpy's float64, less overhead
        k = int(np.argmax(scores))
        hi, lo = float(scores[k]), float(scores.min())
        offsets = self._offsets_list
        offset = offsets[k]
        if self._uniform[k]:
            # parabola through the best score and its neighbours (our refinement)
            a, c = float(scores[k - 1]), float(scores[k + 1])
            den = a - 2 * hi + c
            if den < 0:
                offset += 0.5 * (a - c) / den * (offsets[k + 1] - offsets[k])
        conf = (hi - lo) / (hi + lo) if hi + lo > 0 else 0.0  # Eq. (2)
        return Measurement(offset, conf)


class VolumeFollower:
    """``plant_size="auto"`` over a sequence of frames: the plant volume followed (beyond the paper).

    The plants' size changes over days, while the volume of the largest
    contrast on one frame jumps with the weeds and the gaps in it, and a frame
    read with too wide a volume can land on the wrong phase. The follower keeps
    an exponential mean of each volume's best score and contrast (:meth:`PatternMatcher.bank_scores`, weight ``smoothing`` for
    the new frame; the first frame is taken as it is) and reads each frame
    with the volume whose mean is highest: the volume is estimated from the
    frames seen so far, nothing else. ``smoothing=1`` is the per-frame choice
    of :meth:`PatternMatcher.measure`. :class:`~rowlib.guidance.Guidance`
    uses one with ``plant_size="auto"``.

    Parameters
    ----------
    matcher : PatternMatcher
        With ``plant_size="auto"``; it is not changed (the state is here).
    smoothing : float
        In (0, 1]; :data:`VOLUME_SMOOTHING` by default.

    Examples
    --------
    >>> pm = PatternMatcher(Camera.paper(), Crop.maize(), lines=20, plant_size="auto")
    >>> follower = VolumeFollower(pm)
    >>> follower.size_factor is None            # no frame yet
    True
    """

    def __init__(self, matcher: PatternMatcher, smoothing: float = VOLUME_SMOOTHING):
        if not isinstance(matcher, PatternMatcher) or matcher.plant_size != "auto":
            raise ValueError("matcher must be a PatternMatcher with plant_size='auto', got "
                             f"{getattr(matcher, 'plant_size', type(matcher).__name__)!r}")
        if isinstance(smoothing, bool) or not isinstance(smoothing, (int, float)) or not 0 < smoothing <= 1:
            raise ValueError(f"smoothing must be a number in (0, 1], got smoothing={smoothing!r}")
        self.matcher, self.smoothing = matcher, float(smoothing)
        self._mean = None

    def reset(self):
        """Forget the frames seen: the next frame's volume is taken as it is."""
        self._mean = None

    @property
    def size_factor(self):
        """The factor of :attr:`PatternMatcher.size_factors` in use (None before any frame)."""
        return None if self._mean is None else self.matcher.size_factors[self.matcher.choose_bank(self._mean)]

    def measure(self, mask) -> Measurement:
        """Offset and confidence of one mask, as :meth:`PatternMatcher.measure` with the followed volume.

        A mask without a pattern (no plant, or only plant) gives
        :data:`~rowlib.measurement.NO_PATTERN` and leaves the mean as it is.
        """
        return self.matcher._read(self.matcher.analysed(mask), self.from_scores)

    def from_scores(self, scores) -> Measurement:
        """Update the mean with one frame's scores (all banks) and read them with the volume it names."""
        best = self.matcher.bank_scores(scores)
        self._mean = best if self._mean is None else (1 - self.smoothing) * self._mean + self.smoothing * best
        return self.matcher._from_scores(scores, bank=self.matcher.choose_bank(self._mean))
