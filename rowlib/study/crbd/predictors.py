"""Predictors of CRBD's rows: the self-calibrating fit and the paper's methods (see :mod:`rowlib.study.crbd`)."""

from __future__ import annotations

import math
import os
import re
import shutil
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from ... import mount
from ..._args import writable_folder
from ..._io import atomic_write, signals_held
from ..._validate import check_choice, check_fraction, check_int, check_rgb
from ...camera import Camera
from ...crop import Crop
from ...measurement import Measurement
from ...multiband import MultiBandHistogram
from ...pattern import PLANT_SIZES, PatternMatcher
from ...segmentation import excess_green, segment_index
from ...selfcal import RowFit, fit_rows
from ...single_histogram import SingleHistogram
from .files import (IMAGE_SIZE, _NAME_RE, CrbdError, crda, ground_truth_path, list_images, read_classification,
                    read_ground_truth, read_image, read_rows, result_name, write_rows)


def _package():
    """The package :mod:`rowlib.study.crbd`, whose names the predictors look up when they run: it is the
    public surface (where the benchmark is, the predictor of each method), and a caller who replaces one
    of its names (a notebook, a test) replaces it for the command line too."""
    from ... import study

    return study.crbd


# ---------------------------------------------------------------------------
# The method on real images
# ---------------------------------------------------------------------------


def segment_crbd(rgb, *, window_fraction: float = 0.19, excess: float = 0.03, median_px: int = 0,
                 canopy_cover: float = 0.35) -> np.ndarray:
    """Vegetation mask of a real field image: excess green above its local mean.

    A pixel is plant when its excess green ExG = 2g - r - b exceeds the mean
    ExG of a horizontal window around it by ``excess``. Against a single
    global threshold (Otsu's), the local one keeps faint seedlings on a sunny
    soil when a patch of bright grass at the horizon would otherwise take the
    threshold, and it drops uniform green (a meadow beyond the field) that
    carries no row information. A median filter then removes isolated pixels
    (the paper's filtering before the lines are analysed, section 2.3.4).

    A closed canopy is the exception: where leaves cover most of the image,
    the local mean is itself leaf, so the local threshold splits the leaves
    into bright and dark halves and the rows are lost; what shows them is the
    soil in the gaps between rows. So when Otsu's threshold of ExG calls more
    than ``canopy_cover`` of the image vegetation, that global mask is used
    instead (then the same median filter).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
        RGB image.
    window_fraction : float
        Width of the horizontal averaging window as a fraction of W (about
        97 px on CRBD's 320 px: wider than a row, narrower than the field).
    excess : float
        Margin above the local mean, in ExG units (chromatic coordinates).
    median_px : int
        Aperture of the median filter (odd, or 0/1 for none).
    canopy_cover : float
        Share of the image, in (0, 1], above which Otsu's vegetation is taken
        as a closed canopy and its global mask used; 1 never switches.

    Returns
    -------
    mask : (H, W) bool ndarray

    Notes
    -----
    The defaults were chosen on the twin's CRBD-like scenes, never on the
    real photographs (:mod:`rowlib.study.tuning`, ``make tune``: on the
    scenes of the calibrated twin the median filter is off; before the
    tuning: 0.19, 0.03 and 3, chosen on CRBD's tuning split, and no
    closed-canopy rule, ``canopy_cover=1``).

    Examples
    --------
    >>> img = np.full((4, 40, 3), (120, 100, 80), np.uint8); img[:, 20] = (60, 160, 50)
    >>> segment_crbd(img, median_px=0)[0].nonzero()[0].tolist()
    [20]
    """
    check_rgb(rgb)
    window_fraction = check_fraction(window_fraction, "window_fraction")
    if window_fraction == 0:
        raise ValueError(f"window_fraction must be in (0, 1], got {window_fraction=}")
    excess = float(excess)
    if not math.isfinite(excess):
        raise ValueError(f"excess must be finite, got {excess=}")
    if median_px not in (0, 1) and (median_px < 3 or median_px % 2 == 0):
        raise ValueError(f"median_px must be 0, 1 or an odd integer >= 3, got {median_px=}")
    canopy_cover = check_fraction(canopy_cover, "canopy_cover")
    if canopy_cover == 0:
        raise ValueError(f"canopy_cover must be in (0, 1], got {canopy_cover=}")
    exg = excess_green(rgb)
    mask = segment_index(exg) if canopy_cover < 1 else None
    if mask is None or np.count_nonzero(mask) <= canopy_cover * mask.size:
        win = max(3, int(round(window_fraction * rgb.shape[1])) | 1)
        local = cv2.blur(exg, (win, 1), borderType=cv2.BORDER_REFLECT)
        mask = (exg - local) > excess
    if median_px >= 3:
        mask = cv2.medianBlur(mask.astype(np.uint8), median_px).astype(bool)
    return mask


