"""results/README.md from the results themselves, and the run log results/runs.csv.

``make figures`` ends with ``python -m rowlib.study.report readme``, which
writes ``results/README.md``: first a map of every file under ``results/``
(what it holds, which notebook or command writes it), then where the
reproduction stands, computed from ``tables/comparison_with_paper.csv`` and
``tables/summary_accuracy_confidence.csv`` (the checks of
:mod:`rowlib.study.check`). The README carries no fact of a run (no commit,
date or time): the same results give the same bytes.

The facts of each run go to ``results/runs.csv`` instead, one row per run,
appended by ``python -m rowlib.study.report run TARGET -- COMMAND ...``, which
the Makefile wraps around every notebook it executes and around the whole
``make figures`` (and ``make whatif``). Its columns are :data:`RUN_COLUMNS`:
the target, the commit of the code and whether the code (outside
``results/``) had uncommitted changes, the start (UTC), the wall time in
seconds, the peak resident memory of the largest process in megabytes
(``/usr/bin/time -f`` when present, else ``resource.getrusage``) and the exit
status.

Usage::

    python -m rowlib.study.report [readme] [--results DIR]
    python -m rowlib.study.report run TARGET [--log FILE] -- COMMAND [ARG ...]
"""

from __future__ import annotations

import argparse
import csv
import fcntl
import fnmatch
import io
import os
import resource
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from .._io import atomic_write
from .._args import existing_folder, output_file
from .check import COUNTED_TABLES, PASS_FRACTION, TABLE_SPECS, evaluate_claims
from .results import REPO_ROOT, RESULTS_DIR

__all__ = ["DESCRIPTIONS", "MIRRORS", "NOT_COMMITTED", "FIXED", "CLAIM_TEXT", "RUN_COLUMNS", "describe", "results_files",
           "file_map", "standing", "render_readme", "write_readme", "git_state", "append_run", "run_logged", "main"]

