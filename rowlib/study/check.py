"""The reproduction check: our tables against the paper's, cell by cell, and its claims.

``python -m rowlib.study.check`` (``make check``) runs a reduced version of the
accuracy and confidence experiments (fewer frames per displacement, 2 cm
steps), compares every cell of Tables 1-8 with the transcribed values of
``data/paper/tables.csv`` and evaluates the paper's qualitative claims on our
own numbers. It writes ``results/check/report.csv`` with the columns
``table, crop, algorithm, variant, condition, metric, paper, reproduced,
tolerance, ok`` (claims are rows with ``table = "claim"``).

The target is the paper's: 80 % of the non-suspect cells of Tables 1-3 and
5-7 within tolerance, and every claim. Where the reproduction misses it, each
counted cell outside tolerance and each failing claim is listed with its
measured cause, one list per twin preset (:data:`DEVIATIONS`:
``data/paper/deviations_paper.csv`` for the paper's twin, the reproduction,
and ``data/paper/deviations_field.csv`` for the twin calibrated on real
rows), and the check holds the reproduction to its list: it exits 1 when a
cell leaves tolerance that the list does not name, when a listed cell comes
back within tolerance (so that the list stays true), or when a claim changes
state; 0 when the reproduction is exactly as the list says; 2 on a bad
option. ``make check`` runs the paper preset and, beside it, the field
preset, each held to its own list; it runs in CI (``.ci/run``).

Tolerances: precision within max(8 mm, 35 % of the paper's value), r^2 within
0.03, confidence within 0.12. Cells the transcription marks ``suspect``
(copy errors of the paper) are reported but not counted.

The claims, each a named row of the report (computed on the reproduction only):

- ``pattern_all_best_precision``: Pattern/All Lines has the best precision in
  every column of Tables 1-4.
- ``precision_worsens_with_disturbance``: for the Hist and Pattern variants,
  precision at the highest weed (missing) level is worse than at the lowest.
- ``distortion_correction_improves_histograms``: for Hists and Hist, the
  "No Dist." precision is better than "With Dist." on average over the
  columns of Tables 1-4.
- ``single_beats_multiple_bands``: Hist is more precise than Hists, variant by
  variant, on average over the columns of Tables 1-4.

Every claim holds on the paper's own numbers (a test checks it).
- ``pattern20_within_8mm_up_to_40pct_weeds``: Pattern/20 Lines is within 8 mm
  of All Lines for 5-40 % weeds.
- ``confidence_falls_with_disturbance``: every variant's confidence at the
  highest weed (missing) level is lower than at the lowest.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ..crop import Crop
from .sweeps import SERIES, Sweep, offsets_for, run_sweeps
from .metrics import summarize
from .paper import load_paper_tables
from .._validate import check_choice
from ..twin.field import PRESETS, paper_preset_values
from .._args import int_at_least, output_file, output_folder, positive_float
from .results import RESULTS_DIR, TABLES_DIR, atomic_write, read_text_table, save_table
from .variants import ORDER

__all__ = ["TABLE_SPECS", "paper_sweeps", "preset_options", "preset_summaries", "preset_twin", "presets_table", "cell_roles", "summarize_tables", "reproduce_summary", "paper_layout", "compare_with_paper", "evaluate_claims",
           "check_report", "main", "PASS_FRACTION", "DEVIATIONS", "load_deviations",
           "compare_with_deviations"]

#: Table number -> (crop, series, metrics), as in the paper.
TABLE_SPECS = {
    1: ("maize", "weed", ("precision_mm", "r2")),
    2: ("maize", "missing", ("precision_mm", "r2")),
    3: ("soybean", "weed", ("precision_mm", "r2")),
    4: ("soybean", "missing", ("precision_mm", "r2")),
    5: ("maize", "weed", ("confidence",)),
    6: ("maize", "missing", ("confidence",)),
    7: ("soybean", "weed", ("confidence",)),
    8: ("soybean", "missing", ("confidence",)),
}
#: Tables whose non-suspect cells make the pass count.
COUNTED_TABLES = (1, 2, 3, 5, 6, 7)
PASS_FRACTION = 0.80


def tolerance(metric: str, paper_value: float) -> float:
    """Allowed difference for one cell."""
    if metric == "precision_mm":
        return max(8.0, 0.35 * paper_value)
    if metric == "r2":
        return 0.03
    if metric == "confidence":
        return 0.12
    raise ValueError(f"no tolerance for metric {metric!r}")


def paper_sweeps(*, per_offset: int = 50, step_m: float = 0.01, seed: int = 0, crops=("maize", "soybean"),
                 conditions=None, **options):
    """The sweeps of Tables 1-8 (missing_5 is not run: it is the weed_20 set), or of ``conditions`` only.

    ``options`` are fields of :class:`~rowlib.study.sweeps.Sweep`: ``twin``
    (a :class:`~rowlib.twin.TwinConfig` or a dict of its settings to change,
    such as ``{"vp_noise_deg": 0.0}``), ``variants``, ``lens_dist``,
    ``plant_scale``, ``size``, ``radius_ab``; None keeps a default. Variants
    with options must keep the seven (algorithm, variant) rows of the tables.
    """
    if conditions is None:
        conditions = SERIES["weed"] + [c for c in SERIES["missing"] if c != "missing_5"]
    options = {name: value for name, value in options.items() if value is not None}
    if "variants" in options:
        options["variants"] = tuple(options["variants"])
    return [Sweep(crop, cond, offsets_for(Crop.by_name(crop), step_m=step_m), per_offset=per_offset, seed=seed,
                  **options)
            for crop in crops for cond in conditions]


def summarize_tables(rows: pd.DataFrame) -> pd.DataFrame:
    """Summary of the rows of :func:`paper_sweeps`, with missing_5 as the weed_20 set."""
    summary = summarize(rows.drop(columns="options"))
    # the missing-plant series starts from the 20 %-weed data set (paper section 2.4)
    base = summary.xs("weed_20", level="condition", drop_level=False).rename(index={"weed_20": "missing_5"})
    return pd.concat([summary, base]).sort_index()


def reproduce_summary(*, per_offset: int = 50, step_m: float = 0.01, seed: int = 0, executor=None,
                      workers=None, progress=True, crops=("maize", "soybean"), **options) -> pd.DataFrame:
    """Run the sweeps of Tables 1-8 and summarise them (index crop, condition, algorithm, variant).

    ``options`` are those of :func:`paper_sweeps`.
    """
    rows = run_sweeps(paper_sweeps(per_offset=per_offset, step_m=step_m, seed=seed, crops=crops, **options),
                      executor=executor, workers=workers, progress=progress)
    return summarize_tables(rows)


def paper_layout(summary: pd.DataFrame, table: int) -> pd.DataFrame:
    """One of our tables in the paper's layout: rows (algorithm, variant), columns (condition, metric)."""
    crop, series, metrics = TABLE_SPECS[table]
    conds = SERIES[series]
    cols = pd.MultiIndex.from_product([conds, list(metrics)], names=["condition", "metric"])
    out = pd.DataFrame(index=pd.MultiIndex.from_tuples(ORDER, names=["algorithm", "variant"]), columns=cols,
                       dtype=float)
    for alg, var in ORDER:
        for cond in conds:
            for m in metrics:
                key = (crop, cond, alg, var)
                out.loc[(alg, var), (cond, m)] = summary.loc[key, m] if key in summary.index else np.nan
    return out