def fit_image(rgb, *, segment_kwargs=None, **fit_kwargs) -> tuple[RowFit, np.ndarray]:
    """Segment a real image and fit its rows with :func:`rowlib.selfcal.fit_rows`.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
    segment_kwargs : dict, optional
        Options of :func:`segment_crbd` (its defaults when omitted).
    **fit_kwargs
        Options of :func:`rowlib.selfcal.fit_rows`.

    Returns
    -------
    fit : RowFit
    mask : (H, W) bool ndarray
        The vegetation mask that was fitted.
    """
    mask = segment_crbd(rgb, **(segment_kwargs or {}))
    return fit_rows(mask, **fit_kwargs), mask


def rows_from_fit(fit: RowFit, height_px: int = IMAGE_SIZE[0]) -> np.ndarray:
    """The three central rows of a fit, in TMGEM's format.

    Returns
    -------
    rows_x : (H, 3) float ndarray
        x of rows -1, 0, 1 of the fit (left to right) for v = 0 .. H-1.
    """
    v = np.arange(height_px, dtype=float)
    return np.stack([fit.row_x(v, i) for i in (-1, 0, 1)], axis=1)


def predict_rows(rgb, *, segment_kwargs=None, **fit_kwargs) -> tuple[np.ndarray, RowFit]:
    """Rows of a real image in TMGEM's format, and the fit they come from
    (options as :func:`fit_image`).

    Returns
    -------
    rows_x : (H, 3) float ndarray
    fit : RowFit
    """
    fit, _ = fit_image(rgb, segment_kwargs=segment_kwargs, **fit_kwargs)
    return rows_from_fit(fit, rgb.shape[0]), fit


#: Methods of :func:`predict_files`: the self-calibrating fit of :mod:`rowlib.selfcal` (the default), and
#: the paper's three methods on a camera calibrated from each photograph's own rows (:mod:`rowlib.mount`).
METHODS = ("selfcal", "pattern", "single", "multiband")
#: The crop the paper's methods assume on CRBD. Its row spacing in metres is unknown, but CRDA scores
#: pixels, and the calibrated height scales with the spacing: the paper's maize serves (chosen before any
#: photograph was scored; its plant volume sets the width of the pattern method's templates).
NOMINAL_CROP = Crop.maize()
#: Field of view assumed for CRBD's camera (unknown; a compact camera's wide end is about the paper's):
#: the paper's, with an ideal lens.
NOMINAL_FOV_DEG = (45.0, 60.0)
_ALGORITHMS = {"pattern": PatternMatcher, "single": SingleHistogram, "multiband": MultiBandHistogram}


@dataclass(frozen=True)
class MethodPrediction:
    """What :func:`predict_with_method` found on one photograph.

    Attributes
    ----------
    rows_x : (H, 3) float ndarray
        The three central straight rows of the best template (TMGEM's format).
    measurement : Measurement
        The method's offset (metres, of :data:`NOMINAL_CROP`) and its own
        confidence (Eq. (2) for the pattern method, Eq. (1) for the
        histograms); the confidence is 0 when the calibration found no rows
        (the method then ran on a camera no row vouched for).
    mount : rowlib.mount.FrameMount
        The photograph's calibration (its status says whether it was refused).
    camera : Camera
        The camera the method ran on (looking along the rows, ideal lens).
    mask : (H, W) bool ndarray
        The plant mask the method read (turned along the rows when the
        calibration was used).
    algorithm : PatternMatcher, SingleHistogram or MultiBandHistogram
        The method as it ran (built on ``camera``), to read ``mask`` again.
    """

    rows_x: np.ndarray
    measurement: Measurement
    mount: object
    camera: Camera
    mask: np.ndarray
    algorithm: object

    @property
    def confidence(self) -> float:
        """The calibrated pipeline's confidence: the method's, times how well straight rows fit the photograph
        the camera was calibrated from, ``exp(-residual_px / FIT_TRUST_PX)`` (beyond the paper; chosen on the
        twin scenes, ``data/crbd/confidence_protocol.md``)."""
        return self.measurement.confidence * fit_trust(self.mount.residual_px, FIT_TRUST_PX)


