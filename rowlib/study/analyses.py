"""Where each method measures, and why it scatters: analyses on the twin beyond the paper.

:func:`yaw_sensitivity`: the twin yaws every frame's rows by up to
``vp_noise_deg`` (the paper's "noise of the vanishing point", section 2.4)
about the ground point at the image centre, where the offset is defined. A
method that in effect reads the rows at a ground distance ``Y_eff`` then adds
``tan(yaw) * (Y_eff - Y_pivot)`` to the offset, a large part of the precision
of Tables 1-4 (notebook 05).

:func:`plant_noise_scatter` looks at the scatter that remains without any yaw:
every method follows the frame-to-frame wander of the crop's own lateral
position, which the plants' dither, rotation and asymmetric shapes make; it
measures each method with them switched off in turn.

:func:`pattern_confidence_ceiling` sets the pattern method's confidence,
Eq. (2), on the frames beside that of a mask equal to the in-phase template
(rows that fill their band and nothing else), and measures how much of the
band the twin's rows fill.

:func:`error_tails` measures how much of the precision of Tables 1-4 comes
from a few frames far off. Notebook 09 runs the last three.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .._validate import check_int
from ..segmentation import segment_lab
from .metrics import error_tail
from .sweeps import Sweep, _setup, run_sweep_groups, run_sweeps
from .variants import VARIANTS

__all__ = ["yaw_sensitivity", "plant_noise_scatter", "PLANT_NOISE_SETTINGS", "pattern_confidence_ceiling",
           "band_cover", "CONFIDENCE_SETTINGS", "error_tails", "PLANT_SIZE_TEMPLATES", "plant_size_robustness"]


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
                  variants=tuple(variants), twin=dict(vp_noise_deg=0.0))
    twin, tint, algorithms = _setup(sweep)
    rows = []
    for label, changes in settings.items():
        render_twin = twin.replace(**changes) if changes else twin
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
                               settings: dict | None = None, **sweep_options) -> pd.DataFrame:
    """The pattern method's confidence (Eq. (2)) against the most its rows could give (beyond the paper).

    Eq. (2) depends on how crisply the rows fill the template's band: a mask
    equal to the in-phase template gives its ceiling. On the frames at offset
    0 of the sweeps (same seed and indices) this measures Pattern/All Lines,
    with its templates and the target tint of the twin as drawn, while the
    twin that renders the frames changes as ``settings`` says
    (:data:`CONFIDENCE_SETTINGS` by default: as drawn, without the yaw, and
    with clean rows: no yaw, weeds, missing plants or shade).
    ``sweep_options`` are those of :func:`rowlib.study.check.paper_sweeps`
    (a preset's twin, lens, drawn plant scale and variants, as
    ``case_options(preset_case(values))`` gives them): the Pattern/All Lines
    variant is then the one of ``variants``, with its options.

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
    sweep_options = dict(sweep_options)
    variants = sweep_options.pop("variants", VARIANTS)
    variant = next(v for v in variants if (v.algorithm, v.variant) == ("Pattern", "All Lines"))
    sweep = Sweep(crop, condition, (0.0,), per_offset=max(n_frames, 2), seed=seed, variants=(variant,),
                  **sweep_options)
    twin, tint, ((_, pattern),) = _setup(sweep)
    k = int(np.argmin(np.abs(pattern.offsets_m)))
    if pattern.offsets_m[k] != 0.0:
        raise ValueError("the pattern method's templates must include offset 0")
    band = pattern.templates[k]                         # all lines: the in-phase template, (H, W)
    ceiling = pattern.measure(band).confidence
    rows = []
    for label, changes in settings.items():
        render_twin = twin.replace(**changes) if changes else twin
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


