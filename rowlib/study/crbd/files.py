"""CRBD's files and its score: images, ground truth, predictions, CRDA (see :mod:`rowlib.study.crbd`)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..._io import atomic_write
from ..._validate import check_finite, check_positive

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


