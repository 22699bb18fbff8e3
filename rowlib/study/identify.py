"""The paper's own twin, identified from part of its tables and judged on the rest (beyond the paper).

The paper's Tables 1-8 measure the paper's own digital twin (section 2.4),
whose choices its text leaves open: what the weed cover is a fraction of, how
large the weeds are, how the plants are drawn, the yaw model, the lens, the
shading, the region a histogram reads, the volume a template fills. The
*paper preset* models that twin with a few global settings, each in the range
the paper's words allow (``data/paper/twin_preset.csv``: range, field value,
identified value, reason).

System identification, not tuning:

- the split of the paper's cells is pre-registered in ``data/paper/split.csv``
  (committed before any search): *calibration* = the ``weed_5`` and
  ``weed_60`` columns of Tables 1, 3, 5 and 7 (84 cells); *held-out* = the
  ``weed_20`` and ``weed_40`` columns of those tables and every non-suspect
  cell of Tables 2, 4, 6 and 8 (164 cells);
- the objective (:func:`score_calibration`) reads the calibration cells only:
  the share within the check's tolerances, ties broken by the mean normalised
  error;
- one joint search (:func:`run_search`, Optuna's TPE, seeded, resumable from
  its own journal) over the 14 settings, the same for both crops, at a reduced
  size; the best few trials are then confirmed at the check's size
  (:func:`confirm`) and the best of them is written as the preset's value;
- the held-out cells are read only by the report of the identified preset
  (``make check``), never while searching.

After the identification, :func:`diagnose` explains what it could not reach:
one setting at a time moved across its range about the identified preset
(every other setting kept), every counted cell of Tables 1-8 scored under each
such what-if, and for each cell that the preset misses, the single changes
that would bring it within tolerance (if any). It never changes the preset:
it reads the held-out cells only to say why they fail, after the preset is
written.

``python -m rowlib.study.identify search|confirm|diagnose|status`` (``make identify``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..camera import PAPER_DIST, Camera
from ..twin.field import PAPER_PRESET_FILE, paper_preset_values, parse_preset_value, preset_twin_settings, \
    read_preset_file
from .._args import int_at_least, positive_float
from .check import check_report, paper_sweeps, summarize_tables, tolerance
from .metrics import summarize
from .paper import load_paper_tables
from .results import REPO_ROOT, RESULTS_DIR, TABLES_DIR, atomic_write, read_text_table
from .sweeps import local_pool, run_sweep_groups
from .whatif import Case, case_options

__all__ = ["SPLIT", "ROLES", "load_split", "split_rule", "cells_of_role", "preset_space", "preset_case",
           "calibration_sweeps", "score_cells", "score_calibration", "evaluate", "run_search", "confirm",
           "SEARCH_TABLE", "SEARCH_DIR", "load_study", "search_history", "search_importances",
           "write_preset_values", "identification_state", "oat_cases", "diagnose", "OAT_TABLE", "OAT_CELLS",
           "NEEDS_TABLE", "main"]

#: The pre-registered split of the paper's counted cells (``table, crop, algorithm, variant, condition,
#: metric, role``), committed before the first search.
SPLIT = REPO_ROOT / "data" / "paper" / "split.csv"
ROLES = ("calibration", "held_out")
_CELL = ["table", "crop", "algorithm", "variant", "condition", "metric"]

#: Every trial of the search: its settings and scores (written after each trial).
SEARCH_TABLE = TABLES_DIR / "paper_twin_search.csv"
#: The search's own storage (Optuna's journal) and the confirmation's rows, resumable.
SEARCH_DIR = RESULTS_DIR / "identify"

#: The diagnosis about the identified preset (:func:`diagnose`): one row per what-if, one row per cell and
#: what-if, and what each cell that the preset misses would need.
OAT_TABLE = TABLES_DIR / "paper_twin_oat.csv"
OAT_CELLS = SEARCH_DIR / "oat_cells.csv"
NEEDS_TABLE = TABLES_DIR / "paper_twin_cell_needs.csv"

#: The calibration conditions: the sweeps a trial runs.
CALIBRATION_CONDITIONS = ("weed_5", "weed_60")


# ---------------------------------------------------------------------- the split
def split_rule(paper: pd.DataFrame | None = None) -> pd.DataFrame:
    """The split as the issue words it, computed from the transcribed tables (the committed file must equal it)."""
    paper = load_paper_tables() if paper is None else paper
    cells = paper[(paper["table"] <= 8) & ~paper["suspect"]].copy()
    calibration = cells["table"].isin([1, 3, 5, 7]) & cells["condition"].isin(CALIBRATION_CONDITIONS)
    cells["role"] = np.where(calibration, "calibration", "held_out")
    out = cells[_CELL + ["role"]].reset_index(drop=True)
    out["table"] = out["table"].astype(int)
    return out


def load_split(path=SPLIT) -> pd.DataFrame:
    """The committed split: one row per counted cell with its ``role`` (``calibration`` or ``held_out``)."""
    split = read_text_table(path, _CELL + ["role"], "split")
    bad = sorted(set(split["role"]) - set(ROLES))
    if bad:
        raise ValueError(f"{path}: unknown roles {bad}; the roles are {list(ROLES)}")
    if split.duplicated(_CELL).any():
        raise ValueError(f"{path}: a cell is listed twice")
    split["table"] = split["table"].astype(int)
    return split


def cells_of_role(role: str, paper: pd.DataFrame | None = None, split: pd.DataFrame | None = None) -> pd.DataFrame:
    """The paper's cells (``load_paper_tables`` rows) of one role of the split, with their ``value``."""
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, got role={role!r}")
    paper = load_paper_tables() if paper is None else paper
    split = load_split() if split is None else split
    keys = split.loc[split["role"] == role, _CELL]
    return paper.merge(keys, on=_CELL, how="inner")