#: Descriptions of the results, (glob relative to results/, writer, what it holds); the first match wins.
#: A writer "NN_name" is the notebook notebooks/NN_name.ipynb, run by ``make figures``.
DESCRIPTIONS = [
    # tables/ -- notebook 01 to 07
    ("tables/segmentation_twin.csv", "01_segmentation",
     "Fig. 1's segmentations scored against the twin's crop and plant masks (IoU, precision, recall)"),
    ("tables/twin_drawn.csv", "02_digital_twin", "what the twin drew per crop and condition: weed cover, yaw, plants, the share of the frame crop and weeds cover"),
    ("tables/twin_row_calibration.csv", "02_digital_twin",
     "the twin's rows against CRBD's at the same growth stage, by plant model: line cover, floor, width, tails, "
     "fill, within tolerance"),
    ("tables/twin_row_calibration_stage.csv", "02_digital_twin",
     "how the calibration's verdict moves with the growth-stage window (all photographs, x1.25, x1.5)"),
    ("tables/twin_row_width.csv", "02_digital_twin", "the band the twin's rows cover, the templates' width"),
    ("tables/twin_presets_drawn.csv", "02_digital_twin",
     "the share of the frame the crop and the weeds cover on each preset, crop and weed level"),
    ("tables/response_wide_range.csv", "04_response",
     "estimate against true offset over a wide range, every method, on the paper and the field preset"),
    ("tables/summary_accuracy_confidence.csv", "05_accuracy",
     "precision, r², MAE, bias and mean confidence of every crop, condition and method on the paper preset "
     "(Tables 1-8's source)"),
    ("tables/summary_accuracy_confidence_field.csv", "05_accuracy", "the same on the field preset, beside it"),
    ("tables/comparison_with_paper.csv", "05_accuracy",
     "Tables 1-8 cell by cell on both presets: the paper's value, ours, tolerance, within tolerance, suspect, "
     "role in the split"),
    ("tables/table01_maize_weeds.csv", "05_accuracy", "Table 1 (paper preset): maize, varying weeds, precision and r²"),
    ("tables/table02_maize_missing.csv", "05_accuracy", "Table 2 (paper preset): maize, missing plants, precision and r²"),
    ("tables/table03_soybean_weeds.csv", "05_accuracy", "Table 3 (paper preset): soybean, varying weeds, precision and r²"),
    ("tables/table04_soybean_missing.csv", "05_accuracy",
     "Table 4 (paper preset): soybean, missing plants, precision and r²"),
    ("tables/side_median_filter.csv", "05_accuracy", "section 3.2: the 7x7 median filter (and dilation) on and off"),
    ("tables/side_resolution.csv", "05_accuracy", "section 3.2: the methods at 240x320, 480x640 and 600x800"),
    ("tables/beyond_wrong_plant_size.csv", "05_accuracy", "beyond the paper: templates built for a wrong plant size"),
    ("tables/beyond_plant_size_auto.csv", "05_accuracy",
     "beyond the paper: nominal, true-size and plant_size=\"auto\" templates on plants 0.6-1.4 times the crop's"),
    ("tables/default_plant_size.csv", "python -m rowlib.study.default_plant_size",
     "issue 29's rule for Guidance's default plant size: nominal against auto on twin sweeps, the samples, CRBD, and the cost"),
    ("tables/beyond_yaw_sensitivity.csv", "05_accuracy",
     "beyond the paper: how each method's estimate follows the rows' yaw"),
    ("tables/table05_confidence_maize_weeds.csv", "06_confidence",
     "Table 5 (paper preset): maize, varying weeds, mean confidence"),
    ("tables/table06_confidence_maize_missing.csv", "06_confidence",
     "Table 6 (paper preset): maize, missing plants, mean confidence"),
    ("tables/table07_confidence_soybean_weeds.csv", "06_confidence",
     "Table 7 (paper preset): soybean, varying weeds, mean confidence"),
    ("tables/table08_confidence_soybean_missing.csv", "06_confidence",
     "Table 8 (paper preset): soybean, missing plants, mean confidence"),
    ("tables/confidence_thresholds.csv", "06_confidence",
     "the rejection threshold of each method on the field preset, the one applied to real photographs"),
    ("tables/confidence_thresholds_paper.csv", "06_confidence",
     "section 3.3: the rejection threshold of each method on the paper preset"),
    ("tables/table09_timing_long.csv", "07_timing", "Table 9's timings, one row per size, method and implementation"),
    ("tables/table09_timing.csv", "07_timing", "Table 9: time per frame in the paper's layout"),
    ("tables/table09_speedup.csv", "07_timing", "Table 9: the fast path's speed-up over the reference"),
    # tables/ -- make tune: the self-calibrating method's parameters chosen on the twin scenes of make scenes
    ("tables/scenes_crda_by_kind.csv", "make tune", "CRDA of the self-calibrating method per kind of twin scene"),
    ("tables/tuning_search.csv", "make tune", "every configuration the search scored, its mean CRDA on the scenes"),
    ("tables/tuning_cv.csv", "make tune", "CRBD 7-fold cross-validation: per fold the parameters chosen, held-out CRDA"),
    ("tables/tuning_moved.csv", "make tune", "each parameter the search moved: CRDA with it and without it"),
    ("tables/tuning_confidence.csv", "make tune", "confidence against CRDA: rank correlation, rejection thresholds"),
    ("tables/calibrated_thresholds.csv", "make tune",
     "the paper's methods on calibrated cameras: each one's threshold for its confidence, chosen on the twin scenes"),
    ("tables/tuning_summary.csv", "make tune", "the tuning's headline numbers: scenes, CRBD out of fold, time"),
    ("tables/crbd_methods.csv", "08_real_images",
     "CRBD: the paper's methods (camera calibrated from each photograph) beside the self-calibrating one"),
    ("tables/table09_timing_auto.csv", "07_timing",
     "the pattern variants' timings with the automatic tint, reference and fast path"),
    # tables/ -- make whatif: notebook 09 at the check's size (per_offset 12, step 0.02 m, every case)
    ("tables/beyond_yaw_pivot.csv", "make whatif (09_open_choices)", "the reduced check with the rows yawing about five points"),
    ("tables/beyond_yaw_range.csv", "make whatif (09_open_choices)", "the reduced check with smaller yaws of the rows"),
    ("tables/beyond_hist_estimators.csv", "make whatif (09_open_choices)",
     "the reduced check with our histogram estimators in place of the paper's words"),
    ("tables/beyond_lens.csv", "make whatif (09_open_choices)", "the reduced check with an ideal and a stronger lens"),
    ("tables/beyond_template_width.csv", "make whatif (09_open_choices)", "the reduced check with narrower templates"),
    ("tables/beyond_template_volume.csv", "make whatif (09_open_choices)",
     "the reduced check with templates of the plants' ground band instead of their volume"),
    ("tables/beyond_combined.csv", "make whatif (09_open_choices)", "the reduced check with the closest choices joined"),
    ("tables/beyond_plant_noise.csv", "make whatif (09_open_choices)", "each method's scatter with the plants' own noise switched off"),
    ("tables/beyond_plant_noise_check.csv", "make whatif (09_open_choices)", "the reduced check on twins with quieter plants"),
    ("tables/beyond_weed_size.csv", "make whatif (09_open_choices)", "the reduced check with smaller and larger weeds"),
    ("tables/beyond_plant_size.csv", "make whatif (09_open_choices)", "the reduced check with smaller and larger plants"),
    ("tables/beyond_plant_model.csv", "make whatif (09_open_choices)",
     "the reduced check with the twin's plants standing or seen from above"),
    # the paper's twin identified (make identify) and judged (make check)
    ("tables/paper_twin_search.csv", "make identify",
     "every trial of the paper twin's search: its 14 settings and its calibration cells within tolerance"),
    ("identify/search.journal", "make identify", "the search's Optuna journal (make identify resumes from it)"),
    ("identify/confirm.csv", "make identify", "the search's best trials re-run at the check's size on the calibration cells"),
    ("tables/paper_twin_oat.csv", "make identify (diagnose)",
     "one setting at a time about the identified preset: calibration and held-out cells within tolerance, claims"),
    ("tables/paper_twin_cell_needs.csv", "make identify (diagnose)",
     "each counted cell the paper preset misses: the single changes that bring it within tolerance, the closest"),
    ("identify/oat_cells.csv", "make identify (diagnose)", "every counted cell under every one-at-a-time what-if"),
    ("tables/paper_twin_confidence.csv", "make whatif (09_open_choices)",
     "the pattern method's confidence on the paper preset against the most Eq. (2) gives with its templates"),
    ("tables/twin_presets.csv", "make check",
     "every cell of Tables 1-8: the paper's value, the paper preset's and the field preset's, with the cell's role"),
    ("tables/closed_loop_tracking.csv", "10_closed_loop", "section 3.6: tools' RMS error by crop, weeds, missing, variant"),
    ("tables/closed_loop_delays.csv", "10_closed_loop", "section 3.6: half-step lag of each controller variant"),
    ("tables/closed_loop_filter_lags.csv", "10_closed_loop", "section 3.6: step and ramp lags of the filters alone"),
    ("tables/closed_loop_sweep.csv", "10_closed_loop", "section 3.6: RMS error against the drift period"),
    ("tables/closed_loop_fastest.csv", "10_closed_loop", "section 3.6: the fastest drift each variant follows"),
    ("tables/closed_loop_anomalies.csv", "10_closed_loop", "section 3.6: frames held and tools moved in anomalies"),
    ("tables/beyond_error_tail.csv", "make whatif (09_open_choices)", "maize, 60 % missing plants: the tail of large errors"),
    ("tables/beyond_pattern_confidence.csv", "make whatif",
     "the pattern confidence against the most a mask could give"),
    # figures/
    ("figures/fig01_segmentation_twin.png", "01_segmentation", "Fig. 1 on twin frames: Lab ellipse, ExG and MExG"),
    ("figures/fig01_segmentation_real.png", "01_segmentation", "Fig. 1 on CRBD photographs"),
    ("figures/fig02_multiband.png", "03_algorithms", "Fig. 2: the multiple-band histograms"),
    ("figures/fig03_single_histogram.png", "03_algorithms", "Fig. 3: the single bird's-eye histogram"),
    ("figures/fig04_templates.png", "03_algorithms", "Fig. 4: the pattern method's templates"),
    ("figures/fig05_07_xnor_scores.png", "03_algorithms", "Figs. 5-7: XNOR scores over the templates"),
    ("figures/fig06_lines.png", "03_algorithms", "Fig. 6: the image lines the pattern method reads"),
    ("figures/fig09_sprites.png", "02_digital_twin", "Fig. 9: the twin's plant and weed sprites"),
    ("figures/beyond_plant_size_auto.png", "05_accuracy",
     "beyond the paper: precision and bias of the three templates against the plants' size"),
    ("figures/fig1[01]_weeds_*.png", "02_digital_twin", "Figs. 10-11: twin frames at every weed level"),
    ("figures/fig10b_twin_presets.png", "02_digital_twin",
     "frames of the field and the paper preset at every weed level, both crops"),
    ("figures/twin_presets_beside_crbd_real.png", "02_digital_twin", "the same frames beside CRBD photographs"),
    ("figures/fig12_missing.png", "02_digital_twin", "Fig. 12: twin frames with missing plants"),
    ("figures/fig13_geometry.png", "02_digital_twin", "Fig. 13: the camera geometry and displacements"),
    ("figures/twin_plant_models.png", "02_digital_twin", "the twin's three plant models and their bird's-eye views"),
    ("figures/twin_row_calibration.png", "02_digital_twin", "the twin's row profiles against CRBD's, by plant model"),
    ("figures/fig1[456]_*_response.png", "04_response", "Figs. 14-16: estimate against true offset"),
    ("figures/fig*_precision_mm.png", "05_accuracy", "Figs. 17, 19, 21, 23: precision by condition beside the paper's"),
    ("figures/fig*_r2.png", "05_accuracy", "Figs. 18, 20, 22, 24: r² by condition beside the paper's"),
    ("figures/fig2[5-8]_confidence_*.png", "06_confidence", "Figs. 25-28: mean confidence by condition"),
    ("figures/fig29_time_per_frame.png", "07_timing", "Fig. 29: time per frame"),
    ("figures/fig30_flop_per_frame.png", "07_timing", "Fig. 30: operations per frame"),
    ("figures/fig_closed_loop_trajectories.png", "10_closed_loop", "section 3.6: rows, tractor and tools on the move"),
    ("figures/fig_closed_loop_errors.png", "10_closed_loop", "section 3.6: the tools' lateral errors by variant"),
    ("figures/fig_closed_loop_step.png", "10_closed_loop", "section 3.6: step response of the controller variants"),
    ("figures/fig_closed_loop_sweep.png", "10_closed_loop", "section 3.6: RMS error against the drift frequency"),
    ("figures/fig_closed_loop_anomalies.png", "10_closed_loop", "section 3.6: confidence and tools through anomalies"),
    ("figures/fig_closed_loop_frames.png", "10_closed_loop", "section 3.6: video-twin frames, rows and anomalies"),
    # notebooks/
    ("notebooks/09_open_choices_whatif.ipynb", "make whatif", "notebook 09 executed at the check's size"),
    ("notebooks/*.ipynb", "make figures", "the notebook of the same name, executed (papermill), with its outputs"),
    # 08_real_images/
    ("08_real_images/crda_per_image.csv", "08_real_images",
     "CRBD: CRDA, TMGEM's CRDA, confidence, time and geometry of every image"),
    ("08_real_images/crda_summary.csv", "08_real_images", "CRBD: mean and median CRDA, ours and TMGEM's"),
    ("08_real_images/crda_by_group.csv", "08_real_images", "CRBD: mean CRDA by row shape and vegetation cover"),
    ("08_real_images/anomaly_confidence.csv", "08_real_images",
     "section 3.5 on real images: the confidence of rotated and crossed rows"),
    ("08_real_images/anomaly_below_threshold.csv", "08_real_images",
     "section 3.5 on real images: the share of each case below the threshold"),
    ("08_real_images/row_profile_shape.csv", "08_real_images", "how full and sharp real and twin rows are"),
    ("08_real_images/fig1_overlays.png", "08_real_images", "rows found on CRBD photographs (Fig. 31-like)"),
    ("08_real_images/fig2_cumulative_crda.png", "08_real_images", "CRBD: cumulative CRDA beside TMGEM's"),
    ("08_real_images/fig3_anomaly_examples.png", "08_real_images", "rotated and crossed CRBD photographs"),
    ("08_real_images/fig3_anomaly_confidence.png", "08_real_images", "the confidence of the anomalous cases"),
    ("08_real_images/fig4_row_profiles.png", "08_real_images", "folded cross-row profiles, real and twin"),
    ("08_real_images/methods_per_image.csv", "08_real_images",
     "CRBD: CRDA and confidence of every method on every photograph, the paper's on a calibrated camera"),
    ("08_real_images/fig5_pattern_worst.png", "08_real_images",
     "CRBD: the paper's pattern method's worst photographs, calibrated camera"),
]

