"""How full and sharp-edged rows are: real (CRBD) and twin rows folded onto one row period (beyond the paper).

:func:`row_profiles` folds the masks of the CRBD images (by their ground-truth
rows) and of the twin's frames (by their true rows) onto one row period, and
:func:`profile_summary` says how full and how sharp-edged each source's rows
are (:func:`profile_shape`; notebook 08, Figure 4).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .._validate import check_int
from .analyses import _segmented_frames
from .sweeps import Sweep, _setup

__all__ = ["folded_profile", "profile_shape", "LINE_HALF_WIDTH", "row_profiles", "profile_summary"]


def folded_profile(mask, phase, *, n_bins: int = 100) -> np.ndarray:
    """Plant cover by position across the rows: the image folded onto one row period.

    Bin ``j`` holds the pixels whose ``phase`` (in row spacings, 0 on a row,
    -0.5 midway between two: :meth:`FieldTwin.row_phase
    <rowlib.twin.FieldTwin.row_phase>`, :func:`rowlib.study.crbd.row_phase`) lies in
    ``[-0.5 + j / n_bins, -0.5 + (j + 1) / n_bins)``; its value is the fraction
    of them that ``mask`` covers. Pixels with a NaN phase are ignored.

    Examples
    --------
    >>> phase = np.array([[-0.5, -0.25, 0.0, 0.25]])
    >>> folded_profile(np.array([[False, False, True, True]]), phase, n_bins=2).tolist()
    [0.0, 1.0]
    """
    mask, phase = np.asarray(mask), np.asarray(phase, dtype=float)
    if mask.dtype != bool or mask.shape != phase.shape:
        raise ValueError(f"mask must be a bool array of the phase's shape {phase.shape}, got {mask.dtype} {mask.shape}")
    n_bins = check_int(n_bins, "n_bins", 2)
    if n_bins % 2:
        raise ValueError(f"n_bins must be even (bins symmetric about the row line), got n_bins={n_bins}")
    ok = np.isfinite(phase)
    if not ok.any():
        raise ValueError("phase holds no finite value: no pixel lies between known rows")
    if ((phase[ok] < -0.5) | (phase[ok] >= 0.5)).any():
        raise ValueError("phase must lie in [-0.5, 0.5)")
    bins = np.minimum(((phase[ok] + 0.5) * n_bins).astype(np.int64), n_bins - 1)
    counts = np.bincount(bins, minlength=n_bins)
    if (counts == 0).any():
        raise ValueError(f"{np.count_nonzero(counts == 0)} of n_bins={n_bins} bins hold no pixel; use fewer bins")
    return np.bincount(bins, weights=mask[ok], minlength=n_bins) / counts


#: Half-width of the bins :func:`profile_shape` averages for ``line_cover``, row spacings.
LINE_HALF_WIDTH = 0.05


def profile_shape(profile) -> dict:
    """How crisply a crop fills its rows, from a :func:`folded_profile`.

    Returns
    -------
    shape : dict
        ``line_cover``: the cover within :data:`LINE_HALF_WIDTH` row spacings
        of the row line; ``floor_cover``: the lowest cover of a bin (what lies
        everywhere, weeds mostly); ``width50`` and ``width90``: the widths, in
        row spacings, of the bands centred on the row line that hold 50 % and
        90 % of the cover above the floor; ``tail_ratio = width90 / width50``,
        1.8 for a crop that fills a sharp-edged band evenly, 2.4 for one
        spread like a Gaussian, more the farther the crop strays from its core.

    Examples
    --------
    >>> box = np.zeros(100); box[40:60] = 1.0           # a full band 0.2 spacings wide
    >>> {k: round(v, 3) for k, v in profile_shape(box).items()}
    {'line_cover': 1.0, 'floor_cover': 0.0, 'width50': 0.1, 'width90': 0.18, 'tail_ratio': 1.8}
    """
    p = np.asarray(profile, dtype=float)
    if p.ndim != 1 or p.size < 2 or p.size % 2 or not np.isfinite(p).all():
        raise ValueError(f"profile must be a 1-D array of an even number of finite values, got shape {p.shape}")
    n = p.size
    centres = (np.arange(n) + 0.5) / n - 0.5
    floor = float(p.min())
    excess = p - floor
    if excess.sum() <= 0:
        raise ValueError("profile is flat: no row stands out of the floor")
    # fold the two halves onto the distance from the row line: bins n/2 + j and n/2 - 1 - j
    half = n // 2
    mass = excess[half:] + excess[:half][::-1]
    cumulative = np.concatenate([[0.0], np.cumsum(mass) / mass.sum()])
    distance = np.arange(half + 1) / n                   # bin edges, row spacings from the line
    width50, width90 = (2 * float(np.interp(q, cumulative, distance)) for q in (0.5, 0.9))
    return dict(line_cover=float(p[np.abs(centres) < LINE_HALF_WIDTH].mean()), floor_cover=floor,
                width50=width50, width90=width90, tail_ratio=width90 / width50)


def row_profiles(crbd_dir=None, *, n_frames: int = 20, seed: int = 0, n_bins: int = 100) -> dict:
    """Folded cross-row profiles of real rows (CRBD) and of the twin's rows (beyond the paper).

    The twin's plants are drawn, not photographed, and the paper's cannot be
    seen; CRBD's ground truth gives the rows of real images. Folding each
    mask onto one row period by its rows (:func:`folded_profile`) makes the
    two comparable without a camera model: the phase is in row spacings in
    both. Real images are segmented twice, with :func:`rowlib.study.crbd.segment_crbd`
    (excess green above its local mean, without its closed-canopy rule) and with
    Otsu's threshold of excess green; the twin's frames (weed_5, offset 0,
    indices ``0 .. n_frames - 1``) as the sweeps segment them, and also by
    their exact crop mask.

    Returns
    -------
    profiles : dict
        ``(source, mask) -> (n_images, n_bins)`` array of profiles; the
        sources are ``"CRBD"``, ``"twin maize"`` and ``"twin soybean"``.
    """
    from . import crbd
    from ..segmentation import excess_green, segment_index

    n_frames = check_int(n_frames, "n_frames", 1)
    root = crbd.resolve_crbd_dir(crbd_dir)
    images = crbd.list_images(root / "Images")
    real = {"ExG above local mean": [], "ExG Otsu": []}
    for number, path in images.items():
        rgb = crbd.read_image(path)
        phase = crbd.row_phase(crbd.read_ground_truth(crbd.ground_truth_path(root / "GT", number)))
        real["ExG above local mean"].append(folded_profile(crbd.segment_crbd(rgb, canopy_cover=1.0), phase, n_bins=n_bins))
        real["ExG Otsu"].append(folded_profile(segment_index(excess_green(rgb)), phase, n_bins=n_bins))
    profiles = {("CRBD", mask): np.array(rows) for mask, rows in real.items()}
    for crop in ("maize", "soybean"):
        sweep = Sweep(crop, "weed_5", (0.0,), per_offset=max(n_frames, 2), seed=seed, variants=())
        twin, tint, _ = _setup(sweep)
        segmented, exact = [], []
        for frame, mask in _segmented_frames(twin, tint, sweep.radius_ab, 0.0, n_frames):
            phase = twin.row_phase(frame.offset_m, frame.params["yaw_deg"])
            segmented.append(folded_profile(mask, phase, n_bins=n_bins))
            exact.append(folded_profile(frame.mask_crop, phase, n_bins=n_bins))
        profiles[(f"twin {crop}", "segmented")] = np.array(segmented)
        profiles[(f"twin {crop}", "crop mask")] = np.array(exact)
    return profiles


def profile_summary(profiles: dict) -> pd.DataFrame:
    """The shape of each source's rows (:func:`profile_shape`): medians over its images.

    Returns
    -------
    table : DataFrame
        Index (source, mask); ``n_images``, the medians of the
        :func:`profile_shape` values over the images, and the quartiles of
        ``tail_ratio`` (``tail_ratio_q25``, ``tail_ratio_q75``).
    """
    rows = []
    for (source, mask), array in profiles.items():
        shapes = pd.DataFrame([profile_shape(p) for p in np.atleast_2d(array)])
        row = dict(source=source, mask=mask, n_images=len(shapes), **shapes.median().to_dict())
        row.update(tail_ratio_q25=float(shapes.tail_ratio.quantile(0.25)),
                   tail_ratio_q75=float(shapes.tail_ratio.quantile(0.75)))
        rows.append(row)
    if not rows:
        raise ValueError("profiles must hold at least one source")
    return pd.DataFrame(rows).set_index(["source", "mask"])
