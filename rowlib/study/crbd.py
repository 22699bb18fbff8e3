"""Real field images: the Crop Row Benchmark Dataset (CRBD) and its score, CRDA.

The paper validates the pattern method on real images by eye only (section 3.5,
Fig. 31). CRBD (Vidovic, Cupec and Hocenski 2016) is a public benchmark of 281
real 320x240 field images with hand-made ground truth and an official score,
the crop row detection accuracy (CRDA). This module reads the benchmark's
files, implements CRDA exactly as the benchmark defines it, runs the
self-calibrating pattern search of :mod:`rowlib.selfcal` on its images and
offers a command line::

    python -m rowlib.study.crbd predict IMAGES_DIR OUT_DIR
    python -m rowlib.study.crbd score PRED_DIR GT_DIR

The project never bundles CRBD: every function takes the folder as an argument
(default :data:`DEFAULT_CRBD_DIR`, ``../shared/crbd-train`` next to the repo).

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

import argparse
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .._validate import check_fraction, check_positive, check_rgb
from .._io import atomic_write
from ..segmentation import excess_green, segment_index
from ..selfcal import RowFit, fit_rows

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
    "row_phase",
    "read_rows",
    "write_rows",
    "read_classification",
    "crda",
    "segment_crbd",
    "predict_rows",
    "fit_image",
    "rows_from_fit",
    "predict_folder",
    "score_folder",
    "resolve_crbd_dir",
    "plant_fraction",
    "evaluate",
    "anomaly_confidences",
    "cumulative_histogram",
    "rotate_image",
    "crossed_sowing",
    "main",
]

#: The repository root (the folder holding ``rowlib/``); paths are relative to it.
REPO_ROOT = Path(__file__).resolve().parents[2]

#: Where the CRBD tuning split lives by default: ``../shared/crbd-train`` next to the repo.
DEFAULT_CRBD_DIR = REPO_ROOT.parent / "shared" / "crbd-train"

#: CRBD image size (H, W) in pixels.
IMAGE_SIZE = (240, 320)

_NAME_RE = re.compile(r"^crop_row_(\d+)\.(jpg|jpeg|png|crp|tmg|txt)$", re.IGNORECASE)


class CrbdError(ValueError):
    """A CRBD file or folder that cannot be used (unreadable, missing, malformed)."""


@dataclass(frozen=True)
class GroundTruth:
    """CRBD ground truth of one image.

    Parameters
    ----------
    v0 : int
        First image row with ground truth (rows above had no visible crop).
    c_px : (H - v0,) float ndarray
        x of the central crop row relative to the image centre, per image row.
    d_px : (H - v0,) float ndarray
        Distance in pixels between adjacent crop rows, per image row.
    width_px : int
        Image width; the centre is ``width_px / 2`` (160 in CRBD).
    """

    v0: int
    c_px: np.ndarray
    d_px: np.ndarray
    width_px: int = IMAGE_SIZE[1]

    @property
    def v(self) -> np.ndarray:
        """Image rows ``v0 .. H-1`` covered by the ground truth."""
        return np.arange(self.v0, self.v0 + len(self.c_px))

    def row_x(self, i) -> np.ndarray:
        """x of ground-truth row ``i`` (0 = central) on each image row ``v0 .. H-1``."""
        return self.width_px / 2 + self.c_px + np.asarray(i, float) * self.d_px


def image_number(path) -> int:
    """The benchmark's image number NNN of ``crop_row_NNN.ext``.

    Examples
    --------
    >>> image_number("Images/crop_row_010.jpg")
    10
    """
    m = _NAME_RE.match(Path(path).name)
    if m is None:
        raise CrbdError(f"not a CRBD file name (crop_row_NNN.ext): path={str(path)!r}")
    return int(m.group(1))


def _check_dir(path, name: str) -> Path:
    path = Path(path)
    if not path.is_dir():
        raise CrbdError(f"{name} must be an existing folder, got {name}={str(path)!r}")
    return path


def list_images(images_dir) -> dict[int, Path]:
    """CRBD images of a folder, by image number.

    File names mix ``.JPG`` and ``.jpg``; both (and ``.jpeg``, ``.png``) count.

    Parameters
    ----------
    images_dir : str or Path
        Folder with ``crop_row_NNN.JPG`` files.

    Returns
    -------
    images : dict of int to Path
        Sorted by image number.

    Raises
    ------
    CrbdError
        If the folder does not exist or holds no CRBD image.
    """
    images_dir = _check_dir(images_dir, "images_dir")
    found = {}
    for p in images_dir.iterdir():
        m = _NAME_RE.match(p.name)
        if m and m.group(2).lower() in ("jpg", "jpeg", "png") and p.is_file():
            n = int(m.group(1))
            if n in found:
                raise CrbdError(f"two images with number {n} in images_dir={str(images_dir)!r}")
            found[n] = p
    if not found:
        raise CrbdError(f"no CRBD image (crop_row_NNN.JPG) in images_dir={str(images_dir)!r}")
    return dict(sorted(found.items()))


def read_image(path) -> np.ndarray:
    """Read an image as an ``(H, W, 3)`` uint8 RGB array (not BGR).

    Raises
    ------
    CrbdError
        If the file cannot be read or decoded.
    """
    path = Path(path)
    buf = np.fromfile(path, np.uint8) if path.is_file() else None
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf is not None and buf.size else None
    if bgr is None:
        raise CrbdError(f"cannot read image path={str(path)!r} (missing or not an image)")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def ground_truth_path(gt_dir, number: int) -> Path:
    """The ground-truth file ``crop_row_NNN.crp`` of image ``number`` in ``gt_dir``.

    >>> ground_truth_path("GT", 7).as_posix()
    'GT/crop_row_007.crp'
    """
    return Path(gt_dir) / f"crop_row_{int(number):03d}.crp"


def read_ground_truth(path, *, height_px: int = IMAGE_SIZE[0]) -> GroundTruth:
    """Parse a CRBD ground-truth file ``crop_row_NNN.crp``.

    Parameters
    ----------
    path : str or Path
        The ``.crp`` file: one line ``c_v<TAB>d_v`` per image row v = v0 .. H-1.
    height_px : int
        Image height H (240 in CRBD); v0 = H - number of lines.

    Returns
    -------
    gt : GroundTruth

    Raises
    ------
    CrbdError
        If the file is missing, empty, has more than H lines, a line without
        two numbers, or a non-positive row spacing.
    """
    path = Path(path)
    if not path.is_file():
        raise CrbdError(f"missing ground truth path={str(path)!r}")
    rows = []
    for k, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        try:
            if len(parts) != 2:
                raise ValueError
            rows.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise CrbdError(f"{path}: line {k} must hold two numbers 'c_v d_v', got {line!r}") from None
    if not rows or len(rows) > height_px:
        raise CrbdError(f"{path}: expected 1..{height_px} lines, got {len(rows)}")
    a = np.array(rows)
    if not np.isfinite(a).all() or (a[:, 1] <= 0).any():
        raise CrbdError(f"{path}: c_v must be finite and d_v > 0 on every line")
    return GroundTruth(v0=height_px - len(a), c_px=a[:, 0].copy(), d_px=a[:, 1].copy())


def row_phase(gt: GroundTruth, height_px: int = IMAGE_SIZE[0]) -> np.ndarray:
    """Where each pixel lies across the ground-truth rows, in row spacings.

    On image row v, ``(x - x_v) / d_v`` taken modulo 1 into [-0.5, 0.5), with
    x_v the central ground-truth row and d_v the spacing there: 0 on a crop
    row, -0.5 midway between two. NaN on the rows above ``gt.v0``.

    Examples
    --------
    >>> gt = GroundTruth(v0=1, c_px=np.array([0.0]), d_px=np.array([80.0]))
    >>> ph = row_phase(gt, height_px=2)
    >>> bool(np.isnan(ph[0]).all()), float(ph[1, 160]), float(ph[1, 200]), float(ph[1, 240])
    (True, 0.0, -0.5, 0.0)
    """
    height_px = int(height_px)
    if gt.v0 < 0 or gt.v0 + len(gt.c_px) != height_px:
        raise ValueError(f"ground truth covers image rows {gt.v0}..{gt.v0 + len(gt.c_px) - 1}, "
                         f"not the end of an image of height_px={height_px}")
    x = np.arange(gt.width_px, dtype=float)
    phase = np.full((height_px, gt.width_px), np.nan)
    rel = (x[None, :] - gt.row_x(0)[:, None]) / gt.d_px[:, None]
    phase[gt.v0:] = np.mod(rel + 0.5, 1.0) - 0.5
    return phase


def read_rows(path, *, height_px: int = IMAGE_SIZE[0]) -> np.ndarray:
    """Read a result file (TMGEM ``.tmg`` or a prediction ``.txt``).

    Returns
    -------
    rows_x : (H, 3) float ndarray
        x of the three central rows, left to right, for v = 0 .. H-1.

    Raises
    ------
    CrbdError
        If the file is missing or not H lines of three numbers.
    """
    path = Path(path)
    if not path.is_file():
        raise CrbdError(f"missing result file path={str(path)!r}")
    try:
        rows = [[float(x) for x in line.split()] for line in path.read_text().splitlines() if line.strip()]
        a = np.array(rows, float)
    except ValueError:
        raise CrbdError(f"{path}: every line must hold three numbers") from None
    if a.shape != (height_px, 3):
        raise CrbdError(f"{path}: expected {height_px} lines of 3 numbers, got shape {a.shape}")
    return a


def write_rows(path, rows_x) -> None:
    """Write ``rows_x`` ((H, 3) x coordinates) in TMGEM's format, atomically.

    The text goes to a temporary file in the same folder that then replaces
    ``path`` (``os.replace``), so a crash never leaves a half-written result.
    """
    rows_x = np.asarray(rows_x, float)
    if rows_x.ndim != 2 or rows_x.shape[1] != 3:
        raise ValueError(f"rows_x must have shape (H, 3), got shape {rows_x.shape}")
    if not np.isfinite(rows_x).all():
        raise ValueError("rows_x must be finite everywhere")
    path = Path(path)
    text = "".join("\t".join(f"{x:.6f}" for x in r) + "\t\n" for r in rows_x)
    atomic_write(path, lambda tmp: tmp.write_text(text))


def read_classification(path) -> dict[int, int]:
    """Read ``classification.tsv``: image number -> 1 (straight) or 2 (curved)."""
    path = Path(path)
    if not path.is_file():
        raise CrbdError(f"missing classification file path={str(path)!r}")
    out = {}
    for line in path.read_text().splitlines():
        parts = line.split()
        if len(parts) == 2:
            out[image_number(parts[0])] = int(parts[1])
    return out


def crda(rows_x, gt: GroundTruth, *, sigma: float = 0.1, max_shift: int = 3) -> float:
    """Crop row detection accuracy of one image, exactly as CRBD defines it.

    .. math::

        s(u, u^*, d^*) = \\max(0, 1 - ((u - u^*) / (\\sigma d^*))^2)

        CRDA = \\max_{k=-K..K} \\frac{1}{3 (H - v_0)}
               \\sum_{v=v_0}^{H-1} \\sum_{j=0}^{2} s(u_{v,j}, u^*_{v,k+j-1}, d^*_v)

    with :math:`u^*_{v,i} = 160 + c_v + i d_v`.

    Parameters
    ----------
    rows_x : (H, 3) float ndarray
        x of the three adjacent detected rows, left to right, for v = 0 .. H-1.
    gt : GroundTruth
        The image's ground truth (rows v0 .. H-1).
    sigma : float
        Tolerance as a fraction of the row spacing (0.1 in the benchmark).
    max_shift : int
        K: the three rows may match any three adjacent ground-truth rows
        k-1, k, k+1 with |k| <= K (3 in the benchmark: nine rows).

    Returns
    -------
    crda : float
        In [0, 1].

    Examples
    --------
    >>> gt = GroundTruth(v0=238, c_px=np.zeros(2), d_px=np.full(2, 50.0))
    >>> perfect = np.tile([110.0, 160.0, 210.0], (240, 1))
    >>> crda(perfect, gt), crda(perfect + 50.0, gt), crda(perfect + 5.0, gt)
    (1.0, 1.0, 0.0)
    """
    rows_x = np.asarray(rows_x, float)
    h = gt.v0 + len(gt.c_px)
    if rows_x.shape != (h, 3):
        raise ValueError(f"rows_x must have shape {(h, 3)} (one row per image row), got {rows_x.shape}")
    sigma = check_positive(sigma, "sigma")
    if int(max_shift) != max_shift or max_shift < 0:
        raise ValueError(f"max_shift must be an integer >= 0, got {max_shift=}")
    u = rows_x[gt.v0:][:, None, :]  # (n, 1, 3)
    k = np.arange(-int(max_shift), int(max_shift) + 1)[:, None] + np.arange(3)[None, :] - 1  # (K, 3)
    ustar = gt.width_px / 2 + gt.c_px[:, None, None] + k[None] * gt.d_px[:, None, None]
    s = np.maximum(0.0, 1.0 - ((u - ustar) / (sigma * gt.d_px[:, None, None])) ** 2)
    return float(s.mean(axis=(0, 2)).max())


# ---------------------------------------------------------------------------
# The method on real images
# ---------------------------------------------------------------------------


def segment_crbd(rgb, *, window_fraction: float = 0.19, excess: float = 0.03, median_px: int = 3) -> np.ndarray:
    """Vegetation mask of a real field image: excess green above its local mean.

    A pixel is plant when its excess green ExG = 2g - r - b exceeds the mean
    ExG of a horizontal window around it by ``excess``. Against a single
    global threshold (Otsu's), the local one keeps faint seedlings on a sunny
    soil when a patch of bright grass at the horizon would otherwise take the
    threshold, and it drops uniform green (a meadow beyond the field) that
    carries no row information. A median filter then removes isolated pixels
    (the paper's filtering before the lines are analysed, section 2.3.4).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
        RGB image.
    window_fraction : float
        Width of the horizontal averaging window as a fraction of W (about
        61 px on CRBD's 320 px: wider than a row, narrower than the field).
    excess : float
        Margin above the local mean, in ExG units (chromatic coordinates).
    median_px : int
        Aperture of the median filter (odd, or 0/1 for none).

    Returns
    -------
    mask : (H, W) bool ndarray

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
    exg = excess_green(rgb)
    win = max(3, int(round(window_fraction * rgb.shape[1])) | 1)
    local = cv2.blur(exg, (win, 1), borderType=cv2.BORDER_REFLECT)
    mask = (exg - local) > excess
    if median_px >= 3:
        mask = cv2.medianBlur(mask.astype(np.uint8), median_px).astype(bool)
    return mask


def fit_image(rgb, **fit_kwargs) -> tuple[RowFit, np.ndarray]:
    """Segment a real image and fit its rows with :func:`rowlib.selfcal.fit_rows`.

    Returns
    -------
    fit : RowFit
    mask : (H, W) bool ndarray
        The vegetation mask that was fitted.
    """
    mask = segment_crbd(rgb)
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


def predict_rows(rgb, **fit_kwargs) -> tuple[np.ndarray, RowFit]:
    """Rows of a real image in TMGEM's format, and the fit they come from.

    Returns
    -------
    rows_x : (H, 3) float ndarray
    fit : RowFit
    """
    fit, _ = fit_image(rgb, **fit_kwargs)
    return rows_from_fit(fit, rgb.shape[0]), fit


def predict_folder(images_dir, out_dir, *, progress=None, **fit_kwargs) -> dict[int, RowFit]:
    """Predict every image of a folder; write ``out_dir/crop_row_NNN.txt``.

    Each result is written atomically (temporary file, then ``os.replace``) as
    soon as it is computed. An unreadable image does not stop the others; it
    is reported at the end, when the readable images' results are written.

    Parameters
    ----------
    images_dir : str or Path
        Folder of ``crop_row_NNN.JPG`` images.
    out_dir : str or Path
        Output folder (created if missing).
    progress : callable, optional
        Called as ``progress(number, fit)`` after each image.
    **fit_kwargs
        Options of :func:`rowlib.selfcal.fit_rows`.

    Returns
    -------
    fits : dict of int to RowFit

    Raises
    ------
    CrbdError
        If the folder is missing or empty, or (after the other images are
        done) if some image could not be read; the message names them.
    """
    images = list_images(images_dir)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fits, errors = {}, []
    for n, path in images.items():
        try:
            rgb = read_image(path)
        except CrbdError as exc:
            errors.append(str(exc))
            continue
        rows_x, fit = predict_rows(rgb, **fit_kwargs)
        write_rows(out_dir / f"crop_row_{n:03d}.txt", rows_x)
        fits[n] = fit
        if progress is not None:
            progress(n, fit)
    if errors:
        raise CrbdError(
            f"{len(errors)} of {len(images)} images could not be read "
            f"({len(fits)} results written to {str(out_dir)!r}):\n  " + "\n  ".join(errors)
        )
    return fits


def score_folder(pred_dir, gt_dir, *, sigma: float = 0.1, suffixes=(".txt", ".tmg")) -> dict[int, float]:
    """CRDA of every prediction in a folder against the ground truth.

    Parameters
    ----------
    pred_dir : str or Path
        Folder of ``crop_row_NNN.txt`` (or ``.tmg``) results.
    gt_dir : str or Path
        Folder of ``crop_row_NNN.crp`` ground-truth files.

    Returns
    -------
    scores : dict of int to float
        CRDA by image number, sorted.

    Raises
    ------
    CrbdError
        If a folder is missing, holds no result, or a result has no ground truth.
    """
    pred_dir = _check_dir(pred_dir, "pred_dir")
    gt_dir = _check_dir(gt_dir, "gt_dir")
    preds = {}
    for p in pred_dir.iterdir():
        m = _NAME_RE.match(p.name)
        if m and p.suffix.lower() in suffixes:
            preds[int(m.group(1))] = p
    if not preds:
        raise CrbdError(f"no result file (crop_row_NNN.txt) in pred_dir={str(pred_dir)!r}")
    scores = {}
    for n in sorted(preds):
        gt_path = ground_truth_path(gt_dir, n)
        if not gt_path.is_file():
            raise CrbdError(f"missing ground truth for image {n}: {str(gt_path)!r}")
        scores[n] = crda(read_rows(preds[n]), read_ground_truth(gt_path), sigma=sigma)
    return scores


def resolve_crbd_dir(crbd_dir=None) -> Path:
    """The CRBD folder: ``crbd_dir`` if given (relative paths from the repo
    root), else :data:`DEFAULT_CRBD_DIR`.

    Raises
    ------
    CrbdError
        If the folder has no ``Images`` subfolder.
    """
    path = DEFAULT_CRBD_DIR if crbd_dir in (None, "") else Path(crbd_dir)
    if not path.is_absolute():
        path = REPO_ROOT / path
    if not (path / "Images").is_dir():
        raise CrbdError(f"crbd_dir must hold an Images/ folder (the CRBD split), got crbd_dir={str(path)!r}")
    return path


def plant_fraction(rgb) -> float:
    """Fraction of the image that excess green with Otsu's threshold calls
    vegetation: a crop-independent proxy for the growth stage (seedlings
    against canopy), used to group results when no crop labels are given."""
    return float(segment_index(excess_green(rgb)).mean())


def evaluate(crbd_dir=None, *, progress=None, **fit_kwargs):
    """Run the method on every image of a CRBD folder and score it.

    Parameters
    ----------
    crbd_dir : str or Path, optional
        Folder with ``Images/``, ``GT/`` and optionally ``TMGEM/`` and
        ``classification.tsv`` (default :data:`DEFAULT_CRBD_DIR`).
    progress : callable, optional
        Called as ``progress(number)`` after each image.
    **fit_kwargs
        Options of :func:`rowlib.selfcal.fit_rows`.

    Returns
    -------
    table : pandas.DataFrame
        One row per image, indexed by image number: ``crda``, ``crda_tmgem``
        (NaN without TMGEM results), ``confidence``, ``curved`` (bool; NaN
        when unclassified), ``plant_fraction``, ``time_ms`` (segmentation
        plus fit, ``time.perf_counter``), and the fit's vanishing point
        ``vp_x_px``, ``vp_v_px`` and bottom-line spacing ``spacing_bottom_px``.
    """
    import time

    import pandas as pd

    root = resolve_crbd_dir(crbd_dir)
    images = list_images(root / "Images")
    cls_path = root / "classification.tsv"
    cls = read_classification(cls_path) if cls_path.is_file() else {}
    rows = []
    for n, path in images.items():
        rgb = read_image(path)
        t0 = time.perf_counter()
        fit, _ = fit_image(rgb, **fit_kwargs)
        dt = time.perf_counter() - t0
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

    root = resolve_crbd_dir(crbd_dir)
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


def cumulative_histogram(scores, *, n_bins: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """The benchmark's normalised cumulative CRDA histogram.

    For each CRDA level x in [0, 1], the fraction of images whose CRDA is at
    least x (1 at x = 0, falling to the fraction of perfect images at x = 1):
    a curve further up and right is a better method.

    Returns
    -------
    levels : (n_bins + 1,) float ndarray
    fraction : (n_bins + 1,) float ndarray

    Examples
    --------
    >>> lv, fr = cumulative_histogram([0.2, 0.8], n_bins=2)
    >>> lv.tolist(), fr.tolist()
    ([0.0, 0.5, 1.0], [1.0, 0.5, 0.0])
    """
    scores = np.asarray(scores, float).ravel()
    if scores.size == 0:
        raise ValueError("scores must not be empty")
    levels = np.linspace(0.0, 1.0, int(n_bins) + 1)
    fraction = (scores[None, :] >= levels[:, None] - 1e-12).mean(axis=1)
    return levels, fraction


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


# ---------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------


def _cmd_predict(args) -> int:
    import time

    t0 = time.perf_counter()
    fits = predict_folder(args.images_dir, args.out_dir)
    dt = time.perf_counter() - t0
    print(f"wrote {len(fits)} results to {args.out_dir} ({1000 * dt / len(fits):.1f} ms per image incl. I/O)")
    return 0


def _cmd_score(args) -> int:
    scores = score_folder(args.pred_dir, args.gt_dir)
    vals = np.array(list(scores.values()))
    if args.verbose:
        for n, s in scores.items():
            print(f"crop_row_{n:03d}\t{s:.4f}")
    print(f"images: {len(vals)}")
    print(f"mean CRDA: {vals.mean():.4f}")
    print(f"median CRDA: {np.median(vals):.4f}")
    return 0


def main(argv=None) -> int:
    """Command line: ``predict IMAGES_DIR OUT_DIR`` and ``score PRED_DIR GT_DIR``.

    Returns the exit status: 0 on success, 2 on a bad folder or file (with a
    message on stderr naming it).
    """
    parser = argparse.ArgumentParser(prog="python -m rowlib.study.crbd", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("predict", help="fit the rows of every image; write crop_row_NNN.txt files")
    p.add_argument("images_dir", help="folder of crop_row_NNN.JPG images")
    p.add_argument("out_dir", help="folder for the results (created if missing)")
    p.set_defaults(func=_cmd_predict)
    s = sub.add_parser("score", help="print the mean and median CRDA of a folder of results")
    s.add_argument("pred_dir", help="folder of crop_row_NNN.txt (or .tmg) results")
    s.add_argument("gt_dir", help="folder of crop_row_NNN.crp ground truth")
    s.add_argument("-v", "--verbose", action="store_true", help="also print each image's CRDA")
    s.set_defaults(func=_cmd_score)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (CrbdError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