#: Folders whose tables are smaller runs of those of another: folder -> (writer, folder of the full tables).
MIRRORS = {"09_open_choices/": ("09_open_choices", "tables/")}

#: Outputs that show CRBD photographs: never committed (.gitignore), always listed.
NOT_COMMITTED = [
    "figures/fig01_segmentation_real.png",
    "figures/twin_presets_beside_crbd_real.png",
    "notebooks/01_segmentation.ipynb",
    "notebooks/08_real_images.ipynb",
    "08_real_images/fig1_overlays.png",
    "08_real_images/fig3_anomaly_examples.png",
    "08_real_images/fig5_pattern_worst.png",
]

#: Entries always listed, present or not: path -> (writer, what it holds). Folders end with "/".
FIXED = {
    "README.md": ("make figures", "this file (python -m rowlib.study.report); no fact of a run in it"),
    "runs.csv": ("make figures", "one row per run of make figures, of each notebook and of make whatif: target, "
                 "commit, dirty, start, wall time, peak memory, exit status"),
    "cache/": ("make figures", "not committed: one CSV per (sweep, displacement), keyed by the code's fingerprint"),
    "check/": ("make check", "not committed: the reduced check's report.csv and summary.csv"),
    "scenes/": ("make scenes", "not committed: 500 CRBD-like twin scenes (Images/, GT/ in CRBD's format, "
                "kinds.csv, classification.tsv)"),
}

