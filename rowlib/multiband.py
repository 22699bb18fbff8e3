"""Multiple vertical histograms after Søgaard and Olsen (2003) (paper section 2.3.1, Eq. (1)).

The mask is cut into horizontal bands; the vertical histogram of each band
(column sums) is folded over the sowing period that the camera model predicts
for that band (in pixels, pinhole geometry at the band's centre row), and the
position of the top of the folded (mean) histogram gives the position of the
rows in that band, and the offset is the mean of the band estimates.

As the paper words it (the defaults): a band's phase is that of its folded
histogram's maximum (``peak="maximum"``), and the offset is "the average
phase from the phases of each band", their plain mean (``average="plain"``).
Our own estimators stay as options: ``peak="fundamental"``, the phase of the
fold's fundamental, the middle of a flat top
(:func:`~rowlib.measurement.fold_histogram`), and ``average="circular"``,
the mean taken on the circle, so that band phases either side of half a
period do not cancel. The confidence of a band is Eq. (1):

    (max(MeanHist) - min(MeanHist)) / (band height * 1),

the modulation of the folded histogram over its largest possible value for a
binary mask, averaged over the bands.

With ``undistort=True`` the lens distortion of the mask is corrected first
(the "No Dist." rows of Tables 1-9); otherwise the histograms see the
distorted image and its bent rows ("With Dist.").
"""

from __future__ import annotations

import numpy as np

from ._validate import check_bool, check_choice, check_view
from .camera import Camera
from .crop import Crop
from .measurement import NO_PATTERN, PEAKS, Measurement, check_algorithm_mask, circular_mean_phase, fold_histogram

__all__ = ["MultiBandHistogram", "AVERAGES"]

#: How :class:`MultiBandHistogram` averages the band phases (``average``).
AVERAGES = ("plain", "circular")


class MultiBandHistogram:
    """Row offset from per-band folded vertical histograms (section 2.3.1).

    Parameters
    ----------
    camera : Camera
    crop : Crop
    bands : int
        Number of horizontal bands (the paper uses 10).
    undistort : bool
        Correct the lens distortion of the mask before the histograms.
    peak : {"maximum", "fundamental"}
        How a band's phase is read off its folded histogram
        (:func:`~rowlib.measurement.fold_histogram`): as the paper says, at
        its maximum (the default), or at the phase of its fundamental.
    average : {"plain", "circular"}
        How the band phases are averaged: their plain mean, as the paper says
        (the default), or their mean on the circle.

    Examples
    --------
    >>> mb = MultiBandHistogram(Camera.paper(), Crop.maize())
    >>> mb.period_px.shape
    (10,)
    """

    def __init__(self, camera: Camera, crop: Crop, *, bands: int = 10, undistort: bool = False,
                 peak: str = "maximum", average: str = "plain"):
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a rowlib.Camera, got {type(camera).__name__}")
        if not isinstance(crop, Crop):
            raise TypeError(f"crop must be a rowlib.Crop, got {type(crop).__name__}")
        check_view(camera, crop)          # rows the frame shows and resolves
        h = camera.height
        if isinstance(bands, bool) or not isinstance(bands, (int, np.integer)) or not 1 <= bands <= h:
            raise ValueError(f"bands must be an int in [1, {h}], got bands={bands!r}")
        self.camera, self.crop = camera, crop
        check_choice(peak, "peak", PEAKS)
        check_choice(average, "average", AVERAGES)
        self.bands, self.undistort, self.peak, self.average = int(bands), check_bool(undistort, "undistort"), peak, average
        self.edges = np.linspace(0, h, self.bands + 1).round().astype(np.intp)
        centres = (self.edges[:-1] + self.edges[1:] - 1) / 2.0
        s = crop.row_spacing_m
        # theoretical period and reference (row at X = s/2, offset 0) per band,
        # from the pinhole model at the band's centre row
        _, y = camera.image_to_ground(np.full(self.bands, camera.cx), centres, distorted=False)
        if not np.isfinite(y).all():
            raise ValueError("every band must look at the ground: some band centre is above the horizon")
        u_ref, _ = camera.ground_to_image(np.full(self.bands, s / 2), y, distorted=False)
        u_next, _ = camera.ground_to_image(np.full(self.bands, 1.5 * s), y, distorted=False)
        self.period_px = u_next - u_ref
        self.ref_px = u_ref

    def histograms(self, mask):
        """Per-band folded mean histograms and phases (for plots).

        Returns
        -------
        hists : list of (W,) ndarray
            Column sums of each band.
        folded : list of ndarray
            Folded mean histogram of each band.
        phases : (bands,) ndarray
            Phase of each band's rows (its maximum, or its fundamental), in periods.
        """
        mask = check_algorithm_mask(mask, self.camera)
        if self.undistort:
            mask = self.camera.undistort(mask)
        hists, folded, phases = [], [], []
        for b in range(self.bands):
            band = mask[self.edges[b]:self.edges[b + 1]]
            hist = np.count_nonzero(band, axis=0).astype(float)
            mean_hist, phase = fold_histogram(hist, self.period_px[b], self.ref_px[b], peak=self.peak)
            hists.append(hist)
            folded.append(mean_hist)
            phases.append(phase)
        return hists, folded, np.array(phases)

    def measure(self, mask) -> Measurement:
        """Offset (mean of the band phases) and confidence (mean Eq. (1))."""
        mask = check_algorithm_mask(mask, self.camera)
        n_on = np.count_nonzero(mask)
        if n_on == 0 or n_on == mask.size:
            return NO_PATTERN
        _, folded, phases = self.histograms(mask)
        heights = np.diff(self.edges)
        conf = np.mean([(np.nanmax(f) - np.nanmin(f)) / hgt for f, hgt in zip(folded, heights)])  # Eq. (1)
        # section 2.3.1: "the average phase from the phases of each band"
        phase = float(np.mean(phases)) if self.average == "plain" else circular_mean_phase(phases)
        offset = phase * self.crop.row_spacing_m
        return Measurement(float(offset), float(conf))
