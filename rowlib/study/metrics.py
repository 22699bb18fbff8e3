"""Figures of merit of a measurement sweep (paper section 2.5).

The paper's *precision* is twice the mean, over the displacements, of the
standard deviation of the estimates at each displacement (about the spread of
95 % of the measurements); *r^2* is the coefficient of determination of the
estimates against the true displacement (a linear regression,
``scipy.stats.linregress``). We add the mean absolute error and the bias (mean
error), which the paper leaves out, and the mean confidence.

Standard deviations are sample standard deviations (``ddof=1``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import linregress

__all__ = ["summarize", "precision_mm", "error_tail", "confidence_threshold", "confidence_thresholds", "METRICS"]

#: Columns of :func:`summarize`, in order.
METRICS = ("precision_mm", "r2", "mae_mm", "bias_mm", "confidence", "n_images")


def precision_mm(true_m, estimate_m) -> float:
    """2 x mean over displacements of the std of the estimates, millimetres."""
    df = pd.DataFrame({"true": np.asarray(true_m, float), "est": np.asarray(estimate_m, float)})
    std = df.groupby("true")["est"].std(ddof=1)
    if std.isna().any():
        raise ValueError("precision needs at least two estimates at every displacement")
    return float(2000.0 * std.mean())


def summarize(df: pd.DataFrame, by=("crop", "condition", "algorithm", "variant")) -> pd.DataFrame:
    """Precision, r^2, MAE, bias and mean confidence of each group of a sweep.

    Parameters
    ----------
    df : DataFrame
        One row per image and algorithm, with columns ``offset_m`` (true),
        ``estimate_m``, ``confidence`` and the ``by`` columns.
    by : sequence of str
        Grouping columns.

    Returns
    -------
    DataFrame
        Indexed by ``by``, columns :data:`METRICS`.

    Examples
    --------
    >>> df = pd.DataFrame(dict(g=1, offset_m=[0.0, 0.0, 0.1, 0.1], estimate_m=[0.0, 0.002, 0.1, 0.102],
    ...                        confidence=0.5))
    >>> round(float(summarize(df, by=["g"])["precision_mm"].iloc[0]), 3)
    2.828
    """
    missing = {"offset_m", "estimate_m", "confidence", *by} - set(df.columns)
    if missing:
        raise ValueError(f"summarize: missing columns {sorted(missing)}")
    rows = {}
    for key, g in df.groupby(list(by), sort=False):
        err = g["estimate_m"] - g["offset_m"]
        fit = linregress(g["offset_m"], g["estimate_m"])
        rows[key] = dict(
            precision_mm=precision_mm(g["offset_m"], g["estimate_m"]),
            r2=float(fit.rvalue**2),
            mae_mm=float(1000.0 * err.abs().mean()),
            bias_mm=float(1000.0 * err.mean()),
            confidence=float(g["confidence"].mean()),
            n_images=int(len(g)),
        )
    return _by_group(rows, by)[list(METRICS)]


def error_tail(df: pd.DataFrame, by=("crop", "condition", "algorithm", "variant"), *,
               gross_mm=(100.0, 200.0)) -> pd.DataFrame:
    """How much of a group's precision comes from a few gross errors (beyond the paper).

    The paper's precision is a standard deviation, so a few frames far off
    weigh as much as the bulk. Beside it this gives the median and the 90th
    percentile of the absolute error, the share of frames whose error exceeds
    each of ``gross_mm``, and a *robust precision*: the precision with each
    displacement's standard deviation replaced by 1.4826 times the median
    absolute deviation of its estimates (the same for normal scatter, blind
    to a tail of outliers).

    Returns
    -------
    DataFrame
        Indexed by ``by``: ``precision_mm``, ``robust_precision_mm``,
        ``median_error_mm``, ``p90_error_mm`` and ``beyond_<g>mm`` for each
        ``g`` of ``gross_mm``.

    Examples
    --------
    >>> df = pd.DataFrame(dict(g=1, offset_m=0.0, estimate_m=[0.0, 0.002, -0.002, 0.001, -0.001, 0.3]))
    >>> t = error_tail(df, by=["g"])
    >>> round(float(t["precision_mm"].iloc[0])), round(float(t["robust_precision_mm"].iloc[0]), 1)
    (245, 4.4)
    >>> float(t["beyond_200mm"].iloc[0])
    0.16666666666666666
    """
    missing = {"offset_m", "estimate_m", *by} - set(df.columns)
    if missing:
        raise ValueError(f"error_tail: missing columns {sorted(missing)}")
    gross = [float(g) for g in gross_mm]
    if not gross or not all(np.isfinite(g) and g > 0 for g in gross):
        raise ValueError(f"gross_mm must be positive millimetres, got gross_mm={gross_mm!r}")
    rows = {}
    for key, g in df.groupby(list(by), sort=False):
        err_mm = 1000.0 * (g["estimate_m"] - g["offset_m"]).abs()
        mad = g.groupby("offset_m")["estimate_m"].agg(lambda e: np.median(np.abs(e - np.median(e))))
        row = dict(precision_mm=precision_mm(g["offset_m"], g["estimate_m"]),
                   robust_precision_mm=float(2000.0 * 1.4826 * mad.mean()),
                   median_error_mm=float(err_mm.median()), p90_error_mm=float(err_mm.quantile(0.9)))
        row |= {f"beyond_{g_mm:g}mm": float((err_mm > g_mm).mean()) for g_mm in gross}
        rows[key] = row
    return _by_group(rows, by)


def _by_group(rows: dict, by) -> pd.DataFrame:
    """A frame of ``{group key: row dict}``, indexed by the ``by`` columns."""
    out = pd.DataFrame.from_dict(rows, orient="index")
    out.index = pd.MultiIndex.from_tuples(out.index, names=list(by)) if len(by) > 1 else pd.Index(
        [k[0] if isinstance(k, tuple) else k for k in out.index], name=by[0])
    return out


def confidence_threshold(error_m, confidence, *, max_error_m: float = 0.03):
    """One confidence threshold below which a measurement is rejected (section 3.3).

    A frame is *good* when its absolute error is at most ``max_error_m``. The
    threshold is the confidence value that best separates good frames (kept:
    confidence >= threshold) from bad ones (rejected), maximising the balanced
    accuracy (mean of the fraction of good frames kept and of bad frames
    rejected).

    Returns
    -------
    threshold : float
    balanced_accuracy : float
    kept_good, rejected_bad : float
        Fractions at that threshold.
    """
    err = np.abs(np.asarray(error_m, float))
    conf = np.asarray(confidence, float)
    good = err <= max_error_m
    if good.all() or not good.any():
        raise ValueError("confidence_threshold needs both good and bad frames")
    best = (-1.0, 0.0, 0.0, 0.0)
    for t in np.unique(conf):
        kept = conf >= t
        tpr, tnr = kept[good].mean(), (~kept[~good]).mean()
        score = 0.5 * (tpr + tnr)
        if score > best[0]:
            best = (score, float(t), float(tpr), float(tnr))
    return best[1], best[0], best[2], best[3]


def confidence_thresholds(rows: pd.DataFrame, *, max_error_m: float = 0.03) -> pd.DataFrame:
    """:func:`confidence_threshold` of each method over every frame of a sweep (section 3.3).

    ``rows`` are sweep rows (``algorithm, variant, offset_m, estimate_m,
    confidence``). Returns one row per (algorithm, variant), in the order of
    ``rows``: ``threshold, balanced_accuracy, good_kept, bad_rejected`` and
    ``bad_fraction`` (the share of frames more than ``max_error_m`` off).
    """
    out = []
    for (alg, var), g in rows.groupby(["algorithm", "variant"], sort=False):
        error_m = g["estimate_m"] - g["offset_m"]
        t, bal, kept, rejected = confidence_threshold(error_m, g["confidence"], max_error_m=max_error_m)
        out.append(dict(algorithm=alg, variant=var, threshold=t, balanced_accuracy=bal, good_kept=kept,
                        bad_rejected=rejected, bad_fraction=float((error_m.abs() > max_error_m).mean())))
    return pd.DataFrame(out).set_index(["algorithm", "variant"])