#: Folders of results/ and what they hold.
FOLDERS = {
    "": "this folder",
    "tables/": "every table as CSV",
    "figures/": "every figure as PNG, numbered after the paper's",
    "notebooks/": "the executed notebooks",
    "08_real_images/": "notebook 08's tables and figures on the CRBD benchmark (its out_dir)",
    "09_open_choices/": "notebook 09's what-if tables at its own small size (its tables_dir; make figures)",
    "identify/": "the paper twin's search, resumable (make identify)",
}

#: The paper's claims (:func:`rowlib.study.check.evaluate_claims`), in words.
CLAIM_TEXT = {
    "pattern_all_best_precision": "Pattern/All Lines has the best precision in every column of Tables 1-4",
    "precision_worsens_with_disturbance": "precision worsens from the lowest to the highest weed (missing) level",
    "distortion_correction_improves_histograms": "correcting lens distortion improves both histogram methods",
    "single_beats_multiple_bands": "the single histogram beats the multiple bands",
    "pattern20_within_8mm_up_to_40pct_weeds": "Pattern/20 Lines is within 8 mm of All Lines for 5-40 % weeds",
    "confidence_falls_with_disturbance": "every method's confidence falls from the lowest to the highest level",
}

#: Columns of results/runs.csv.
RUN_COLUMNS = ("target", "commit", "dirty", "started_utc", "wall_s", "max_rss_mb", "exit_status")

