"""The paper's methods beside the self-calibrating one on CRBD: one table for notebook 08.

Every method runs on each photograph alone: the paper's three on a camera
calibrated from the photograph's own rows (:func:`predict_with_method`), the
self-calibrating search of :mod:`rowlib.selfcal` as it is. No parameter of any
of them, nor any acceptance threshold, is chosen on CRBD: the thresholds are
notebook 06's, chosen on the twin (``results/tables/confidence_thresholds.csv``),
and the self-calibrating method's is the one chosen on the twin's CRBD-like
scenes (``results/tables/tuning_confidence.csv``). So a photograph's result
does not depend on any other, and the out-of-fold scores of the 7-fold split
of :mod:`rowlib.study.tuning` (image n in fold ``n % 7``) are the split's own;
the table gives them per fold (mean over the folds and their spread) to show
how much the mean moves with the images.
"""

from __future__ import annotations

import numpy as np

from ..results import TABLES_DIR
from .files import crda, ground_truth_path, list_images, read_ground_truth, read_image
from .predictors import _package, fit_trust

__all__ = ["METHOD_VARIANTS", "K_FOLDS", "compare_methods", "method_summary", "halves_agreement",
           "confidence_candidates", "confidence_rho"]

#: The methods compared: label -> (method of :func:`predict_files`, lines, the notebook-06 row of its
#: threshold as (algorithm, variant) of confidence_thresholds.csv; None for the self-calibrating method).
#: The histogram methods' thresholds are those of frames without lens distortion: the methods run on
#: the photograph undistorted and turned along the rows, with an ideal lens assumed.
METHOD_VARIANTS = {
    "self-calibrating pattern": ("selfcal", None, None),
    "Pattern, All Lines": ("pattern", None, ("Pattern", "All Lines")),
    "Pattern, 20 Lines": ("pattern", 20, ("Pattern", "20 Lines")),
    "Pattern, 10 Lines": ("pattern", 10, ("Pattern", "10 Lines")),
    "Hist (single)": ("single", None, ("Hist", "No Dist.")),
    "Hists (multiband)": ("multiband", None, ("Hists", "No Dist.")),
}
#: Folds of the out-of-fold split, as :func:`rowlib.study.tuning.fold_of` (image n in fold n % K).
K_FOLDS = 7


def compare_methods(crbd_dir=None, *, variants=None, progress=None, numbers=None):
    """Every method of :data:`METHOD_VARIANTS` on every photograph of a CRBD folder.

    Parameters
    ----------
    crbd_dir : str or Path, optional
        As :func:`rowlib.study.crbd.resolve_crbd_dir`.
    variants : sequence of str, optional
        Labels of :data:`METHOD_VARIANTS` to run (all by default).
    progress : callable, optional
        Called as ``progress(label, number)`` after each photograph.
    numbers : collection of int, optional
        Only the photographs of these numbers (all by default).

    Returns
    -------
    per_image : pandas.DataFrame
        One row per (method, image): ``method`` (label), ``image``, ``fold``,
        ``crda`` (sigma = 0.1), ``confidence`` and ``mount`` (the
        calibration's status; empty for the self-calibrating method).
    """
    import pandas as pd

    crbd = _package()
    labels = list(METHOD_VARIANTS) if variants is None else list(variants)
    unknown = [v for v in labels if v not in METHOD_VARIANTS]
    if unknown:
        raise ValueError(f"variants must be labels of METHOD_VARIANTS ({', '.join(METHOD_VARIANTS)}), got {unknown}")
    root = crbd.resolve_crbd_dir(crbd_dir)
    images = list_images(root / "Images")
    if numbers is not None:
        wanted = set(numbers)
        images = {n: p for n, p in images.items() if n in wanted}
    rows = []
    for n, path in images.items():
        rgb = read_image(path)
        gt = read_ground_truth(ground_truth_path(root / "GT", n), height_px=rgb.shape[0])
        for label in labels:
            method, lines, _ = METHOD_VARIANTS[label]
            if method == "selfcal":
                rows_x, fit = crbd.predict_rows(rgb)
                confidence, status = fit.confidence, ""
            else:
                pred = crbd.predict_with_method(rgb, method, lines=lines)
                rows_x, confidence, status = pred.rows_x, pred.confidence, pred.mount.status
            rows.append(dict(method=label, image=n, fold=n % K_FOLDS, crda=crda(rows_x, gt),
                             confidence=float(confidence), mount=status))
            if progress is not None:
                progress(label, n)
    return pd.DataFrame(rows)


#: The table of :func:`calibrated_thresholds` (``make tune``), read by :func:`method_summary` where it exists.
CALIBRATED_THRESHOLDS = "calibrated_thresholds.csv"


