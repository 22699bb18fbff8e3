"""Where each method measures: sensitivity of the estimates to the rows' yaw (beyond the paper).

The twin yaws every frame's rows by up to ``vp_noise_deg`` (the paper's "noise
of the vanishing point", section 2.4) about the ground point at the image
centre, where the offset is defined. A method that in effect reads the rows at
a ground distance ``Y_eff`` then adds ``tan(yaw) * (Y_eff - Y_pivot)`` to the
offset, a term that is a large part of the precision of Tables 1-4.

:func:`yaw_pivot_whatif` asks the converse question: how would the reproduction
check (:mod:`rowlib.study.check`) come out if the paper's rows had yawed about
another point? ``python -m rowlib.study.sensitivity`` (``make whatif``) writes its
table to ``results/tables/beyond_yaw_pivot.csv``. It is a what-if, never the
reproduction: the pivot stays the twin's documented default everywhere else.
:func:`yaw_range_whatif` does the same for smaller yaws (none, 2.5 degrees, and
the paper's 5 degrees read in the image instead of on the ground;
``beyond_yaw_range.csv``), and :func:`hist_window_whatif` for bird's-eye
windows of the single histogram that reach farther than its default, which is
centred on the pivot (``beyond_hist_window.csv``); :func:`hist_peak_whatif`
lets both histogram methods read the rows at the bin of the folded maximum,
as the paper words it, instead of the phase of the fundamental
(``beyond_hist_peak.csv``); :func:`lens_whatif` gives the camera an ideal lens
or one twice as strong as the default (``beyond_lens.csv``);
:func:`template_width_whatif` narrows the pattern method's templates below
the width the rows measure on the twin (``beyond_template_width.csv``), and
:func:`combined_whatif` joins the two choices that each brought the check
closest to the paper, to bound what the open choices can do together
(``beyond_combined.csv``).

:func:`plant_noise_scatter` looks at the scatter that remains without any yaw:
every method follows the frame-to-frame wander of the crop's own lateral
position, which the plants' dither, rotation and asymmetric shapes
(:class:`~rowlib.twin.FieldTwin` ``plant_dither_m``, ``plant_rotation_deg``,
``mirrored_plants``) make; it measures each method with them switched off in
turn (``results/tables/beyond_plant_noise.csv``, also
written by ``make whatif``). :func:`plant_noise_whatif` runs the whole
reduced check on such quieter twins, a calibration of the twin's plants
that the paper's wording leaves open (``beyond_plant_noise_check.csv``);
:func:`weed_size_whatif` does the same with smaller and larger weeds at the
same cover, the calibration of the weeds (``beyond_weed_size.csv``), and
:func:`plant_size_whatif` with smaller and larger plants, whose size the
methods know (``beyond_plant_size.csv``).

:func:`error_tails` measures how much of the precision of Tables 1-4 comes
from a few frames far off (``beyond_error_tail.csv``).

:func:`pattern_confidence_ceiling` looks at the pattern method's confidence,
Eq. (2), which on the twin stays 0.1-0.2 below the paper's at every weed and
missing-plant level: it sets the confidence of the frames beside that of a
mask equal to the in-phase template (rows that fill their band and nothing
else) and measures how much of the band the twin's rows fill
(``results/tables/beyond_pattern_confidence.csv``, also written by
``make whatif``).

:func:`row_profiles` grounds that in real images: it folds the masks of the
CRBD images (by their ground-truth rows) and of the twin's frames (by their
true rows) onto one row period, and :func:`profile_summary` says how full and
how sharp-edged each source's rows are (notebook 08, Figure 4).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import pandas as pd

from ..camera import PAPER_DIST, Camera
from .sweeps import SERIES, VARIANTS, Sweep, _setup, run_sweeps
from .metrics import error_tail
from .results import TABLES_DIR, save_table
from .._validate import check_below, check_finite, check_int, check_positive
from ..segmentation import segment_lab
from ..twin.field import PLANT_DITHER_M, PLANT_ROTATION_DEG, WEED_DIAMETER_M, check_weed_diameter

__all__ = ["yaw_sensitivity", "yaw_pivot_whatif", "whatif_pivots", "plant_noise_scatter", "PLANT_NOISE_SETTINGS",
           "pattern_confidence_ceiling", "band_cover", "CONFIDENCE_SETTINGS", "yaw_range_whatif", "whatif_yaw_ranges",
           "ground_yaw_for_image_angle", "hist_window_whatif", "whatif_hist_windows", "hist_peak_whatif", "error_tails",
           "folded_profile", "profile_shape", "LINE_HALF_WIDTH", "row_profiles", "profile_summary",
           "whatif_lenses", "lens_whatif", "whatif_template_widths", "template_width_whatif",
           "combined_whatif", "whatif_plant_noise", "plant_noise_whatif", "whatif_weed_sizes", "weed_size_whatif",
           "whatif_plant_sizes", "plant_size_whatif"]

#: The twins of :func:`plant_noise_scatter`: label -> FieldTwin parameters changed.
PLANT_NOISE_SETTINGS = {
    "as drawn": {},
    "no dither": dict(plant_dither_m=0.0),
    "no rotation": dict(plant_rotation_deg=0.0),
    "neither": dict(plant_dither_m=0.0, plant_rotation_deg=0.0),
    "mirrored sprites": dict(mirrored_plants=True),
    "none of the three": dict(plant_dither_m=0.0, plant_rotation_deg=0.0, mirrored_plants=True),
}

#: The twins of :func:`pattern_confidence_ceiling`: label -> FieldTwin parameters changed.
CONFIDENCE_SETTINGS = {
    "as drawn": {},
    "no yaw": dict(vp_noise_deg=0.0),
    "clean rows": dict(vp_noise_deg=0.0, weed_cover=0.0, missing=0.0, shading=False),
}


def _segmented_frames(twin, tint, radius_ab, offset_m, n_frames):
    """Frames ``0 .. n_frames - 1`` of ``twin`` at ``offset_m`` and their masks, segmented as the
    sweeps segment them: yields (frame, mask)."""
    for index in range(n_frames):
        frame = twin.render(offset_m, index=index)
        yield frame, segment_lab(frame.rgb, target_ab=tint, radius_ab=radius_ab)


def _measure_frames(twin, tint, radius_ab, algorithms, offset_m, n_frames):
    """Each algorithm's estimates on frames ``0 .. n_frames - 1`` of ``twin`` at ``offset_m``
    (:func:`_segmented_frames`); returns (frame parameters, {variant: estimates array})."""
    params, estimates = [], {v: [] for v, _ in algorithms}
    for frame, mask in _segmented_frames(twin, tint, radius_ab, offset_m, n_frames):
        params.append(frame.params)
        for variant, algorithm in algorithms:
            estimates[variant].append(algorithm.measure(mask).offset_m)
    return params, {v: np.asarray(e) for v, e in estimates.items()}


def yaw_sensitivity(crop: str, condition: str = "weed_5", *, n_frames: int = 40, seed: int = 0,
                    variants=VARIANTS) -> pd.DataFrame:
    """How each method's estimate follows the rows' yaw (an analysis beyond the paper).

    The twin yaws every frame's rows by up to ``vp_noise_deg`` about the ground
    point at the image centre, where the offset is defined. A method that in
    effect measures the rows at a ground distance ``Y_eff`` then reads
    ``tan(yaw) * (Y_eff - Y_pivot)`` on top of the offset. On ``n_frames``
    frames at offset 0 (the frames of the sweeps) this fits ``estimate =
    slope * tan(yaw) + c`` per variant.

    Returns
    -------
    table : DataFrame
        Index (algorithm, variant): ``slope_m`` (``Y_eff - Y_pivot``),
        ``sd_mm`` (scatter of the estimates) and ``sd_without_yaw_mm`` (of
        the residuals of the fit: the scatter the yaw does not explain).
    """
    n_frames = check_int(n_frames, "n_frames", 3, "a line fit needs a spread")
    sweep = Sweep(crop, condition, (0.0,), per_offset=n_frames, seed=seed, variants=tuple(variants))
    twin, tint, algorithms = _setup(sweep)
    params, estimates = _measure_frames(twin, tint, sweep.radius_ab, algorithms, 0.0, n_frames)
    t = np.tan(np.radians([p["yaw_deg"] for p in params]))
    rows = []
    for variant, e in estimates.items():
        slope, icpt = np.polyfit(t, e, 1)
        rows.append(dict(algorithm=variant.algorithm, variant=variant.variant, slope_m=float(slope),
                         sd_mm=float(1e3 * e.std()), sd_without_yaw_mm=float(1e3 * (e - slope * t - icpt).std())))
    return pd.DataFrame(rows).set_index(["algorithm", "variant"])


def plant_noise_scatter(crop: str, condition: str = "weed_5", *, offset_m: float = 0.0, n_frames: int = 40,
                        seed: int = 0, variants=VARIANTS, settings: dict | None = None) -> pd.DataFrame:
    """Scatter of every method without the rows' yaw, with the plants' own noise switched off in turn.

    The frames are those of the sweeps (same seed and indices) with
    ``vp_noise_deg = 0``; the algorithms, their templates and the target tint
    stay those of the twin as drawn (what a user would have), and only the
    twin that renders the frames changes, as ``settings`` says
    (:data:`PLANT_NOISE_SETTINGS` by default).

    Returns
    -------
    table : DataFrame
        Index (setting, algorithm, variant): ``sd_mm`` (scatter of the
        estimates over the frames) and ``bias_mm`` (their mean minus the true
        offset).
    """
    n_frames = check_int(n_frames, "n_frames", 2, "a scatter needs two frames")
    settings = PLANT_NOISE_SETTINGS if settings is None else dict(settings)
    if not settings:
        raise ValueError("settings must name at least one twin")
    sweep = Sweep(crop, condition, (float(offset_m),), per_offset=n_frames, seed=seed,
                  variants=tuple(variants), vp_noise_deg=0.0)
    twin, tint, algorithms = _setup(sweep)
    rows = []
    for label, changes in settings.items():
        render_twin = twin._with(**changes) if changes else twin
        _, estimates = _measure_frames(render_twin, tint, sweep.radius_ab, algorithms, offset_m, n_frames)
        for variant, e in estimates.items():
            rows.append(dict(setting=label, algorithm=variant.algorithm, variant=variant.variant,
                             sd_mm=float(1e3 * e.std()), bias_mm=float(1e3 * (e.mean() - offset_m))))
    return pd.DataFrame(rows).set_index(["setting", "algorithm", "variant"])


def band_cover(mask, band) -> tuple:
    """How a crop mask fills a template's band: (fill, outside).

    ``fill`` is the fraction of the band's pixels that the mask covers,
    ``outside`` the fraction of the other pixels that it covers; a mask equal
    to the band gives (1, 0).

    Examples
    --------
    >>> band = np.array([[True, True, False, False]])
    >>> band_cover(np.array([[True, False, True, False]]), band)
    (0.5, 0.5)
    """
    mask, band = np.asarray(mask), np.asarray(band)
    if mask.shape != band.shape or mask.dtype != bool or band.dtype != bool:
        raise ValueError(f"mask and band must be bool arrays of one shape, got mask {mask.dtype} {mask.shape} "
                         f"and band {band.dtype} {band.shape}")
    n_in, n_out = np.count_nonzero(band), np.count_nonzero(~band)
    if n_in == 0 or n_out == 0:
        raise ValueError(f"band must hold both on and off pixels, got {n_in} on and {n_out} off")
    return float(np.count_nonzero(mask & band) / n_in), float(np.count_nonzero(mask & ~band) / n_out)


def pattern_confidence_ceiling(crop: str, condition: str = "weed_5", *, n_frames: int = 20, seed: int = 0,
                               settings: dict | None = None) -> pd.DataFrame:
    """The pattern method's confidence (Eq. (2)) against the most its rows could give (beyond the paper).

    Eq. (2) depends on how crisply the rows fill the template's band: a mask
    equal to the in-phase template gives its ceiling. On the frames at offset
    0 of the sweeps (same seed and indices) this measures Pattern/All Lines,
    with its templates and the target tint of the twin as drawn, while the
    twin that renders the frames changes as ``settings`` says
    (:data:`CONFIDENCE_SETTINGS` by default: as drawn, without the yaw, and
    with clean rows: no yaw, weeds, missing plants or shade).

    Returns
    -------
    table : DataFrame
        Index setting: ``confidence`` (mean over the segmented frames),
        ``confidence_exact_mask`` (on the twin's exact crop mask: no
        segmentation, no weeds), ``band_fill`` and ``crop_outside`` (the
        crop mask against the in-phase template, :func:`band_cover`, mean over
        the frames) and ``ceiling`` (Eq. (2) of the in-phase template itself).
    """
    n_frames = check_int(n_frames, "n_frames", 1)
    settings = CONFIDENCE_SETTINGS if settings is None else dict(settings)
    if not settings:
        raise ValueError("settings must name at least one twin")
    variant = next(v for v in VARIANTS if (v.algorithm, v.variant) == ("Pattern", "All Lines"))
    sweep = Sweep(crop, condition, (0.0,), per_offset=max(n_frames, 2), seed=seed, variants=(variant,))
    twin, tint, ((_, pattern),) = _setup(sweep)
    k = int(np.argmin(np.abs(pattern.offsets_m)))
    if pattern.offsets_m[k] != 0.0:
        raise ValueError("the pattern method's templates must include offset 0")
    band = pattern.templates[k]                         # all lines: the in-phase template, (H, W)
    ceiling = pattern.measure(band).confidence
    rows = []
    for label, changes in settings.items():
        render_twin = twin._with(**changes) if changes else twin
        conf, exact, fill, outside = [], [], [], []
        for frame, mask in _segmented_frames(render_twin, tint, sweep.radius_ab, 0.0, n_frames):
            conf.append(pattern.measure(mask).confidence)
            exact.append(pattern.measure(frame.mask_crop).confidence)
            f, o = band_cover(frame.mask_crop, band)
            fill.append(f)
            outside.append(o)
        rows.append(dict(setting=label, confidence=float(np.mean(conf)), confidence_exact_mask=float(np.mean(exact)),
                         band_fill=float(np.mean(fill)), crop_outside=float(np.mean(outside)), ceiling=ceiling))
    return pd.DataFrame(rows).set_index("setting")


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
    (excess green above its local mean, as the CRBD evaluation does) and with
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
        real["ExG above local mean"].append(folded_profile(crbd.segment_crbd(rgb), phase, n_bins=n_bins))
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


def whatif_pivots(camera: Camera | None = None) -> dict:
    """Candidate yaw pivots, label -> ground distance Y in metres (None: the twin's default).

    The camera's foot (a yaw of the camera about its own vertical axis), the
    nearest and farthest ground points on the image's centre column, the
    image centre (the twin's default) and 0.2 m beyond it (about where the
    pattern method reads the rows, :func:`yaw_sensitivity`).
    """
    cam = Camera.paper() if camera is None else camera
    return {"camera foot": 0.0, "image bottom": _centre_column_y(cam, cam.size[0] - 1),
            "image centre (default)": None, "0.2 m beyond the centre": _centre_column_y(cam, cam.cy) + 0.2,
            "image top": _centre_column_y(cam, 0)}


def _centre_column_y(camera: Camera, v: float) -> float:
    """Ground distance Y seen at image row ``v`` of the centre column (ideal lens)."""
    return float(camera.image_to_ground(camera.cx, v, distorted=False)[1])


def yaw_pivot_whatif(pivots: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                     workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check with the rows yawed about other points (beyond the paper).

    Runs the reduced experiment of ``make check`` once per pivot and compares
    it with the paper as :func:`rowlib.study.check.check_report` does.

    Parameters
    ----------
    pivots : dict, optional
        Label -> ``yaw_pivot_m`` (None: the twin's default); :func:`whatif_pivots`
        by default.

    Returns
    -------
    table : DataFrame
        One row per pivot: ``pivot``, ``yaw_pivot_m`` (the distance used),
        ``within_tolerance`` (fraction of the counted cells), ``table_N`` for
        each counted table, one boolean column per claim, and ``passed``.
    """
    pivots = whatif_pivots() if pivots is None else dict(pivots)
    if not pivots:
        raise ValueError("pivots must name at least one pivot")
    camera = Camera.paper()
    centre_y = _centre_column_y(camera, camera.cy)        # the twin's default pivot
    cases = {label: (centre_y if p is None else float(p), dict(yaw_pivot_m=p)) for label, p in pivots.items()}
    return _check_whatif("pivot", "yaw_pivot_m", cases, per_offset=per_offset, step_m=step_m, seed=seed,
                         workers=workers, progress=progress)


def whatif_yaw_ranges(camera: Camera | None = None) -> dict:
    """Candidate yaw ranges, label -> largest ground yaw in degrees (None: the twin's default, 5).

    The paper's "noise of +-5 deg of the vanishing point" does not say in
    which plane the 5 degrees lie. The twin reads them on the ground; read in
    the image, as the angle the centre row's image turns through at the image
    centre, they are a smaller yaw on the ground (:func:`ground_yaw_for_image_angle`).
    Half the default and no yaw at all bracket them.
    """
    cam = Camera.paper() if camera is None else camera
    return {"no yaw": 0.0, "2.5 deg on the ground": 2.5,
            "5 deg in the image": ground_yaw_for_image_angle(cam, 5.0),
            "5 deg on the ground (default)": None}


def ground_yaw_for_image_angle(camera: Camera, image_angle_deg: float) -> float:
    """Ground yaw (degrees) of a row through the image centre's ground point whose image there
    turns ``image_angle_deg`` from the vertical (ideal lens).

    Examples
    --------
    >>> round(ground_yaw_for_image_angle(Camera.paper(), 5.0), 2)   # the image stretches the yaw
    3.7
    """
    from scipy.optimize import brentq

    target = check_below(image_angle_deg, "image_angle_deg", 0.0, 45.0)
    y0 = _centre_column_y(camera, camera.cy)
    dy = 1e-3

    def image_angle(yaw_deg):
        t = np.tan(np.radians(yaw_deg))
        u, v = camera.ground_to_image(np.array([-t * dy, t * dy]), np.array([y0 - dy, y0 + dy]), distorted=False)
        return float(np.degrees(np.arctan2(u[1] - u[0], v[0] - v[1]))) - target

    return 0.0 if target == 0.0 else float(brentq(image_angle, 0.0, 60.0, xtol=1e-9))


def yaw_range_whatif(ranges: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                     workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check with smaller yaws of the rows (beyond the paper).

    As :func:`yaw_pivot_whatif`, once per range of ``ranges`` (label ->
    ``vp_noise_deg``, None: the default; :func:`whatif_yaw_ranges` by
    default); the table's first columns are ``yaw`` and ``vp_noise_deg``.
    """
    ranges = whatif_yaw_ranges() if ranges is None else dict(ranges)
    if not ranges:
        raise ValueError("ranges must name at least one yaw range")
    default = Sweep.__dataclass_fields__["vp_noise_deg"].default
    cases = {label: (default if r is None else float(r), dict(vp_noise_deg=r)) for label, r in ranges.items()}
    return _check_whatif("yaw", "vp_noise_deg", cases, per_offset=per_offset, step_m=step_m, seed=seed,
                         workers=workers, progress=progress)


def whatif_hist_windows(camera: Camera | None = None) -> dict:
    """Candidate bird's-eye windows of the single histogram, label -> farthest ground distance Y in metres
    (None: :class:`~rowlib.single_histogram.SingleHistogram`'s default).

    Every window starts at the ground seen at the bottom of the image centre
    and spans ``x_range_m`` = +-1.2 m. The default ends as far beyond the
    image centre's ground point (the yaw pivot) as it starts before it, so
    that a yaw of the rows barely moves the fold; the paper only says that the
    image is corrected to the ground. The others reach 2.0 m and the top of
    the image (the whole view, as far as +-1.2 m covers it).
    """
    cam = Camera.paper() if camera is None else camera
    return {"centred on the pivot (default)": None, "to 2.0 m": 2.0, "to the image top": _centre_column_y(cam, 0)}


def hist_window_whatif(windows: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                       workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check with other bird's-eye windows for the single histogram (beyond the paper).

    As :func:`yaw_pivot_whatif`, once per window of ``windows`` (label ->
    farthest ground Y in metres, None: the default; :func:`whatif_hist_windows`
    by default): both Hist variants get ``y_range_m`` = (nearest ground of the
    image centre column, Y), every other variant and the twin stay as they
    are. The table's first columns are ``window`` and ``y_far_m``.
    """
    windows = whatif_hist_windows() if windows is None else dict(windows)
    if not windows:
        raise ValueError("windows must name at least one window")
    camera = Camera.paper()
    y_near = _centre_column_y(camera, camera.height - 1)
    default_far = 2.0 * _centre_column_y(camera, camera.cy) - y_near   # SingleHistogram's default window
    cases = {}
    for label, y_far in windows.items():
        if y_far is None:
            cases[label] = (default_far, dict(variants=None))
            continue
        y_far = check_finite(y_far, "y_far_m")
        if not y_far > y_near:
            raise ValueError(f"y_far_m must be beyond the nearest ground seen, {y_near:.3f} m, got y_far_m={y_far!r}")
        cases[label] = (y_far, dict(variants=_variants_with(("Hist",), y_range_m=(y_near, y_far))))
    return _check_whatif("window", "y_far_m", cases, per_offset=per_offset, step_m=step_m, seed=seed,
                         workers=workers, progress=progress)


def hist_peak_whatif(*, per_offset: int = 12, step_m: float = 0.02, seed: int = 0, workers=None,
                     progress: bool = False) -> pd.DataFrame:
    """The reproduction check with the histogram methods reading the paper's maximum (beyond the paper).

    As :func:`yaw_pivot_whatif`, twice: with the phase of the folded
    histogram's fundamental (the default of both histogram methods) and with
    the bin of its maximum (``peak="maximum"``,
    :func:`~rowlib.measurement.fold_histogram`), as the paper words it, for
    every Hists and Hist variant. The table's first columns are ``peak`` and
    ``maximum`` (1.0 for the maximum, 0.0 for the fundamental).
    """
    maximum = _variants_with(("Hists", "Hist"), peak="maximum")
    cases = {"fundamental (default)": (0.0, dict(variants=None)),
             "maximum (the paper's words)": (1.0, dict(variants=maximum))}
    return _check_whatif("peak", "maximum", cases, per_offset=per_offset, step_m=step_m, seed=seed,
                         workers=workers, progress=progress)


def whatif_lenses() -> dict:
    """Candidate lenses, label -> (k1, k2, p1, p2, k3) (None: :data:`~rowlib.camera.PAPER_DIST`).

    The paper names its lens (C-mount, 6 mm, 45 x 60 degrees) but not its
    distortion. An ideal lens, the default and a lens twice as strong (the
    image corner 23 % towards the centre instead of 11 %, still one-to-one
    over the image) bracket what such a lens can be.
    """
    k1, k2 = PAPER_DIST[:2]
    return {"ideal lens": (0.0,) * 5, "default": None, "twice the default": (2 * k1, 2 * k2, 0.0, 0.0, 0.0)}


def lens_whatif(lenses: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check with other lens distortions (beyond the paper).

    As :func:`yaw_pivot_whatif`, once per lens of ``lenses`` (label ->
    ``lens_dist`` of :class:`~rowlib.study.sweeps.Sweep`, None: the default;
    :func:`whatif_lenses` by default). The twin distorts its frames with that
    lens and every method knows it (the pattern templates, the "No Dist."
    corrections), as a calibrated user's would. The table's first columns are
    ``lens`` and ``k1``, its last ``hists_with_dist_weed_mm_maize`` and
    ``..._soybean``: the mean precision of the multiple-band histograms on
    the distorted frames over the weed columns (Tables 1 and 3), the method a
    stronger lens should hurt most.
    """
    lenses = whatif_lenses() if lenses is None else dict(lenses)
    if not lenses:
        raise ValueError("lenses must name at least one lens")
    cases = {label: (PAPER_DIST[0] if d is None else d[0], dict(lens_dist=d)) for label, d in lenses.items()}
    return _check_whatif("lens", "k1", cases, extra=_hists_with_dist_weed_mm, per_offset=per_offset, step_m=step_m,
                         seed=seed, workers=workers, progress=progress)


def whatif_template_widths() -> dict:
    """Candidate widths of the pattern templates, label -> factor on the default width (None: the default).

    The paper builds its templates from "the average height and width of the
    plants" and does not say how a user measures that width. The default is
    the band the rows cover at least half of the time
    (:meth:`~rowlib.twin.FieldTwin.row_width_m`, 0.32 m in maize, 0.24 m in
    soybean), the widest band in which a pixel is more often plant than
    soil. Narrower templates keep only the core of the rows.
    """
    return {"as the rows measure (default)": None, **{f"{f:.1f} of it": f for f in (0.9, 0.8, 0.7, 0.6, 0.5)}}


def template_width_whatif(widths: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                          workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check with narrower or wider pattern templates (beyond the paper).

    As :func:`yaw_pivot_whatif`, once per width of ``widths`` (label ->
    factor on the default template width, None: the default;
    :func:`whatif_template_widths` by default): the three Pattern variants get
    ``plant_width_factor``, the histogram methods and the twin stay as they
    are. The table's first columns are ``width`` and ``factor``, its last the
    Pattern/All Lines precision at the least and the most weeds of each crop
    (``pattern_all_weed_5_mm_maize`` ...), between which a narrower template
    trades precision for robustness.
    """
    widths = whatif_template_widths() if widths is None else dict(widths)
    if not widths:
        raise ValueError("widths must name at least one template width")
    cases = {}
    for label, factor in widths.items():
        if factor is None:
            cases[label] = (1.0, dict(variants=None))
            continue
        factor = check_positive(factor, "factor")
        cases[label] = (factor, dict(variants=_variants_with(("Pattern",), plant_width_factor=factor)))
    return _check_whatif("width", "factor", cases, extra=_pattern_all_weed_ends_mm, per_offset=per_offset,
                         step_m=step_m, seed=seed, workers=workers, progress=progress)


def combined_whatif(*, per_offset: int = 12, step_m: float = 0.02, seed: int = 0, workers=None,
                    progress: bool = False) -> pd.DataFrame:
    """The reproduction check with the best open choices joined (beyond the paper).

    Each what-if above changes one choice the paper leaves open; the two that
    brought the check closest to the paper are the yaw pivot 0.2 m beyond the
    image centre (:func:`whatif_pivots`) and pattern templates 0.7-0.8 times
    as wide as the rows measure (:func:`whatif_template_widths`). Joined, and
    with the yaw removed altogether beside them, they bound how close the
    choices left open can bring the check: if the bar is missed here, no
    combination of those choices explains the gap. As :func:`yaw_pivot_whatif`,
    once per case; the first row is the default. The table's columns are
    those of :func:`template_width_whatif`, with ``case`` first and the
    pivot and the yaw range after ``factor``.
    """
    camera = Camera.paper()
    beyond_m = whatif_pivots(camera)["0.2 m beyond the centre"]
    centre_m = _centre_column_y(camera, camera.cy)

    narrow = {f: _variants_with(("Pattern",), plant_width_factor=f) for f in (0.8, 0.7)}
    cases = {"default": (1.0, dict(variants=None)),
             "pivot 0.2 m beyond the centre, templates 0.8 wide": (0.8, dict(yaw_pivot_m=beyond_m,
                                                                            variants=narrow[0.8])),
             "pivot 0.2 m beyond the centre, templates 0.7 wide": (0.7, dict(yaw_pivot_m=beyond_m,
                                                                            variants=narrow[0.7])),
             "no yaw, templates 0.8 wide": (0.8, dict(vp_noise_deg=0.0, variants=narrow[0.8]))}
    table = _check_whatif("case", "factor", cases, extra=_pattern_all_weed_ends_mm, per_offset=per_offset,
                          step_m=step_m, seed=seed, workers=workers, progress=progress)
    changes = [c for _, c in cases.values()]
    table.insert(2, "yaw_pivot_m", [centre_m if c.get("yaw_pivot_m") is None else c["yaw_pivot_m"] for c in changes])
    table.insert(3, "vp_noise_deg", [c.get("vp_noise_deg", Sweep.vp_noise_deg) for c in changes])
    return table


def whatif_plant_noise() -> dict:
    """Candidate plant noise of the twin, label -> options of the sweeps (empty: the twin as drawn).

    The paper places its plant images "with slight random rotation, random
    axial flip ... and dither respect theoretical position" and gives no
    sizes; the twin's defaults are a 12 mm dither and rotations up to 8
    degrees (:data:`~rowlib.twin.PLANT_DITHER_M`,
    :data:`~rowlib.twin.PLANT_ROTATION_DEG`). Changing them is a global
    calibration of the twin (one model per crop), not a per-cell one. The
    cases halve both, remove both, remove both and make every sprite
    symmetric, and last the same without the rows' yaw: the cleanest twin
    these switches give, a bound rather than a candidate.
    """
    clean = dict(plant_dither_m=0.0, plant_rotation_deg=0.0)
    return {"as drawn (default)": {},
            "slight: dither 6 mm, rotation 4 deg": dict(plant_dither_m=0.006, plant_rotation_deg=4.0),
            "no dither, no rotation": clean,
            "none of the three (symmetric sprites too)": clean | dict(mirrored_plants=True),
            "none of the three, and no yaw": clean | dict(mirrored_plants=True, vp_noise_deg=0.0)}


def plant_noise_whatif(cases: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                       workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check on a twin whose plants carry less noise (beyond the paper).

    :func:`plant_noise_scatter` measures how much each plant-noise switch
    moves one method's estimates; this runs the whole reduced check, as
    :func:`yaw_pivot_whatif`, once per case of ``cases`` (label -> options
    of :func:`rowlib.study.check.paper_sweeps` among ``plant_dither_m``,
    ``plant_rotation_deg``, ``mirrored_plants`` and ``vp_noise_deg``;
    :func:`whatif_plant_noise` by default). The table's columns are those of
    :func:`template_width_whatif`, with ``case`` first and the twin's plant
    dither, rotation, symmetry and yaw range after it.
    """
    cases = whatif_plant_noise() if cases is None else dict(cases)
    if not cases:
        raise ValueError("cases must name at least one plant-noise case")
    known = ("plant_dither_m", "plant_rotation_deg", "mirrored_plants", "vp_noise_deg")
    for label, options in cases.items():
        unknown = sorted(set(options) - set(known))
        if unknown:
            raise ValueError(f"case {label!r}: unknown options {unknown}, expected some of {list(known)}")
    settings = [dict(plant_dither_m=PLANT_DITHER_M, plant_rotation_deg=PLANT_ROTATION_DEG, mirrored_plants=False,
                     vp_noise_deg=Sweep.vp_noise_deg) | options for options in cases.values()]
    runs = {label: (setting["plant_dither_m"], options) for (label, options), setting in zip(cases.items(), settings)}
    table = _check_whatif("case", "plant_dither_m", runs, extra=_pattern_all_weed_ends_mm, per_offset=per_offset,
                          step_m=step_m, seed=seed, workers=workers, progress=progress)
    for i, name in enumerate(known[1:], start=2):
        table.insert(i, name, [setting[name] for setting in settings])
    return table


def whatif_weed_sizes() -> dict:
    """Candidate weed sizes, label -> (smallest, largest) ground diameter in metres (None: the twin's).

    The twin's weeds are 0.05-0.30 m across, most of them small
    (:data:`~rowlib.twin.WEED_DIAMETER_M`); the paper shows its weeds and
    gives no sizes. The same cover made of smaller weeds is spread more
    evenly over the inter-row, of larger ones in fewer, bigger patches.
    """
    return {"0.05-0.30 m (default)": None, "small: 0.02-0.10 m": (0.02, 0.10), "large: 0.10-0.40 m": (0.10, 0.40)}


def weed_size_whatif(sizes: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                     workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check with smaller or larger weeds at the same cover (beyond the paper).

    As :func:`yaw_pivot_whatif`, once per size range of ``sizes`` (label ->
    ``weed_diameter_m``, None: the twin's; :func:`whatif_weed_sizes` by
    default). The table's columns are those of :func:`template_width_whatif`,
    with ``weeds`` first and the smallest and largest diameter after it.
    """
    sizes = whatif_weed_sizes() if sizes is None else dict(sizes)
    if not sizes:
        raise ValueError("sizes must name at least one weed size range")
    ranges = {label: WEED_DIAMETER_M if d is None else check_weed_diameter(d) for label, d in sizes.items()}
    cases = {label: (ranges[label][0], dict(weed_diameter_m=d)) for label, d in sizes.items()}
    table = _check_whatif("weeds", "weed_diameter_min_m", cases, extra=_pattern_all_weed_ends_mm,
                          per_offset=per_offset, step_m=step_m, seed=seed, workers=workers, progress=progress)
    table.insert(2, "weed_diameter_max_m", [high for _, high in ranges.values()])
    return table


def whatif_plant_sizes() -> dict:
    """Candidate plant sizes, label -> factor on the crop's plant height and width (None: the crop's own).

    The paper gives its plants' heights ("about 50 cm" maize, "about 30 cm"
    soybean) and no widths; the crops' plants are 0.50 x 0.40 m and
    0.30 x 0.25 m (:meth:`~rowlib.crop.Crop.maize`,
    :meth:`~rowlib.crop.Crop.soybean`), and every method knows them. A
    factor scales both, in the twin and for the methods, as a user would
    measure their own plants at another growth stage.
    """
    return {"as the crop's (default)": None, "0.75 of it": 0.75, "1.25 of it": 1.25}


def plant_size_whatif(sizes: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                      workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check with smaller or larger plants (beyond the paper).

    As :func:`yaw_pivot_whatif`, once per factor of ``sizes`` (label ->
    ``plant_scale`` of :class:`~rowlib.study.sweeps.Sweep`, None: the crop's
    own size; :func:`whatif_plant_sizes` by default). The pattern templates
    follow, since their width is measured on the twin's rows. The table's
    columns are those of :func:`template_width_whatif`, with ``plants`` and
    ``plant_scale`` first.
    """
    sizes = whatif_plant_sizes() if sizes is None else dict(sizes)
    if not sizes:
        raise ValueError("sizes must name at least one plant size")
    cases = {label: (1.0 if f is None else check_positive(f, "plant_scale"), dict(plant_scale=f))
             for label, f in sizes.items()}
    return _check_whatif("plants", "plant_scale", cases, extra=_pattern_all_weed_ends_mm, per_offset=per_offset,
                         step_m=step_m, seed=seed, workers=workers, progress=progress)


def error_tails(*, per_offset: int = 50, step_m: float = 0.01, seed: int = 0, workers=None,
                progress: bool = False) -> pd.DataFrame:
    """Gross errors in the sweeps of Tables 1-8 (beyond the paper): :func:`rowlib.study.metrics.error_tail`
    of every crop, condition and variant.

    The sizes are those of ``make figures`` by default (the paper's), so the
    sweeps come from its cache when it has run (seconds; about 20 minutes
    otherwise); ``per_offset=12, step_m=0.02`` gives those of ``make check``.
    """
    from .check import paper_sweeps   # check builds on the experiments, as this module

    rows = run_sweeps(paper_sweeps(per_offset=per_offset, step_m=step_m, seed=seed), workers=workers,
                      progress=progress)
    return error_tail(rows)


def _variants_with(algorithms: tuple, **options) -> tuple:
    """The seven table variants, those of ``algorithms`` with ``options`` added."""
    return tuple(v.with_options(**options) if v.algorithm in algorithms else v for v in VARIANTS)


def _check_whatif(label_column, parameter, cases, *, extra=None, **run) -> pd.DataFrame:
    """The reduced check once per case: label -> (value of ``parameter``, keyword arguments of the run).

    ``extra``, if given, maps each case's summary to more columns of its row.
    """
    from .check import check_report, reproduce_summary   # check builds on the experiments, as this module

    rows = []
    for label, (value, changes) in cases.items():
        summary = reproduce_summary(**run, **changes)
        report, verdict = check_report(summary)
        claims = report[report["table"] == "claim"]
        row = {label_column: label, parameter: float(value), "within_tolerance": verdict["fraction_within_tolerance"]}
        row |= {f"table_{int(t)}": frac for t, frac in sorted(verdict["per_table"].items(), key=lambda kv: int(kv[0]))}
        row |= {name: bool(ok) for name, ok in zip(claims["algorithm"], claims["ok"])}
        row["passed"] = verdict["passed"]
        if extra is not None:
            row |= extra(summary)
        rows.append(row)
    return pd.DataFrame(rows)


def _hists_with_dist_weed_mm(summary: pd.DataFrame) -> dict:
    """Mean precision (mm) of Hists/With Dist. over the weed columns of Tables 1 and 3, per crop."""
    out = {}
    for crop in ("maize", "soybean"):
        cells = [summary.loc[(crop, cond, "Hists", "With Dist."), "precision_mm"] for cond in SERIES["weed"]
                 if (crop, cond, "Hists", "With Dist.") in summary.index]
        out[f"hists_with_dist_weed_mm_{crop}"] = float(np.mean(cells)) if cells else float("nan")
    return out


def _pattern_all_weed_ends_mm(summary: pd.DataFrame) -> dict:
    """Precision (mm) of Pattern/All Lines at the least and the most weeds (Tables 1 and 3), per crop."""
    out = {}
    for crop in ("maize", "soybean"):
        for cond in (SERIES["weed"][0], SERIES["weed"][-1]):
            key = (crop, cond, "Pattern", "All Lines")
            out[f"pattern_all_{cond}_mm_{crop}"] = (float(summary.loc[key, "precision_mm"]) if key in summary.index
                                                    else float("nan"))
    return out


def _show(table, out, t0, *, index=True):
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(table.to_string(index=index, float_format=lambda v: f"{v:.2f}"))
    print(f"({time.perf_counter() - t0:.0f} s) -> {out}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rowlib.study.sensitivity",
                                     description="Analyses beyond the paper: the reduced check with the rows' yaw "
                                                 "about other points, with smaller yaws, with other bird's-eye "
                                                 "windows, with the histograms' literal maximum, with other "
                                                 "lenses, with narrower pattern templates, with the best of "
                                                 "these joined, with less plant noise, with other weed sizes "
                                                 "and with other plant sizes; the scatter the plants' own noise "
                                                 "makes; the pattern method's confidence against its ceiling.")
    parser.add_argument("--only", choices=("pivots", "yaw", "window", "peak", "lens", "width", "combined", "noise",
                                            "weeds", "sizes", "tail", "plants", "confidence"), default=None,
                        help="run one analysis only")
    checks = "pivots, yaw, window, peak, lens, width, combined, noise, weeds, sizes"   # those running the check
    parser.add_argument("--per-offset", type=int, default=12, help=f"{checks}: frames per displacement (as make check)")
    parser.add_argument("--step-m", type=float, default=0.02, help=f"{checks}: displacement step, metres (as make check)")
    parser.add_argument("--frames", type=int, default=40, help="plants, confidence: frames per crop and offset")
    parser.add_argument("--workers", type=int, default=None, help=f"{checks}, tail: processes (default: all cores)")
    parser.add_argument("--out", default=str(TABLES_DIR), help="folder of the CSV tables")
    args = parser.parse_args(argv)
    from .check import paper_sweeps   # check builds on the experiments, as this module
    try:   # the options checked before anything runs, so that a bad one costs no finished analysis
        paper_sweeps(per_offset=args.per_offset, step_m=args.step_m)
        check_int(args.frames, "frames", 2, "a scatter needs two frames")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    checks = {"pivots": (yaw_pivot_whatif, "beyond_yaw_pivot"), "yaw": (yaw_range_whatif, "beyond_yaw_range"),
              "window": (hist_window_whatif, "beyond_hist_window"), "peak": (hist_peak_whatif, "beyond_hist_peak"),
              "lens": (lens_whatif, "beyond_lens"), "width": (template_width_whatif, "beyond_template_width"),
              "combined": (combined_whatif, "beyond_combined"),
              "noise": (plant_noise_whatif, "beyond_plant_noise_check"),
              "weeds": (weed_size_whatif, "beyond_weed_size"), "sizes": (plant_size_whatif, "beyond_plant_size")}
    for name, (whatif, table_name) in checks.items():
        if args.only in (None, name):
            t0 = time.perf_counter()
            table = whatif(per_offset=args.per_offset, step_m=args.step_m, workers=args.workers,
                           progress=sys.stderr.isatty())
            _show(table, save_table(table, table_name, folder=args.out, index=False), t0, index=False)
    if args.only in (None, "tail"):
        t0 = time.perf_counter()
        table = error_tails(workers=args.workers, progress=sys.stderr.isatty())   # the tables' full sizes
        _show(table, save_table(table, "beyond_error_tail", folder=args.out), t0)
    if args.only in (None, "plants"):
        t0 = time.perf_counter()
        table = pd.concat({(crop, off): plant_noise_scatter(crop, offset_m=off, n_frames=args.frames)
                           for crop in ("maize", "soybean") for off in (0.0, 0.1)}, names=["crop", "offset_m"])
        out = save_table(table, "beyond_plant_noise", folder=args.out)
        _show(table["sd_mm"].unstack("setting")[list(PLANT_NOISE_SETTINGS)], out, t0)
    if args.only in (None, "confidence"):
        t0 = time.perf_counter()
        table = pd.concat({(crop, cond): pattern_confidence_ceiling(crop, cond, n_frames=args.frames)
                           for crop in ("maize", "soybean") for cond in ("weed_5", "weed_60")},
                          names=["crop", "condition"])
        _show(table, save_table(table, "beyond_pattern_confidence", folder=args.out), t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