# ---------------------------------------------------------------------- the space and the preset
def preset_space(path=None) -> list[dict]:
    """The preset's settings: ``name, target, kind, low, high, choices, field, value, reason`` (text)."""
    return read_preset_file(path)


def preset_case(values: dict, camera: Camera | None = None) -> Case:
    """The :class:`~rowlib.study.whatif.Case` that runs the tables under the preset ``values`` (the file's names).

    The twin settings go to the twin; ``plant_fill`` scales the twin's plants
    only (the methods keep the crop's nominal volume) and ``lens_k1`` the lens
    of camera and methods alike (a known lens, section 2.3.3); the methods'
    options (``hist_window``, ``hist_estimator``, ``template_height_factor``)
    go to the table variants, so that a method still sees only the camera,
    the crop and its options.
    """
    camera = Camera.paper() if camera is None else camera
    twin = preset_twin_settings(values, camera)
    sweep = {}
    if values["plant_fill"] != 1.0:
        sweep["twin_plant_scale"] = float(values["plant_fill"])
    if values["lens_k1"] != PAPER_DIST[0]:
        sweep["lens_dist"] = (float(values["lens_k1"]),) + tuple(PAPER_DIST[1:])
    variants = {}
    hist, hists = {}, {}
    if values["hist_window"] != "image":
        hist["window"] = values["hist_window"]
    if values["hist_estimator"] == "ours":
        hist["peak"] = "fundamental"
        hists |= dict(peak="fundamental", average="circular")
    if hist:
        variants["Hist"] = hist
    if hists:
        variants["Hists"] = hists
    if values["template_height_factor"] != 1.0:
        variants["Pattern"] = {"plant_height_factor": float(values["template_height_factor"])}
    return Case(dict(values), twin=twin, sweep=sweep, variants=variants)


def calibration_sweeps(values: dict, *, per_offset: int, step_m: float, seed: int = 0,
                       conditions=CALIBRATION_CONDITIONS) -> list:
    """The sweeps of one trial: both crops at the calibration conditions, under the preset ``values``."""
    return paper_sweeps(per_offset=per_offset, step_m=step_m, seed=seed, conditions=conditions,
                        **case_options(preset_case(values)))