def compare_with_paper(summary: pd.DataFrame, paper: pd.DataFrame | None = None) -> pd.DataFrame:
    """Cell-by-cell comparison of Tables 1-8 (paper value, ours, tolerance, ok, suspect)."""
    paper = load_paper_tables() if paper is None else paper
    rows = []
    for table, (crop, series, metrics) in TABLE_SPECS.items():
        cells = paper[(paper["table"] == table) & paper["metric"].isin(metrics)]
        for cell in cells.itertuples(index=False):
            key = (crop, cell.condition, cell.algorithm, cell.variant)
            ours = float(summary.loc[key, cell.metric]) if key in summary.index else np.nan
            tol = tolerance(cell.metric, cell.value)
            rows.append(dict(table=str(table), crop=crop, algorithm=cell.algorithm, variant=cell.variant,
                             condition=cell.condition, metric=cell.metric, paper=cell.value, reproduced=ours,
                             tolerance=tol, ok=bool(np.isfinite(ours) and abs(ours - cell.value) <= tol),
                             suspect=bool(cell.suspect), reason=cell.reason))
    return pd.DataFrame(rows)


def _claim(name, ok, detail):
    return dict(table="claim", crop="", algorithm=name, variant="", condition="", metric="", paper=np.nan,
                reproduced=np.nan, tolerance=np.nan, ok=bool(ok), suspect=False, reason=detail)


