"""Which plant size should :class:`~rowlib.guidance.Guidance` assume by default: one measurement.

:func:`default_plant_size_study` measures, in one run, the default method
(pattern, 20 lines, automatic tint: ``Guidance(camera, crop)``) with the
crop's nominal plant volume against ``plant_size="auto"``
(:class:`~rowlib.pattern.PatternMatcher`, followed over the frames by a
:class:`~rowlib.pattern.VolumeFollower`) on

- field twin sweeps of both crops with plants 0.7, 1 and 1.3 times the crop's
  (:attr:`~rowlib.study.sweeps.Sweep.twin_plant_scale`: the methods keep the
  nominal crop) at a few weed levels: precision, bias, MAE and the share of
  frames accepted at the CLI's default threshold;
- the shipped sample photographs ``data/samples/*.png``
  (:data:`rowlib.twin.samples.SAMPLES` holds their crop and true offset): the
  error;
- the CRBD tuning split, each photograph calibrated from its own rows
  (:func:`rowlib.study.crbd.predict_with_method`, 20 lines): mean CRDA of the
  best template's rows;
- the per-frame cost of ``Guidance.measure``, nominal and auto timed in the
  same run, pass by pass (:func:`rowlib.study.timing.compare_per_frame`).

Issue 29's rule reads the table (:func:`decide`): ``auto`` becomes the
default if it is as accurate or better in every accuracy row and costs at most
:data:`MAX_COST_RATIO` times nominal. Command line (about 5 minutes on a
loaded 2-core machine)::

    python -m rowlib.study.default_plant_size [--out results/tables/default_plant_size.csv] [--crbd-dir DIR]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from .._validate import check_int, check_positive
from ..camera import Camera
from ..cli import DEFAULT_MIN_CONFIDENCE
from ..crop import Crop
from ..guidance import Guidance
from .._args import output_file
from .results import REPO_ROOT, TABLES_DIR, save_table
from .sweeps import Sweep, _setup, offsets_for
from .timing import compare_per_frame, timing_frames

__all__ = ["PLANT_SIZES", "MAX_COST_RATIO", "COLUMNS", "default_plant_size_study", "decide", "main"]

#: The two plant sizes compared, as ``Guidance(..., plant_size=...)`` takes them.
PLANT_SIZES = ("nominal", "auto")
#: Issue 29's bound on auto's per-frame cost, as a multiple of nominal's.
MAX_COST_RATIO = 1.5
#: Columns of the table. ``rule`` is ``"accuracy"`` for the rows the rule reads as accuracy,
#: ``"cost"`` for the cost ratio and empty for the others; ``auto_ok`` says whether auto passes
#: that row (empty where ``rule`` is).
COLUMNS = ("part", "case", "metric", "nominal", "auto", "rule", "auto_ok")
#: Metrics of the twin sweeps: name -> (rule, how auto passes: "lower", "abs_lower" or "higher").
_TWIN_METRICS = {"precision_mm": ("accuracy", "lower"), "mae_mm": ("accuracy", "lower"),
                 "bias_mm": ("accuracy", "abs_lower"), "accepted_share": ("", "higher")}
_SAMPLES_DIR = REPO_ROOT / "data" / "samples"


def _row(part, case, metric, nominal, auto, rule="", better="lower") -> dict:
    """One row of the table; ``auto_ok`` from the direction ``better`` when ``rule`` is set."""
    nominal, auto = float(nominal), float(auto)
    ok = {"lower": auto <= nominal, "abs_lower": abs(auto) <= abs(nominal), "higher": auto >= nominal}[better]
    return dict(part=part, case=case, metric=metric, nominal=nominal, auto=auto, rule=rule,
                auto_ok=ok if rule else None)


def _guidances(camera: Camera, crop: Crop) -> dict:
    """The default ``Guidance`` with each plant size (auto's one warning about a clipped factor is expected)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="plant_size='auto'")
        return {size: Guidance(camera, crop, plant_size=size) for size in PLANT_SIZES}


def _twin_rows(crops, scales, conditions, per_offset, step_m, seed, threshold, progress) -> list:
    """Precision, MAE, bias and accepted share of nominal and auto on the twin sweeps."""
    rows = []
    for crop_name in crops:
        crop = Crop.by_name(crop_name)
        offsets = offsets_for(crop, step_m=step_m)
        guidances = None
        for scale in scales:
            for condition in conditions:
                sweep = Sweep(crop_name, condition, offsets, per_offset=per_offset, seed=seed, variants=(),
                              twin_plant_scale=None if scale == 1.0 else float(scale))
                twin, _, _ = _setup(sweep)
                if guidances is None:                         # the nominal crop, whatever the twin's plants
                    guidances = _guidances(twin.camera, crop)
                records = []
                for offset_m in offsets:
                    for g in guidances.values():          # each displacement is its own sequence of frames
                        g.reset()
                    for index in range(per_offset):
                        rgb = twin.render(offset_m, index=index).rgb
                        for size, g in guidances.items():
                            m = g.measure(rgb)
                            records.append((size, offset_m, m.offset_m, m.confidence))
                df = pd.DataFrame(records, columns=["size", "offset_m", "estimate_m", "confidence"])
                case = f"{crop_name} plants x{scale:g} {condition}"
                stats = {size: _sweep_stats(g, threshold) for size, g in df.groupby("size")}
                for metric, (rule, better) in _TWIN_METRICS.items():
                    rows.append(_row("twin", case, metric, stats["nominal"][metric], stats["auto"][metric],
                                     rule, better))
                if progress is not None:
                    progress(case)
    return rows


def _sweep_stats(df: pd.DataFrame, threshold: float) -> dict:
    """Precision (the paper's: 2 x mean std per displacement), MAE, bias (mm) and accepted share of a sweep."""
    from .metrics import precision_mm

    err = df.estimate_m - df.offset_m
    return dict(precision_mm=precision_mm(df.offset_m, df.estimate_m), mae_mm=1e3 * err.abs().mean(),
                bias_mm=1e3 * err.mean(), accepted_share=float((df.confidence >= threshold).mean()))


def _check_samples(samples_dir: Path) -> None:
    """Every sample of :data:`rowlib.twin.samples.SAMPLES` is a file of ``samples_dir``."""
    from ..twin.samples import SAMPLES

    missing = [name for name in SAMPLES if not (samples_dir / name).is_file()]
    if missing:
        raise ValueError(f"samples_dir must hold the samples {missing}, got samples_dir={str(samples_dir)!r}")


def _sample_rows(samples_dir) -> list:
    """The error of nominal and auto on each shipped sample photograph (one frame, fresh ``Guidance``)."""
    import cv2

    from ..twin.samples import SAMPLES

    rows = []
    for name, (crop_name, _, offset_m, _) in SAMPLES.items():
        path = Path(samples_dir) / name
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"samples_dir must hold the sample {name}, got samples_dir={str(samples_dir)!r}")
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        camera = Camera.paper().resized(rgb.shape[:2])
        errors = {size: 1e3 * (g.measure(rgb).offset_m - offset_m)
                  for size, g in _guidances(camera, Crop.by_name(crop_name)).items()}
        rows.append(_row("sample", name, "error_mm", errors["nominal"], errors["auto"], "accuracy", "abs_lower"))
    return rows


