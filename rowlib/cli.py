"""The command line: ``rowlib measure`` on a user's own photos, videos, cameras and ROS bags.

Not a part of the paper: it runs :class:`~rowlib.Guidance` (paper Fig. 8) on
every frame of the inputs (see :mod:`rowlib.sources`) and writes one CSV row
per measured frame, ``source, frame, time_s, offset_m, confidence,
accepted``; optionally an overlay of the matched rows on each frame.
``rowlib measure --help`` documents every option; :func:`main` is the entry
point of the ``rowlib`` console script and of ``python -m rowlib``.

Exit status: 0 when every frame was measured, 2 when some frame or input could
not be read (each is named on stderr with the reason; the others are
measured) or the arguments are wrong, 1 for an internal error, 130 when
interrupted (the CSV then holds whole rows only).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import os
import sys
import tempfile
import tomllib
import traceback
from pathlib import Path

import cv2
import numpy as np

from .camera import Camera
from .crop import Crop
from .guidance import METHODS, Guidance
from .measurement import Measurement
from .mount import FrameMount, MountFit, fit_mount, row_polylines as mount_row_polylines
from ._io import atomic_write
from .sources import MIN_SIZE_PX, ImageFile, open_inputs
from .temporal import OffsetFilter, TemporalGuidance

__all__ = ["main", "build_parser", "load_camera", "load_crop", "draw_overlay", "draw_calibration", "camera_file_text",
           "HEADER", "DEFAULT_MIN_CONFIDENCE",
           "ALL_LINES_MIN_CONFIDENCE", "FEW_LINES_MIN_CONFIDENCE"]

#: Columns of the output CSV.
HEADER = ("source", "frame", "time_s", "offset_m", "confidence", "accepted", "filtered_offset_m", "holding")

#: Default rejection thresholds (a frame is accepted when confidence >= the
#: threshold): the thresholds of results/tables/confidence_thresholds.csv
#: (notebook 06, the twin's frames of every data set, best balanced accuracy
#: between frames within the paper's tolerance and the others), rounded to two
#: decimals. Pattern: 0.154 with 20 lines (the default), 0.165 with 10 lines
#: (:data:`FEW_LINES_MIN_CONFIDENCE`, for 10 lines or fewer) and 0.134 with all
#: lines (:data:`ALL_LINES_MIN_CONFIDENCE`); single: "Hist, With Dist." 0.341;
#: multiband: "Hists, With Dist." 0.804 (the CLI measures the frames as
#: captured, without correcting the lens distortion).
DEFAULT_MIN_CONFIDENCE = {"pattern": 0.15, "single": 0.34, "multiband": 0.80}
#: The pattern method's default threshold with ``--lines all``.
ALL_LINES_MIN_CONFIDENCE = 0.13
#: The pattern method's default threshold with ``--lines 10`` or fewer.
FEW_LINES_MIN_CONFIDENCE = 0.17

#: Above this many frames a progress bar is shown (unless --quiet).
_PROGRESS_MIN_FRAMES = 5

_CAMERA_KEYS = {"height_m", "tilt_deg", "fov_deg", "size", "dist"}
_CAMERA_REQUIRED = ("height_m", "tilt_deg", "fov_deg", "size")
_OPENCV_KEYS = {"K", "dist", "image_size", "height_m", "tilt_deg"}
_OPENCV_REQUIRED = ("K", "image_size", "height_m", "tilt_deg")
_CROP_FIELDS = tuple(f.name for f in dataclasses.fields(Crop))


class UsageError(Exception):
    """A wrong argument or configuration file: exit status 2 with a message, no traceback."""


# ---------------------------------------------------------------------------- configuration files
def _load_mapping(path, what: str) -> dict:
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".json", ".toml"):
        raise UsageError(f"{what} file {path}: must end in .json or .toml")
    try:
        if suffix == ".json":
            data = json.loads(path.read_text(encoding="utf-8"))
        else:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"{what} file {path}: cannot read it ({exc.strerror or exc})") from None
    except (json.JSONDecodeError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"{what} file {path}: not valid {suffix[1:].upper()} ({exc})") from None
    if not isinstance(data, dict):
        raise UsageError(f"{what} file {path}: must hold a table of keys, got {type(data).__name__}")
    return data


def _check_keys(data: dict, allowed, required, where: str):
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise UsageError(f"{where}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                         f"(allowed: {', '.join(sorted(allowed))})")
    missing = [k for k in required if k not in data]
    if missing:
        raise UsageError(f"{where}: missing key{'s' if len(missing) > 1 else ''} {', '.join(map(repr, missing))}")


def _listed(data: dict, key: str, form: str) -> tuple:
    """``data[key]`` as a tuple; a ValueError naming the key and the form when it is not a list."""
    value = data[key]
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise ValueError(f"{key} must be a list {form}, got {key}={value!r}")
    return tuple(value)


def load_camera(path, *, notes: list | None = None) -> Camera:
    """A :class:`~rowlib.Camera` from a JSON or TOML camera file.

    Two forms. From the field of view: ``height_m``, ``tilt_deg``,
    ``fov_deg = [vertical, horizontal]`` (degrees, :class:`~rowlib.Camera`'s
    order), ``size = [H, W]`` (pixels) and optionally ``dist = [k1, k2, p1, p2,
    k3]`` (OpenCV's order; default: an ideal lens). From an OpenCV calibration
    (``cv2.calibrateCamera``): ``K`` (3x3), optionally ``dist``, ``image_size
    = [W, H]`` (OpenCV's imageSize order: width first), ``height_m`` and
    ``tilt_deg``. Unknown keys are refused by name. A principal point more
    than a tenth of the image away from its centre adds a note to ``notes``
    (a swapped ``image_size``?); one outside the image is refused.

    Raises
    ------
    UsageError
        For an unreadable file, unknown or missing keys, or an impossible camera.
    """
    data = _load_mapping(path, "camera")
    where = f"camera file {path}"
    try:
        if "K" in data:
            _check_keys(data, _OPENCV_KEYS, _OPENCV_REQUIRED, where + " (OpenCV form, with K)")
            K = np.asarray(data["K"], dtype=float)
            if K.size != 9:
                raise ValueError(f"K must be a 3x3 matrix, got {data['K']!r}")
            K = K.reshape(3, 3)
            try:
                w, h = data["image_size"]
            except (TypeError, ValueError):
                raise ValueError(f"image_size must be [W, H], got {data['image_size']!r}") from None
            if not (0 <= K[0, 2] < w and 0 <= K[1, 2] < h):
                raise ValueError(f"the principal point ({K[0, 2]:g}, {K[1, 2]:g}) of K lies outside the image "
                                 f"image_size={data['image_size']!r}; image_size is [W, H], width first, as "
                                 f"OpenCV's imageSize")
            camera = Camera.from_opencv(K, data.get("dist", (0.0,) * 5), (h, w), data["height_m"], data["tilt_deg"])
            far = abs(K[0, 2] - (w - 1) / 2) > 0.1 * w or abs(K[1, 2] - (h - 1) / 2) > 0.1 * h
            if far and notes is not None:
                notes.append(f"{where}: the principal point ({K[0, 2]:g}, {K[1, 2]:g}) of K is far from the "
                             f"centre of a {w} x {h} image; image_size is [W, H], width first, as OpenCV's "
                             f"imageSize")
        else:
            _check_keys(data, _CAMERA_KEYS, _CAMERA_REQUIRED, where)
            camera = Camera(data["height_m"], data["tilt_deg"], _listed(data, "fov_deg", "[vertical, horizontal] degrees"),
                            _listed(data, "size", "[H, W] pixels"),
                            _listed(data, "dist", "[k1, k2, p1, p2, k3]") if "dist" in data else (0.0,) * 5)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"{where}: {exc}") from None
    if camera.height < MIN_SIZE_PX[0] or camera.width < MIN_SIZE_PX[1]:
        raise UsageError(f"{where}: size {camera.size} is below the minimum {MIN_SIZE_PX[0]}x{MIN_SIZE_PX[1]} px")
    return camera


def load_crop(value: str) -> Crop:
    """A crop preset (``maize``, ``soybean``) or a JSON/TOML file with the fields of :class:`~rowlib.Crop`.

    In a file, ``name`` is optional (default: the file's stem); every other
    field (``row_spacing_m``, ``plant_spacing_m``, ``plant_height_m``,
    ``plant_width_m``, metres) is required.
    """
    if value in ("maize", "soybean") and not Path(value).exists():
        return Crop.by_name(value)
    if not Path(value).suffix:
        raise UsageError(f"--crop {value!r}: neither a preset (maize, soybean) nor a .json/.toml file")
    data = _load_mapping(value, "crop")
    where = f"crop file {value}"
    _check_keys(data, _CROP_FIELDS, [f for f in _CROP_FIELDS if f != "name"], where)
    try:
        return Crop(**({"name": Path(value).stem} | data))
    except (TypeError, ValueError) as exc:
        raise UsageError(f"{where}: {exc}") from None


# ---------------------------------------------------------------------------- argument parsing
def _plant_size(text: str):
    if text in ("nominal", "auto"):
        return text
    try:
        h, w = (float(p) for p in text.lower().split("x"))
        if not (math.isfinite(h) and math.isfinite(w)):
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'nominal', 'auto' or HEIGHTxWIDTH in metres (e.g. 0.5x0.4), "
                                         f"got {text!r}") from None
    return h, w


def _tint(text: str):
    try:
        a, b = (float(p) for p in text.split(","))
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A,B (two numbers, CIE a* and b*), got {text!r}") from None
    return a, b


def _lines(text: str):
    if text == "all":
        return "all"
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a number of image rows >= 1 or 'all', got {text!r}")
    return n


def _fraction(text: str):
    try:
        x = float(text)
    except ValueError:
        x = float("nan")
    if not 0.0 <= x <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a confidence in [0, 1], got {text!r}")
    return x


def _positive_int(text: str):
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return n


_MEASURE_DESCRIPTION = """\
Measure the lateral offset of the crop rows on every frame of the inputs
(De Bortoli et al.: Lab segmentation, then XNOR template matching or a row
histogram) and write one CSV row per measured frame:

  source, frame, time_s, offset_m, confidence, accepted, filtered_offset_m, holding

offset_m is the offset of the rows in metres (positive: rows to the right;
0 = camera centred between two rows), time_s is empty for still images,
accepted is true when confidence >= --min-confidence. filtered_offset_m is
what a controller should follow (section 3.6): the offset filter's value
(--offset-filter; without one, the last accepted offset), and holding is
true while it holds through rejected frames. Each INPUT is filtered as one
sequence. A frame that cannot be measured has no row; it is named on stderr
with the reason.

INPUT is any of: image files; folders (their image files, in natural order);
globs ('frames/*.jpg', quoted; '**' recurses); video files (.mp4, .avi, ...);
a camera index (0, 1, ...; stop with Ctrl-C or --max-frames); a ROS 2 bag
folder or ROS 1 .bag file with a sensor_msgs/msg/Image (rgb8, bgr8, rgba8,
bgra8) or sensor_msgs/msg/CompressedImage topic (--topic).
"""

_MEASURE_EPILOG = f"""\
camera file (JSON or TOML), either from the field of view:
  height_m = 1.1            # optical centre above the ground, metres
  tilt_deg = 45.0           # optical axis below the horizontal
  fov_deg = [45.0, 60.0]    # [vertical, horizontal], degrees, each in [5, 170]
  size = [240, 320]         # [H, W] of the frames, pixels
  dist = [-0.25, 0.05, 0.0, 0.0, 0.0]   # k1, k2, p1, p2, k3 (OpenCV); default 0
or from an OpenCV calibration (cv2.calibrateCamera):
  K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dist = [...] (optional),
  image_size = [W, H] (OpenCV's order), height_m, tilt_deg.
Without --camera the paper's camera is used (the values above).

crop file (JSON or TOML): name (optional), row_spacing_m, plant_spacing_m,
plant_height_m, plant_width_m (metres).

default --min-confidence per method: pattern {DEFAULT_MIN_CONFIDENCE['pattern']} \
({ALL_LINES_MIN_CONFIDENCE} with --lines all,
{FEW_LINES_MIN_CONFIDENCE} with 10 lines or fewer), single {DEFAULT_MIN_CONFIDENCE['single']}, multiband \
{DEFAULT_MIN_CONFIDENCE['multiband']}
(results/tables/confidence_thresholds.csv: the thresholds that best separate the
twin's frames within the paper's tolerance from the others).

exit status: 0 every frame measured; 2 some input or frame could not be
measured (named on stderr), or bad arguments; 1 internal error (--debug shows
the traceback); 130 interrupted (the CSV holds whole rows; --resume goes on).

examples:
  rowlib measure photos/ --camera cam.toml --crop maize --out offsets.csv
  rowlib measure run.mp4 --crop soybean --out run.csv --overlay run_overlay.mp4
  rowlib measure 0 --crop maize --out live.csv --max-frames 300
  rowlib measure my_bag/ --topic /camera/image_raw --crop maize --out bag.csv
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``rowlib`` argument parser (subcommands ``measure`` and ``calibrate``)."""
    parser = argparse.ArgumentParser(prog="rowlib", description="Crop-row guidance by template matching "
                                     "(De Bortoli et al.) on your own images.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("measure", help="measure the row offset of images, videos, cameras or ROS bags",
                       description=_MEASURE_DESCRIPTION, epilog=_MEASURE_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="images, folders, globs, videos, camera index, ROS bags")
    p.add_argument("--out", required=True, metavar="OUT.csv", help="the CSV to write")
    p.add_argument("--camera", metavar="FILE", help="camera file (JSON or TOML, see below); default: the paper's")
    p.add_argument("--crop", required=True, metavar="NAME|FILE",
                   help="maize, soybean, or a crop file (JSON or TOML, see below)")
    p.add_argument("--method", choices=METHODS, default="pattern",
                   help="pattern: XNOR template matching (default); single: one bird's-eye histogram; "
                        "multiband: histograms of image bands")
    p.add_argument("--lines", type=_lines, metavar="N|all",
                   help="image rows the pattern method analyses (default 20, as the paper)")
    p.add_argument("--plant-size", type=_plant_size, default="nominal", metavar="nominal|auto|HEIGHTxWIDTH",
                   help="the pattern templates' plant volume: the crop's (nominal, the default), estimated from "
                        "the frames and followed over each input (auto), or a height and width in metres "
                        "(e.g. 0.5x0.4)")
    p.add_argument("--min-confidence", type=_fraction, metavar="X",
                   help="accept a frame when confidence >= X (default: per method, see below)")
    p.add_argument("--tint", type=_tint, metavar="A,B",
                   help="fixed target tint (CIE a*, b*) of the crop, e.g. --tint=-40,40 (with '=' when A is "
                        "negative); default: the mean tint of the green, followed from frame to frame "
                        "(a slow mean of each frame's, started anew for each input)")
    p.add_argument("--mask-frames", type=_positive_int, default=1, metavar="K",
                   help="average the last K segmented masks before measuring (section 3.6; default 1: none)")
    p.add_argument("--offset-filter", choices=("none", "kalman", "iir"), default="none",
                   help="filter of the accepted offsets (section 3.6): kalman (constant velocity, noise from the "
                        "confidence), iir (the paper's low-coefficient filter), or none (the last accepted offset)")
    p.add_argument("--fps", type=float, default=10.0,
                   help="frame rate of still-image sequences, for the offset filter (videos and bags carry their "
                        "own times; default 10)")
    p.add_argument("--resize", action="store_true",
                   help="resize frames to the camera's size (default: refuse frames of another size)")
    p.add_argument("--overlay", metavar="DIR|FILE.mp4",
                   help="draw the matched rows, the confidence and accepted/rejected on each frame: one PNG per "
                        "frame in DIR, or one MP4 video")
    p.add_argument("--topic", metavar="/NAME", help="image topic of the ROS bags (needed if a bag has several)")
    p.add_argument("--max-frames", type=_positive_int, metavar="N",
                   help="measure at most N frames of each input (a camera runs until Ctrl-C without it)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true",
                      help="keep OUT.csv and measure only the frames it lacks, appending")
    mode.add_argument("--overwrite", action="store_true", help="replace OUT.csv and overlay files")
    p.add_argument("--quiet", action="store_true", help="no progress bar, notes or summary (errors still)")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    _add_calibrate_parser(sub)
    return parser


# ---------------------------------------------------------------------------- output
def _format_row(values) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def _read_done(path: Path) -> dict[str, set[int]]:
    """(source -> frames) already in the CSV at ``path``; a partial last line is cut off."""
    with open(path, encoding="utf-8", newline="") as f:
        text = f.read()
    if text and not text.endswith("\n"):
        cut = text.rfind("\n") + 1
        with open(path, "r+b") as f:
            f.truncate(len(text[:cut].encode("utf-8")))
        text = text[:cut]
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return {}
    if tuple(rows[0]) != HEADER:
        raise UsageError(f"--resume: {path} is not a rowlib measure CSV (its header is {rows[0]!r}, "
                         f"expected {list(HEADER)!r})")
    done: dict[str, set[int]] = {}
    for row in rows[1:]:
        try:
            done.setdefault(row[0], set()).add(int(row[1]))
        except (IndexError, ValueError):
            raise UsageError(f"--resume: {path} has a malformed row {row!r}") from None
    return done


class _CsvOut:
    """Whole rows, flushed one by one: a new file directly, --resume appends, --overwrite via a temporary file."""

    def __init__(self, path: Path, *, append: bool, replace: bool):
        self.path, self.tmp = path, None
        path.parent.mkdir(parents=True, exist_ok=True)
        if replace and path.exists():
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            os.close(fd)
            self.tmp = Path(tmp)
            self.f = open(self.tmp, "w", encoding="utf-8", newline="")
        elif append and path.exists() and path.stat().st_size > 0:
            self.f = open(path, "a", encoding="utf-8", newline="")
            return
        else:
            self.f = open(path, "w", encoding="utf-8", newline="")
        self.write(HEADER)

    def write(self, values):
        self.f.write(_format_row(values))
        self.f.flush()

    def close(self):
        self.f.close()
        if self.tmp is not None:
            os.chmod(self.tmp, 0o666 & ~_umask())
            os.replace(self.tmp, self.path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _safe_name(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text).strip("._") or "frame"


class _PngOverlays:
    """One PNG per frame in a folder, written atomically, named after the source and the frame."""

    def __init__(self, folder: Path, sources):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        stems = {}
        for src in sources:
            stems.setdefault(_safe_name(Path(src.name).stem if not src.live else src.name), []).append(src.name)
        self.stems = {}
        for stem, names in stems.items():
            for name in names:  # same stem from two folders: tell them apart by their position
                self.stems[name] = stem if len(names) == 1 else f"{stem}_{names.index(name) + 1}"

    def write(self, source: str, frame: int, bgr: np.ndarray):
        ok, buf = cv2.imencode(".png", bgr)
        if not ok:
            raise RuntimeError("cv2.imencode could not encode the overlay as PNG")
        atomic_write(self.folder / f"{self.stems[source]}_{frame:06d}.png", lambda tmp: tmp.write_bytes(buf.tobytes()))

    def close(self):
        pass


class _Mp4Overlay:
    """One MP4 (mp4v) of every measured frame, written to a temporary file and renamed when closed."""

    def __init__(self, path: Path, fps: float, size_hw):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp.mp4", dir=path.parent)
        os.close(fd)
        self.path, self.tmp, self.n = path, Path(tmp), 0
        h, w = size_hw
        self.writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        if not self.writer.isOpened():
            self.tmp.unlink(missing_ok=True)
            raise UsageError(f"--overlay {path}: OpenCV cannot write an mp4v video here")

    def write(self, source: str, frame: int, bgr: np.ndarray):
        self.writer.write(bgr)
        self.n += 1

    def close(self):
        self.writer.release()
        if self.n:
            os.chmod(self.tmp, 0o666 & ~_umask())
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)


# ---------------------------------------------------------------------------- drawing
def _view_extent(camera: Camera):
    """Ground seen by the camera: (x_max_m, y_near_m, y_far_m), and the undistorted radius of its far corner."""
    h, w = camera.size
    u = np.concatenate([np.arange(w), np.full(h, w - 1), np.arange(w), np.zeros(h)]).astype(float)
    v = np.concatenate([np.zeros(w), np.arange(h), np.full(w, h - 1), np.arange(h)]).astype(float)
    X, Y = camera.image_to_ground(u, v)
    ok = np.isfinite(X) & np.isfinite(Y)
    # a margin beyond the border's ground: the points outside the image are dropped when drawing
    y_near = 0.8 * float(Y[ok].min())
    y_far = float(min(1.5 * Y[ok].max(), 30.0 * camera.height_m))
    corners = np.array([[[0.0, 0.0]], [[w - 1.0, 0.0]], [[0.0, h - 1.0]], [[w - 1.0, h - 1.0]]])
    xy = cv2.undistortPoints(corners, camera.K, camera.dist_coeffs).reshape(-1, 2)
    return 1.5 * float(np.abs(X[ok]).max()), y_near, y_far, float(np.hypot(xy[:, 0], xy[:, 1]).max())


def row_polylines(camera: Camera, crop: Crop, offset_m: float, *, n_points: int = 500):
    """The sowing lines ``X = offset_m + (k + 1/2) row_spacing_m`` in the captured image.

    Returns
    -------
    lines : list of (n, 2) float ndarray
        (u, v) pixel polylines, one per row in view.
    """
    x_max, y_near, y_far, r_corner = _view_extent(camera)
    s = crop.row_spacing_m
    ys = 1.0 / np.linspace(1.0 / y_near, 1.0 / y_far, n_points)  # about even steps in the image
    h, w = camera.size
    out = []
    k0 = int(math.floor((-x_max - offset_m) / s - 0.5)) - 1
    k1 = int(math.ceil((x_max - offset_m) / s - 0.5)) + 1
    for k in range(k0, k1 + 1):
        X = np.full_like(ys, offset_m + (k + 0.5) * s)
        u, v = camera.ground_to_image(X, ys)
        ui, vi = camera.ground_to_image(X, ys, distorted=False)
        r = np.hypot((ui - camera.cx) / camera.fx, (vi - camera.cy) / camera.fy)
        keep = (r <= r_corner * 1.001) & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
        if keep.sum() >= 2:
            out.append(np.stack([u[keep], v[keep]], axis=1))
    return out


def draw_overlay(rgb, camera: Camera, crop: Crop, offset_m: float, confidence: float, accepted: bool):
    """The frame with its matched rows, confidence and accepted state drawn on it, as BGR (for OpenCV writers).

    Rows are yellow on an accepted frame, red on a rejected one.
    """
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    h, w = bgr.shape[:2]
    colour = (0, 230, 255) if accepted else (60, 40, 255)  # BGR: yellow, red (green would vanish on plants)
    thick = max(1, round(w / 320))
    for line in row_polylines(camera, crop, offset_m):
        cv2.polylines(bgr, [np.round(line).astype(np.int32).reshape(-1, 1, 2)], False, colour, thick, cv2.LINE_AA)
    text = f"offset {offset_m:+.3f} m  conf {confidence:.2f}  {'accepted' if accepted else 'REJECTED'}"
    scale = max(0.3, w / 900)
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    cv2.rectangle(bgr, (0, 0), (min(w - 1, tw + 6), th + base + 6), (0, 0, 0), cv2.FILLED)
    cv2.putText(bgr, text, (3, th + 3), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
    return bgr


# ---------------------------------------------------------------------------- the run
def _err(msg: str, bar=None):
    if bar is not None:
        bar.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr, flush=True)


def _where(src, frame) -> str:
    if frame.frame is None or isinstance(src, ImageFile):
        return frame.source
    return f"{frame.source} frame {frame.frame}"


def _check_outputs(args, out: Path, overlay: Path | None, sources):
    hint = "pass --resume to measure only the frames it lacks, or --overwrite to replace it"
    if out.exists() and out.is_dir():
        raise UsageError(f"--out {out} is a directory; give a CSV file name")
    if out.exists() and not (args.resume or args.overwrite):
        raise UsageError(f"{out} exists: {hint}")
    if overlay is None:
        return
    if overlay.suffix.lower() == ".mp4":
        if args.resume:
            raise UsageError(f"--resume cannot append to the video {overlay}; use --overlay DIR for PNG frames")
        if overlay.exists() and not args.overwrite:
            raise UsageError(f"{overlay} exists: pass --overwrite to replace it")
    elif overlay.exists():
        if not overlay.is_dir():
            raise UsageError(f"--overlay {overlay} is a file, not a folder (or give a .mp4 file name)")
        if any(not e.startswith(".") for e in os.listdir(overlay)) and not (args.resume or args.overwrite):
            raise UsageError(f"the overlay folder {overlay} already holds other files: pass --resume to add the "
                             f"missing frames, or --overwrite to replace same-named files")


def _measure(args) -> int:
    out = Path(args.out)
    overlay_path = Path(args.overlay) if args.overlay else None
    notes = []
    if args.camera:
        camera = load_camera(args.camera, notes=notes)
    else:
        camera = Camera.paper()
        if not args.quiet:
            _err("rowlib measure: note: no --camera given: using the paper's camera (1.1 m high, 45 deg tilt, "
                 "field of view 45 x 60 deg, 240 x 320 px, its barrel lens); offsets are right only for that geometry")
    crop = load_crop(args.crop)
    if isinstance(args.plant_size, tuple):
        try:
            crop = dataclasses.replace(crop, plant_height_m=args.plant_size[0], plant_width_m=args.plant_size[1])
        except ValueError as exc:
            raise UsageError(f"--plant-size {args.plant_size[0]:g}x{args.plant_size[1]:g}: {exc}") from None
    if args.plant_size == "auto" and args.method != "pattern":
        raise UsageError(f"--plant-size auto is for the pattern method, not --method {args.method}")
    if args.lines is not None and args.method != "pattern":
        raise UsageError(f"--lines is for the pattern method, not --method {args.method}")
    lines = 20 if args.lines is None and args.method == "pattern" else args.lines
    lines = None if lines == "all" else lines                      # Guidance's lines=None: every image row
    if args.min_confidence is not None:
        min_conf = args.min_confidence
    elif args.method == "pattern" and lines is None:
        min_conf = ALL_LINES_MIN_CONFIDENCE
    elif args.method == "pattern" and lines <= 10:
        min_conf = FEW_LINES_MIN_CONFIDENCE
    else:
        min_conf = DEFAULT_MIN_CONFIDENCE[args.method]
    try:
        options = {"lines": lines} if args.method == "pattern" else {}
        if args.plant_size == "auto":
            options["plant_size"] = "auto"
        guidance = Guidance(camera, crop, method=args.method, target_ab=args.tint, **options)
    except ValueError as exc:
        raise UsageError(f"cannot set up the {args.method} method for this camera and crop: {exc}") from None

    if not (math.isfinite(args.fps) and args.fps > 0):
        raise UsageError(f"--fps must be a positive number, got --fps {args.fps!r}")
    # gate only ("none"): an IIR of gain 1 takes each accepted offset as it is and holds through the others
    model, alpha = ("iir", 1.0) if args.offset_filter == "none" else (args.offset_filter, 0.3)
    stream = TemporalGuidance(guidance, mask_frames=args.mask_frames,
                              offset_filter=OffsetFilter(1.0 / args.fps, model=model, alpha=alpha,
                                                         min_confidence=min_conf))

    sources, input_notes = open_inputs(args.inputs, topic=args.topic)
    notes += input_notes
    _check_outputs(args, out, overlay_path, sources)
    done = _read_done(out) if args.resume and out.exists() else {}

    total = sum(len(s) for s in sources) - sum(len(done.get(s.name, ())) for s in sources if not s.live)
    if args.max_frames:
        total = min(total, args.max_frames * len(sources))
    if not args.quiet:
        for note in notes:
            _err(f"rowlib measure: note: {note}")
    bar = None
    if not args.quiet and (total > _PROGRESS_MIN_FRAMES or any(s.live for s in sources)):
        from tqdm import tqdm
        bar = tqdm(total=total or None, unit="frame", file=sys.stderr, dynamic_ncols=True)

    csv_out = _CsvOut(out, append=args.resume, replace=args.overwrite)
    overlay = None
    n_ok = n_accepted = n_bad = 0
    warned_aspect = False
    current = None
    try:
        if overlay_path is not None:
            if overlay_path.suffix.lower() == ".mp4":
                fps = next((s.fps for s in sources if s.fps), None) or 10.0
                overlay = _Mp4Overlay(overlay_path, fps, camera.size)
            else:
                overlay = _PngOverlays(overlay_path, sources)
        for src in sources:
            guidance.reset()            # the automatic tint (and plant volume) follow each input on its own
            stream.reset()              # and so do the masks averaged and the offset filter
            last_time_s = None
            seen = done.get(src.name, set())
            first = (max(seen) + 1) if (src.live and seen) else 0
            current = src.name
            for frame in src.frames(skip=frozenset() if src.live else frozenset(seen), max_frames=args.max_frames):
                if frame.error is not None:
                    n_bad += 1
                    _err(f"rowlib measure: {_where(src, frame)}: {frame.error}", bar)
                    continue
                index = frame.frame + first
                current = f"{src.name} frame {index}"
                rgb = frame.rgb
                if rgb.shape[:2] != camera.size:
                    fh, fw = rgb.shape[:2]
                    if not args.resize:
                        n_bad += 1
                        _err(f"rowlib measure: {_where(src, frame)}: wrong size: the frame is {fh}x{fw} px (HxW), "
                             f"the camera's is {camera.height}x{camera.width}: pass --resize to resize the "
                             f"frames, or give the camera file the frames' size (size = [{fh}, {fw}])", bar)
                        continue
                    if not warned_aspect and abs(fw / fh - camera.width / camera.height) > 0.01 * fw / fh:
                        warned_aspect = True
                        _err(f"rowlib measure: note: --resize stretches {fh}x{fw} frames to the camera's "
                             f"{camera.height}x{camera.width}: the aspect ratio changes; a camera file with "
                             f"the frames' size measures them as they are", bar)
                    interp = cv2.INTER_AREA if fh * fw > camera.height * camera.width else cv2.INTER_LINEAR
                    rgb = cv2.resize(rgb, (camera.width, camera.height), interpolation=interp)
                dt_s = None
                if frame.time_s is not None:
                    if last_time_s is not None and frame.time_s > last_time_s:
                        dt_s = frame.time_s - last_time_s
                    last_time_s = frame.time_s
                f = stream.measure(rgb, dt_s=dt_s)
                m = Measurement(f.measured_offset_m, f.confidence)
                accepted = m.confidence >= min_conf
                time_s = "" if frame.time_s is None else f"{frame.time_s:.6f}"
                csv_out.write((frame.source, index, time_s, f"{m.offset_m:.4f}", f"{m.confidence:.4f}",
                               "true" if accepted else "false", f"{f.offset_m:.4f}",
                               "true" if f.holding else "false"))
                n_ok += 1
                n_accepted += accepted
                if overlay is not None:
                    overlay.write(frame.source, index, draw_overlay(rgb, camera, crop, m.offset_m, m.confidence,
                                                                    accepted))
                if bar is not None:
                    bar.update()
                current = f"{src.name} after frame {index}"
            current = None
    except UsageError:
        _close(csv_out, overlay, bar)
        raise
    except KeyboardInterrupt:
        _close(csv_out, overlay, bar)
        _err(f"rowlib measure: interrupted: {out} holds the {n_ok} frames measured so far, as whole rows "
             f"(run again with --resume to go on)")
        return 130
    except Exception as exc:
        _close(csv_out, overlay, bar)
        where = f" on {current}" if current else ""
        _err(f"rowlib measure: internal error{where}: {type(exc).__name__}: {exc}")
        if args.debug:
            traceback.print_exc()
        else:
            _err("rowlib measure: (run with --debug for the traceback)")
        return 1
    _close(csv_out, overlay, bar)
    if not args.quiet:
        _err(f"rowlib measure: {n_ok} frames measured, {n_accepted} accepted (confidence >= {min_conf:g}), "
             f"{n_bad} not measured{' (named above)' if n_bad else ''}; wrote {out}")
    return 2 if n_bad else 0


def _close(csv_out, overlay, bar):
    if bar is not None:
        bar.close()
    csv_out.close()
    if overlay is not None:
        overlay.close()


# ---------------------------------------------------------------------------- rowlib calibrate
_CALIBRATE_DESCRIPTION = """\
Measure the camera's height and tilt from frames of crop rows on flat ground
(the rows' vanishing point gives the tilt, their spacing in pixels against the
crop's row spacing the height) and write the camera file that
'rowlib measure --camera' reads. The field of view and lens are not measured:
give them with --fov and --dist (default: the paper's 45 x 60 deg field of
view and an ideal lens). Prints the fitted values with their uncertainty and
the frames that were left out (no rows, an outlier, an impossible geometry).

INPUT is what 'rowlib measure' takes: image files, folders, globs, videos,
a camera index, ROS bags. Every frame must have the same size.
"""

_CALIBRATE_EPILOG = """\
exit status: 0 written from every frame; 2 some input or frame could not be
read (named on stderr; the camera file is written from the others), no frame
showing rows, an impossible geometry, or bad arguments (nothing written);
1 internal error.

example:
  rowlib calibrate field/ --crop maize --fov 45,60 --dist=-0.25,0.05,0,0,0 --out camera.toml
  rowlib measure run.mp4 --camera camera.toml --crop maize --out run.csv
"""


def _numbers(count: int, what: str):
    def parse(text: str):
        try:
            values = tuple(float(p) for p in text.split(","))
            if len(values) != count or not all(math.isfinite(x) for x in values):
                raise ValueError
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} ({count} numbers separated by commas), "
                                             f"got {text!r}") from None
        return values
    return parse


def _add_calibrate_parser(sub):
    p = sub.add_parser("calibrate", help="measure the camera's height and tilt from frames of crop rows",
                       description=_CALIBRATE_DESCRIPTION, epilog=_CALIBRATE_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", metavar="FRAMES", help="images, folders, globs, videos, camera index, ROS bags")
    p.add_argument("--crop", required=True, metavar="NAME|FILE",
                   help="maize, soybean, or a crop file (JSON or TOML, as rowlib measure): its row spacing")
    p.add_argument("--fov", type=_numbers(2, "V,H degrees"), metavar="V,H",
                   help="field of view, vertical and horizontal, degrees (default 45,60, the paper's)")
    p.add_argument("--dist", type=_numbers(5, "k1,k2,p1,p2,k3"), metavar="k1,k2,p1,p2,k3",
                   help="lens distortion in OpenCV's order (default: an ideal lens); with '=' when k1 is negative")
    p.add_argument("--out", required=True, metavar="CAMERA.toml", help="the camera file to write (.toml or .json)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing camera file")
    p.add_argument("--overlay", metavar="DIR", help="draw the fitted rows and vanishing point on each frame: "
                   "one PNG per frame in DIR")
    p.add_argument("--topic", metavar="/NAME", help="image topic of the ROS bags (needed if a bag has several)")
    p.add_argument("--max-frames", type=_positive_int, default=50, metavar="N",
                   help="use at most the first N frames of each input (default 50)")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    return p


def camera_file_text(camera: Camera, fit: MountFit, *, json_form: bool = False) -> str:
    """The camera file of a calibration: the keys :func:`load_camera` reads, the fit's uncertainty as comments (TOML)."""
    data = {"height_m": round(camera.height_m, 4), "tilt_deg": round(camera.tilt_deg, 3),
            "fov_deg": list(camera.fov_deg), "size": list(camera.size), "dist": list(camera.dist)}
    if json_form:
        return json.dumps(data, indent=2) + "\n"
    head = [f"# written by rowlib calibrate from {len(fit.frames)} frames ({fit.n_used} used)",
            f"# height_m +- {fit.height_se_m:.4f}, tilt_deg +- {fit.tilt_se_deg:.3f} (standard errors); "
            f"rows' yaw {fit.yaw_deg:.2f} deg, roll {fit.roll_deg:.2f} deg (not in the camera)"]
    body = [f"{k} = {json.dumps(v)}" for k, v in data.items()]
    return "\n".join(head + body) + "\n"


def draw_calibration(rgb, frame: FrameMount, camera: Camera):
    """A frame with its fitted straight rows and vanishing point drawn on it, as BGR (for OpenCV writers).

    A frame that gave no mount gets its status written on it instead. The
    vanishing point is marked where it lies inside the image, else its
    position is written.
    """
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    h, w = bgr.shape[:2]
    scale = max(0.3, w / 900)
    thick = max(1, round(w / 320))
    colour = (0, 230, 255) if frame.status == "used" else (60, 40, 255)   # BGR: yellow used, red left out
    text = f"{frame.status}"
    if frame.lines:
        rows, (u_vp, v_vp) = mount_row_polylines(frame, camera)
        for line in rows:
            cv2.polylines(bgr, [np.round(line).astype(np.int32).reshape(-1, 1, 2)], False, colour, thick, cv2.LINE_AA)
        if 0 <= u_vp < w and 0 <= v_vp < h:
            cv2.drawMarker(bgr, (int(round(u_vp)), int(round(v_vp))), colour, cv2.MARKER_CROSS, 4 * thick + 6, thick)
        text = (f"{frame.status[:40]}: tilt {frame.tilt_deg:.1f} deg, height {frame.height_m:.2f} m, "
                f"vp ({u_vp:.0f}, {v_vp:.0f})")
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    cv2.rectangle(bgr, (0, 0), (min(w - 1, tw + 6), th + base + 6), (0, 0, 0), cv2.FILLED)
    cv2.putText(bgr, text, (3, th + 3), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
    return bgr


def _calibrate(args) -> int:
    out = Path(args.out)
    if out.suffix.lower() not in (".toml", ".json"):
        raise UsageError(f"--out {out}: the camera file must end in .toml or .json (rowlib measure --camera reads both)")
    if out.is_dir():
        raise UsageError(f"--out {out} is a directory; give a camera file name")
    if out.exists() and not args.overwrite:
        raise UsageError(f"{out} exists: pass --overwrite to replace it")
    overlay = Path(args.overlay) if args.overlay else None
    if overlay is not None and overlay.exists() and not overlay.is_dir():
        raise UsageError(f"--overlay {overlay} is a file, not a folder")
    if (overlay is not None and overlay.is_dir() and any(not e.startswith(".") for e in os.listdir(overlay))
            and not args.overwrite):
        raise UsageError(f"the overlay folder {overlay} already holds other files: pass --overwrite to replace "
                         "same-named files")
    crop = load_crop(args.crop)
    try:  # the optics alone, checked before any frame is read
        Camera(1.0, 45.0, args.fov or (45.0, 60.0), (240, 320), args.dist or (0.0,) * 5)
    except ValueError as exc:
        raise UsageError(f"--fov/--dist: {exc}") from None
    sources, notes = open_inputs(args.inputs, topic=args.topic)
    for note in notes:
        _err(f"rowlib calibrate: note: {note}")
    frames, names, keys, n_bad = [], [], [], 0
    for src in sources:
        for frame in src.frames(max_frames=args.max_frames):
            where = _where(src, frame)
            if frame.error is not None:
                n_bad += 1
                _err(f"rowlib calibrate: {where}: {frame.error}")
            elif frames and frame.rgb.shape[:2] != frames[0].shape[:2]:
                n_bad += 1
                _err(f"rowlib calibrate: {where}: wrong size: {frame.rgb.shape[0]}x{frame.rgb.shape[1]} px (HxW), "
                     f"the first frame ({names[0]}) is {frames[0].shape[0]}x{frames[0].shape[1]}: one camera, "
                     f"one size")
            else:
                frames.append(frame.rgb)
                names.append(where)
                keys.append((frame.source, frame.frame or 0))
    if not frames:
        raise UsageError("no frame could be read: nothing to calibrate from")
    try:
        fit = fit_mount(frames, crop.row_spacing_m, fov_deg=args.fov, dist=args.dist, names=names)
    except ValueError as exc:
        raise UsageError(f"cannot calibrate from these frames: {exc}") from None
    camera = fit.camera
    text = camera_file_text(camera, fit, json_form=out.suffix.lower() == ".json")
    atomic_write(out, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    load_camera(out)  # what rowlib measure --camera will read: fail here, not there
    if overlay is not None:
        pngs = _PngOverlays(overlay, sources)
        for rgb, key, frame in zip(frames, keys, fit.frames):
            pngs.write(*key, draw_calibration(rgb, frame, camera))
    print(fit.summary())
    _err(f"rowlib calibrate: wrote {out} ({fit.n_used} of {len(fit.frames)} frames used"
         f"{f'; {n_bad} frames not read, named above' if n_bad else ''})")
    return 2 if n_bad else 0


def main(argv=None) -> int:
    """Run the ``rowlib`` command line on ``argv`` (default: ``sys.argv[1:]``) and return the exit status."""
    # FFmpeg's own log lines ("moov atom not found") would repeat what the bad-input message says
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a bad argument (2)
        return int(exc.code or 0)
    try:
        return _calibrate(args) if args.command == "calibrate" else _measure(args)
    except UsageError as exc:
        _err(f"rowlib {args.command}: error: {exc}")
        return 2
    except KeyboardInterrupt:  # before the loop: nothing written yet
        _err(f"rowlib {args.command}: interrupted before any frame was {args.command}d")
        return 130
    except Exception as exc:
        _err(f"rowlib {args.command}: internal error: {type(exc).__name__}: {exc}")
        if args.debug:
            traceback.print_exc()
        else:
            _err(f"rowlib {args.command}: (run with --debug for the traceback)")
        return 1
