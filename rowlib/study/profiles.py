"""How full and sharp-edged rows are: real (CRBD) and twin rows folded onto one row period (beyond the paper).

:func:`row_profiles` folds the masks of the CRBD images (by their ground-truth
rows) and of the twin's frames (by their true rows) onto one row period, and
:func:`profile_summary` says how full and how sharp-edged each source's rows
are (:func:`profile_shape`; notebook 08, Figure 4). :func:`row_calibration`
holds the twin's plant models against real rows at the same growth stage (notebook 02).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .._validate import check_int
from .analyses import _segmented_frames
from .sweeps import Sweep, _setup

__all__ = ["folded_profile", "profile_shape", "row_fill", "LINE_HALF_WIDTH", "REAL_SEGMENTATION", "row_profiles",
           "profile_summary", "row_calibration", "stage_sensitivity", "profiles_at_stage", "CALIBRATION_MARGIN",
           "STAGE_FACTOR"]

#: How the real photographs are segmented for their row profiles (excess green above its local
#: mean, :func:`rowlib.study.crbd.segment_crbd`), fixed here rather than taken from
#: ``segment_crbd``'s defaults: those are tuned on the twin's scenes (``make tune``), so taking
#: them would let the twin move the real reference it is calibrated against. These are the
#: values the twin's calibration was made with (the defaults of ``make tune`` on the scenes of
#: the twin before its calibration), without the closed-canopy rule.
REAL_SEGMENTATION = dict(window_fraction=0.3, excess=0.01, median_px=5, canopy_cover=1.0)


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


def row_fill(mask, phase) -> float:
    """How continuously plants fill the row lines: the fraction of image lines whose
    row-line pixels (within :data:`LINE_HALF_WIDTH` row spacings of a row) are at
    least half covered by ``mask``.

    Examples
    --------
    >>> phase = np.tile([-0.5, -0.25, 0.0, 0.25], (4, 1))
    >>> mask = np.zeros((4, 4), bool); mask[:3, 2] = True         # three lines of four
    >>> row_fill(mask, phase)
    0.75
    """
    mask, phase = np.asarray(mask), np.asarray(phase, dtype=float)
    if mask.dtype != bool or mask.shape != phase.shape or mask.ndim != 2:
        raise ValueError(f"mask must be a 2-D bool array of the phase's shape {phase.shape}, got {mask.dtype} {mask.shape}")
    core = np.abs(np.nan_to_num(phase, nan=1.0)) < LINE_HALF_WIDTH
    lines = core.sum(axis=1)
    if not lines.any():
        raise ValueError("no pixel lies on a row line")
    covered = (mask & core).sum(axis=1)
    seen = lines > 0
    return float(np.mean(covered[seen] >= 0.5 * lines[seen]))


def _profiled(crbd_dir, *, n_frames: int, seed: int, n_bins: int, plants=("flat",)):
    """Yield ``(source, mask, profile, fill)`` for every CRBD image (two segmentations) and twin frame
    (segmented as the sweeps do, and its exact crop mask) of each plant model of ``plants``."""

    from . import crbd
    from ..segmentation import excess_green, segment_index
    from ..twin import PLANT_MODELS

    n_frames = check_int(n_frames, "n_frames", 1)
    plants = tuple(plants)
    for model in plants:
        if model not in PLANT_MODELS:
            raise ValueError(f"plants must hold models of {PLANT_MODELS}, got {model!r}")
    root = crbd.resolve_crbd_dir(crbd_dir)
    for number, path in crbd.list_images(root / "Images").items():
        rgb = crbd.read_image(path)
        phase = crbd.row_phase(crbd.read_ground_truth(crbd.ground_truth_path(root / "GT", number)))
        for name, mask in (("ExG above local mean", crbd.segment_crbd(rgb, **REAL_SEGMENTATION)),
                           ("ExG Otsu", segment_index(excess_green(rgb)))):
            yield "CRBD", name, folded_profile(mask, phase, n_bins=n_bins), row_fill(mask, phase)
    for crop in ("maize", "soybean"):
        sweep = Sweep(crop, "weed_5", (0.0,), per_offset=max(n_frames, 2), seed=seed, variants=())
        base, tint, _ = _setup(sweep)
        for model in plants:
            twin = base if model == base.plants else base.replace(plants=model)
            source = f"twin {crop}" if model == "flat" else f"twin {crop} ({model} plants)"
            for frame, mask in _segmented_frames(twin, tint, sweep.radius_ab, 0.0, n_frames):
                phase = twin.row_phase(frame.offset_m, frame.params["yaw_deg"])
                for name, m in (("segmented", mask), ("crop mask", frame.mask_crop)):
                    yield source, name, folded_profile(m, phase, n_bins=n_bins), row_fill(m, phase)


def row_profiles(crbd_dir=None, *, n_frames: int = 20, seed: int = 0, n_bins: int = 100, plants=("flat",)) -> dict:
    """Folded cross-row profiles of real rows (CRBD) and of the twin's rows (beyond the paper).

    The twin's plants are drawn, not photographed, and the paper's cannot be
    seen; CRBD's ground truth gives the rows of real images. Folding each
    mask onto one row period by its rows (:func:`folded_profile`) makes the
    two comparable without a camera model: the phase is in row spacings in
    both. Real images are segmented twice, with :func:`rowlib.study.crbd.segment_crbd`
    (excess green above its local mean, with the fixed :data:`REAL_SEGMENTATION`) and with
    Otsu's threshold of excess green; the twin's frames (weed_5, offset 0,
    indices ``0 .. n_frames - 1``) as the sweeps segment them, and also by
    their exact crop mask, for each plant model of ``plants``
    (:data:`rowlib.twin.PLANT_MODELS`).

    Returns
    -------
    profiles : dict
        ``(source, mask) -> (n_images, n_bins)`` array of profiles; the
        sources are ``"CRBD"``, ``"twin maize"`` and ``"twin soybean"``
        (the flat plants of the twin's default), and ``"twin maize (top
        plants)"`` ... for the other models.
    """
    rows = {}
    for source, mask, profile, _ in _profiled(crbd_dir, n_frames=n_frames, seed=seed, n_bins=n_bins, plants=plants):
        rows.setdefault((source, mask), []).append(profile)
    return {key: np.array(value) for key, value in rows.items()}


#: How close the twin's rows must come to real ones (:func:`row_calibration`): each of the
#: shape's numbers within the band that CRBD's own two segmentations span, widened by the margin.
CALIBRATION_MARGIN = {"line_cover": 0.10, "floor_cover": 0.05, "width50": 0.03, "tail_ratio": 0.5, "fill": 0.10}

#: The growth stage of a row profile: the mean of its folded profile, the share of the ground between the
#: rows that plants cover. :func:`row_calibration` holds each twin crop against the CRBD photographs whose
#: stage lies within this factor of the twin's: rows at the same stage, since how rows fill and how sharp
#: their edges are changes as the plants grow.
STAGE_FACTOR = 1.25


def _check_stage_factor(stage_factor, *, allow_none: bool = True):
    """Raise unless ``stage_factor`` is a finite number above 1 (or None, every photograph, where allowed)."""
    if stage_factor is None and allow_none:
        return
    if isinstance(stage_factor, bool) or not isinstance(stage_factor, (int, float)) or \
            not np.isfinite(stage_factor) or stage_factor <= 1:
        allowed = "a finite number above 1" + (" or None" if allow_none else "")
        raise ValueError(f"stage_factor must be {allowed}, got stage_factor={stage_factor!r}")


def _at_stage(stages, stage: float, stage_factor: float) -> np.ndarray:
    """Which of ``stages`` lie within ``stage_factor`` of ``stage`` (:data:`STAGE_FACTOR`)."""
    stages = np.asarray(stages, dtype=float)
    return (stages >= stage / stage_factor) & (stages <= stage * stage_factor)


def _shapes(crbd_dir, *, n_frames: int, seed: int, n_bins: int, plants) -> pd.DataFrame:
    """One row per image and mask: source, mask, ``stage`` and the numbers of :data:`CALIBRATION_MARGIN`."""
    rows = []
    for source, mask, profile, fill in _profiled(crbd_dir, n_frames=n_frames, seed=seed, n_bins=n_bins,
                                                 plants=plants):
        shape = profile_shape(profile)
        rows.append(dict(source=source, mask=mask, stage=float(profile.mean()),
                         **{name: shape[name] for name in CALIBRATION_MARGIN if name != "fill"}, fill=fill))
    return pd.DataFrame(rows)


def _band(real: pd.DataFrame) -> tuple:
    """The tolerance around real rows: the range of the per-segmentation medians, widened by the margin."""
    medians = real.groupby("mask")[list(CALIBRATION_MARGIN)].median()
    margin = pd.Series(CALIBRATION_MARGIN)
    return medians.min() - margin, medians.max() + margin


def _calibration_table(shapes: pd.DataFrame, stage_factor) -> pd.DataFrame:
    """:func:`row_calibration`'s table from :func:`_shapes` (``stage_factor`` None: every CRBD photograph)."""
    names = list(CALIBRATION_MARGIN)
    table = shapes.groupby(["source", "mask"], sort=False)[["stage"] + names].median()
    table.insert(0, "n_images", shapes.groupby(["source", "mask"], sort=False).size())
    real = shapes[shapes.source == "CRBD"]
    low_all, high_all = _band(real)
    twin = [key for key in table.index if key[0] != "CRBD" and key[1] == "segmented"]
    extra, verdicts = [], {}
    for key in twin:
        stage = table.loc[key, "stage"]
        if stage_factor is None:
            low, high = low_all, high_all
        else:
            near = real[_at_stage(real.stage, stage, stage_factor)]
            if near.empty:
                raise ValueError(f"no CRBD photograph has a stage within stage_factor={stage_factor} of {key[0]}'s "
                                 f"{stage:.3f}")
            low, high = _band(near)
            for mask, group in near.groupby("mask"):
                extra.append(pd.Series(dict(n_images=len(group), **group[["stage"] + names].median()),
                                       name=(f"CRBD at the stage of {key[0]}", mask)))
            extra += [low.rename((f"CRBD band at the stage of {key[0]}", "low")),
                      high.rename((f"CRBD band at the stage of {key[0]}", "high"))]
        ok = {f"{name}_ok": bool(low[name] <= table.loc[key, name] <= high[name]) for name in names}
        ok["within"] = all(ok.values())
        ok["within_all_images"] = all(low_all[n] <= table.loc[key, n] <= high_all[n] for n in names)
        verdicts[key] = ok
    verdict = pd.DataFrame(list(verdicts.values()), index=pd.MultiIndex.from_tuples(list(verdicts),
                                                                                  names=["source", "mask"]))
    table = table.join(verdict.astype(object))
    band = pd.DataFrame([low_all, high_all], index=pd.MultiIndex.from_tuples(
        [("CRBD band", "low"), ("CRBD band", "high")], names=["source", "mask"]))
    out = pd.concat([table, pd.DataFrame(extra), band])
    out.index = pd.MultiIndex.from_tuples(out.index, names=["source", "mask"])
    return out