def error_tails(*, per_offset: int = 50, step_m: float = 0.01, seed: int = 0, workers=None,
                progress: bool = False) -> pd.DataFrame:
    """Gross errors in the sweeps of Tables 1-8 (beyond the paper): :func:`rowlib.study.metrics.error_tail`
    of every crop, condition and variant.

    The sizes are those of ``make figures`` by default (the paper's), so the
    sweeps come from its cache when it has run (seconds; about 20 minutes
    otherwise); ``per_offset=12, step_m=0.02`` gives those of ``make check``.
    """
    from .check import paper_sweeps   # check builds on the sweeps, as this module

    rows = run_sweeps(paper_sweeps(per_offset=per_offset, step_m=step_m, seed=seed), workers=workers,
                      progress=progress)
    return error_tail(rows)


#: The templates of :func:`plant_size_robustness`: label -> options of the pattern variants
#: (``None``: scaled with the twin's plants, the template of the true size).
PLANT_SIZE_TEMPLATES = {"nominal": {}, "true size": None, "auto": {"plant_size": "auto"}}


def plant_size_robustness(crop: str, *, scales=(0.6, 0.8, 1.0, 1.2, 1.4), condition: str = "weed_5",
                          per_offset: int = 12, step_m: float = 0.02, seed: int = 0, lines=(None, 20),
                          workers: int | None = None, cache_dir=None) -> pd.DataFrame:
    """The pattern method on twins whose plants are not the crop's nominal size (beyond the paper).

    For each factor of ``scales`` the twin's plants (height and width) are
    scaled by it (:attr:`Sweep.twin_plant_scale`) while the methods keep the
    crop's nominal numbers, and the pattern method reads the frames with three
    templates: the crop's nominal volume (what the paper's method knows), the
    true volume (scaled with the plants: the best a user can know), and
    ``plant_size="auto"`` (:class:`~rowlib.pattern.PatternMatcher`: the volume
    estimated from the frames, followed over each displacement's frames by a
    :class:`~rowlib.pattern.VolumeFollower`, as :class:`~rowlib.guidance.Guidance`
    measures).

    Returns
    -------
    table : DataFrame
        Index (variant, plant_scale, template); the metrics of
        :func:`~rowlib.study.metrics.summarize`, and ``precision_vs_true``:
        the precision over that of the true-size template at the same scale.
    """
    from .metrics import summarize
    from .sweeps import offsets_for
    from ..crop import Crop

    labels = {None: "All Lines", 20: "20 Lines", 10: "10 Lines"}
    offsets = offsets_for(Crop.by_name(crop), step_m=step_m)
    sweeps, names = [], []
    for scale in scales:
        variants, named = [], {}
        for n_lines in lines:
            base = next(v for v in VARIANTS if v.algorithm == "Pattern" and v.variant == labels[n_lines])
            for name, options in PLANT_SIZE_TEMPLATES.items():
                if options is None:
                    options = dict(plant_height_factor=float(scale), plant_width_factor=float(scale))
                v = base.with_options(**options) if options else base
                variants.append(v)
                named[(v.variant, v.options_label)] = name
        sweeps.append(Sweep(crop, condition, offsets, per_offset=per_offset, seed=seed, variants=tuple(variants),
                            twin_plant_scale=None if scale == 1.0 else float(scale)))
        names.append(named)
    # one pool for every scale
    frames = run_sweep_groups([[sweep] for sweep in sweeps], workers=workers, cache_dir=cache_dir, progress=False)
    rows = []
    for scale, df, named in zip(scales, frames, names):
        table = summarize(df, by=("variant", "options"))
        for (variant, options), metrics in table.iterrows():
            rows.append(dict(variant=variant, plant_scale=float(scale), template=named[(variant, options)],
                             **metrics.to_dict()))
    out = pd.DataFrame(rows).set_index(["variant", "plant_scale", "template"]).sort_index()
    true = out.xs("true size", level="template")["precision_mm"]
    out["precision_vs_true"] = [p / true.loc[(v, s)] for (v, s, _), p in out["precision_mm"].items()]
    return out