def evaluate_claims(summary: pd.DataFrame) -> pd.DataFrame:
    """The paper's qualitative claims, evaluated on our numbers (see the module docstring)."""
    prec = summary["precision_mm"]
    conf = summary["confidence"]
    columns = [(TABLE_SPECS[t][0], c) for t in (1, 2, 3, 4) for c in SERIES[TABLE_SPECS[t][1]]]
    rows = []

    fails = [f"{crop}/{cond}" for crop, cond in columns
             if prec[(crop, cond, "Pattern", "All Lines")] > min(prec[(crop, cond, a, v)] for a, v in ORDER)]
    rows.append(_claim("pattern_all_best_precision", not fails, "fails in " + ", ".join(fails) if fails else "every column"))

    def trend(series_values, name, kinds):
        fails = []
        for crop in ("maize", "soybean"):
            for series in ("weed", "missing"):
                lo, hi = SERIES[series][0], SERIES[series][-1]
                for alg, var in ORDER:
                    if alg not in kinds:
                        continue
                    if not series_values[(crop, hi, alg, var)] > series_values[(crop, lo, alg, var)]:
                        fails.append(f"{crop}/{series}/{alg} {var}")
        return _claim(name, not fails, "fails for " + ", ".join(fails) if fails else "holds for all")

    rows.append(trend(prec, "precision_worsens_with_disturbance", ("Hist", "Pattern")))

    # On average over the columns of Tables 1-4: the paper's own tables have a
    # tie (soybean 20 % weeds, Hist 17 = 17 mm) and an exception (soybean 5 %
    # weeds, Hists No Dist. 15 < Hist 16 mm), so "in every column" would fail
    # on the paper itself.
    def mean_prec(alg, var):
        return float(np.mean([prec[(crop, cond, alg, var)] for crop, cond in columns]))

    fails = [f"{alg}: {mean_prec(alg, 'No Dist.'):.1f} mm corrected vs {mean_prec(alg, 'With Dist.'):.1f} mm"
             for alg in ("Hists", "Hist") if not mean_prec(alg, "No Dist.") < mean_prec(alg, "With Dist.")]
    rows.append(_claim("distortion_correction_improves_histograms", not fails,
                       "fails for " + "; ".join(fails) if fails else "holds for both"))

    fails = [f"{var}: Hist {mean_prec('Hist', var):.1f} mm vs Hists {mean_prec('Hists', var):.1f} mm"
             for var in ("With Dist.", "No Dist.") if not mean_prec("Hist", var) < mean_prec("Hists", var)]
    rows.append(_claim("single_beats_multiple_bands", not fails, "fails for " + "; ".join(fails) if fails else "holds for both"))

    fails = [f"{crop}/{cond}: {prec[(crop, cond, 'Pattern', '20 Lines')] - prec[(crop, cond, 'Pattern', 'All Lines')]:.1f} mm"
             for crop in ("maize", "soybean") for cond in ("weed_5", "weed_20", "weed_40")
             if prec[(crop, cond, "Pattern", "20 Lines")] - prec[(crop, cond, "Pattern", "All Lines")] > 8.0]
    rows.append(_claim("pattern20_within_8mm_up_to_40pct_weeds", not fails,
                       "fails in " + ", ".join(fails) if fails else "holds"))

    # confidence falls: a higher value at the high level is a failure, so compare -confidence
    rows.append(trend(-conf, "confidence_falls_with_disturbance", ("Hists", "Hist", "Pattern")))
    return pd.DataFrame(rows)


def cell_roles(cells: pd.DataFrame, split: pd.DataFrame | None = None) -> pd.Series:
    """Each cell's role in the pre-registered split (``data/paper/split.csv``): ``calibration``, ``held_out``,
    or ``uncounted`` (a suspect cell, which the split does not list)."""
    from .identify import load_split     # identify builds on the check's tolerances

    split = load_split() if split is None else split
    key = ["table", "algorithm", "variant", "condition", "metric"]
    roles = {tuple(str(v) for v in row[:-1]): row[-1] for row in split[key + ["role"]].itertuples(index=False)}
    return pd.Series([roles.get(tuple(str(v) for v in row), "uncounted") for row in cells[key].itertuples(index=False)],
                     index=cells.index, name="role")