#: The scale of the calibration's trust in :attr:`MethodPrediction.confidence`, pixels of the straight-row fit's
#: residual: chosen among 1, 2, 4 and 8 on the 500 twin scenes of ``make scenes`` by Spearman's rho with CRDA
#: (Pattern/All Lines; ``python -m rowlib.study.crbd confidence results/scenes``).
FIT_TRUST_PX = 2.0


def fit_trust(residual_px: float, r0_px: float) -> float:
    """exp(-residual_px / r0_px): how well straight rows fit the photograph the camera was calibrated from (0 for NaN)."""
    return float(np.exp(-residual_px / r0_px)) if np.isfinite(residual_px) else 0.0


def _template_rows(camera: Camera, crop: Crop, offset_m: float, R, height_px: int) -> np.ndarray:
    """The sowing lines ``X = offset + (k + 1/2) s`` of the aligned camera, back in the photograph, as
    the x of the three central rows on every image line (the row nearest the centre of the bottom line
    and its neighbours)."""
    v = np.arange(height_px, dtype=float)
    # ground distances from below the bottom line to near the horizon, evenly in the image
    y_m = camera.height_m / np.tan(np.radians(np.linspace(89.0, 0.3, 400)))
    s = crop.row_spacing_m
    xs = []
    for k in range(-8, 8):
        u, vv = camera.ground_to_image(np.full(y_m.size, offset_m + (k + 0.5) * s), y_m, distorted=False)
        if R is not None:
            u, vv = mount.from_aligned(u, vv, R, camera)
        ok = np.isfinite(u) & np.isfinite(vv)
        order = np.argsort(vv[ok])
        xs.append(np.interp(v, vv[ok][order], u[ok][order]))
    xs = np.array(xs)
    k0 = int(np.clip(np.argmin(np.abs(xs[:, -1] - (camera.width - 1) / 2)), 1, len(xs) - 2))
    return xs[k0 - 1:k0 + 2].T


def predict_with_method(rgb, method: str = "pattern", *, lines=None, crop: Crop = NOMINAL_CROP,
                        segment_kwargs=None, plant_size: str = "nominal") -> MethodPrediction:
    """One of the paper's methods on a photograph, with the camera calibrated from its own rows.

    The photograph is segmented by :func:`segment_crbd` (the real-image
    segmentation, chosen on the twin's scenes, as the self-calibrating method
    uses; the paper's Lab ellipse is tuned to the twin's tints), its mount
    fitted by :func:`rowlib.mount.fit_frame`, the mask turned to look along
    the rows (:func:`rowlib.mount.align_to_rows`: the paper's templates have
    no yaw or roll), and the method run on it; the best template's straight
    rows are taken back into the photograph. When the calibration refuses
    the photograph but still gives a possible geometry, that geometry is
    used; otherwise the paper's camera, ideal lens. A geometry the method
    itself cannot build on (a camera below the crop's plants, an image whose
    bottom sees no ground) is refused too (the mount's status says why) and
    the paper's camera is used. In every such case the confidence is 0.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
    method : {"pattern", "single", "multiband"}
    lines : int, optional
        Image lines of the pattern method (None: all, the default).
    crop : Crop
        The crop assumed (:data:`NOMINAL_CROP`).
    segment_kwargs : dict, optional
        Options of :func:`segment_crbd`.
    plant_size : {"nominal", "auto"}
        The pattern method's plant volume (:class:`~rowlib.pattern.PatternMatcher`):
        the crop's, or estimated from the photograph alone (each photograph is
        its own sequence of one frame).

    Returns
    -------
    MethodPrediction
    """
    check_choice(method, "method", tuple(_ALGORITHMS))
    if lines is not None and method != "pattern":
        raise ValueError(f"lines is for the pattern method, got lines={lines!r} with method={method!r}")
    _check_plant_size(plant_size, method)
    rgb = check_rgb(rgb)
    mask = segment_crbd(rgb, **(segment_kwargs or {}))
    optics = Camera(1.0, 45.0, NOMINAL_FOV_DEG, rgb.shape[:2])
    frame = mount.fit_frame(mask, optics, crop.row_spacing_m)
    (t_lo, t_hi), (h_lo, h_hi) = mount.TILT_RANGE_DEG, mount.HEIGHT_RANGE_M
    options = {"lines": lines, "plant_size": plant_size} if method == "pattern" else {}
    algorithm = None
    if frame.lines and t_lo <= frame.tilt_deg <= t_hi and h_lo <= frame.height_m <= h_hi:
        camera = Camera(frame.height_m, frame.tilt_deg, NOMINAL_FOV_DEG, rgb.shape[:2])
        try:
            algorithm = _ALGORITHMS[method](camera, crop, **options)
        except ValueError as exc:
            # a mount the calibration allows but the method cannot build on (a camera below the crop's
            # plants, an image whose bottom sees no ground): refused, as a geometry no row vouches for
            frame = replace(frame, status=f"impossible geometry: {exc}")
        else:
            mask, R = mount.align_to_rows(mask, frame, camera)
    if algorithm is None:
        camera, R = Camera.paper(distorted=False).resized(rgb.shape[:2]), None
        algorithm = _ALGORITHMS[method](camera, crop, **options)
    m = algorithm.measure(mask)
    if frame.status != "used":
        m = Measurement(m.offset_m, 0.0)
    return MethodPrediction(_template_rows(camera, crop, m.offset_m, R, rgb.shape[0]), m, frame, camera, mask,
                            algorithm)