_SKIP_DIRS = {"cache", "check", "scenes"}


def describe(relpath: str) -> tuple[str, str]:
    """(writer, what it holds) of a file under results/, or ("", "(no description)")."""
    if relpath in FIXED:
        return FIXED[relpath]
    for pattern, writer, text in DESCRIPTIONS:
        if fnmatch.fnmatchcase(relpath, pattern):
            return writer, text
    for folder, (writer, full) in MIRRORS.items():
        if relpath.startswith(folder) and "/" not in relpath[len(folder):]:
            text = describe(full + relpath[len(folder):])[1]
            if text != "(no description)":
                return writer, f"{text}; a few cases at a small size (make whatif writes {full}{relpath[len(folder):]})"
    folder = relpath.split("/", 1)[0]
    if "/" in relpath and (REPO_ROOT / "notebooks" / f"{folder}.ipynb").is_file():
        return folder, "(no description)"
    return "", "(no description)"


def results_files(results_dir) -> list[str]:
    """Every result under ``results_dir`` (paths relative to it, "/"-separated), with
    :data:`NOT_COMMITTED` and :data:`FIXED` whether present or not.

    Left out: ``cache/``, ``check/`` and ``scenes/`` (listed as folders), hidden and ``*.tmp``
    files (a write in progress).
    """
    root = Path(results_dir)
    found = set(NOT_COMMITTED) | set(FIXED)
    if root.is_dir():
        for path in root.rglob("*"):
            rel = path.relative_to(root)
            if (not path.is_file() or rel.parts[0] in _SKIP_DIRS or any(p.startswith(".") for p in rel.parts)
                    or ".tmp" in path.name):
                continue
            found.add(rel.as_posix())
    return sorted(found)


def file_map(results_dir) -> str:
    """The markdown map of the results: one line per file, grouped by folder."""
    groups: dict[str, list[str]] = {}
    for rel in results_files(results_dir):
        folder = rel.rsplit("/", 1)[0] + "/" if "/" in rel.rstrip("/") else ""
        groups.setdefault(folder, []).append(rel)
    lines = []
    for folder in sorted(groups, key=lambda f: (f != "", f)):
        if folder in FOLDERS:
            title = FOLDERS[folder]
        elif (REPO_ROOT / "notebooks" / f"{folder.rstrip('/')}.ipynb").is_file():
            title = f"written by notebook {folder.rstrip('/')} (no description)"
        else:
            title = "(no description)"
        lines.append(f"### `{folder or 'results/'}`: {title}\n")
        for rel in groups[folder]:
            writer, text = describe(rel)
            note = " (not committed: shows CRBD photographs)" if rel in NOT_COMMITTED else ""
            by = f" [{writer}]" if writer else ""
            lines.append(f"- `{rel[len(folder):]}`{by}: {text}{note}")
        lines.append("")
    return "\n".join(lines)