# ---------------------------------------------------------------------- the objective
def score_cells(summary: pd.DataFrame, cells: pd.DataFrame) -> dict:
    """Of the paper's ``cells``: how many the ``summary`` reproduces within the check's tolerances.

    Returns ``n_cells``, ``n_within``, ``share``, ``mean_norm_error`` (the mean
    over the cells of |ours - paper| / tolerance, a missing value counting 10)
    and ``objective`` = ``n_within + 1 / (1 + mean_norm_error)``: the count
    first, the error only to break its ties.
    """
    errors, within = [], 0
    for cell in cells.itertuples(index=False):
        key = (cell.crop, cell.condition, cell.algorithm, cell.variant)
        ours = float(summary.loc[key, cell.metric]) if key in summary.index else math.nan
        tol = tolerance(cell.metric, cell.value)
        err = abs(ours - cell.value) / tol if math.isfinite(ours) else 10.0
        errors.append(min(err, 10.0))
        within += bool(err <= 1.0)
    n = len(errors)
    mean_err = float(np.mean(errors)) if n else math.nan
    return dict(n_cells=n, n_within=int(within), share=within / n if n else math.nan, mean_norm_error=mean_err,
                objective=within + 1.0 / (1.0 + mean_err) if n else math.nan)


def score_calibration(summary: pd.DataFrame, paper: pd.DataFrame | None = None,
                      split: pd.DataFrame | None = None) -> dict:
    """The search's objective: :func:`score_cells` on the calibration cells only (no held-out value is read)."""
    return score_cells(summary, cells_of_role("calibration", paper, split))


def evaluate(values: dict, *, per_offset: int, step_m: float, seed: int = 0, executor=None, workers=None,
             progress: bool = False) -> pd.DataFrame:
    """The summary (index crop, condition, algorithm, variant) of one trial's calibration sweeps."""
    sweeps = calibration_sweeps(values, per_offset=per_offset, step_m=step_m, seed=seed)
    (rows,) = run_sweep_groups([sweeps], executor=executor, workers=workers, progress=progress)
    return summarize(rows.drop(columns="options"))


# ---------------------------------------------------------------------- the search
def _suggest(trial, space) -> dict:
    values = {}
    for row in space:
        if row["kind"] == "float":
            values[row["name"]] = trial.suggest_float(row["name"], float(row["low"]), float(row["high"]))
        else:
            values[row["name"]] = trial.suggest_categorical(row["name"], row["choices"].split(";"))
    return values


def _journal(folder: Path):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    folder.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return JournalStorage(JournalFileBackend(str(folder / "search.journal")))


def _trials_table(study) -> pd.DataFrame:
    rows = []
    for t in study.trials:
        if t.state.name != "COMPLETE":
            continue
        rows.append(dict(trial=t.number, **t.params, **t.user_attrs))
    return pd.DataFrame(rows)