def check_report(summary: pd.DataFrame, split: pd.DataFrame | None = None) -> tuple[pd.DataFrame, dict]:
    """The report rows (cells then claims, each cell with its ``role`` in the split) and the verdict.

    The verdict holds the share of the counted cells of Tables 1-3, 5-7
    within tolerance (``fraction_within_tolerance``, the paper's target), the
    shares of the split's ``calibration`` and ``held_out`` cells
    (``calibration_share``, ``held_out_share``, with their counts) and the
    claims.
    """
    cells = compare_with_paper(summary)
    cells["role"] = cell_roles(cells, split)
    claims = evaluate_claims(summary).assign(role="claim")
    counted = cells[cells["table"].astype(int).isin(COUNTED_TABLES) & ~cells["suspect"]]
    fraction = float(counted["ok"].mean()) if len(counted) else 0.0
    per_table = counted.groupby("table")["ok"].mean().to_dict()
    verdict = dict(fraction_within_tolerance=fraction, per_table=per_table, claims_failed=int((~claims["ok"]).sum()),
                   passed=bool(fraction >= PASS_FRACTION and claims["ok"].all()))
    for role in ("calibration", "held_out"):
        of_role = cells[cells["role"] == role]
        verdict[f"{role}_cells"] = int(len(of_role))
        verdict[f"{role}_within"] = int(of_role["ok"].sum())
        verdict[f"{role}_share"] = float(of_role["ok"].mean()) if len(of_role) else float("nan")
    report = pd.concat([cells, claims], ignore_index=True)
    return report, verdict


#: Preset -> the counted cells and claims outside tolerance on that twin, each with its measured cause
#: (see the module docstring).
DEVIATIONS = {preset: Path(__file__).resolve().parents[2] / "data" / "paper" / f"deviations_{preset}.csv"
              for preset in PRESETS}
_DEVIATION_KEY = ["table", "algorithm", "variant", "condition", "metric"]


def load_deviations(path=DEVIATIONS["paper"]) -> pd.DataFrame:
    """The listed deviations: ``table, algorithm, variant, condition, metric, cause`` (a claim is a row with
    ``table = "claim"`` and its name in ``algorithm``); every row must give a cause, and no key may repeat."""
    table = read_text_table(path, _DEVIATION_KEY + ["cause"], "deviations list")
    empty = table[table["cause"].str.strip() == ""]
    if len(empty):
        raise ValueError(f"{path}: rows {list(empty.index + 2)} give no cause")
    repeated = table[table.duplicated(_DEVIATION_KEY, keep=False)]
    if len(repeated):
        raise ValueError(f"{path}: rows {list(repeated.index + 2)} repeat a cell or claim")
    return table


def compare_with_deviations(report: pd.DataFrame, deviations: pd.DataFrame) -> pd.DataFrame:
    """What differs between the report and the list: one row per problem (``kind``, the key, ``detail``).

    ``kind`` is ``"new deviation"`` (a counted cell outside tolerance that the
    list does not name), ``"back within tolerance"`` (a listed cell that is
    within tolerance now), ``"claim changed"`` (a listed claim that holds, or
    an unlisted one that fails) or ``"not in the report"`` (a listed key that
    names no counted cell or claim).
    """
    cells = report[report["table"] != "claim"]
    counted = cells[cells["table"].astype(int).isin(COUNTED_TABLES) & ~cells["suspect"].astype(bool)]
    claims = report[report["table"] == "claim"]
    keyed = {tuple(str(v) for v in row): ok for row, ok in
             zip(counted[_DEVIATION_KEY].itertuples(index=False), counted["ok"])}
    keyed |= {("claim", name, "", "", ""): ok for name, ok in zip(claims["algorithm"], claims["ok"])}
    listed = {tuple(row) for row in deviations[_DEVIATION_KEY].itertuples(index=False)}
    problems = []
    for key, ok in keyed.items():
        if key[0] == "claim":
            if ok == (key in listed):
                state = "holds although the list says it fails" if ok else "fails and the list does not name it"
                problems.append(("claim changed", key, state))
        elif not ok and key not in listed:
            problems.append(("new deviation", key, "outside tolerance and not in the list"))
        elif ok and key in listed:
            problems.append(("back within tolerance", key, "within tolerance: remove it from the list"))
    problems += [("not in the report", key, "names no counted cell or claim") for key in sorted(listed - set(keyed))]
    return pd.DataFrame([dict(kind=kind, **dict(zip(_DEVIATION_KEY, key)), detail=detail)
                         for kind, key, detail in problems],
                        columns=["kind", *_DEVIATION_KEY, "detail"])