def row_calibration(crbd_dir=None, *, n_frames: int = 20, seed: int = 0, plants=("flat", "top", "standing"),
                    n_bins: int = 100, stage_factor=STAGE_FACTOR) -> pd.DataFrame:
    """The twin's row profile against CRBD's, for each plant model: the calibration of step 1.

    For every source (CRBD's two segmentations; each crop and plant model of
    the twin, segmented as the sweeps do), the medians over its images of
    the growth ``stage`` (:data:`STAGE_FACTOR`), of :func:`profile_shape`'s
    ``line_cover``, ``floor_cover``, ``width50`` and ``tail_ratio`` and of
    :func:`row_fill`. The twin's rows are calibrated when each number lies in
    the band of CRBD's two segmentations widened by :data:`CALIBRATION_MARGIN`
    (how much the two ways of reading the same photographs disagree is the
    measure of what "like real rows" can mean). The band is that of the CRBD
    photographs at the twin crop's growth stage: their stage within
    ``stage_factor`` of the twin's. CRBD's crops are not the paper's, and most
    of its photographs show rows just after emergence, narrower and gappier
    than rows of plants 0.3-0.5 m tall; ``within_all_images`` says whether the
    twin's rows also lie in the band of all 56 photographs.

    Parameters
    ----------
    stage_factor : float > 1 or None, optional
        How near in stage a CRBD photograph must be to count; None: every
        photograph (the band of ``within_all_images``).

    Returns
    -------
    table : DataFrame
        Index (source, mask); ``n_images``, the six medians, and for the
        twin's segmented rows ``within`` (every number within tolerance),
        ``within_all_images`` and, per number, ``<name>_ok``. The rows
        ``("CRBD at the stage of <source>", <mask>)`` give the photographs at
        each twin source's stage and ``("CRBD band at the stage of <source>",
        "low" | "high")`` their tolerance; the last rows, ``("CRBD band",
        "low" | "high")``, the tolerance of all photographs.

    Raises
    ------
    ValueError
        If ``stage_factor`` is not None nor a number above 1, or no CRBD
        photograph lies within it of a twin source's stage.
    """
    _check_stage_factor(stage_factor)
    shapes = _shapes(crbd_dir, n_frames=n_frames, seed=seed, n_bins=n_bins, plants=plants)
    return _calibration_table(shapes, stage_factor)


