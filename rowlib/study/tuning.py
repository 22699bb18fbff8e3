"""Choosing the self-calibrating method's parameters without fitting the real photographs.

The self-calibrating pattern method (:func:`rowlib.selfcal.fit_rows` on the
mask of :func:`rowlib.study.crbd.segment_crbd`) has a dozen parameters. Chosen
while looking at CRBD's 56 tuning photographs they score better there than on
the benchmark's unseen images. Here they are chosen on the twin's CRBD-like
scenes (:mod:`rowlib.study.scenes`) instead, and the real photographs serve
only to report, by k-fold cross-validation:

1. a bounded coordinate search on the scenes over :data:`GRID` from
   :data:`START` (each parameter in turn over its listed values, the others
   held, the best value kept; ``n_passes`` passes or until nothing moves).
   Every configuration it visits is scored by the mean CRDA over the search
   scenes (numbers up to ``n_search``; the others are held out);
2. the ``n_top`` best configurations on the scenes are the candidates;
3. k-fold cross-validation on the real split, folds fixed by image number
   (image n in fold ``n % k``): on each fold the candidate with the best mean
   CRDA on the other k-1 folds is chosen and scored on the held-out fold.
   The out-of-fold mean estimates how the procedure "twin search, then a
   choice among its best on real images" does on images it never saw. The
   scenes' best alone (``rank 1``, chosen without any real image) is scored
   on all real images too;
4. confidence: Spearman's rank correlation between each image's
   :attr:`rowlib.selfcal.RowFit.confidence` and its CRDA, and a rejection
   threshold chosen on the scenes (or, per fold, on the k-1 training folds):
   the threshold t that maximises the sum over kept images of
   ``CRDA - 0.5``, i.e. an image is worth keeping when its rows are more
   than half right.

Command line (``make tune``, a few minutes)::

    python -m rowlib.study.tuning SCENES_DIR [--crbd-dir DIR] [--tables-dir results/tables]
"""

from __future__ import annotations

import argparse
import inspect
import itertools
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validate import check_int
from .._args import existing_folder, int_at_least, output_folder
from ..selfcal import fit_rows
from . import crbd

__all__ = ["GRID", "SEGMENT_PARAMS", "START", "FAIL_LEVELS", "defaults", "Images", "load_images", "score_config", "coordinate_search",
           "fold_of", "cross_validate", "choose_threshold", "threshold_utility", "confidence_report", "tune",
           "TABLE_NAMES", "read_tables", "main"]

#: Parameters of :func:`rowlib.study.crbd.segment_crbd` (the rest are :func:`rowlib.selfcal.fit_rows`'s).
SEGMENT_PARAMS = ("window_fraction", "excess", "median_px", "canopy_cover")

#: The search grid: each parameter with the values the coordinate search tries
#: (the :data:`START` value among them). Parameters left out: ``confidence_band_ratio``
#: (it changes the confidence only, not the rows), ``curvature`` (always on:
#: CRBD's rows are mostly curved), ``n_phase`` and ``coarse_lines`` (grid
#: resolutions), ``vp_x_fraction`` (the camera looks along the rows).
#: ``canopy_cover`` 1.0 is the former segmentation (never the closed-canopy mask).
GRID = {
    "excess": (0.01, 0.02, 0.03, 0.05),
    "window_fraction": (0.1, 0.19, 0.3),
    "median_px": (0, 3, 5),
    "band_ratios": ((0.05, 0.1, 0.2), (0.1, 0.2), (0.05, 0.1), (0.05, 0.1, 0.2, 0.3)),
    "outer_weight": (0.25, 0.5, 1.0),
    "n_rows": (3, 5, 7),
    "coarse_band_ratio": (0.1, 0.2, 0.3),
    "lines": (24, 32, 48),
    "top_fraction": (0.0, 0.1, 0.25),
    "n_starts": (3, 5),
    "vp_height": ((0.9, 2.2), (0.7, 3.0)),
    "canopy_cover": (0.35, 0.5, 0.65, 1.0),
}

#: Where the search starts: the values chosen earlier while looking at CRBD's 56
#: tuning photographs (issue 5), the defaults before this tuning. Fixed here so
#: that ``make tune`` reproduces its tables whatever the current defaults are.
START = dict(window_fraction=0.19, excess=0.03, median_px=3, band_ratios=(0.05, 0.1, 0.2), outer_weight=0.5,
             n_rows=5, coarse_band_ratio=0.2, lines=32, top_fraction=0.0, n_starts=3, vp_height=(0.9, 2.2),
             canopy_cover=1.0)