def preset_options(preset: str) -> dict:
    """Keyword arguments of :func:`paper_sweeps` that run the tables on a twin preset (``field``: none)."""
    check_choice(preset, "preset", PRESETS)
    if preset == "field":
        return {}
    from .identify import preset_case     # identify builds on the check's tolerances
    from .whatif import case_options

    return case_options(preset_case(paper_preset_values()))


def preset_summaries(*, per_offset: int = 50, step_m: float = 0.01, seed: int = 0, workers=None, progress=True,
                     presets=("paper", "field")) -> dict:
    """:func:`reproduce_summary` of Tables 1-8 on each twin preset: preset -> summary (the notebooks' tables)."""
    return {preset: reproduce_summary(per_offset=per_offset, step_m=step_m, seed=seed, workers=workers,
                                      progress=progress, **preset_options(preset))
            for preset in presets}


def preset_twin(crop: str, condition: str, preset: str = "paper", *, seed: int = 0):
    """The :class:`~rowlib.twin.FieldTwin` that renders the frames of ``crop`` at ``condition`` (``"weed_5"``
    ...) on a twin preset, as the tables' sweeps render them (its lens and drawn plant scale included)."""
    from .sweeps import _setup

    twin, _, _ = _setup(Sweep(crop, condition, (0.0,), per_offset=2, seed=seed, **preset_options(preset)))
    return twin


def presets_table(reports: dict) -> pd.DataFrame:
    """One row per cell and claim: the paper's value and each preset's (``reports``: preset -> report of
    :func:`check_report`), with whether each is within tolerance."""
    key = ["table", "crop", "algorithm", "variant", "condition", "metric"]
    out = None
    for preset, report in reports.items():
        part = report[key + ["role", "paper", "reproduced", "ok"]].rename(
            columns={"reproduced": f"{preset}_preset", "ok": f"{preset}_ok"})
        out = part if out is None else out.merge(part.drop(columns=["role", "paper"]), on=key, how="outer", sort=False)
    return out


def _print_verdict(preset, report, verdict, args, seconds) -> None:
    counted = report[(report["table"] != "claim")]
    print(f"reproduction check on the {preset} preset: {len(counted)} cells, per-offset {args.per_offset}, "
          f"step {args.step_m} m, {seconds:.0f} s")
    for table, frac in sorted(verdict["per_table"].items(), key=lambda kv: int(kv[0])):
        print(f"  Table {table}: {frac:.0%} of the non-suspect cells within tolerance")
    print(f"  Tables 1-3, 5-7: {verdict['fraction_within_tolerance']:.0%} within tolerance "
          f"(need {PASS_FRACTION:.0%})")
    for role in ("calibration", "held_out"):
        print(f"  {role.replace('_', '-')} cells: {verdict[f'{role}_within']} of {verdict[f'{role}_cells']} "
              f"({verdict[f'{role}_share']:.0%}) within tolerance")
    for claim in report[report["table"] == "claim"].itertuples():
        print(f"  claim {claim.algorithm}: {'holds' if claim.ok else 'FAILS'} ({claim.reason})")
    print(f"  target (80 % of the cells and every claim): {'reached' if verdict['passed'] else 'not reached'}")


