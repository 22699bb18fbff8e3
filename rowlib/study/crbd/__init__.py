"""Real field images: the Crop Row Benchmark Dataset (CRBD) and its score, CRDA.

The paper validates the pattern method on real images by eye only (section 3.5,
Fig. 31). CRBD (Vidovic, Cupec and Hocenski 2016) is a public benchmark of 281
real 320x240 field images with hand-made ground truth and an official score,
the crop row detection accuracy (CRDA). This module reads the benchmark's
files, implements CRDA exactly as the benchmark defines it, runs the
self-calibrating pattern search of :mod:`rowlib.selfcal` on its images and
offers a command line::

    python -m rowlib.study.crbd predict IMAGES_DIR OUT_DIR [--overwrite] [--method pattern|single|multiband]
                                        [--lines all|20|10] [--plant-size nominal|auto]
    python -m rowlib.study.crbd score PRED_DIR GT_DIR [-v] [--allow-missing]

``predict`` runs the self-calibrating method by default; ``--method`` runs
one of the paper's three on a camera calibrated from each photograph's own
rows (:func:`predict_with_method`). ``score`` prints the mean and median CRDA
at the benchmark's sigma = 0.1 and at 0.3 (which some published figures use). Neither command ever scores
silently wrong: an image or file that cannot be used (unreadable, binary,
grayscale, not 320x240, a non-finite number, a ground truth that looks cut),
predictions and ground truth that do not pair one to one, or an output folder
that holds other results is named on stderr, and the exit status is 2 (0 when
all is well, 1 on an internal error).

The package, by concern: :mod:`.files` (the benchmark's files and CRDA),
:mod:`.predictors` (the segmentation, the self-calibrating fit, the paper's
methods on a camera calibrated from each photograph, ``predict_files``,
``evaluate``), :mod:`.compare` (every method side by side, notebook 08's
table), :mod:`.cli` (the command line); this module says where the benchmark
is and re-exports every public name, so ``from rowlib.study import crbd`` is
all a caller needs.

The project never bundles CRBD: every function takes the folder as an argument;
without one, :func:`resolve_crbd_dir` reads the environment variable
``ROWLIB_CRBD``, else :data:`DEFAULT_CRBD_DIR` (``../shared/crbd-train`` next to
the repo), and :func:`available` says whether the benchmark is there.

File formats (from the benchmark's README)
------------------------------------------
- ``Images/crop_row_NNN.JPG`` (some ``.jpg``): 320x240 RGB images.
- ``GT/crop_row_NNN.crp``: one line per image row v from v0 to 239, two
  tab-separated numbers ``c_v d_v``; row i lies at ``x = 160 + c_v + i d_v``.
- ``TMGEM/crop_row_NNN.tmg`` and this module's predictions
  (``crop_row_NNN.txt``): 240 lines of three tab-separated x coordinates, the
  three central rows left to right, for every image row v = 0..239.
- ``classification.tsv``: ``crop_row_NNN.JPG<TAB>1|2``, 1 = straight rows,
  2 = curved rows.

References
----------
I. Vidovic, R. Cupec, Z. Hocenski, "Crop row detection by global energy
minimization", Pattern Recognition 58 (2016) 55-64.
"""

from __future__ import annotations

import os
from pathlib import Path

from .files import (
    IMAGE_SIZE, GroundTruth, CrbdError, image_number, list_images, read_image, ground_truth_path,
    read_ground_truth, write_ground_truth, ground_truth_horizon, HORIZON_MARGIN_PX, check_ground_truth,
    row_phase, read_rows, write_rows, read_classification, crda, result_name, SIGMAS, ScoreReport,
    score_files, score_folder, cumulative_histogram,
)
from .predictors import (
    segment_crbd, predict_rows, fit_image, rows_from_fit, PredictReport, predict_files, predict_folder,
    plant_fraction, evaluate, anomaly_confidences, rotate_image, crossed_sowing, METHODS, NOMINAL_CROP,
    NOMINAL_FOV_DEG, MethodPrediction, predict_with_method, CONFIDENCE_NAME, FIT_TRUST_PX, fit_trust,
)
from .compare import METHOD_VARIANTS, compare_methods, method_summary
from .cli import main