#: CRDA below which a fit counts as failed (the threshold's utility, see the module docstring).
FAIL_CRDA = 0.5

#: The failure levels the confidence table reports: CRDA 0.5 (rows more than
#: half wrong) and 0.7 (an error of about 5 % of the row spacing on average).
FAIL_LEVELS = (0.5, 0.7)


def defaults() -> dict:
    """The current defaults of every parameter of :data:`GRID` (from the signatures)."""
    out = {}
    for fn in (crbd.segment_crbd, fit_rows):
        for name, p in inspect.signature(fn).parameters.items():
            if name in GRID:
                out[name] = p.default
    return out


def _key(cfg: dict) -> tuple:
    return tuple(sorted((k, tuple(v) if isinstance(v, (list, tuple)) else v) for k, v in cfg.items()))


def _split(cfg: dict):
    seg = {k: v for k, v in cfg.items() if k in SEGMENT_PARAMS}
    fit = {k: v for k, v in cfg.items() if k not in SEGMENT_PARAMS}
    return seg, fit


@dataclass
class Images:
    """A CRBD-like folder held in memory: images, ground truth, and the masks of each segmentation.

    Attributes
    ----------
    numbers : list of int
    rgb : list of (H, W, 3) uint8 ndarray
    gt : list of GroundTruth
    masks : dict
        Masks by segmentation options (filled on demand).
    """

    numbers: list
    rgb: list
    gt: list
    masks: dict
    scores: dict = None

    def subset(self, keep) -> "Images":
        """The images whose numbers satisfy ``keep(number)`` (masks and scores are not shared)."""
        idx = [i for i, n in enumerate(self.numbers) if keep(n)]
        return Images([self.numbers[i] for i in idx], [self.rgb[i] for i in idx], [self.gt[i] for i in idx], {})

    def masks_for(self, seg: dict) -> list:
        key = _key(seg)
        if key not in self.masks:
            self.masks[key] = [crbd.segment_crbd(x, **seg) for x in self.rgb]
        return self.masks[key]


def load_images(folder, *, numbers=None) -> Images:
    """Read ``Images/`` and ``GT/`` of a CRBD-like folder (all images, or those of ``numbers``)."""
    root = Path(folder)
    found = crbd.list_images(root / "Images")
    if numbers is not None:
        found = {n: found[n] for n in numbers}
    rgb, gts = [], []
    for n, path in found.items():
        x = crbd.read_image(path)
        rgb.append(x)
        gts.append(crbd.read_ground_truth(crbd.ground_truth_path(root / "GT", n), height_px=x.shape[0]))
    return Images(list(found), rgb, gts, {})


def score_config(images: Images, cfg: dict):
    """CRDA and confidence of every image for one configuration.

    Returns
    -------
    crda, confidence : (n,) float ndarray
    """
    if images.scores is None:
        images.scores = {}
    key = _key(cfg)
    if key in images.scores:
        return images.scores[key]
    seg, fit = _split(cfg)
    masks = images.masks_for(seg)
    crdas, conf = np.empty(len(masks)), np.empty(len(masks))
    for i, (m, gt) in enumerate(zip(masks, images.gt)):
        f = fit_rows(m, **fit)
        crdas[i] = crbd.crda(crbd.rows_from_fit(f, m.shape[0]), gt)
        conf[i] = f.confidence
    images.scores[key] = (crdas, conf)
    return crdas, conf


def coordinate_search(images: Images, *, grid=None, start=None, n_passes: int = 2, progress=None):
    """Bounded coordinate search of the mean CRDA over ``images``.

    Each parameter of ``grid`` in turn is set to each of its values (the
    others held at the current best), and the best value kept; a pass
    visits every parameter once; the search stops after ``n_passes`` passes
    or a pass that moves nothing. At most ``n_passes * sum(len(values))``
    configurations are scored.

    Returns
    -------
    best : dict
        The best configuration found.
    visited : list of (dict, float)
        Every configuration scored, with its mean CRDA, in the order scored.
    """
    grid = GRID if grid is None else grid
    n_passes = check_int(n_passes, "n_passes", 1)
    current = dict(defaults() if start is None else start)
    scores = {}
    visited = []

    def mean_crda(cfg):
        k = _key(cfg)
        if k not in scores:
            scores[k] = float(score_config(images, cfg)[0].mean())
            visited.append((dict(cfg), scores[k]))
            if progress is not None:
                progress(cfg, scores[k])
        return scores[k]

    best = mean_crda(current)
    for _ in range(n_passes):
        moved = False
        for name, values in grid.items():
            for v in values:
                s = mean_crda({**current, name: v})
                if s > best + 1e-9:
                    best, current, moved = s, {**current, name: v}, True
        if not moved:
            break
    return current, visited


