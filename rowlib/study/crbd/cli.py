"""The command line ``python -m rowlib.study.crbd predict|score`` (see :mod:`rowlib.study.crbd`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ...pattern import PLANT_SIZES
from ..._args import int_at_least, output_file, output_folder
from ..._io import Terminated, sigterm_interrupts, signals_held
from .files import SIGMAS, CrbdError, _missing_lines, list_images, score_files
from .predictors import METHODS, predict_files

# ---------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------


def _warn(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def _cmd_predict(args) -> int:
    import time

    t0 = time.perf_counter()
    if args.lines is not None and args.method != "pattern":
        _warn(f"--lines is for --method pattern, not --method {args.method}")
        return 2
    if args.plant_size is not None and args.method != "pattern":
        _warn(f"--plant-size is for --method pattern, not --method {args.method}")
        return 2
    lines = None if args.lines in (None, "all") else int(args.lines)
    report = predict_files(args.images_dir, args.out_dir, overwrite=args.overwrite, method=args.method, lines=lines,
                           plant_size=args.plant_size or "nominal")
    with signals_held() as held:    # the results are in place: a stop now would not leave them "as they were"
        status = _report_predict(args, report, time.perf_counter() - t0)
        if report.stopped or held:
            print(f"stopped as the run ended: the results in {args.out_dir} are this run's, complete", file=sys.stderr)
        return status


def _report_predict(args, report, dt) -> int:
    for msg in report.problems:
        _warn(msg)
    for path in report.removed:
        print(f"deleted {path}", file=sys.stderr)
    n_all = len(report.fits) + len(report.problems)
    per_image = f" ({1000 * dt / len(report.fits):.1f} ms per image incl. I/O)" if report.fits else ""
    print(f"wrote {len(report.fits)} of {n_all} results to {args.out_dir}{per_image}")
    return 2 if report.problems else 0


def _cmd_score(args) -> int:
    report = score_files(args.pred_dir, args.gt_dir, allow_missing=args.allow_missing)
    for msg in _missing_lines(report):
        if args.allow_missing:
            print(f"warning: {msg}", file=sys.stderr)
        else:
            _warn(msg)
    for msg in report.problems:
        _warn(msg)
    if report.missing and not args.allow_missing:
        _warn("predictions and ground truth must pair one to one: nothing scored "
              "(--allow-missing scores the pairs that exist)")
        return 2
    scores = report.crda
    numbers = sorted(scores[SIGMAS[0]])
    if args.verbose:
        print("image\t" + "\t".join(f"sigma={s:g}" for s in SIGMAS))
        for n in numbers:
            print(f"crop_row_{n:03d}\t" + "\t".join(f"{scores[s][n]:.4f}" for s in SIGMAS))
    n_pairs = len(numbers) + len(report.problems)
    left_out = len(report.missing_predictions) + len(report.missing_ground_truth)
    note = [f"{len(report.problems)} rejected, see stderr"] if report.problems else []
    note += [f"{left_out} files without a partner left out"] if left_out else []
    print(f"images: {len(numbers)}" + (f" of {n_pairs + left_out} ({'; '.join(note)})" if note else ""))
    if numbers:
        for s in SIGMAS:
            vals = np.array([scores[s][n] for n in numbers])
            tag = " (the benchmark's)" if s == 0.1 else ""
            print(f"sigma {s:g}{tag}: mean CRDA: {vals.mean():.4f}  median CRDA: {np.median(vals):.4f}")
    return 2 if report.problems or not numbers else 0


def _cmd_confidence(args) -> int:
    from .compare import choose_confidence, confidence_candidates, confidence_rho

    if args.table_dir:      # before the analysis: one table per root, each with a name of its own
        _output(output_folder, args.table_dir, "--table-dir")
        names = [_table_name(root) for root in args.roots]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise CrbdError(f"--table-dir: two roots end in the same folder name ({', '.join(twice)}): their tables "
                            f"would be written to the same file; give roots of different names")
    for i, root in enumerate(args.roots):
        table = confidence_candidates(root)
        rho = confidence_rho(table)
        print(f"{root}: {len(table)} photographs, mean CRDA {table['crda'].mean():.3f}; Spearman's rho with CRDA: "
              + ", ".join(f"{name} {value:.4f}" for name, value in rho.items()))
        if i == 0:
            print(f"chosen on {root} (data/crbd/confidence_protocol.md): {choose_confidence(rho)}")
        if args.table_dir:
            from ..._io import atomic_write

            atomic_write(Path(args.table_dir) / f"confidence_candidates_{_table_name(root)}.csv",
                         lambda p, t=table: t.to_csv(p, index=False))
    return 0


def _output(check, path, option) -> Path:
    """An output checked before the work (:mod:`rowlib._args`), its refusal a CrbdError (exit 2)."""
    try:
        return check(path, option)
    except ValueError as exc:
        raise CrbdError(str(exc)) from None


def _table_name(root) -> str:
    return Path(root).resolve().name or "root"


def _cmd_thresholds(args) -> int:
    from ..._io import atomic_write
    from ..results import TABLES_DIR
    from .compare import CALIBRATED_THRESHOLDS, calibrated_thresholds

    out = _output(output_file, args.out if args.out else TABLES_DIR / CALIBRATED_THRESHOLDS, "--out")
    list_images(Path(args.scenes_dir) / "Images")      # the scenes are there, before any work
    table = calibrated_thresholds(args.scenes_dir, n_search=args.n_search)
    atomic_write(out, lambda p: table.to_csv(p, index=False))
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
    print(f"wrote {out}")
    return 0


def main(argv=None) -> int:
    """Command line: ``predict IMAGES_DIR OUT_DIR`` and ``score PRED_DIR GT_DIR``.

    Every problem with an input file gets a line ``error: ...`` on stderr
    naming the file and the reason; the other images go on.

    Returns
    -------
    status : int
        0 when all is well; 2 when some input was refused (a missing or
        empty folder, an unusable image or file, predictions and ground
        truth that do not pair one to one, an output folder holding other
        files); 1 on an internal error (with its traceback on stderr).
    """
    parser = argparse.ArgumentParser(
        prog="python -m rowlib.study.crbd", description=__doc__.split("\n\n")[0],
        epilog="exit status: 0 all well, 2 some input refused (named on stderr), 1 internal error",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("predict", help="fit the rows of every image; write crop_row_NNN.txt files",
                       description="Fit the rows of every CRBD image (320x240 colour) of IMAGES_DIR and write "
                       "OUT_DIR/crop_row_NNN.txt in TMGEM's format (240 lines of three x coordinates). An image "
                       "that cannot be used is named on stderr and gets no result (an earlier result of it is "
                       "deleted); the others go on, and the exit status is then 2.")
    p.add_argument("images_dir", help="folder of crop_row_NNN.JPG images")
    p.add_argument("out_dir", help="folder for the results (created if missing); it may hold only results of "
                   "these images, e.g. from an earlier run")
    p.add_argument("--overwrite", action="store_true",
                   help="accept an out_dir holding other files: this run's crop_row_NNN.txt files are replaced, "
                   "and after the run the crop_row_NNN.txt files of images not in images_dir are deleted; no "
                   "other file is replaced or deleted (a .tmg, notes)")
    p.add_argument("--method", choices=METHODS, default="selfcal",
                   help="selfcal: the self-calibrating template search (default); pattern, single, multiband: "
                   "the paper's methods, on a camera calibrated from each photograph's own rows (rowlib.mount), "
                   "also writing OUT_DIR/confidence.tsv (the method's confidence times exp(-residual / 2 px) of "
                   "the calibration's straight-row fit, chosen on the twin scenes)")
    p.add_argument("--lines", choices=("all", "20", "10"), help="image lines of --method pattern (default all)")
    p.add_argument("--plant-size", choices=PLANT_SIZES, help="plant volume of --method pattern's templates: the "
                   "crop's (nominal, the default) or estimated from each photograph (auto)")
    p.set_defaults(func=_cmd_predict)
    s = sub.add_parser("score", help="print the mean and median CRDA of a folder of results",
                       description="Score every crop_row_NNN.txt (or .tmg) of PRED_DIR against "
                       "GT_DIR/crop_row_NNN.crp with CRBD's CRDA, at the benchmark's sigma = 0.1 and at 0.3. "
                       "Predictions and ground truth must pair one to one. A file that cannot be used is named "
                       "on stderr and left out; the exit status is then 2.")
    s.add_argument("pred_dir", help="folder of crop_row_NNN.txt (or .tmg) results")
    s.add_argument("gt_dir", help="folder of crop_row_NNN.crp ground truth")
    s.add_argument("-v", "--verbose", action="store_true", help="also print each image's CRDA")
    s.add_argument("--allow-missing", action="store_true",
                   help="when some files have no partner, score the pairs that exist (the missing files are "
                   "still listed on stderr, the exit status stays 0)")
    s.set_defaults(func=_cmd_score)
    c = sub.add_parser("confidence", help="Pattern/All Lines: Spearman's rho of CRDA with the pre-registered "
                       "candidate confidences of issue 28 (data/crbd/confidence_protocol.md)",
                       description="For each ROOT (a folder with Images/ and GT/ in CRBD's format, e.g. the twin "
                       "scenes of make scenes, then CRBD's split), run the pattern method on every photograph's "
                       "calibrated camera and print Spearman's rho between CRDA and each candidate: Eq. (2), "
                       "Eq. (2) times the agreement of the offsets of the image's two halves, and Eq. (2) times "
                       "exp(-residual / r0) of the calibration's straight-row fit (rowlib.study.crbd.compare); "
                       "the choice of data/crbd/confidence_protocol.md is made on the first ROOT.")
    c.add_argument("roots", nargs="+", help="folders with Images/ and GT/ (the first: where the choice is made)")
    c.add_argument("--table-dir", default=None, help="also write each ROOT's per-photograph table there, "
                   "confidence_candidates_<ROOT name>.csv")
    c.set_defaults(func=_cmd_confidence)
    t = sub.add_parser("thresholds", help="each calibrated method's acceptance threshold for its confidence, chosen "
                       "on the twin scenes (data/crbd/confidence_protocol.md)",
                       description="Run the paper's methods, each on a camera calibrated from the scene's rows, on "
                       "the search scenes of SCENES_DIR (numbers up to --n-search) and choose each method's threshold "
                       "by rowlib.study.tuning.choose_threshold; write results/tables/calibrated_thresholds.csv, "
                       "which notebook 08's Table 2 reads.")
    t.add_argument("scenes_dir", help="the twin scenes of make scenes (Images/ and GT/)")
    t.add_argument("--n-search", type=int_at_least(1), default=200,
                   help="search scenes: numbers up to this (default 200)")
    t.add_argument("--out", default=None, help="the table to write (default results/tables/calibrated_thresholds.csv)")
    t.set_defaults(func=_cmd_thresholds)
    args = parser.parse_args(argv)
    with sigterm_interrupts():     # SIGTERM stops the run as Ctrl-C does
        try:
            return args.func(args)
        except KeyboardInterrupt as exc:     # Ctrl-C or SIGTERM: predict's earlier results stay as they were
            what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
            kept = f": the results in {args.out_dir} are as they were" if getattr(args, "out_dir", None) else ""
            print(f"{what}{kept}", file=sys.stderr)
            return 143 if isinstance(exc, Terminated) else 130
        except (CrbdError, OSError) as exc:
            _warn(str(exc))
            return 2
        except Exception:  # a bug, not a bad input: say so, with the traceback
            import traceback

            traceback.print_exc()
            print("internal error (a bug in rowlib.study.crbd, not a problem with the input)", file=sys.stderr)
            return 1

if __name__ == "__main__":
    sys.exit(main())