def _check_plant_size(plant_size, method: str) -> None:
    """``plant_size`` is one of :data:`rowlib.pattern.PLANT_SIZES`, and other than nominal only for the pattern method."""
    check_choice(plant_size, "plant_size", PLANT_SIZES)
    if plant_size != "nominal" and method != "pattern":
        raise ValueError(f"plant_size is for the pattern method, got plant_size={plant_size!r} with method={method!r}")


@dataclass(frozen=True)
class PredictReport:
    """What :func:`predict_files` did.

    Parameters
    ----------
    fits : dict of int to RowFit
        The fit of every image whose result was written, by image number.
    problems : tuple of str
        One message per image that got no result, naming the file and why.
    removed : tuple of Path
        Result files deleted: earlier results of the images that failed, and
        with ``overwrite=True`` the results of images not in the input.
    stopped : bool
        A Ctrl-C or SIGTERM came while the results moved into place: it
        waited, and they are complete.
    """

    fits: dict
    problems: tuple = ()
    removed: tuple = ()
    stopped: bool = False


#: The file of the paper's methods' confidences beside their results: ``crop_row_NNN.txt<TAB>confidence<TAB>mount``.
CONFIDENCE_NAME = "confidence.tsv"
#: The folder in ``out_dir`` where :func:`predict_files` writes a run's results until every image is done.
STAGING_NAME = ".rowlib-partial"