def run_search(n_trials: int = 300, *, folder=SEARCH_DIR, table=SEARCH_TABLE, seed: int = 0, per_offset: int = 6,
               step_m: float = 0.04, workers=None, objective=None, progress: bool = True,
               study_name: str = "paper_twin") -> pd.DataFrame:
    """One joint, seeded, resumable search over the preset's settings; returns every trial's row.

    Trial 0 is the field twin's values (the start the paper's words do not
    move); the others are drawn by TPE. Each trial's sampler is seeded with
    ``seed`` plus the number of trials completed before it, so that a search
    resumed from its journal, even after a trial was cut off, proposes what
    an uninterrupted one would. ``objective`` (values -> score
    dict of :func:`score_cells`) replaces the twin's evaluation, for tests.
    After each trial its settings and scores are written to ``table``
    (through a temporary file).
    """
    import optuna

    space = preset_space()
    storage = _journal(Path(folder))
    study = optuna.create_study(storage=storage, study_name=study_name, direction="maximize", load_if_exists=True)
    own_pool = None
    if objective is None:
        own_pool = local_pool(workers)      # one pool for every trial
        paper, split = load_paper_tables(), load_split()

        def objective(values):
            summary = evaluate(values, per_offset=per_offset, step_m=step_m, seed=seed, executor=own_pool)
            return score_calibration(summary, paper, split)

    def wrapped(trial):
        values = _suggest(trial, space)
        t0 = time.perf_counter()
        scores = objective(values)
        for key, value in scores.items():
            trial.set_user_attr(key, value)
        trial.set_user_attr("seconds", round(time.perf_counter() - t0, 1))
        return scores["objective"]

    bar = None
    done = len([t for t in study.trials if t.state.name == "COMPLETE"])
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_trials, initial=min(done, n_trials), desc="paper twin search", unit="trial")
    try:
        while done < n_trials:
            # a trial that an interruption left running is failed, then run again with its own seed
            for t in study.trials:
                if t.state.name == "RUNNING":
                    study.tell(t.number, state=optuna.trial.TrialState.FAIL)
            # seeded by the number of trials done, so that a trial cut off is proposed again as it was
            with warnings.catch_warnings():       # multivariate TPE is "experimental" in Optuna's words
                warnings.simplefilter("ignore")
                study.sampler = optuna.samplers.TPESampler(seed=seed + done, n_startup_trials=20,
                                                           multivariate=True, group=True)
            if done == 0 and not study.trials:
                study.enqueue_trial(paper_preset_values(column="field"))
            study.optimize(wrapped, n_trials=1, catch=())
            done = len([t for t in study.trials if t.state.name == "COMPLETE"])
            rows = _trials_table(study)
            atomic_write(Path(table), lambda p: rows.to_csv(p, index=False, lineterminator="\n", float_format="%.6g"))
            if bar is not None:
                bar.update(1)
                bar.set_postfix(best=f"{study.best_value:.2f}")
    finally:
        if bar is not None:
            bar.close()
        if own_pool is not None:
            own_pool.shutdown()
    return _trials_table(study)


def load_study(folder=SEARCH_DIR, study_name: str = "paper_twin"):
    """The search's Optuna study, read from its journal in ``folder``."""
    import optuna

    path = Path(folder) / "search.journal"
    if not path.is_file():
        raise FileNotFoundError(f"no search journal at path={str(path)!r}; run `make identify`")
    return optuna.load_study(study_name=study_name, storage=_journal(Path(folder)))


def search_history(table=SEARCH_TABLE) -> pd.DataFrame:
    """Each trial's calibration cells within tolerance and the best so far (``trial, n_within, best_within,
    mean_norm_error, seconds``), from the search's table."""
    trials = pd.read_csv(table, keep_default_na=False).sort_values("trial")
    out = trials[["trial", "n_within", "n_cells", "mean_norm_error", "seconds"]].copy()
    out["best_within"] = out["n_within"].cummax()
    return out.reset_index(drop=True)


def search_importances(folder=SEARCH_DIR) -> pd.DataFrame:
    """How much each setting decides whether a trial lands among the best, by Optuna's PED-ANOVA
    (numpy only; fANOVA would need scikit-learn): ``setting, importance`` (summing to 1), most important first."""
    import optuna
    from optuna.importance import PedAnovaImportanceEvaluator

    study = load_study(folder)
    importances = optuna.importance.get_param_importances(study, evaluator=PedAnovaImportanceEvaluator())
    return pd.DataFrame({"setting": list(importances), "importance": list(importances.values())})