def profiles_at_stage(profiles: dict, source: str, *, stage_factor: float = STAGE_FACTOR) -> dict:
    """The CRBD profiles of :func:`row_profiles` at the growth stage of a twin ``source``.

    The stage of a profile is its mean (:data:`STAGE_FACTOR`); the twin's is
    the median over its segmented frames, as in :func:`row_calibration`.

    Returns
    -------
    profiles : dict
        ``(f"CRBD at the stage of {source}", mask) -> (n, n_bins)`` array for each
        CRBD segmentation with at least one photograph within ``stage_factor``.

    Raises
    ------
    ValueError
        If ``stage_factor`` is not a finite number above 1, or ``profiles``
        hold no segmented rows of ``source``.
    """
    _check_stage_factor(stage_factor, allow_none=False)
    if (source, "segmented") not in profiles:
        raise ValueError(f"profiles hold no segmented rows of source={source!r}")
    stage = float(np.median(profiles[(source, "segmented")].mean(axis=1)))
    out = {}
    for (name, mask), array in profiles.items():
        if name == "CRBD":
            near = array[_at_stage(array.mean(axis=1), stage, stage_factor)]
            if len(near):
                out[(f"CRBD at the stage of {source}", mask)] = near
    return out


def stage_sensitivity(crbd_dir=None, *, n_frames: int = 20, seed: int = 0, factors=(None, STAGE_FACTOR, 1.5),
                      n_bins: int = 100) -> pd.DataFrame:
    """How the calibration's verdict on the default (flat) twin depends on the stage window.

    One row per ``stage_factor`` of ``factors`` (None: every photograph) and
    twin crop: the number of CRBD photographs in the window (over both
    segmentations), ``within`` and each ``<name>_ok`` of :func:`row_calibration`.
    Each factor is checked as :func:`row_calibration` checks ``stage_factor``,
    before any profile is computed.
    """
    for factor in factors:
        _check_stage_factor(factor)
    shapes = _shapes(crbd_dir, n_frames=n_frames, seed=seed, n_bins=n_bins, plants=("flat",))
    rows = []
    for factor in factors:
        table = _calibration_table(shapes, factor)
        for crop in ("maize", "soybean"):
            source = f"twin {crop}"
            verdict = table.loc[(source, "segmented")]
            if factor is None:
                n = int(table.loc["CRBD", "n_images"].sum())
            else:
                n = int(table.loc[f"CRBD at the stage of {source}", "n_images"].sum())
            rows.append(dict(stage_factor="all images" if factor is None else factor, source=source,
                             n_crbd_profiles=n, within=bool(verdict["within"]),
                             **{f"{name}_ok": bool(verdict[f"{name}_ok"]) for name in CALIBRATION_MARGIN}))
    return pd.DataFrame(rows)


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