def _pct(ok: int, n: int) -> str:
    return f"{ok} of {n} ({100 * ok / n:.0f} %)" if n else "no cell to count"


def standing(results_dir) -> str:
    """Where the reproduction stands, in markdown, from the comparison and summary tables."""
    tables = Path(results_dir) / "tables"
    comp_path = tables / "comparison_with_paper.csv"
    if not comp_path.is_file():
        return "No `tables/comparison_with_paper.csv` yet: run notebook 05 (`make figures`).\n"
    comp = pd.read_csv(comp_path, dtype={"table": str})
    comp = comp[comp["table"] != "claim"]
    comp["n"] = comp["table"].astype(int)
    field = None
    if "preset" in comp.columns:     # notebook 05 runs the paper preset (the reproduction) and the field preset
        field = comp[comp["preset"] == "field"]
        comp = comp[comp["preset"] == "paper"]
    counted = comp[comp["n"].isin(COUNTED_TABLES) & ~comp["suspect"].astype(bool)]
    ok = counted["ok"].astype(bool)
    counted_names = ", ".join(str(t) for t in COUNTED_TABLES)
    out = [] if field is None else [
        "On the paper preset, our model of the paper's own twin (its `weed_5` and `weed_60` columns of Tables 1, 3,",
        "5 and 7 were fitted by `make identify`; the other cells are held out), at the paper's full size."]
    out += ["From `tables/comparison_with_paper.csv` (notebook 05), with the tolerances of `rowlib.study.check`:",
           "precision within max(8 mm, 35 %), r² within 0.03, confidence within 0.12. Cells the transcription",
           "marks suspect (the paper's own copy errors) are not counted. The bar, as for `make check`:",
           f"{100 * PASS_FRACTION:.0f} % of the non-suspect cells of Tables {counted_names} within tolerance, and "
           "every claim holding.", "",
           f"**Within tolerance: {_pct(int(ok.sum()), len(ok))} of the non-suspect cells of Tables "
           f"{counted_names}.**", ""]
    out += ["| crop | within tolerance |", "|---|---|"]
    for crop, g in counted.groupby("crop"):
        out.append(f"| {crop} | {_pct(int(g['ok'].astype(bool).sum()), len(g))} |")
    out += ["", "| table | crop | series | metrics | counted in the bar | within tolerance | suspect cells |",
            "|---|---|---|---|---|---|---|"]
    for n, g in comp.groupby("n"):
        crop, series, metrics = TABLE_SPECS[n]
        fair = g[~g["suspect"].astype(bool)]
        out.append(f"| {n} | {crop} | {series} | {', '.join(metrics)} | {'yes' if n in COUNTED_TABLES else 'no'} | "
                   f"{_pct(int(fair['ok'].astype(bool).sum()), len(fair))} | {int(g['suspect'].astype(bool).sum())} |")
    out.append("")
    if "role" in comp.columns:
        for role in ("calibration", "held_out"):
            of_role = comp[comp["role"] == role]
            if len(of_role):
                out.append(f"- {role.replace('_', '-')} cells (the split's, Tables 1-8): "
                           f"{_pct(int(of_role['ok'].astype(bool).sum()), len(of_role))} within tolerance")
        out.append("")
    if field is not None:
        fair = field[field["n"].isin(COUNTED_TABLES) & ~field["suspect"].astype(bool)]
        out += [f"On the field preset (the twin calibrated on real rows), beside it: "
                f"{_pct(int(fair['ok'].astype(bool).sum()), len(fair))} of the same cells within tolerance.", ""]
    summary_path = tables / "summary_accuracy_confidence.csv"
    if not summary_path.is_file():
        out.append("The claims need `tables/summary_accuracy_confidence.csv` (notebook 05), which is missing.")
        return "\n".join(out) + "\n"
    summary = pd.read_csv(summary_path).set_index(["crop", "condition", "algorithm", "variant"])
    claims = evaluate_claims(summary)
    held = int(claims["ok"].sum())
    out += [f"**The paper's claims on our numbers: {held} of {len(claims)} hold** "
            "(`rowlib.study.check.evaluate_claims` on `tables/summary_accuracy_confidence.csv`).", ""]
    for claim in claims.itertuples():
        text = CLAIM_TEXT.get(claim.algorithm, claim.algorithm)
        out.append(f"- {'holds' if claim.ok else 'FAILS'}: {text} (`{claim.algorithm}`; {claim.reason})")
    passed = bool(len(ok) and ok.mean() >= PASS_FRACTION and claims["ok"].all())
    out += ["", f"**The bar is {'met' if passed else 'not met'}.**"]
    return "\n".join(out) + "\n"