def predict_files(images_dir, out_dir, *, overwrite: bool = False, progress=None, method: str = "selfcal",
                  lines=None, plant_size: str = "nominal", **fit_kwargs) -> PredictReport:
    """Predict every image of a folder; write ``out_dir/crop_row_NNN.txt``.

    The results are written to the folder :data:`STAGING_NAME` in
    ``out_dir`` as they are computed and moved into place when every image
    is done, so a stopped run leaves the earlier results as they were, never
    a mix of two runs. An image that cannot be used (unreadable, not an
    image, no colour, not CRBD's 320x240) gets no result and does not stop the
    others; its earlier result in ``out_dir``, if any, is deleted, so that
    no stale result of it is ever scored.

    ``out_dir`` must hold nothing but results of the input's images (a
    re-run into the same folder is fine): any other file would be scored
    with this run's results. Unless ``overwrite`` is set such a folder is
    refused before any work; with ``overwrite`` the ``crop_row_NNN.txt``
    results of other images are deleted after the run (:func:`_stale_results`:
    the only files of the kind this function writes), and every other file
    (a ``.tmg`` of TMGEM, notes) is left alone.

    Parameters
    ----------
    images_dir : str or Path
        Folder of ``crop_row_NNN.JPG`` images.
    out_dir : str or Path
        Output folder (created if missing).
    overwrite : bool
        Allow an ``out_dir`` that holds other files (see above).
    progress : callable, optional
        Called as ``progress(number, fit)`` after each image.
    method : {"selfcal", "pattern", "single", "multiband"}
        :data:`METHODS`: the self-calibrating fit (the default), or one of the
        paper's methods on a camera calibrated from each photograph
        (:func:`predict_with_method`); these also write
        ``out_dir/confidence.tsv`` (:data:`CONFIDENCE_NAME`: each result's
        name, the calibrated pipeline's confidence
        (:attr:`MethodPrediction.confidence`) and the calibration's status),
        which a self-calibrating run into the same folder deletes.
    lines : int, optional
        Image lines of the pattern method (None: all).
    plant_size : {"nominal", "auto"}
        The pattern method's plant volume (:func:`predict_with_method`).
    **fit_kwargs
        Options of :func:`rowlib.selfcal.fit_rows` (method ``"selfcal"`` only).

    Returns
    -------
    report : PredictReport
        With ``method != "selfcal"``, ``fits`` holds :class:`MethodPrediction`.

    Raises
    ------
    CrbdError
        If ``images_dir`` is missing or holds no image, ``out_dir`` is not a
        folder, or (without ``overwrite``) it holds other files.
    """
    check_choice(method, "method", METHODS)
    if method != "selfcal" and fit_kwargs:
        raise ValueError(f"options of fit_rows ({', '.join(sorted(fit_kwargs))}) are for method='selfcal', "
                         f"got method={method!r}")
    if lines is not None and method != "pattern":
        raise ValueError(f"lines is for the pattern method, got lines={lines!r} with method={method!r}")
    _check_plant_size(plant_size, method)
    images = list_images(images_dir)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise CrbdError(f"out_dir must be a folder, got out_dir={str(out_dir)!r} (a file)")
    ours = {result_name(n) for n in images} | {CONFIDENCE_NAME, STAGING_NAME}
    others = sorted(p for p in out_dir.iterdir() if p.name not in ours) if out_dir.is_dir() else []
    if others and not overwrite:
        shown = ", ".join(p.name for p in others[:8]) + (", ..." if len(others) > 8 else "")
        raise CrbdError(
            f"out_dir={str(out_dir)!r} already holds {len(others)} files that are not results of the "
            f"{len(images)} images of images_dir={str(images_dir)!r} ({shown}); they would be scored with this "
            "run's results: choose an empty folder, or pass --overwrite (overwrite=True) to delete the other "
            "crop_row_NNN.txt results after the run (other files are kept)"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        writable_folder(out_dir, "out_dir", out_dir)
    except ValueError as exc:
        raise CrbdError(str(exc)) from None
    # the run's results wait in a staging folder and replace the folder's only when every image is done:
    # a stopped run (Ctrl-C, SIGTERM) leaves the earlier results whole, never a mix of two runs
    staging = out_dir / STAGING_NAME
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        fits, unusable = _predict_into(staging, images, method, lines, plant_size, progress, fit_kwargs)
        with signals_held() as held:    # every image done: the folder changes whole, a Ctrl-C waits for it
            removed = _commit_results(out_dir, staging, fits, unusable, method, _stale_results(others) if overwrite
                                      else [])
            shutil.rmtree(staging, ignore_errors=True)      # still held: the run is whole once this returns
    finally:
        shutil.rmtree(staging, ignore_errors=True)          # a stopped or failed run's, gone too
    problems = [msg + (f"; deleted its earlier result {str(out_dir / result_name(n))!r}"
                       if out_dir / result_name(n) in removed else "") for n, msg in unusable.items()]
    return PredictReport(fits=fits, problems=tuple(problems), removed=tuple(removed), stopped=bool(held))


def _commit_results(out_dir: Path, staging: Path, fits, unusable, method, stale) -> list[Path]:
    """Move the staged results in; delete the unusable images' earlier ones and ``stale``; the files deleted."""
    removed = []
    for n in fits:
        os.replace(staging / result_name(n), out_dir / result_name(n))
    for n in unusable:
        out = out_dir / result_name(n)
        if out.is_file() or out.is_symlink():
            out.unlink()
            removed.append(out)
    conf_path = out_dir / CONFIDENCE_NAME
    if method != "selfcal":
        text = "".join(f"{result_name(n)}\t{f.confidence:.6f}\t{f.mount.status}\n" for n, f in fits.items())
        atomic_write(conf_path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    elif conf_path.is_file():
        conf_path.unlink()
        removed.append(conf_path)
    for p in stale:
        p.unlink()
        removed.append(p)
    return removed


def _predict_into(folder: Path, images, method, lines, plant_size, progress, fit_kwargs):
    """Predict each image into ``folder``: the fits by number, and the reason of each image that cannot be used."""
    fits, unusable = {}, {}
    h, w = IMAGE_SIZE
    for n, path in images.items():
        try:
            rgb = read_image(path)
            if rgb.shape[:2] != IMAGE_SIZE:
                raise CrbdError(f"image path={str(path)!r} is {rgb.shape[1]}x{rgb.shape[0]} px; CRBD's images "
                                f"and its result format are {w}x{h} (W x H)")
        except CrbdError as exc:
            unusable[n] = str(exc)
            continue
        if method == "selfcal":
            rows_x, fit = _package().predict_rows(rgb, **fit_kwargs)
        else:
            fit = _package().predict_with_method(rgb, method, lines=lines, plant_size=plant_size)
            rows_x = fit.rows_x
        write_rows(folder / result_name(n), rows_x)
        fits[n] = fit
        if progress is not None:
            progress(n, fit)
    return fits, unusable


def _stale_results(paths) -> list[Path]:
    """The files of ``paths`` that ``predict --overwrite`` deletes: results named as it writes them,
    ``crop_row_NNN.txt`` (a regular file or a link), never a ``.tmg`` or anything else."""
    return [p for p in paths if re.fullmatch(r"crop_row_\d+\.txt", p.name) and not p.is_dir()]


def predict_folder(images_dir, out_dir, *, overwrite: bool = False, progress=None, **fit_kwargs) -> dict[int, RowFit]:
    """:func:`predict_files`, raising when some image got no result.

    Returns
    -------
    fits : dict of int to RowFit

    Raises
    ------
    CrbdError
        As :func:`predict_files`, and (after the other images are done) if
        some image could not be used; the message names each one.
    """
    report = predict_files(images_dir, out_dir, overwrite=overwrite, progress=progress, **fit_kwargs)
    if report.problems:
        raise CrbdError(
            f"{len(report.problems)} of {len(report.problems) + len(report.fits)} images got no result "
            f"({len(report.fits)} results written to {str(out_dir)!r}):\n  " + "\n  ".join(report.problems)
        )
    return report.fits


def plant_fraction(rgb) -> float:
    """Fraction of the image that excess green with Otsu's threshold calls
    vegetation: a crop-independent proxy for the growth stage (seedlings
    against canopy), used to group results when no crop labels are given."""
    return float(segment_index(excess_green(rgb)).mean())


def evaluate(crbd_dir=None, *, progress=None, segment_kwargs=None, repeats: int = 3, **fit_kwargs):
    """Run the method on every image of a CRBD folder and score it.

    Parameters
    ----------
    crbd_dir : str or Path, optional
        Folder with ``Images/``, ``GT/`` and optionally ``TMGEM/`` and
        ``classification.tsv`` (default :data:`DEFAULT_CRBD_DIR`).
    progress : callable, optional
        Called as ``progress(number)`` after each image.
    segment_kwargs : dict, optional
        Options of :func:`segment_crbd`.
    repeats : int
        Times each image is segmented and fitted (the same result each time):
        ``time_ms`` is the fastest, as :mod:`timeit` advises, since on a shared
        machine the slower runs measure the other work running meanwhile.
    **fit_kwargs
        Options of :func:`rowlib.selfcal.fit_rows`.

    Returns
    -------
    table : pandas.DataFrame
        One row per image, indexed by image number: ``crda``, ``crda_tmgem``
        (NaN without TMGEM results), ``confidence``, ``curved`` (bool; NaN
        when unclassified), ``plant_fraction``, ``time_ms`` (segmentation
        plus fit, ``time.perf_counter``, the fastest of ``repeats`` runs; the
        first image is fitted once untimed before, so that no image pays the
        one-off set-up of a process, as a controller pays it once before its
        first frame), and the fit's vanishing point ``vp_x_px``, ``vp_v_px``
        and bottom-line spacing ``spacing_bottom_px``.
    """
    import time

    import pandas as pd

    repeats = check_int(repeats, "repeats", 1)
    root = _package().resolve_crbd_dir(crbd_dir)
    images = list_images(root / "Images")
    cls_path = root / "classification.tsv"
    cls = read_classification(cls_path) if cls_path.is_file() else {}
    rows = []
    if images:  # warm-up, untimed: the grids and templates cached per image size, the first calls' imports
        fit_image(read_image(next(iter(images.values()))), segment_kwargs=segment_kwargs, **fit_kwargs)
    for n, path in images.items():
        rgb = read_image(path)
        dt = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            fit, _ = fit_image(rgb, segment_kwargs=segment_kwargs, **fit_kwargs)
            dt = min(dt, time.perf_counter() - t0)
        gt = read_ground_truth(ground_truth_path(root / "GT", n), height_px=rgb.shape[0])
        tmg = root / "TMGEM" / f"crop_row_{n:03d}.tmg"
        xv, vv = fit.vanishing_point
        rows.append(
            dict(
                image=n,
                crda=crda(rows_from_fit(fit, rgb.shape[0]), gt),
                crda_tmgem=crda(read_rows(tmg, height_px=rgb.shape[0]), gt) if tmg.is_file() else np.nan,
                confidence=fit.confidence,
                curved=(cls[n] == 2) if n in cls else np.nan,
                plant_fraction=plant_fraction(rgb),
                time_ms=1000 * dt,
                vp_x_px=xv,
                vp_v_px=vv,
                spacing_bottom_px=float(fit.spacing(rgb.shape[0] - 1)),
            )
        )
        if progress is not None:
            progress(n)
    return pd.DataFrame(rows).set_index("image")


def anomaly_confidences(crbd_dir=None, *, rotations_deg=(20, 30, 40), crossings_deg=(30, 60, 90), **fit_kwargs):
    """Confidence on section 3.5's anomalous cases made from real images.

    For every image: the original, the image rotated by each angle of
    ``rotations_deg`` (alternately clockwise and counter-clockwise, so both
    directions are covered) and the crossed sowing of each angle of
    ``crossings_deg`` (:func:`crossed_sowing`).

    Returns
    -------
    table : pandas.DataFrame
        Columns ``image``, ``case`` ('original', 'rotated', 'crossed'),
        ``angle_deg`` and ``confidence``.
    """
    import pandas as pd

    root = _package().resolve_crbd_dir(crbd_dir)
    rows = []
    for k, (n, path) in enumerate(list_images(root / "Images").items()):
        rgb = read_image(path)
        sign = 1 if k % 2 == 0 else -1
        cases = [("original", 0.0, rgb)]
        cases += [("rotated", sign * a, rotate_image(rgb, sign * a)) for a in rotations_deg]
        cases += [("crossed", sign * a, crossed_sowing(rgb, sign * a)) for a in crossings_deg]
        for case, angle, img in cases:
            fit, _ = fit_image(img, **fit_kwargs)
            rows.append(dict(image=n, case=case, angle_deg=float(angle), confidence=fit.confidence))
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------
# Helpers for the notebook: the benchmark's histogram, section 3.5's anomalies
# ---------------------------------------------------------------------------
def rotate_image(rgb, angle_deg: float) -> np.ndarray:
    """The image rotated by ``angle_deg`` (counter-clockwise) about its centre.

    Section 3.5's first anomaly (rows at an angle to the travel direction).
    The corners that the rotation brings in are filled by mirroring the image,
    so that no black (non-plant) wedge gives the rows away.
    """
    check_rgb(rgb)
    h, w = rgb.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2 - 0.5, h / 2 - 0.5), float(angle_deg), 1.0)
    return cv2.warpAffine(rgb, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)


def crossed_sowing(rgb, angle_deg: float, *, weight: float = 0.5) -> np.ndarray:
    """Section 3.5's crossed sowing: the image blended with a rotated copy.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
    angle_deg : float
        Rotation of the second sowing (:func:`rotate_image`).
    weight : float
        Weight of the rotated copy in the blend of the soil, in [0, 1].

    Returns
    -------
    crossed : (H, W, 3) uint8 ndarray
        ``(1 - weight) * rgb + weight * rotated``, except that the plants of
        both sowings (excess green above Otsu's threshold in either image)
        keep their own colour, so that neither sowing fades out of the mask.
    """
    check_rgb(rgb)
    weight = check_fraction(weight, "weight")
    rot = rotate_image(rgb, angle_deg)
    out = cv2.addWeighted(rgb, 1.0 - weight, rot, weight, 0.0)
    green_a = segment_index(excess_green(rgb))
    green_b = segment_index(excess_green(rot)) & ~green_a
    out[green_a] = rgb[green_a]
    out[green_b] = rot[green_b]
    return out