def identification_state(table=SEARCH_TABLE, folder=SEARCH_DIR, presets_table=TABLES_DIR / "twin_presets.csv",
                         n_trials: int = 300, preset_file=None) -> dict:
    """Where the identification stands, for notebook 09 and ``results/README.md``.

    Returns ``text`` (one line), ``trials_done``, ``best`` (the five best trials, or None), ``confirmed``
    (the confirmation's rows, or None), ``identified`` (whether the preset file holds values) and
    ``presets`` (``results/tables/twin_presets.csv`` of ``make check``, or None).
    """
    table, folder, presets_table = Path(table), Path(folder), Path(presets_table)
    trials = pd.read_csv(table, keep_default_na=False) if table.is_file() else None
    confirmed = pd.read_csv(folder / "confirm.csv", keep_default_na=False) if (folder / "confirm.csv").is_file() else None
    try:
        paper_preset_values(preset_file)
        identified = True
    except ValueError:
        identified = False
    done = 0 if trials is None else len(trials)
    best = None if trials is None else trials.sort_values(["objective", "trial"], ascending=[False, True]).head(5)
    if trials is None:
        text = "the paper twin's search has not started (make identify)"
    elif not identified:
        top = best.iloc[0]
        text = (f"the paper twin's search is at {done} of {n_trials} trials (make identify resumes it); best so far, "
                f"trial {int(top['trial'])}: {int(top['n_within'])} of {int(top['n_cells'])} calibration cells "
                f"within tolerance at the search's reduced size; the preset is not identified yet")
    else:
        text = f"the paper preset is identified ({done} trials, the best {0 if confirmed is None else len(confirmed)} confirmed)"
    presets = pd.read_csv(presets_table, dtype={"table": str}) if presets_table.is_file() else None
    return dict(text=text, trials_done=done, best=best, confirmed=confirmed, identified=identified, presets=presets)


def _values_of_row(row, space) -> dict:
    return {r["name"]: parse_preset_value(r, str(row[r["name"]])) for r in space}


def confirm(top: int = 5, *, table=SEARCH_TABLE, folder=SEARCH_DIR, per_offset: int = 12, step_m: float = 0.02,
            seed: int = 0, workers=None, write_preset: bool = True, progress: bool = True) -> pd.DataFrame:
    """The best ``top`` trials of the search re-run at the check's size on the calibration cells.

    The best of them on the same objective (calibration cells only) becomes
    the preset's ``value`` in :data:`~rowlib.twin.field.PAPER_PRESET_FILE`
    when ``write_preset``. Each confirmed trial's row is kept in
    ``folder/confirm.csv``, so an interrupted confirmation resumes.
    """
    space = preset_space()
    trials = pd.read_csv(table, keep_default_na=False)
    best = trials.sort_values(["objective", "trial"], ascending=[False, True]).head(top)
    out_path = Path(folder) / "confirm.csv"
    done = pd.read_csv(out_path, keep_default_na=False) if out_path.is_file() else pd.DataFrame()
    paper, split = load_paper_tables(), load_split()
    rows = [] if done.empty else done.to_dict("records")
    for row in best.itertuples(index=False):
        row = row._asdict()
        if any(r["trial"] == row["trial"] for r in rows):
            continue
        values = _values_of_row(row, space)
        summary = evaluate(values, per_offset=per_offset, step_m=step_m, seed=seed, workers=workers,
                           progress=progress)
        scores = score_calibration(summary, paper, split)
        rows.append(dict(trial=row["trial"], **values, **scores))
        frame = pd.DataFrame(rows)
        atomic_write(out_path, lambda p: frame.to_csv(p, index=False, lineterminator="\n", float_format="%.6g"))
    result = pd.DataFrame(rows).sort_values(["objective", "trial"], ascending=[False, True])
    if write_preset and len(result):
        write_preset_values(_values_of_row(result.iloc[0], space))
    return result


def write_preset_values(values: dict, path=None) -> None:
    """Write ``values`` (name -> value) as the ``value`` column of the preset file (through a temporary file)."""
    path = Path(PAPER_PRESET_FILE if path is None else path)
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    space = {row["name"]: row for row in read_preset_file(path)}
    unknown = sorted(set(values) - set(space))
    if unknown or len(values) != len(space):
        raise ValueError(f"values must name every preset setting once; unknown {unknown}, "
                         f"missing {sorted(set(space) - set(values))}")
    table["value"] = [repr(float(values[n])) if space[n]["kind"] == "float" else str(values[n]) for n in table["name"]]
    for name in table["name"]:       # every written value is within its range
        parse_preset_value(space[name], table.loc[table["name"] == name, "value"].item())
    atomic_write(path, lambda p: table.to_csv(p, index=False, lineterminator="\n"))