def calibrated_thresholds(scenes_dir, *, n_search: int = 200, progress=None):
    """Each calibrated method's threshold for its confidence, chosen on the twin scenes (beyond the paper).

    :attr:`~.predictors.MethodPrediction.confidence` is the method's own times
    the calibration's trust, so notebook 06's thresholds (for the methods' own
    confidences, the camera known) do not fit it. The rule that chose the
    self-calibrating method's threshold (:func:`rowlib.study.tuning.choose_threshold`,
    a failure below :data:`~rowlib.study.tuning.FAIL_CRDA`) on the search
    scenes (numbers up to ``n_search``), as ``data/crbd/confidence_protocol.md``
    registers.

    Returns
    -------
    table : pandas.DataFrame
        ``method, threshold, n_scenes, fail_crda, spearman_rho``.
    """
    import pandas as pd
    from scipy.stats import spearmanr

    from ..tuning import FAIL_CRDA, choose_threshold

    labels = [label for label, (method, _, _) in METHOD_VARIANTS.items() if method != "selfcal"]
    per_image = compare_methods(scenes_dir, variants=labels, progress=progress, numbers=range(1, n_search + 1))
    rows = []
    for label, g in per_image.groupby("method", sort=False):
        rows.append(dict(method=label, threshold=choose_threshold(g.confidence, g.crda, fail_crda=FAIL_CRDA),
                         n_scenes=len(g), fail_crda=FAIL_CRDA, spearman_rho=spearmanr(g.confidence, g.crda)[0]))
    return pd.DataFrame(rows)


def _thresholds(tables_dir):
    """Acceptance threshold of each label: notebook 06's table, and the tuning's for the self-calibrating method."""
    import pandas as pd

    nb06 = pd.read_csv(tables_dir / "confidence_thresholds.csv").set_index(["algorithm", "variant"])["threshold"]
    tuning = pd.read_csv(tables_dir / "tuning_confidence.csv")
    pick = tuning[(tuning.data == "real (56)") & (tuning.chosen_on == "search scenes") & (tuning.fail_crda == 0.5)]
    out = {}
    for label, (_, _, key) in METHOD_VARIANTS.items():
        out[label] = float(pick.threshold.iloc[0]) if key is None else float(nb06[key])
    return out


def method_summary(per_image, *, tables_dir=None):
    """The table of notebook 08: each method on the tuning split and out of fold.

    Parameters
    ----------
    per_image : pandas.DataFrame
        From :func:`compare_methods`.
    tables_dir : Path, optional
        Where ``confidence_thresholds.csv`` (notebook 06) and
        ``tuning_confidence.csv`` and :data:`CALIBRATED_THRESHOLDS` (``make
        tune``) are; ``results/tables``.

    Returns
    -------
    summary : pandas.DataFrame
        One row per method: ``threshold`` (its notebook-06 threshold; for the
        self-calibrating method the one chosen on the twin's scenes),
        ``mean_crda``, ``median_crda``, ``accepted_share`` (confidence >=
        threshold), ``crda_accepted`` (mean CRDA of those), ``spearman_rho``
        (confidence against CRDA), ``calibrated_share`` (photographs whose
        calibration found rows), and out of fold ``oof_mean_crda`` (mean over
        the K_FOLDS folds of each held-out fold's mean; nothing is chosen on
        the other folds, see the module docstring), ``oof_fold_sd`` (the
        spread of the fold means) and ``oof_spearman_rho`` (mean over folds);
        then ``threshold_scenes`` (the threshold chosen on the twin's scenes,
        :func:`calibrated_thresholds`; NaN without that table),
        ``accepted_share_scenes`` and ``crda_accepted_scenes`` at it.
    """
    import pandas as pd
    from scipy.stats import spearmanr

    tables_dir = TABLES_DIR if tables_dir is None else tables_dir
    thresholds = _thresholds(tables_dir)
    path = tables_dir / CALIBRATED_THRESHOLDS
    on_scenes = pd.read_csv(path).set_index("method")["threshold"].to_dict() if path.exists() else {}
    rows = []
    for label, g in per_image.groupby("method", sort=False):
        t = thresholds[label]
        accepted = g.confidence >= t
        # the threshold chosen on the twin's scenes: the self-calibrating method's is already; NaN without the table
        t_scenes = t if METHOD_VARIANTS[label][0] == "selfcal" else on_scenes.get(label, np.nan)
        kept = g.confidence >= t_scenes
        folds = [f for _, f in g.groupby("fold")]
        fold_rho = [spearmanr(f.confidence, f.crda)[0] for f in folds if f.confidence.nunique() > 1]
        rows.append(dict(
            method=label, threshold=t, n_images=len(g), mean_crda=g.crda.mean(), median_crda=g.crda.median(),
            accepted_share=accepted.mean(), crda_accepted=g.crda[accepted].mean() if accepted.any() else np.nan,
            spearman_rho=spearmanr(g.confidence, g.crda)[0],
            calibrated_share=(g.mount == "used").mean() if (g.mount != "").any() else np.nan,
            oof_mean_crda=float(np.mean([f.crda.mean() for f in folds])),
            oof_fold_sd=float(np.std([f.crda.mean() for f in folds], ddof=1)),
            oof_spearman_rho=float(np.mean(fold_rho)) if fold_rho else np.nan,
            threshold_scenes=t_scenes, accepted_share_scenes=kept.mean() if np.isfinite(t_scenes) else np.nan,
            crda_accepted_scenes=g.crda[kept].mean() if kept.any() else np.nan,
        ))
    return pd.DataFrame(rows).set_index("method")