def twins_verdict(results_dir) -> str:
    """The two twins in two lines, from ``tables/twin_presets.csv`` (``make check``) and the search's state."""
    from .identify import identification_state     # identify builds on the check, as this module

    path = Path(results_dir) / "tables" / "twin_presets.csv"
    state = identification_state(table=Path(results_dir) / "tables" / "paper_twin_search.csv",
                                 folder=Path(results_dir) / "identify", presets_table=path)
    if state["presets"] is None:
        return f"The paper's own twin: {state['text']}.\n"
    table = state["presets"]
    lines = []
    for preset, name in (("paper", "the paper's twin (paper preset)"), ("field", "the field twin (field preset)")):
        column = f"{preset}_ok"
        if column not in table.columns:
            continue
        ok = table[column].astype(str).str.lower() == "true"
        held, cal = table["role"] == "held_out", table["role"] == "calibration"
        claims = table["role"] == "claim"
        lines.append(f"- On {name}: held-out cells {_pct(int((ok & held).sum()), int(held.sum()))} within tolerance, "
                     f"calibration cells {_pct(int((ok & cal).sum()), int(cal.sum()))}, claims "
                     f"{int((ok & claims).sum())} of {int(claims.sum())} (`tables/twin_presets.csv`, make check).")
    return "\n".join(lines) + "\n"


def render_readme(results_dir=RESULTS_DIR) -> str:
    """The text of results/README.md for the results in ``results_dir``."""
    return "\n".join([
        "# results/ — what `make figures` writes",
        "",
        "Written by `python -m rowlib.study.report` at the end of `make figures`, from the files below: do not",
        "edit it by hand. It holds no fact of a run, so the same results give the same bytes; the commit, start,",
        "wall time and peak memory of every run are rows of `runs.csv`.",
        "",
        "## The files",
        "",
        "In brackets: the notebook (`notebooks/NN_name.ipynb`, run by `make figures`) or the command that writes",
        "each file.",
        "",
        file_map(results_dir),
        "## Where the reproduction stands",
        "",
        twins_verdict(results_dir),
        standing(results_dir),
    ]).rstrip("\n") + "\n"


def write_readme(results_dir=RESULTS_DIR) -> Path:
    """Write ``results_dir/README.md`` atomically; returns its path."""
    text = render_readme(results_dir)
    return atomic_write(Path(results_dir) / "README.md", lambda p: p.write_text(text, encoding="utf-8"))


# ---------------------------------------------------------------------------
# The run log
# ---------------------------------------------------------------------------


def git_state(repo=REPO_ROOT) -> tuple[str, str]:
    """(commit, dirty) of the code in ``repo``: the HEAD commit and "yes" when a file
    outside results/ differs from it ("no" when none does); ("", "") outside git."""
    def git(*args):
        return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout
    try:
        commit = git("rev-parse", "HEAD").strip()
        dirty = git("status", "--porcelain", "--", ".", ":(exclude)results").strip()
    except (OSError, subprocess.CalledProcessError):
        return "", ""
    return commit, "yes" if dirty else "no"


def append_run(log_path, row: dict) -> Path:
    """Append one row (keys :data:`RUN_COLUMNS`) to the CSV ``log_path``, atomically.

    The log is copied with the new row to a temporary file that is renamed over
    it, under an exclusive lock (``fcntl.flock`` on the log's folder), so
    that runs finishing together (``make -j``) lose no row and no reader sees a
    half-written one. A new log gets the header first.
    """
    missing = [c for c in RUN_COLUMNS if c not in row]
    if missing:
        raise ValueError(f"row must have the columns {RUN_COLUMNS}, missing {missing}")
    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in RUN_COLUMNS])
    lock = os.open(log_path.parent, os.O_RDONLY)   # the folder: no lock file left behind
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)
        old = log_path.read_text(encoding="utf-8") if log_path.is_file() else ",".join(RUN_COLUMNS) + "\n"
        if old and not old.endswith("\n"):
            old += "\n"
        atomic_write(log_path, lambda p: p.write_text(old + buf.getvalue(), encoding="utf-8"))
    finally:
        os.close(lock)   # releases the lock
    return log_path