# ---------------------------------------------------------------------- the diagnosis
def oat_cases(values: dict, space=None, points: int = 4) -> list:
    """The one-at-a-time what-ifs about ``values``: ``(setting, value, values)`` triples, the preset first.

    A float setting takes ``points`` values evenly spread over its range, a
    categorical one each of its other choices; every other setting keeps its
    value in ``values``.
    """
    space = preset_space() if space is None else space
    if points < 2:
        raise ValueError(f"points must be at least 2 (the two ends of each range), got points={points}")
    cases = [("preset", "", dict(values))]
    for row in space:
        name = row["name"]
        if row["kind"] == "float":
            grid = [float(v) for v in np.linspace(float(row["low"]), float(row["high"]), points)]
        else:
            grid = [parse_preset_value(row, c) for c in row["choices"].split(";")]
        for value in grid:
            if value != values[name]:
                cases.append((name, str(value), dict(values) | {name: value}))
    return cases


def diagnose(*, points: int = 4, per_offset: int = 6, step_m: float = 0.04, seed: int = 0, workers=None,
             values: dict | None = None, progress: bool = True, write: bool = True) -> tuple:
    """Why the identified preset misses the cells it misses: one setting at a time about it.

    Every what-if of :func:`oat_cases` runs the sweeps of Tables 1-8 (at the
    search's reduced size by default) through one pool; the sweeps' task
    cache makes an interrupted diagnosis resume where it stopped. Nothing is
    chosen here: the preset stays as :func:`confirm` wrote it.

    Returns
    -------
    cases : DataFrame
        One row per what-if (``setting, value``; the preset first, with
        ``setting="preset"``): calibration and held-out cells within
        tolerance, the claims that hold, and the maize 5 % weeds Pattern/All
        Lines precision and confidence. Written to :data:`OAT_TABLE`.
    needs : DataFrame
        One row per counted cell outside tolerance under the preset: its
        role, the paper's value, the preset's, its normalised error
        (|ours - paper| / tolerance), ``passes_with`` (the single changes
        under which it is within tolerance, ``setting=value`` joined by
        ``;``, empty when none) and the change that comes closest with its
        error. Written to :data:`NEEDS_TABLE`; every cell of every what-if
        goes to :data:`OAT_CELLS`.
    """
    values = paper_preset_values() if values is None else dict(values)
    cases = oat_cases(values, points=points)
    split = load_split()
    plans = [paper_sweeps(per_offset=per_offset, step_m=step_m, seed=seed, **case_options(preset_case(v)))
             for _, _, v in cases]
    frames = run_sweep_groups(plans, workers=workers, progress=progress)
    key = ("maize", "weed_5", "Pattern", "All Lines")
    case_rows, cell_rows = [], []
    for (setting, value, _), rows in zip(cases, frames):
        summary = summarize_tables(rows)
        report, verdict = check_report(summary, split)
        claims = report[report["role"] == "claim"]
        cells = report[report["role"].isin(ROLES)].reset_index(drop=True)
        cells.insert(0, "value", value)
        cells.insert(0, "setting", setting)
        cell_rows.append(cells)
        row = dict(setting=setting, value=value)
        for role in ROLES:
            row[f"{role}_within"] = verdict[f"{role}_within"]
            row[f"{role}_cells"] = verdict[f"{role}_cells"]
        row["claims_held"] = int(claims["ok"].sum())
        row["claims_failing"] = ";".join(claims.loc[~claims["ok"], "algorithm"])
        row["maize_weed5_pattern_all_precision_mm"] = float(summary.loc[key, "precision_mm"])
        row["maize_weed5_pattern_all_confidence"] = float(summary.loc[key, "confidence"])
        case_rows.append(row)
    table = pd.DataFrame(case_rows)
    cells = pd.concat(cell_rows, ignore_index=True)
    cells["norm_error"] = (cells["reproduced"] - cells["paper"]).abs() / cells["tolerance"]
    needs = _cell_needs(cells)
    if write:
        for path, frame in ((OAT_TABLE, table), (NEEDS_TABLE, needs),
                            (OAT_CELLS, cells[["setting", "value", *_CELL, "role", "paper", "reproduced", "ok"]])):
            atomic_write(Path(path), lambda p, f=frame: f.to_csv(p, index=False, lineterminator="\n",
                                                                 float_format="%.6g"))
    return table, needs