def _held_to_list(report, deviations, path, folder, suffix) -> bool:
    """Print how the report differs from its list (saved as ``deviation_problems<suffix>.csv``); True when
    it is exactly as the list says."""
    problems = compare_with_deviations(report, deviations)
    save_table(problems, "deviation_problems" + suffix, folder=folder, index=False)
    if problems.empty:
        print(f"  as listed: the reproduction is as {path} says ({len(deviations)} cells and claims listed with causes)")
        return True
    for p in problems.itertuples(index=False):
        where = p.algorithm if p.table == "claim" else f"Table {p.table} {p.algorithm} {p.variant} {p.condition} {p.metric}"
        print(f"  {p.kind}: {where}: {p.detail}")
    print(f"  {len(problems)} differences from {path}")
    return False


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rowlib.study.check", description=__doc__.split("\n\n")[0])
    parser.add_argument("--per-offset", type=int_at_least(2), default=12, help="frames per displacement (paper: 50)")
    parser.add_argument("--step-m", type=positive_float, default=0.02, help="displacement step, metres (paper: 0.01)")
    parser.add_argument("--seed", type=int_at_least(0), default=0)
    parser.add_argument("--workers", type=int_at_least(1), default=None, help="processes (default: all cores)")
    parser.add_argument("--out", default=str(RESULTS_DIR / "check"), help="folder of report.csv")
    parser.add_argument("--preset", choices=PRESETS, default="paper",
                        help="the twin: 'paper' (the paper's twin, identified on the calibration cells by make "
                             "identify; the default) or 'field' (calibrated on real rows)")
    parser.add_argument("--deviations", default=None,
                        help="the listed deviations of --preset with their causes (default: "
                             "data/paper/deviations_PRESET.csv)")
    parser.add_argument("--beside", choices=PRESETS, default=None,
                        help="also reproduce the tables on this preset, held to its own list "
                             "(data/paper/deviations_PRESET.csv), and write both presets' cells to --presets-table")
    parser.add_argument("--presets-table", default=str(TABLES_DIR / "twin_presets.csv"),
                        help="where --beside writes the cells of both presets (default: "
                             "results/tables/twin_presets.csv)")
    args = parser.parse_args(argv)
    try:   # every option checked before anything runs (exit status 1 means that the check failed)
        if args.beside == args.preset:
            raise ValueError(f"--beside must name the other preset, got --beside {args.beside} "
                             f"with --preset {args.preset}")
        runs = [(args.preset, preset_options(args.preset), args.deviations or DEVIATIONS[args.preset])]
        if args.beside is not None:
            runs.append((args.beside, preset_options(args.beside), DEVIATIONS[args.beside]))
        paper_sweeps(per_offset=args.per_offset, step_m=args.step_m, seed=args.seed, **runs[0][1])
        lists = [load_deviations(path) for _, _, path in runs]
        output_folder(args.out, "--out")
        if args.beside is not None:
            output_file(args.presets_table, "--presets-table")
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    reports, exact = {}, []
    for (preset, options, path), deviations in zip(runs, lists):
        t0 = time.perf_counter()
        summary = reproduce_summary(per_offset=args.per_offset, step_m=args.step_m, seed=args.seed,
                                    workers=args.workers, progress=sys.stderr.isatty(), **options)
        report, verdict = check_report(summary)
        # the first preset's files keep their names (report.csv, summary.csv); the other's carry its name
        suffix = "" if preset == args.preset else f"_{preset}"
        save_table(report, "report" + suffix, folder=args.out, index=False)
        save_table(summary, "summary" + suffix, folder=args.out)
        _print_verdict(preset, report, verdict, args, time.perf_counter() - t0)
        exact.append(_held_to_list(report, deviations, path, args.out, suffix))
        reports[preset] = report
    print(f"reports: {args.out}/report.csv" + (f", {args.out}/report_{args.beside}.csv" if args.beside else ""))
    if args.beside is not None:
        table = presets_table(reports)
        atomic_write(Path(args.presets_table),
                     lambda p: table.to_csv(p, index=False, lineterminator="\n", float_format="%.6g"))
        print(f"both presets, cell by cell: {args.presets_table}")
    if all(exact):
        names = " and ".join(preset for preset, _, _ in runs)
        if len(runs) == 1:
            print(f"PASS: the tables on the {names} preset are exactly as its list of deviations says")
        else:
            print(f"PASS: the tables on the {names} presets are exactly as their lists of deviations say")
        return 0
    failed = [preset for (preset, _, _), ok in zip(runs, exact) if not ok]
    print(f"FAIL: the {' and '.join(failed)} preset{'s differ from their lists' if len(failed) > 1 else ' differs from its list'} "
          f"(deviation_problems*.csv in {args.out})")
    return 1


if __name__ == "__main__":
    sys.exit(main())