# ---------------------------------------------------------------------- a confidence that sees curvature
def halves_agreement(pred) -> float:
    """Eq. (2) of a pattern prediction times the agreement of the offsets of the image's two halves (beyond the paper).

    The pattern method, as it ran (``pred.algorithm``), reads the mask it
    read (``pred.mask``) twice more, once with its lower half blanked and
    once with its upper half blanked; with ``d`` the two offsets' difference
    over half a row spacing (the most two offsets can differ in a periodic
    pattern), the result is ``confidence * max(0, 1 - d)``: curved or yawed
    rows, which CRDA penalises, move the halves apart. No free parameter.
    """
    eq2 = pred.measurement.confidence
    if eq2 == 0.0:
        return 0.0
    matcher = pred.algorithm
    h = pred.mask.shape[0] // 2
    upper, lower = pred.mask.copy(), pred.mask.copy()
    upper[h:] = False
    lower[:h] = False
    o_up, o_low = matcher.measure(upper).offset_m, matcher.measure(lower).offset_m
    if not (np.isfinite(o_up) and np.isfinite(o_low)):
        return 0.0
    d = abs(o_up - o_low) / (matcher.crop.row_spacing_m / 2)
    return float(eq2 * max(0.0, 1.0 - d))


#: The calibration's straight-row fit residuals (pixels) of the candidates ``fit_r0`` (data/crbd/confidence_protocol.md).
FIT_SCALES_PX = (1.0, 2.0, 4.0, 8.0)
#: The margin of rho by which a candidate must beat Eq. (2) on the twin scenes to replace it.
RHO_MARGIN = 0.02


def confidence_candidates(root, *, progress=None):
    """Pattern/All Lines on every photograph of ``root`` (``Images/`` and ``GT/``): CRDA and the candidate confidences.

    Columns ``image, crda, residual_px`` (the calibration's straight-row fit
    residual), ``eq2`` (Eq. (2)), ``agreement`` (:func:`halves_agreement`, the
    first comparison) and ``fit_<r0>`` for each r0 of :data:`FIT_SCALES_PX`
    (Eq. (2) times :func:`~.predictors.fit_trust`): the pre-registered choices of issue 28
    (``data/crbd/confidence_protocol.md``), made on the twin scenes of ``make
    scenes``. Every photograph gets a result: one whose mount is refused is
    read on the paper's camera with confidence 0 (:func:`predict_with_method`).
    """
    import pandas as pd

    pkg = _package()
    images = list_images(f"{root}/Images")
    rows = []
    for n, path in (progress or (lambda x: x))(sorted(images.items())):
        rgb = read_image(path)
        gt = read_ground_truth(ground_truth_path(f"{root}/GT", n), height_px=rgb.shape[0])
        pred = pkg.predict_with_method(rgb, "pattern")
        residual, eq2 = float(pred.mount.residual_px), pred.measurement.confidence
        row = dict(image=n, crda=crda(pred.rows_x, gt), residual_px=residual, eq2=eq2,
                   agreement=halves_agreement(pred))
        row |= {f"fit_{r0:g}": eq2 * fit_trust(residual, r0) for r0 in FIT_SCALES_PX}
        rows.append(row)
    return pd.DataFrame(rows)


def confidence_rho(table) -> dict:
    """Spearman's rho between CRDA and each candidate confidence of a :func:`confidence_candidates` table."""
    from scipy.stats import spearmanr

    names = ["eq2", "agreement"] + [f"fit_{r0:g}" for r0 in FIT_SCALES_PX]
    return {c: float(spearmanr(table[c], table["crda"]).statistic) for c in names if c in table}


def choose_confidence(rho: dict) -> str:
    """The rule of ``data/crbd/confidence_protocol.md`` on the twin scenes' rho: the best ``fit_<r0>``
    replaces ``eq2`` only if its rho is above Eq. (2)'s by more than :data:`RHO_MARGIN`."""
    fits = {k: v for k, v in rho.items() if k.startswith("fit_")}
    best = max(fits, key=fits.get)
    return best if fits[best] > rho["eq2"] + RHO_MARGIN else "eq2"