def _cell_needs(cells: pd.DataFrame) -> pd.DataFrame:
    """For each counted cell that the preset misses: the single changes that bring it within tolerance."""
    base = cells[cells["setting"] == "preset"].set_index(_CELL)
    others = cells[cells["setting"] != "preset"].groupby(_CELL, sort=False)
    rows = []
    for key, cell in base[~base["ok"].astype(bool)].iterrows():
        alt = others.get_group(key)
        passing = alt[alt["ok"].astype(bool)]
        errors = alt["norm_error"].fillna(np.inf)
        best = alt.loc[errors.idxmin()] if len(alt) and np.isfinite(errors.min()) else None
        rows.append(dict(zip(_CELL, key)) | dict(
            role=cell["role"], paper=cell["paper"], preset=cell["reproduced"], norm_error=cell["norm_error"],
            passes_with=";".join(f"{s}={v}" for s, v in zip(passing["setting"], passing["value"])),
            closest=None if best is None else f"{best['setting']}={best['value']}",
            closest_norm_error=np.nan if best is None else best["norm_error"]))
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rowlib.study.identify", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    s = sub.add_parser("search", help="the joint search (resumable: run it again to go on)")
    s.add_argument("--trials", type=int_at_least(1), default=300, help="total trials (default 300)")
    s.add_argument("--per-offset", type=int_at_least(2), default=6, help="frames per displacement in a trial (default 6)")
    s.add_argument("--step-m", type=positive_float, default=0.04,
                   help="displacement step of a trial, metres (default 0.04)")
    s.add_argument("--workers", type=int_at_least(1), default=None)
    c = sub.add_parser("confirm", help="the best trials at the check's size; the best becomes the preset")
    c.add_argument("--top", type=int_at_least(1), default=5)
    c.add_argument("--workers", type=int_at_least(1), default=None)
    d = sub.add_parser("diagnose", help="one setting at a time about the identified preset: what each cell it "
                                        "misses would need (results/tables/paper_twin_cell_needs.csv)")
    d.add_argument("--points", type=int_at_least(2), default=4,
                   help="values of each float setting over its range (default 4)")
    d.add_argument("--per-offset", type=int_at_least(2), default=6, help="frames per displacement (default 6, the search's)")
    d.add_argument("--step-m", type=positive_float, default=0.04,
                   help="displacement step, metres (default 0.04, the search's)")
    d.add_argument("--workers", type=int_at_least(1), default=None)
    sub.add_parser("status", help="how far the search is")
    args = parser.parse_args(argv)
    if args.command == "search":
        rows = run_search(args.trials, per_offset=args.per_offset, step_m=args.step_m, workers=args.workers,
                          progress=True)
        best = rows.sort_values("objective", ascending=False).iloc[0]
        print(f"{len(rows)} trials; best trial {int(best['trial'])}: {int(best['n_within'])} of "
              f"{int(best['n_cells'])} calibration cells within tolerance; {SEARCH_TABLE}")
        return 0
    if args.command == "confirm":
        result = confirm(args.top, workers=args.workers)
        print(result[["trial", "n_within", "n_cells", "share", "mean_norm_error"]].to_string(index=False))
        print(f"preset written: {PAPER_PRESET_FILE}")
        return 0
    if args.command == "diagnose":
        table, needs = diagnose(points=args.points, per_offset=args.per_offset, step_m=args.step_m,
                                workers=args.workers)
        print(table[["setting", "value", "calibration_within", "held_out_within", "claims_held"]].to_string(index=False))
        reachable = (needs["passes_with"] != "").sum()
        print(f"{len(needs)} counted cells outside tolerance under the preset; {reachable} of them come within it "
              f"under one single change; {NEEDS_TABLE}")
        return 0
    if not SEARCH_TABLE.is_file():
        print("no search yet")
        return 0
    rows = pd.read_csv(SEARCH_TABLE)
    print(f"{len(rows)} trials; best objective {rows['objective'].max():.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