def fold_of(numbers, k: int) -> np.ndarray:
    """Fold of each image, fixed by its number: image n is in fold ``n % k``."""
    k = check_int(k, "k", 2)
    return np.asarray(numbers, int) % k


def cross_validate(crda_table, folds, *, candidates=None):
    """k-fold choice among candidates: chosen on the other folds, scored on the held-out one.

    Parameters
    ----------
    crda_table : (n_images, n_candidates) array_like
        CRDA of each image (rows) under each candidate (columns).
    folds : (n_images,) int array_like
        Fold of each image (:func:`fold_of`).
    candidates : sequence, optional
        Names of the columns (default 0 .. n_candidates - 1).

    Returns
    -------
    rows : list of dict
        Per fold: ``fold``, ``n_images``, ``chosen`` (the candidate with the
        best mean CRDA on the other folds; ties to the first), ``train_crda``
        and ``held_out_crda``.
    """
    table = np.asarray(crda_table, float)
    folds = np.asarray(folds)
    if table.ndim != 2 or len(folds) != len(table):
        raise ValueError(f"crda_table must be (n_images, n_candidates) with one fold per image, got "
                         f"shape {table.shape} and {len(folds)} folds")
    names = list(range(table.shape[1])) if candidates is None else list(candidates)
    rows = []
    for f in np.unique(folds):
        train, test = folds != f, folds == f
        if not train.any():
            raise ValueError("cross_validate needs at least two folds")
        j = int(np.argmax(table[train].mean(axis=0)))
        rows.append(dict(fold=int(f), n_images=int(test.sum()), chosen=names[j],
                         train_crda=float(table[train, j].mean()), held_out_crda=float(table[test, j].mean())))
    return rows


def threshold_utility(confidence, crda_values, t: float, *, fail_crda: float = FAIL_CRDA) -> float:
    """Sum over the images kept by threshold ``t`` (confidence >= t) of ``CRDA - fail_crda``."""
    c, s = np.asarray(confidence, float), np.asarray(crda_values, float)
    return float((s[c >= t] - fail_crda).sum())


def choose_threshold(confidence, crda_values, *, fail_crda: float = FAIL_CRDA) -> float:
    """The rejection threshold that maximises :func:`threshold_utility` (0: keep all, when nothing gains).

    The candidates are 0 and every confidence observed; ties go to the lowest.
    """
    c = np.asarray(confidence, float)
    cands = np.unique(np.concatenate([[0.0], c]))
    util = [threshold_utility(c, crda_values, t, fail_crda=fail_crda) for t in cands]
    return float(cands[int(np.argmax(util))])


def confidence_report(confidence, crda_values, t: float, *, fail_crda: float = FAIL_CRDA) -> dict:
    """Spearman's rho of confidence and CRDA, and what threshold ``t`` keeps and rejects."""
    from scipy.stats import spearmanr

    c, s = np.asarray(confidence, float), np.asarray(crda_values, float)
    keep = c >= t
    rho, p = spearmanr(c, s)
    return dict(fail_crda=float(fail_crda), spearman_rho=float(rho), spearman_p=float(p), threshold=float(t),
                rejected_share=float(1 - keep.mean()), crda_all=float(s.mean()),
                crda_kept=float(s[keep].mean()) if keep.any() else float("nan"),
                failures_all=int((s < fail_crda).sum()), failures_kept=int((s[keep] < fail_crda).sum()))


def _fmt(v):
    return str(tuple(v)) if isinstance(v, (list, tuple)) else v