def _measure(command, time_bin):
    """Run ``command``; return (exit status, wall seconds, peak RSS in MB of its largest process)."""
    fd, out = tempfile.mkstemp(prefix=".rowlib-time.", suffix=".tmp")
    os.close(fd)
    try:
        t0 = time.perf_counter()
        prefix = [str(time_bin), "-f", "%e %M", "-o", out] if time_bin is not None else []
        status = _wait(subprocess.Popen([*prefix, *command]))
        wall_s = time.perf_counter() - t0
        rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024   # KiB on Linux
        if time_bin is not None:
            try:   # GNU time writes "Command exited with non-zero status N" first when the command fails
                wall_text, rss_kb = Path(out).read_text().strip().splitlines()[-1].split()
                wall_s, rss_mb = float(wall_text), float(rss_kb) / 1024
            except (IndexError, ValueError):   # no line from time (killed): keep the own measurement
                pass
    finally:
        Path(out).unlink(missing_ok=True)
    return status, wall_s, rss_mb


def _wait(proc) -> int:
    try:
        return proc.wait()
    except KeyboardInterrupt:   # Ctrl-C reaches the whole process group: let the command stop, then log it
        return proc.wait()


def run_logged(command, *, target: str, log_path, time_bin="/usr/bin/time", repo=REPO_ROOT) -> int:
    """Run ``command`` and append its row to the run log ``log_path``; returns its exit status.

    Parameters
    ----------
    command : sequence of str
        The command and its arguments.
    target : str
        What the row is for (a make target, a notebook).
    log_path : str or Path
        The CSV log (:data:`RUN_COLUMNS`), created if absent.
    time_bin : str or Path or None
        GNU ``time``, used when it exists (wall time ``%e``, peak memory ``%M``);
        None or a missing file: ``time.perf_counter`` and
        ``resource.getrusage(RUSAGE_CHILDREN)``.
    repo : str or Path
        The git checkout whose commit is logged.
    """
    command = [str(c) for c in command]
    if not command:
        raise ValueError("command must not be empty")
    if not target:
        raise ValueError(f"target must be a non-empty name, got target={target!r}")
    time_bin = time_bin if time_bin is not None and Path(time_bin).is_file() else None
    commit, dirty = git_state(repo)   # before the run: that is the code that ran
    started = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    status, wall_s, rss_mb = _measure(command, time_bin)
    append_run(log_path, dict(target=target, commit=commit, dirty=dirty, started_utc=started,
                              wall_s=f"{wall_s:.1f}", max_rss_mb=f"{rss_mb:.0f}", exit_status=status))
    return status


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["run"]:
        parser = argparse.ArgumentParser(prog="python -m rowlib.study.report run",
                                         usage="%(prog)s TARGET [--log FILE] -- COMMAND [ARG ...]",
                                         description="Run COMMAND and append its row to the run log.")
        parser.add_argument("target", help="what the row is for (a make target)")
        parser.add_argument("--log", default=str(RESULTS_DIR / "runs.csv"), help="the run log (default: results/runs.csv)")
        rest = argv[1:]
        if "--" not in rest or rest.index("--") == len(rest) - 1:
            parser.error("give the command after --")
        cut = rest.index("--")
        args = parser.parse_args(rest[:cut])
        try:    # before the command runs
            output_file(args.log, "--log")
        except ValueError as exc:
            parser.error(str(exc))
        return run_logged(rest[cut + 1:], target=args.target, log_path=args.log)
    parser = argparse.ArgumentParser(prog="python -m rowlib.study.report", description=__doc__.split("\n\n")[0],
                                     epilog="python -m rowlib.study.report run TARGET [--log FILE] -- COMMAND runs "
                                            "COMMAND and appends its row to the run log (make figures does)")
    parser.add_argument("what", nargs="?", choices=["readme"], default="readme", help="write results/README.md")
    parser.add_argument("--results", type=existing_folder, default=str(RESULTS_DIR),
                        help="the results folder (default: results/)")
    args = parser.parse_args(argv)
    if not (args.results / "tables").is_dir():
        parser.error(f"--results {args.results} holds no tables/ folder: not a results folder of make figures")
    print(f"wrote {write_readme(args.results)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