def _crbd_rows(crbd_dir, progress) -> list:
    """Mean CRDA of nominal and auto (pattern, 20 lines) on CRBD, each photograph calibrated from its rows."""
    from . import crbd

    root = crbd.resolve_crbd_dir(crbd_dir)
    scores = {size: [] for size in PLANT_SIZES}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="plant_size='auto'")
        for n, path in crbd.list_images(root / "Images").items():
            rgb = crbd.read_image(path)
            gt = crbd.read_ground_truth(crbd.ground_truth_path(root / "GT", n), height_px=rgb.shape[0])
            for size in PLANT_SIZES:
                pred = crbd.predict_with_method(rgb, "pattern", lines=20, plant_size=size)
                scores[size].append(crbd.crda(pred.rows_x, gt))
    if progress is not None:
        progress("crbd")
    case = f"CRBD {root.name} ({len(scores['nominal'])} photographs)"
    nominal, auto = (np.asarray(scores[s]) for s in PLANT_SIZES)
    return [_row("crbd", case, "mean_crda", nominal.mean(), auto.mean(), "accuracy", "higher"),
            _row("crbd", case, "median_crda", np.median(nominal), np.median(auto)),
            _row("crbd", case, "share_auto_crda_at_least_nominal", np.nan, np.mean(auto >= nominal))]


def _cost_rows(crops, n_frames, repeats, seed) -> list:
    """Per-frame time of ``Guidance.measure`` (median over passes of the mean per frame), nominal and auto
    timed pass by pass in the same run, and their ratio."""
    rows = []
    for crop_name in crops:
        crop = Crop.by_name(crop_name)
        camera = Camera.paper()
        frames, _ = timing_frames(camera, crop, n_frames=n_frames, seed=seed)
        guidances = _guidances(camera, crop)
        auto, nominal = compare_per_frame(guidances["auto"].measure, guidances["nominal"].measure, frames,
                                          warmup=2 * n_frames, repeats=repeats)
        case = f"Guidance.measure {crop_name} {camera.width}x{camera.height}"
        rows.append(_row("cost", case, "per_frame_us", 1e6 * nominal.pass_median_s, 1e6 * auto.pass_median_s))
        ratio = auto.pass_median_s / nominal.pass_median_s
        rows.append(dict(_row("cost", case, "cost_ratio", 1.0, ratio), rule="cost", auto_ok=ratio <= MAX_COST_RATIO))
    return rows