def tune(scenes_dir, crbd_dir=None, *, n_search: int = 200, n_passes: int = 2, n_top: int = 5, k: int = 7,
         tables_dir=None, progress=None) -> dict:
    """The whole procedure of the module docstring; writes its tables when ``tables_dir`` is given.

    The search runs on the scenes numbered up to ``n_search`` (every kind
    alike: the kinds cycle with the number); the other scenes of the folder
    are held out, to show how far the search fitted its own scenes.

    Returns
    -------
    results : dict of pandas.DataFrame
        ``search`` (every configuration visited and its mean CRDA on the
        scenes), ``cv`` (per fold: chosen candidate and its parameters,
        training and held-out CRDA, plus the mean), ``moved`` (each
        parameter the search moved: CRDA on scenes and real images with the
        chosen value and with it set back to its :data:`START` value), ``by_kind``
        (CRDA per kind of scene, start and chosen), ``confidence`` (rank
        correlation and threshold on scenes and real images) and
        ``summary`` (the headline numbers, with times).
    """
    import pandas as pd

    from .results import save_table
    from .scenes import KINDS, read_kinds

    t_start = time.perf_counter()
    n_search = check_int(n_search, "n_search", 1)
    search_numbers = [n for n in crbd.list_images(Path(scenes_dir) / "Images") if n <= n_search]
    searched = load_images(scenes_dir, numbers=search_numbers)
    base = dict(START)
    best, visited = coordinate_search(searched, start=base, n_passes=n_passes, progress=progress)
    t_search = time.perf_counter() - t_start
    kinds_table = read_kinds(scenes_dir)
    others = [n for n in kinds_table.index if n > n_search]
    held = load_images(scenes_dir, numbers=others)
    real = load_images(crbd.resolve_crbd_dir(crbd_dir))

    search = pd.DataFrame([{**{k_: _fmt(v) for k_, v in cfg.items()}, "scenes_crda": s} for cfg, s in visited])
    order = np.argsort(-search.scenes_crda.to_numpy(), kind="stable")
    top = [visited[i][0] for i in order[:n_top]]
    search["rank"] = np.argsort(order, kind="stable") + 1

    # the candidates on the real images (reporting only)
    real_crda, real_conf = [], []
    for cfg in top:
        c, conf = score_config(real, cfg)
        real_crda.append(c)
        real_conf.append(conf)
    real_crda = np.stack(real_crda, axis=1)

    def all_scenes(cfg):
        a, b = score_config(searched, cfg), score_config(held, cfg)
        return np.concatenate([a[0], b[0]]), np.concatenate([a[1], b[1]])

    scene_numbers = searched.numbers + held.numbers
    folds = fold_of(real.numbers, k)
    cv_rows = cross_validate(real_crda, folds, candidates=list(range(1, len(top) + 1)))
    cv = pd.DataFrame([{**r, **{p: _fmt(v) for p, v in top[r["chosen"] - 1].items() if v != base.get(p)}}
                       for r in cv_rows]).rename(columns={"chosen": "chosen_rank"})
    out_of_fold = float(np.mean([r["held_out_crda"] for r in cv_rows]))
    pooled = float(sum(r["held_out_crda"] * r["n_images"] for r in cv_rows) / len(real.numbers))
    cv["fold"] = cv["fold"].astype(object)
    cv.loc[len(cv)] = dict(fold="mean", n_images=len(real.numbers), held_out_crda=out_of_fold,
                           train_crda=float(np.mean([r["train_crda"] for r in cv_rows])))

    # which parameters moved, and what each gains: the chosen configuration with that one set back
    # (on the searched scenes, the real images, and the held-out fold of each image under CV's choice)
    moved_rows = []
    best_real = float(real_crda[:, 0].mean())
    best_all, best_all_conf = all_scenes(best)
    base_scene, _ = all_scenes(base)
    base_real, _ = score_config(real, base)
    for p, v in best.items():
        if v == base[p]:
            continue
        back = {**best, p: base[p]}
        moved_rows.append(dict(
            parameter=p, start=_fmt(base[p]), chosen=_fmt(v),
            search_scenes_crda_chosen=float(score_config(searched, best)[0].mean()),
            search_scenes_crda_this_at_start=float(score_config(searched, back)[0].mean()),
            held_out_scenes_crda_chosen=float(score_config(held, best)[0].mean()),
            held_out_scenes_crda_this_at_start=float(score_config(held, back)[0].mean()),
            real_crda_chosen=best_real, real_crda_this_at_start=float(score_config(real, back)[0].mean())))
    moved = pd.DataFrame(moved_rows, columns=[
        "parameter", "start", "chosen", "search_scenes_crda_chosen", "search_scenes_crda_this_at_start",
        "held_out_scenes_crda_chosen", "held_out_scenes_crda_this_at_start", "real_crda_chosen",
        "real_crda_this_at_start"])

    kinds = kinds_table.loc[scene_numbers, "kind"].to_numpy()
    by_kind = pd.DataFrame(dict(kind=kinds, start=base_scene, chosen=best_all, confidence=best_all_conf))
    by_kind = by_kind.groupby("kind", sort=False).agg(
        n=("chosen", "size"), crda_start=("start", "mean"), crda_chosen=("chosen", "mean"),
        median_chosen=("chosen", "median"), failed_share_chosen=("chosen", lambda s: float((s < FAIL_CRDA).mean())),
        confidence_chosen=("confidence", "mean"))
    total = pd.DataFrame(dict(n=[len(kinds)], crda_start=[base_scene.mean()], crda_chosen=[best_all.mean()],
                              median_chosen=[np.median(best_all)],
                              failed_share_chosen=[float((best_all < FAIL_CRDA).mean())],
                              confidence_chosen=[best_all_conf.mean()]), index=["all"])
    by_kind = pd.concat([by_kind.reindex([x for x in KINDS if x in by_kind.index]), total])
    by_kind.index.name = "kind"

    # confidence: threshold from the scenes, and per fold from the training folds
    sc_crda, sc_conf = score_config(searched, best)
    ho_crda, ho_conf = score_config(held, best)
    conf_rows = []
    for fail in FAIL_LEVELS:
        t_scenes = choose_threshold(sc_conf, sc_crda, fail_crda=fail)
        conf_rows += [
            dict(data="search scenes", chosen_on="search scenes",
                 **confidence_report(sc_conf, sc_crda, t_scenes, fail_crda=fail)),
            dict(data="held-out scenes", chosen_on="search scenes",
                 **confidence_report(ho_conf, ho_crda, t_scenes, fail_crda=fail)),
            dict(data="real (56)", chosen_on="search scenes",
                 **confidence_report(real_conf[0], real_crda[:, 0], t_scenes, fail_crda=fail))]
        kept = np.zeros(len(folds), bool)
        for f in np.unique(folds):
            tr = folds != f
            kept[~tr] = real_conf[0][~tr] >= choose_threshold(real_conf[0][tr], real_crda[tr, 0], fail_crda=fail)
        r = confidence_report(real_conf[0], real_crda[:, 0], 0.0, fail_crda=fail)
        r.update(threshold=float("nan"), rejected_share=float(1 - kept.mean()),
                 crda_kept=float(real_crda[kept, 0].mean()), failures_kept=int((real_crda[kept, 0] < fail).sum()))
        conf_rows.append(dict(data="real (56)", chosen_on=f"{k}-fold CV (real training folds)", **r))
    confidence = pd.DataFrame(conf_rows)

    # time per image of the chosen configuration, as crbd.evaluate measures it
    seg, fit = _split(best)
    timing = crbd.evaluate(crbd_dir, segment_kwargs=seg, **fit)
    # and the processor time of this process alone (the machine may be shared: wall time then overstates)
    cpu = []
    for x in real.rgb:
        t0 = time.process_time()
        crbd.fit_image(x, segment_kwargs=seg, **fit)
        cpu.append(time.process_time() - t0)
    n_s = len(searched.numbers)
    summary = pd.DataFrame([
        dict(quantity=f"search scenes ({n_s}) mean CRDA, start (former defaults)", value=float(base_scene[:n_s].mean())),
        dict(quantity=f"search scenes ({n_s}) mean CRDA, chosen (rank 1)", value=float(best_all[:n_s].mean())),
        dict(quantity=f"held-out scenes ({len(held.numbers)}) mean CRDA, start", value=float(base_scene[n_s:].mean())),
        dict(quantity=f"held-out scenes ({len(held.numbers)}) mean CRDA, chosen", value=float(best_all[n_s:].mean())),
        dict(quantity=f"all scenes ({len(scene_numbers)}) mean CRDA, chosen", value=float(best_all.mean())),
        dict(quantity="real mean CRDA, start (chosen on the real split earlier)", value=float(base_real.mean())),
        dict(quantity="real mean CRDA, rank 1 (no real image used)", value=best_real),
        dict(quantity=f"real out-of-fold mean CRDA, {k}-fold over the top {len(top)} (mean over folds)", value=out_of_fold),
        dict(quantity="real out-of-fold mean CRDA, pooled over images", value=pooled),
        dict(quantity="real TMGEM mean CRDA", value=float(timing.crda_tmgem.mean())),
        dict(quantity="time per image, ms (mean, crbd.evaluate)", value=float(timing.time_ms.mean())),
        dict(quantity="time per image, ms (median, crbd.evaluate)", value=float(timing.time_ms.median())),
        dict(quantity="processor time per image, ms (mean, time.process_time)", value=1000 * float(np.mean(cpu))),
        dict(quantity="configurations scored on the scenes", value=float(len(visited))),
        dict(quantity="search time, s", value=t_search),
        dict(quantity="total time, s", value=time.perf_counter() - t_start),
    ]).set_index("quantity")
    results = dict(search=search, cv=cv.set_index("fold"), moved=moved, by_kind=by_kind,
                   confidence=confidence, summary=summary, best=best)
    if tables_dir is not None:
        for key, name in TABLE_NAMES.items():
            table = results[key]
            save_table(table, name, folder=tables_dir, index=key in ("cv", "by_kind", "summary"))
    return results