__all__ = [
    "REPO_ROOT",
    "DEFAULT_CRBD_DIR",
    "IMAGE_SIZE",
    "GroundTruth",
    "CrbdError",
    "image_number",
    "list_images",
    "read_image",
    "ground_truth_path",
    "read_ground_truth",
    "write_ground_truth",
    "ground_truth_horizon",
    "HORIZON_MARGIN_PX",
    "check_ground_truth",
    "row_phase",
    "read_rows",
    "write_rows",
    "read_classification",
    "crda",
    "segment_crbd",
    "predict_rows",
    "fit_image",
    "rows_from_fit",
    "result_name",
    "PredictReport",
    "predict_files",
    "predict_folder",
    "SIGMAS",
    "ScoreReport",
    "score_files",
    "score_folder",
    "resolve_crbd_dir",
    "available",
    "missing_reason",
    "CRBD_ENV",
    "plant_fraction",
    "FIT_TRUST_PX",
    "fit_trust",
    "evaluate",
    "anomaly_confidences",
    "cumulative_histogram",
    "rotate_image",
    "crossed_sowing",
    "METHODS",
    "NOMINAL_CROP",
    "NOMINAL_FOV_DEG",
    "MethodPrediction",
    "predict_with_method",
    "CONFIDENCE_NAME",
    "METHOD_VARIANTS",
    "compare_methods",
    "method_summary",
    "main",
]

#: The repository root (the folder holding ``rowlib/``); paths are relative to it.
REPO_ROOT = Path(__file__).resolve().parents[3]

#: Where the CRBD tuning split lives by default: ``../shared/crbd-train`` next to the repo.
DEFAULT_CRBD_DIR = REPO_ROOT.parent / "shared" / "crbd-train"

#: Environment variable naming the CRBD folder, used when no ``crbd_dir`` is given.
CRBD_ENV = "ROWLIB_CRBD"


def _crbd_candidate(crbd_dir=None) -> tuple[Path, str]:
    """The folder to try and where it came from: the argument, then
    :data:`CRBD_ENV`, then :data:`DEFAULT_CRBD_DIR` (relative paths from the
    repo root)."""
    if crbd_dir not in (None, ""):
        path, source = Path(crbd_dir), "crbd_dir"
    elif os.environ.get(CRBD_ENV, ""):
        path, source = Path(os.environ[CRBD_ENV]), f"the environment variable {CRBD_ENV}"
    else:
        path, source = DEFAULT_CRBD_DIR, "the default"
    path = path.expanduser()
    return (path if path.is_absolute() else REPO_ROOT / path), source


def missing_reason(crbd_dir=None) -> str | None:
    """Why the CRBD folder cannot be used, and how to point at it; None when it can.

    Parameters
    ----------
    crbd_dir : str or Path, optional
        As for :func:`resolve_crbd_dir`.

    Returns
    -------
    reason : str or None
        Two sentences: the folder tried and where it came from, and the
        three ways to give the benchmark: the ``crbd_dir`` argument (notebook
        parameter), the environment variable ``ROWLIB_CRBD``, or the default
        folder ``../shared/crbd-train`` beside the repo.
    """
    path, source = _crbd_candidate(crbd_dir)
    if (path / "Images").is_dir():
        return None
    return (f"crbd_dir must hold an Images/ folder (the CRBD split), got crbd_dir={str(path)!r} (from {source}). "
            f"rowlib does not bundle the benchmark: give its folder as the crbd_dir parameter "
            f"(papermill -p crbd_dir DIR), set {CRBD_ENV}=DIR, or place it at ../shared/crbd-train beside the repo")


def available(crbd_dir=None) -> Path | None:
    """The CRBD folder if it can be used, else None (:func:`missing_reason` says why).

    Examples
    --------
    >>> available("/nonexistent") is None
    True
    """
    return None if missing_reason(crbd_dir) is not None else _crbd_candidate(crbd_dir)[0]


def resolve_crbd_dir(crbd_dir=None) -> Path:
    """The CRBD folder: ``crbd_dir`` if given, else the environment variable
    ``ROWLIB_CRBD`` if set and not empty, else :data:`DEFAULT_CRBD_DIR`
    (``../shared/crbd-train`` beside the repo). Relative paths are from the
    repo root.

    Raises
    ------
    CrbdError
        If the folder has no ``Images`` subfolder; the message says how to
        point at the benchmark (:func:`missing_reason`).
    """
    reason = missing_reason(crbd_dir)
    if reason is not None:
        raise CrbdError(reason)
    return _crbd_candidate(crbd_dir)[0]


