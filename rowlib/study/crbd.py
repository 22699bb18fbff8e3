"""Real field images: the Crop Row Benchmark Dataset (CRBD) and its score, CRDA.

The paper validates the pattern method on real images by eye only (section 3.5,
Fig. 31). CRBD (Vidovic, Cupec and Hocenski 2016) is a public benchmark of 281
real 320x240 field images with hand-made ground truth and an official score,
the crop row detection accuracy (CRDA). This module reads the benchmark's
files, implements CRDA exactly as the benchmark defines it, runs the
self-calibrating pattern search of :mod:`rowlib.selfcal` on its images and
offers a command line::

    python -m rowlib.study.crbd predict IMAGES_DIR OUT_DIR [--overwrite]
    python -m rowlib.study.crbd score PRED_DIR GT_DIR [-v] [--allow-missing]

``score`` prints the mean and median CRDA at the benchmark's sigma = 0.1 and
at 0.3 (which some published figures use). Neither command ever scores
silently wrong: an image or file that cannot be used (unreadable, binary,
grayscale, not 320x240, a non-finite number, a ground truth that looks cut),
predictions and ground truth that do not pair one to one, or an output folder
that holds other results is named on stderr, and the exit status is 2 (0 when
all is well, 1 on an internal error).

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

import argparse
import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .._validate import check_finite, check_fraction, check_int, check_positive, check_rgb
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
        # not is_file(): a dangling or looping link is reported by read_image, never skipped silently
        if m and m.group(2).lower() in ("jpg", "jpeg", "png") and not p.is_dir():
            n = int(m.group(1))
            if n in found:
                raise CrbdError(f"two images with number {n} in images_dir={str(images_dir)!r}")
            found[n] = p
    if not found:
        raise CrbdError(f"no CRBD image (crop_row_NNN.JPG) in images_dir={str(images_dir)!r}")
    return dict(sorted(found.items()))


def read_image(path) -> np.ndarray:
    """Read a colour image as an ``(H, W, 3)`` uint8 RGB array (not BGR).

    Raises
    ------
    CrbdError
        If the file cannot be opened or decoded, or holds no colour (red,
        green and blue equal at every pixel, as in a grayscale image: the
        segmentation needs colour, and would find rows in noise). The message
        names the file and the reason.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CrbdError(f"cannot read image path={str(path)!r}: {exc.strerror or exc}") from None
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    if bgr is None:
        raise CrbdError(f"cannot read image path={str(path)!r}: not an image (cannot be decoded)")
    if (bgr[..., 0] == bgr[..., 1]).all() and (bgr[..., 1] == bgr[..., 2]).all():
        raise CrbdError(f"image path={str(path)!r} has no colour (R = G = B everywhere, a grayscale image): "
                        "the excess-green segmentation needs a colour image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def ground_truth_path(gt_dir, number: int) -> Path:
    """The ground-truth file ``crop_row_NNN.crp`` of image ``number`` in ``gt_dir``.

    >>> ground_truth_path("GT", 7).as_posix()
    'GT/crop_row_007.crp'
    """
    return Path(gt_dir) / f"crop_row_{int(number):03d}.crp"


def _read_table(path, n_cols: int, what: str) -> np.ndarray:
    """Lines of ``n_cols`` finite numbers from a text file, as an ``(n, n_cols)`` array.

    Trailing empty lines are ignored; any other line that is not ``n_cols``
    finite numbers (an empty line too, which would shift the image rows of
    all that follow) raises :class:`CrbdError` naming the file and the line.
    """
    path = Path(path)
    if not path.is_file():
        raise CrbdError(f"missing {what} path={str(path)!r}")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CrbdError(f"cannot read {what} path={str(path)!r}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
        if "\x00" in text:
            raise UnicodeError
    except UnicodeError:
        raise CrbdError(f"{what} path={str(path)!r} is not a text file (binary content)") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    rows = []
    for k, line in enumerate(lines, 1):
        parts = line.split()
        try:
            if len(parts) != n_cols:
                raise ValueError
            values = [float(x) for x in parts]
        except ValueError:
            raise CrbdError(f"{what} path={str(path)!r}: line {k} must hold {n_cols} numbers, got {line!r}") from None
        if not all(math.isfinite(x) for x in values):
            raise CrbdError(f"{what} path={str(path)!r}: line {k} holds a number that is not finite: {line!r}")
        rows.append(values)
    return np.array(rows, float).reshape(len(rows), n_cols)


def read_ground_truth(path, *, height_px: int = IMAGE_SIZE[0]) -> GroundTruth:
    """Parse a CRBD ground-truth file ``crop_row_NNN.crp``.

    Only the file's format is checked here; :func:`check_ground_truth` also
    checks that it is consistent with its last line being the image's bottom.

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
        If the file is missing, unreadable, not text, empty, has more than H
        lines, a line without two finite numbers, or a non-positive row
        spacing; the message names the file (and the line).
    """
    a = _read_table(path, 2, "ground truth")
    if not 1 <= len(a) <= height_px:
        raise CrbdError(f"ground truth path={str(path)!r}: expected 1..{height_px} lines, got {len(a)}")
    bad = np.flatnonzero(a[:, 1] <= 0)
    if bad.size:
        raise CrbdError(f"ground truth path={str(path)!r}: line {bad[0] + 1}: the row spacing d_v must be > 0, "
                        f"got {a[bad[0], 1]}")
    return GroundTruth(v0=height_px - len(a), c_px=a[:, 0].copy(), d_px=a[:, 1].copy())


def write_ground_truth(path, gt: GroundTruth, *, height_px: int = IMAGE_SIZE[0]) -> None:
    """Write ``gt`` as a CRBD ``.crp`` file, atomically.

    One line ``c_v<TAB>d_v`` per image row v = v0 .. H-1 (six decimals), so
    that :func:`read_ground_truth` reads the same ground truth back (to
    1e-6 px). The text goes to a temporary file that then replaces ``path``.

    Raises
    ------
    ValueError
        If ``c_px`` and ``d_px`` differ in length, do not end on the image's
        bottom row (``v0 + len(c_px) != height_px``), hold a number that is
        not finite or a spacing that is not > 0.
    """
    c = np.asarray(gt.c_px, float).ravel()
    d = np.asarray(gt.d_px, float).ravel()
    if c.shape != d.shape or c.size == 0:
        raise ValueError(f"gt.c_px and gt.d_px must be non-empty and of one length, got {c.size} and {d.size}")
    if gt.v0 < 0 or gt.v0 + c.size != int(height_px):
        raise ValueError(f"ground truth must end on the image's bottom row (cover rows v0..{int(height_px) - 1}): "
                         f"got v0={gt.v0} and {c.size} lines for height_px={height_px}")
    if not (np.isfinite(c).all() and np.isfinite(d).all()):
        raise ValueError("gt.c_px and gt.d_px must be finite everywhere")
    if (d <= 0).any():
        raise ValueError(f"gt.d_px must be > 0 everywhere, got min(d_px)={d.min()}")
    text = "".join(f"{a:.6f}\t{b:.6f}\n" for a, b in zip(c, d))
    atomic_write(Path(path), lambda tmp: tmp.write_text(text))


def ground_truth_horizon(gt: GroundTruth) -> float:
    """The image row where the ground truth's row spacing would reach zero.

    Under perspective the spacing of parallel rows on the ground grows
    linearly with the image row, ``d_v = a (v - v_h)``, from zero on the
    horizon ``v_h``. This is ``v_h`` of the least-squares line through the
    file's ``(v, d_v)``; ``-inf`` when the spacing does not grow downwards
    (or there are fewer than two lines).

    Examples
    --------
    >>> gt = GroundTruth(v0=200, c_px=np.zeros(40), d_px=0.5 * (np.arange(200, 240) + 60))
    >>> round(ground_truth_horizon(gt), 6)
    -60.0
    """
    if len(gt.d_px) < 2:
        return -math.inf
    slope, intercept = np.polyfit(gt.v.astype(float), gt.d_px, 1)
    return float(-intercept / slope) if slope > 0 else -math.inf


#: How far below the image's top row the horizon implied by a ground truth
#: (:func:`ground_truth_horizon`) may lie before :func:`check_ground_truth`
#: takes the file for a cut one (a tenth of CRBD's 240 rows; on the 56
#: images of the tuning split the horizon lies at most 7 rows below the top).
HORIZON_MARGIN_PX = 24.0


def check_ground_truth(gt: GroundTruth, *, path=None, horizon_margin_px: float = HORIZON_MARGIN_PX) -> GroundTruth:
    """Check that a ground truth can end on the image's bottom row.

    A ``.crp`` file does not say where it starts: v0 = H - number of lines,
    and a legitimate file starts below the top (v0 > 0) when the top rows
    show no crop. A file that lost its last lines (cut after line n) is thus
    read as the bottom n rows, shifted down. What gives it away is the
    perspective: the rows' spacing then reaches zero (the horizon,
    :func:`ground_truth_horizon`) far inside the image, where a real camera
    over a field shows ground with crop rows still wide apart. The file is
    refused when that horizon lies more than ``horizon_margin_px`` below the
    image's top row. A cut that keeps the horizon above that line (a few
    lines lost from a file whose horizon is far above the image) cannot be
    told from a shorter crop and is not detected.

    Parameters
    ----------
    gt : GroundTruth
    path : str or Path, optional
        The file, for the message.
    horizon_margin_px : float
        How far inside the image the horizon may lie (default
        :data:`HORIZON_MARGIN_PX`).

    Returns
    -------
    gt : GroundTruth
        Unchanged.

    Raises
    ------
    CrbdError
        If the implied horizon lies below ``horizon_margin_px``.
    """
    horizon_margin_px = check_finite(horizon_margin_px, "horizon_margin_px")
    v_h = ground_truth_horizon(gt)
    if v_h > horizon_margin_px:
        name = f"path={str(path)!r}" if path is not None else f"with {len(gt.c_px)} lines"
        raise CrbdError(
            f"ground truth {name} looks cut: read as image rows {gt.v0}..{gt.v0 + len(gt.c_px) - 1}, its row "
            f"spacing ({gt.d_px[0]:.1f} px at the top, {gt.d_px[-1]:.1f} px at the bottom) would reach zero at "
            f"image row {v_h:.0f}, more than horizon_margin_px={horizon_margin_px:g} below the image's top: "
            "the file seems to have lost its last lines (a .crp file must end on the image's bottom row)"
        )
    return gt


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
        If the file is missing, unreadable, not text, or not H lines of three
        finite numbers; the message names the file (and the line).
    """
    a = _read_table(path, 3, "result file")
    if len(a) != height_px:
        raise CrbdError(f"result file path={str(path)!r}: expected {height_px} lines of 3 numbers, got {len(a)} lines")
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


def result_name(number: int) -> str:
    """The name of image ``number``'s prediction: ``crop_row_NNN.txt``.

    >>> result_name(7)
    'crop_row_007.txt'
    """
    return f"crop_row_{int(number):03d}.txt"


def _list_numbered(folder, suffixes) -> tuple[dict[int, Path], dict[int, list[Path]], list[str]]:
    """Files ``crop_row_NNN.<suffix>`` of a folder by number (those of the
    numbers that more than one file claims, e.g. ``crop_row_001.txt`` and
    ``crop_row_001.tmg``, are left out), those numbers' files, and a message
    for each such number."""
    found: dict[int, list[Path]] = {}
    for p in sorted(Path(folder).iterdir()):
        m = _NAME_RE.match(p.name)
        if m and p.suffix.lower() in suffixes and not p.is_dir():
            found.setdefault(int(m.group(1)), []).append(p)
    problems = [f"{len(ps)} files claim image {n} in {str(folder)!r}: " + ", ".join(q.name for q in ps)
                + " (which one to score?)" for n, ps in sorted(found.items()) if len(ps) > 1]
    dups = {n: ps for n, ps in sorted(found.items()) if len(ps) > 1}
    return {n: ps[0] for n, ps in sorted(found.items()) if len(ps) == 1}, dups, problems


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
    """

    fits: dict
    problems: tuple = ()
    removed: tuple = ()


def predict_files(images_dir, out_dir, *, overwrite: bool = False, progress=None, **fit_kwargs) -> PredictReport:
    """Predict every image of a folder; write ``out_dir/crop_row_NNN.txt``.

    Each result is written atomically (temporary file, then ``os.replace``) as
    soon as it is computed. An image that cannot be used (unreadable, not an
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
    **fit_kwargs
        Options of :func:`rowlib.selfcal.fit_rows`.

    Returns
    -------
    report : PredictReport

    Raises
    ------
    CrbdError
        If ``images_dir`` is missing or holds no image, ``out_dir`` is not a
        folder, or (without ``overwrite``) it holds other files.
    """
    images = list_images(images_dir)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise CrbdError(f"out_dir must be a folder, got out_dir={str(out_dir)!r} (a file)")
    ours = {result_name(n) for n in images}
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
    fits, problems, removed = {}, [], []
    h, w = IMAGE_SIZE
    for n, path in images.items():
        out = out_dir / result_name(n)
        try:
            rgb = read_image(path)
            if rgb.shape[:2] != IMAGE_SIZE:
                raise CrbdError(f"image path={str(path)!r} is {rgb.shape[1]}x{rgb.shape[0]} px; CRBD's images "
                                f"and its result format are {w}x{h} (W x H)")
        except CrbdError as exc:
            msg = str(exc)
            if out.is_file() or out.is_symlink():
                out.unlink()
                removed.append(out)
                msg += f"; deleted its earlier result {str(out)!r}"
            problems.append(msg)
            continue
        rows_x, fit = predict_rows(rgb, **fit_kwargs)
        write_rows(out, rows_x)
        fits[n] = fit
        if progress is not None:
            progress(n, fit)
    for p in _stale_results(others) if overwrite else ():
        p.unlink()
        removed.append(p)
    return PredictReport(fits=fits, problems=tuple(problems), removed=tuple(removed))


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


#: The tolerances at which :func:`score_files` scores by default: the
#: benchmark's sigma = 0.1, and 0.3, which some published figures use.
SIGMAS = (0.1, 0.3)


@dataclass(frozen=True)
class ScoreReport:
    """What :func:`score_files` found.

    Parameters
    ----------
    crda : dict of float to dict of int to float
        ``crda[sigma][number]``: the CRDA of each scored image at each sigma.
    problems : tuple of str
        One message per file that could not be scored, naming it and why.
    missing_predictions : tuple of Path
        Ground-truth files without a prediction.
    missing_ground_truth : tuple of Path
        Predictions without a ground-truth file.
    """

    crda: dict
    problems: tuple = ()
    missing_predictions: tuple = ()
    missing_ground_truth: tuple = ()

    @property
    def missing(self) -> bool:
        """Whether predictions and ground truth fail to pair one to one."""
        return bool(self.missing_predictions or self.missing_ground_truth)


def score_files(pred_dir, gt_dir, *, sigmas=SIGMAS, suffixes=(".txt", ".tmg"), allow_missing: bool = False,
                horizon_margin_px: float = HORIZON_MARGIN_PX) -> ScoreReport:
    """CRDA of every prediction in a folder against its ground truth.

    Predictions ``crop_row_NNN.txt`` (or ``.tmg``) and ground-truth files
    ``crop_row_NNN.crp`` must pair one to one. When they do not, nothing is
    scored unless ``allow_missing`` is set (then the pairs that exist are);
    either way the report lists the missing files on both sides. A file that
    cannot be used (see :func:`read_rows`, :func:`read_ground_truth`,
    :func:`check_ground_truth`), or an image number that two predictions
    claim, is reported and the other images are scored.

    Parameters
    ----------
    pred_dir : str or Path
        Folder of ``crop_row_NNN.txt`` (or ``.tmg``) results.
    gt_dir : str or Path
        Folder of ``crop_row_NNN.crp`` ground-truth files.
    sigmas : sequence of float
        CRDA tolerances (default :data:`SIGMAS`).
    suffixes : sequence of str
        File name endings of the predictions.
    allow_missing : bool
        Score the pairs that exist when some files have no partner.
    horizon_margin_px : float
        Passed to :func:`check_ground_truth`.

    Returns
    -------
    report : ScoreReport

    Raises
    ------
    CrbdError
        If a folder is missing or holds no file of its kind.
    """
    pred_dir = _check_dir(pred_dir, "pred_dir")
    gt_dir = _check_dir(gt_dir, "gt_dir")
    sigmas = tuple(check_positive(x, "sigmas") for x in sigmas)
    preds, pred_dups, problems = _list_numbered(pred_dir, tuple(x.lower() for x in suffixes))
    gts, gt_dups, gt_problems = _list_numbered(gt_dir, (".crp",))
    if not preds and not pred_dups:
        raise CrbdError(f"no result file (crop_row_NNN.txt) in pred_dir={str(pred_dir)!r}")
    problems += gt_problems
    # a number whose files were left out as duplicates is reported as such, not as missing
    missing_pred = tuple(gts[n] for n in gts if n not in preds and n not in pred_dups)
    missing_gt = tuple(ground_truth_path(gt_dir, n) for n in preds if n not in gts and n not in gt_dups)
    crdas = {s: {} for s in sigmas}
    if not (missing_pred or missing_gt) or allow_missing:
        for n in sorted(set(preds) & set(gts)):
            try:
                rows_x = read_rows(preds[n])
                gt = check_ground_truth(read_ground_truth(gts[n]), path=gts[n], horizon_margin_px=horizon_margin_px)
            except CrbdError as exc:
                problems.append(str(exc))
                continue
            for s in sigmas:
                crdas[s][n] = crda(rows_x, gt, sigma=s)
    return ScoreReport(crda=crdas, problems=tuple(problems), missing_predictions=missing_pred,
                       missing_ground_truth=missing_gt)


def _missing_lines(report: ScoreReport) -> list[str]:
    out = []
    if report.missing_predictions:
        out.append(f"missing predictions for {len(report.missing_predictions)} ground-truth files: "
                   + ", ".join(str(p) for p in report.missing_predictions))
    if report.missing_ground_truth:
        out.append(f"missing ground truth for {len(report.missing_ground_truth)} predictions: "
                   + ", ".join(str(p) for p in report.missing_ground_truth))
    return out


def score_folder(pred_dir, gt_dir, *, sigma: float = 0.1, suffixes=(".txt", ".tmg")) -> dict[int, float]:
    """CRDA of every prediction in a folder; every file must pair and be valid.

    Parameters
    ----------
    pred_dir : str or Path
        Folder of ``crop_row_NNN.txt`` (or ``.tmg``) results.
    gt_dir : str or Path
        Folder of ``crop_row_NNN.crp`` ground-truth files.
    sigma : float
        CRDA tolerance.

    Returns
    -------
    scores : dict of int to float
        CRDA by image number, sorted.

    Raises
    ------
    CrbdError
        If a folder is missing or empty, predictions and ground truth do not
        pair one to one, or a file cannot be used (:func:`score_files`); the
        message names every such file.
    """
    report = score_files(pred_dir, gt_dir, sigmas=(sigma,), suffixes=suffixes)
    lines = _missing_lines(report) + list(report.problems)
    if lines:
        raise CrbdError("cannot score every image:\n  " + "\n  ".join(lines))
    return report.crda[sigma]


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
    root = resolve_crbd_dir(crbd_dir)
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


def _warn(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def _cmd_predict(args) -> int:
    import time

    t0 = time.perf_counter()
    report = predict_files(args.images_dir, args.out_dir, overwrite=args.overwrite)
    dt = time.perf_counter() - t0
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
    args = parser.parse_args(argv)
    try:
        return args.func(args)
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