#: The tables :func:`tune` writes, by key of its results.
TABLE_NAMES = dict(search="tuning_search", cv="tuning_cv", moved="tuning_moved", by_kind="scenes_crda_by_kind",
                   confidence="tuning_confidence", summary="tuning_summary")


def read_tables(tables_dir=None) -> dict:
    """The tables of the last ``make tune`` (:data:`TABLE_NAMES`) as pandas DataFrames.

    Raises
    ------
    FileNotFoundError
        If a table is missing (run ``make scenes`` and ``make tune``).
    """
    import pandas as pd

    from .results import TABLES_DIR

    folder = TABLES_DIR if tables_dir is None else Path(tables_dir)
    out = {}
    for key, name in TABLE_NAMES.items():
        path = folder / f"{name}.csv"
        if not path.is_file():
            raise FileNotFoundError(f"missing {path}: run `make scenes` and `make tune` first")
        out[key] = pd.read_csv(path)
    return out


def main(argv=None) -> int:
    """Command line: ``python -m rowlib.study.tuning SCENES_DIR [--crbd-dir DIR] [--tables-dir DIR]``."""
    from .results import TABLES_DIR

    parser = argparse.ArgumentParser(prog="python -m rowlib.study.tuning", description=__doc__.split("\n\n")[0])
    parser.add_argument("scenes_dir", type=existing_folder, help="folder written by python -m rowlib.study.scenes")
    parser.add_argument("--crbd-dir", default=None, help="CRBD tuning split (default ../shared/crbd-train)")
    parser.add_argument("--tables-dir", default=str(TABLES_DIR), help="where the tuning_*.csv tables go")
    parser.add_argument("--n-search", type=int_at_least(1), default=200,
                        help="the search uses scenes 1..N (default 200); the others are held out")
    parser.add_argument("--passes", type=int_at_least(1), default=2, help="passes of the coordinate search (default 2)")
    parser.add_argument("--top", type=int_at_least(1), default=5,
                        help="candidates cross-validated on the real split (default 5)")
    parser.add_argument("--folds", type=int_at_least(2), default=7, help="folds of the cross-validation (default 7)")
    args = parser.parse_args(argv)
    try:    # before the search, not after it
        output_folder(args.tables_dir, "--tables-dir")
        numbers = crbd.list_images(args.scenes_dir / "Images")
        if not any(n > args.n_search for n in numbers):
            raise ValueError(f"--n-search {args.n_search}: the {len(numbers)} scenes of {args.scenes_dir} leave none "
                             f"held out (numbers above N); give a smaller N")
        real = crbd.list_images(crbd.resolve_crbd_dir(args.crbd_dir) / "Images")
        if len(real) < args.folds:
            raise ValueError(f"--folds {args.folds}: the real split has only {len(real)} images")
    except (ValueError, crbd.CrbdError) as exc:
        parser.error(str(exc))

    def show(cfg, s):
        moved = {k: v for k, v in cfg.items() if v != START[k]}
        print(f"{s:.4f}  {moved}", file=sys.stderr)

    res = tune(args.scenes_dir, args.crbd_dir, n_search=args.n_search, n_passes=args.passes, n_top=args.top, k=args.folds,
               tables_dir=args.tables_dir, progress=show)
    print("chosen:", {k: v for k, v in res["best"].items()})
    print(res["summary"].to_string())
    print(res["cv"].to_string())
    print(res["confidence"].to_string())
    print(res["by_kind"].round(3).to_string())
    print(res["moved"].to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