def default_plant_size_study(*, crops=("maize", "soybean"), scales=(0.7, 1.0, 1.3),
                             conditions=("weed_5", "weed_20", "weed_40"), per_offset: int = 12, step_m: float = 0.03,
                             seed: int = 0, samples_dir=None, crbd_dir=None, crbd: bool = True,
                             timing_frames_n: int = 16, timing_repeats: int = 8, progress=None) -> pd.DataFrame:
    """Nominal against ``plant_size="auto"`` for the default ``Guidance``, everywhere issue 29 asks, in one run.

    Parameters
    ----------
    crops, scales, conditions
        The twin sweeps: each crop with its twin's plants scaled by each factor
        (the methods keep the nominal crop) in each condition of
        :data:`~rowlib.study.sweeps.CONDITIONS`.
    per_offset : int
        Frames per displacement (>= 2); each displacement is its own sequence
        (both ``Guidance`` objects are reset before it).
    step_m : float
        Step of the displacements, within +-30 % of the row spacing.
    seed : int
        The twin's seed (of the sweeps and of the timing frames).
    samples_dir : str or Path, optional
        Folder of the sample photographs (``data/samples``).
    crbd_dir : str or Path, optional
        The CRBD folder (:func:`rowlib.study.crbd.resolve_crbd_dir`).
    crbd : bool
        Measure on CRBD (False leaves its rows out).
    timing_frames_n, timing_repeats : int
        Twin frames timed per crop and passes over them (each plant size).
    progress : callable, optional
        Called with a label after each part.

    Returns
    -------
    table : DataFrame
        Columns :data:`COLUMNS`, one row per (part, case, metric): the number
        with each plant size, and for the rows the rule reads (``rule``)
        whether auto passes. Everything but the ``cost`` rows is the same for
        the same seed, byte for byte; the times are this machine's.
    """
    per_offset = check_int(per_offset, "per_offset", 2, "precision needs a spread")
    step_m = check_positive(step_m, "step_m")
    timing_frames_n = check_int(timing_frames_n, "timing_frames_n", 1)
    timing_repeats = check_int(timing_repeats, "timing_repeats", 2, "the passes alternate")
    for crop_name in crops:
        Crop.by_name(crop_name)
    if not crops or not scales or not conditions:
        raise ValueError(f"crops, scales and conditions must not be empty, got {crops=}, {scales=}, {conditions=}")
    samples_dir = Path(_SAMPLES_DIR if samples_dir is None else samples_dir)
    _check_samples(samples_dir)
    threshold = DEFAULT_MIN_CONFIDENCE["pattern"]
    rows = _twin_rows(crops, scales, conditions, per_offset, step_m, seed, threshold, progress)
    rows += _sample_rows(samples_dir)
    if crbd:
        rows += _crbd_rows(crbd_dir, progress)
    rows += _cost_rows(crops, timing_frames_n, timing_repeats, seed)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def decide(table: pd.DataFrame) -> str:
    """Issue 29's rule on a table of :func:`default_plant_size_study`: ``"auto"`` if it passes every accuracy
    row and the cost rows, else ``"nominal"``.

    Examples
    --------
    >>> t = pd.DataFrame(dict(rule=["accuracy", "cost"], auto_ok=[True, False]))
    >>> decide(t)
    'nominal'
    """
    ruled = table[table.rule.isin(["accuracy", "cost"])]
    if not (ruled.rule == "accuracy").any() or not (ruled.rule == "cost").any():
        raise ValueError("table must hold accuracy and cost rows (from default_plant_size_study)")
    return "auto" if bool(ruled.auto_ok.astype(bool).all()) else "nominal"


def main(argv=None) -> int:
    """Command line: run :func:`default_plant_size_study` and write its table."""
    parser = argparse.ArgumentParser(prog="python -m rowlib.study.default_plant_size",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(TABLES_DIR / "default_plant_size.csv"), metavar="OUT.csv",
                        help="the table to write (default results/tables/default_plant_size.csv)")
    parser.add_argument("--crbd-dir", help="the CRBD folder (default: ROWLIB_CRBD, else ../shared/crbd-train)")
    args = parser.parse_args(argv)
    from . import crbd

    out = Path(args.out)
    try:    # before the sweeps, not after them
        if out.suffix != ".csv":
            raise ValueError(f"--out must end in .csv, got {args.out!r}")
        output_file(out, "--out")
        crbd.resolve_crbd_dir(args.crbd_dir)
    except (ValueError, crbd.CrbdError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    table = default_plant_size_study(crbd_dir=args.crbd_dir, progress=lambda label: print(label, file=sys.stderr))
    save_table(table, out.stem, folder=out.parent, index=False)
    with pd.option_context("display.width", 160, "display.max_rows", 200):
        print(table.to_string(index=False))
    print(f"decision: {decide(table)}; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
