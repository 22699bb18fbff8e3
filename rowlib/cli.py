"""The command line: ``rowlib measure`` and ``rowlib calibrate`` on a user's own photos, videos, cameras and ROS bags.

Not a part of the paper: ``rowlib measure`` runs :class:`~rowlib.Guidance`
(paper Fig. 8) on every frame of the inputs (see :mod:`rowlib.sources`) and
writes one CSV row per measured frame, ``source, frame, time_s, offset_m,
confidence, accepted``; optionally an overlay of the matched rows on each
frame. ``rowlib calibrate`` measures the camera's height and tilt from the
rows of a few frames (:func:`rowlib.mount.fit_mount`) and writes the camera
file that ``rowlib measure --camera`` reads.
``rowlib measure --help`` documents every option; :func:`main` is the entry
point of the ``rowlib`` console script and of ``python -m rowlib``.

Exit status: 0 when every frame was measured, 2 when some frame or input could
not be read (each is named on stderr with the reason; the others are
measured) or the arguments are wrong (before any file is written), 1 for an
internal error or a file system that refuses a write (a full disk: named on
stderr), 130 when interrupted and 143 when terminated (SIGTERM). The
rows go to ``OUT.partial``, renamed over ``OUT`` only when the run ends: a run
that stops leaves ``OUT`` as it was and its whole rows in ``OUT.partial``,
where ``--resume`` goes on; the PNG overlays wait in the folder's
``.rowlib-partial/`` in the same way. Beside each, ``OUT.settings.json`` (and
``OUT.partial.settings.json``) records what its rows were measured with (the
camera, the crop, the method's options): ``--resume`` refuses other settings,
and a CSV without them. A run in which no input gives a frame writes nothing.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import re
import shutil
import stat
import sys
import tempfile
import tomllib
import traceback
import warnings
from pathlib import Path

import cv2
import numpy as np

from .camera import Camera
from .crop import Crop
from .guidance import METHODS, Guidance
from .measurement import Measurement
from .mount import FrameMount, MountFit, fit_mount, row_polylines as mount_row_polylines
from ._args import existing_ancestor, int_at_least, number, writable_folder
from ._io import Terminated, atomic_write, sigterm_interrupts, signals_held
from .sources import MIN_SIZE_PX, ImageFile, RosBag, Video, open_inputs
from .temporal import OffsetFilter, TemporalGuidance

__all__ = ["main", "build_parser", "load_camera", "load_crop", "draw_overlay", "draw_calibration", "camera_file_text",
           "read_resume", "partial_path", "settings_path", "run_settings", "read_settings", "SETTINGS_SUFFIX",
           "HEADER", "DEFAULT_MIN_CONFIDENCE", "ALL_LINES_MIN_CONFIDENCE",
           "FEW_LINES_MIN_CONFIDENCE", "PARTIAL_SUFFIX", "OVERLAY_MANIFEST"]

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
    if max(abs(a), abs(b)) > 128:   # no 8-bit colour has a* or b* beyond [-128, 128]: no pixel would be plant
        raise argparse.ArgumentTypeError(f"CIE a* and b* of 8-bit colours lie within [-128, 128], got {text!r}")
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
    return number(text, lambda x: 0.0 <= x <= 1.0, "a confidence in [0, 1]")


_positive_int = int_at_least(1)


def _metres(text: str):
    return number(text, lambda x: x >= 0, "a length in metres >= 0")


_MEASURE_DESCRIPTION = """\
Measure the lateral offset of the crop rows on every frame of the inputs
(De Bortoli et al.: Lab segmentation, then XNOR template matching or a row
histogram) and write one CSV row per measured frame:

  source, frame, time_s, offset_m, confidence, accepted, filtered_offset_m, holding

offset_m is the offset of the rows in metres (positive: rows to the right;
0 = camera centred between two rows), time_s is empty for still images,
accepted is true when confidence >= --min-confidence. filtered_offset_m is
what a controller should follow (section 3.6): the offset filter's value
(--offset-filter; without one, the last accepted offset; empty before the
first accepted frame), and holding is true while it holds through rejected
frames, or an offset more than a row spacing from the last filtered one. Each INPUT is filtered as one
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
the traceback); 130 interrupted, 143 terminated (SIGTERM): OUT.csv and the
overlays are as they were, OUT.csv.partial holds whole rows (and the overlay
folder's .rowlib-partial/ their PNGs) and --resume goes on. A run in which no
input gives a frame writes nothing (status 2).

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
    p.add_argument("--out", required=True, metavar="OUT.csv",
                   help="the CSV to write ('-': standard output). The rows go to OUT.csv.partial, renamed to "
                        "OUT.csv when the run ends; a run that stops (Ctrl-C, SIGTERM, an error) leaves OUT.csv "
                        "as it was and its rows in OUT.csv.partial, for --resume")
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
                      help="measure only the frames that OUT.csv.partial (else OUT.csv) lacks and add them; the "
                           "file is checked first and left as it is if it is not rowlib's, or if its rows were "
                           f"measured with other settings (OUT.csv{SETTINGS_SUFFIX}; going on with a stopped run, "
                           "its --overlay too)")
    mode.add_argument("--overwrite", action="store_true",
                      help="replace OUT.csv (keeping its permissions) and the overlays rowlib wrote (listed in "
                           f"the folder's {OVERLAY_MANIFEST}); rowlib never replaces a file it did not write")
    p.add_argument("--quiet", action="store_true", help="no progress bar, notes or summary (errors still)")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    _add_calibrate_parser(sub)
    return parser


# ---------------------------------------------------------------------------- output
#: Suffix of the CSV a run writes, beside --out: renamed over --out when the run ends, kept with its whole
#: rows when it stops (Ctrl-C, SIGTERM, an internal error), for --resume to go on with.
PARTIAL_SUFFIX = ".partial"
#: The file of an overlay folder that lists the overlays rowlib wrote there: the only files it replaces.
OVERLAY_MANIFEST = ".rowlib-overlays"
#: The subfolder of an overlay folder where rowlib measure writes the PNGs of a run that has not ended.
OVERLAY_STAGING = ".rowlib-partial"
#: First characters that make a spreadsheet read a cell as a formula (and "'", so that the escape reverses).
_FORMULA_START = ("=", "+", "-", "@", "'")
#: Bytes that temporary names add to a file name: mkstemp's "." + name + "." + 8 characters + ".tmp" (+ ".mp4").
_TMP_NAME_EXTRA = 14
#: Names of video files that --overlay does not write (it would take them for folders of PNGs).
_OTHER_VIDEO_SUFFIXES = (".avi", ".mkv", ".mov", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv")
_MP4_TMP_NAME_EXTRA = 18


def partial_path(out: Path) -> Path:
    """Where a run writes the rows of ``out`` until it ends: ``OUT.csv.partial``."""
    return out.with_name(out.name + PARTIAL_SUFFIX)


def _format_row(values) -> str:
    buf = io.StringIO()
    # the writer quotes only the "\n" of its line ends; a "\r" in a file name must be quoted for readers too
    quoting = csv.QUOTE_ALL if any("\r" in str(v) for v in values) else csv.QUOTE_MINIMAL
    csv.writer(buf, lineterminator="\n", quoting=quoting).writerow(values)
    return buf.getvalue()


def _text_cell(text: str) -> str:
    """A text cell (a file name) that a spreadsheet shows as text: ``'`` before a leading = + - @ or '."""
    return "'" + text if text.startswith(_FORMULA_START) else text


def _check_row(row: list) -> tuple[str, int]:
    """(source, frame) of a row of the CSV; a ValueError saying what is wrong with it."""
    if len(row) != len(HEADER):
        raise ValueError(f"{len(row)} cells, expected {len(HEADER)}")
    cells = dict(zip(HEADER, row))
    if not cells["source"]:
        raise ValueError("an empty source")
    if not (cells["frame"].isascii() and cells["frame"].isdigit()):
        raise ValueError(f"frame {cells['frame']!r} is not a frame number")
    for name in ("time_s", "offset_m", "confidence", "filtered_offset_m"):
        if cells[name] == "" and name in ("time_s", "filtered_offset_m"):
            continue
        try:
            float(cells[name])
        except ValueError:
            raise ValueError(f"{name} {cells[name]!r} is not a number") from None
    for name in ("accepted", "holding"):
        if cells[name] not in ("true", "false"):
            raise ValueError(f"{name} {cells[name]!r} is not true or false")
    source = cells["source"]
    return (source[1:] if source.startswith("'") else source), int(cells["frame"])


def read_resume(path) -> tuple[dict[str, set[int]], str]:
    """Check that ``path`` is a CSV of ``rowlib measure`` and read it, without changing it.

    Returns
    -------
    done : dict of str to set of int
        The frames it holds, by source.
    text : str
        Its header and whole rows: a last row cut off by a killed run is
        left out (it is measured again); "" for an empty file.

    Raises
    ------
    UsageError
        When the file cannot be read, is not UTF-8 text, does not begin with
        the header line, or holds a row that is not a whole row of it.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UsageError(f"--resume: cannot read {path} ({exc.strerror or exc})") from None
    if not data:
        return {}, ""
    header = _format_row(HEADER)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.reason != "unexpected end of data":  # not a character cut by a killed run
            raise UsageError(f"--resume: {path} is not a rowlib measure CSV (not UTF-8 text); it is left as it "
                             f"is") from None
        text = data[:exc.start].decode("utf-8")     # the cut row is measured again
    if not text.startswith(header):
        raise UsageError(f"--resume: {path} is not a rowlib measure CSV (it begins {text[:60]!r}, expected the "
                         f"header line {header.strip()!r}); it is left as it is")
    body = io.StringIO(text[len(header):])
    reader = csv.reader(body, strict=True)
    done: dict[str, set[int]] = {}
    kept = len(header)
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            # a last row cut inside its quotes (a file name with a newline), or cut elsewhere: measured again
            if not text.endswith("\n") or "unexpected end of data" in str(exc):
                break
            raise UsageError(f"--resume: {path} is not a rowlib measure CSV: after its row {len(done) + 1}, "
                             f"{exc}; it is left as it is") from None
        end = len(header) + body.tell()
        if not text[:end].endswith("\n"):  # the last row, cut off by a killed run
            break
        try:
            source, frame = _check_row(row)
        except ValueError as exc:
            raise UsageError(f"--resume: {path} has a row that rowlib measure does not write ({exc}): "
                             f"{row!r}; it is left as it is") from None
        done.setdefault(source, set()).add(frame)
        kept = end
    return done, text[:kept]


#: Beside a CSV (and its .partial), the settings its rows were measured with, as JSON: --resume checks them.
SETTINGS_SUFFIX = ".settings.json"
#: The key that marks a settings file as rowlib's.
_SETTINGS_KEY = "rowlib measure settings"


def settings_path(csv_path: Path) -> Path:
    """The settings file beside ``csv_path`` (``OUT.csv.settings.json``)."""
    return csv_path.with_name(csv_path.name + SETTINGS_SUFFIX)


def run_settings(camera: Camera, crop: Crop, **options) -> dict:
    """What a run's numbers depend on, as JSON values: the camera, the crop and the method's options."""
    def plain(value):
        if isinstance(value, (tuple, list, np.ndarray)):
            return [plain(v) for v in value]
        if isinstance(value, np.generic):
            return value.item()
        return value
    data = {_SETTINGS_KEY: 1, "camera": {k: plain(v) for k, v in dataclasses.asdict(camera).items()},
            "crop": {k: plain(v) for k, v in dataclasses.asdict(crop).items()}}
    data |= {k: plain(v) for k, v in options.items()}
    return json.loads(json.dumps(data))     # as a settings file reads back


def read_settings(path: Path) -> dict | None:
    """The settings file ``path`` (None where there is none); a file there that is not rowlib's is refused."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"cannot read {path} ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        data = json.loads(text)
    except ValueError:
        data = None
    if not isinstance(data, dict) or data.get(_SETTINGS_KEY) != 1:
        raise UsageError(f"{path} is in the way and is not a rowlib measure settings file: rowlib replaces only its "
                         f"own files; move it")
    return data


def _check_resumed_settings(resumed: Path, settings: dict, *, stopped: bool):
    """--resume: the rows of ``resumed`` were measured with ``settings``; going on with a ``stopped`` run's
    ``OUT.partial``, with its overlay folder too (its staged overlays wait there)."""
    stored = read_settings(settings_path(resumed))
    if stored is None:
        raise UsageError(f"--resume: the settings of the rows of {resumed} are not recorded (no "
                         f"{settings_path(resumed).name} beside it: an earlier rowlib, or a file rowlib did not "
                         f"write), so they cannot be checked against this run's: --overwrite measures every frame "
                         f"again")
    keys = set(stored) | set(settings)
    if not stopped:     # a run that ended: its overlays are in place, the next run's may go elsewhere
        keys.discard("overlay")
    changed = [k for k in sorted(keys) if stored.get(k) != settings.get(k)]
    if changed:
        detail = "; ".join(f"{k}: {json.dumps(stored.get(k))} there, {json.dumps(settings.get(k))} now"
                           for k in changed)
        raise UsageError(f"--resume: the rows of {resumed} were measured with other settings ({detail}): resume "
                         f"with the same ones, or --overwrite to measure every frame again")


class _CsvOut:
    """The CSV rows, whole and flushed one by one, to ``OUT.partial``; :meth:`commit` renames it over ``OUT``.

    ``kept`` is what a --resume run goes on from (the header and whole rows
    read by :func:`read_resume`); without it the file starts with the header.
    ``OUT.partial`` is written from the first row on (or at :meth:`commit`),
    so a run that measures nothing leaves the files there as they were, an
    earlier stopped run's ``OUT.partial`` too. With ``path`` None the rows go
    to standard output.
    """

    def __init__(self, path: Path | None, *, kept: str = "", settings: dict | None = None):
        self.path, self.n = path, 0
        if path is None:
            self.partial, self.f = None, sys.stdout
            self._put(_format_row(HEADER))
            return
        self.partial, self.f = partial_path(path), None
        self._start, self._settings = kept or _format_row(HEADER), json.dumps(settings or {}, indent=1) + "\n"

    def _open(self):
        atomic_write(self.partial, lambda tmp: tmp.write_text(self._start, encoding="utf-8", newline=""))
        atomic_write(settings_path(self.partial), lambda tmp: tmp.write_text(self._settings, encoding="utf-8"))
        self.f = open(self.partial, "a", encoding="utf-8", newline="")

    def _put(self, text: str):
        try:
            self.f.write(text)
            self.f.flush()
        except OSError as exc:      # a full disk, a closed pipe: named, not an internal error
            raise OSError(exc.errno, exc.strerror, "standard output" if self.partial is None else
                          str(self.partial)) from None

    def write(self, values):
        if self.f is None:
            self._open()
        self._put(_format_row(values))
        self.n += 1

    def commit(self):
        """The run ended: ``OUT.partial`` becomes ``OUT``, with the permissions of the ``OUT`` it replaces."""
        if self.partial is None:
            self.f.flush()
            return
        if self.f is None:      # no new row (a --resume with nothing left to measure): the file all the same
            self._open()
        self.f.close()
        try:
            mode = stat.S_IMODE(self.path.stat().st_mode)
        except FileNotFoundError:
            mode = 0o666 & ~_umask()
        os.chmod(self.partial, mode)
        os.replace(self.partial, self.path)
        os.replace(settings_path(self.partial), settings_path(self.path))

    def abandon(self):
        """The run stopped: ``OUT`` stays as it was, and ``OUT.partial`` holds its rows (written from its first)."""
        if self.f is not None:
            self.f.flush() if self.partial is None else self.f.close()

    def kept_partial(self) -> bool:
        return self.partial is not None and self.partial.exists()

    def rows_in_partial(self) -> int:
        """The whole rows ``OUT.partial`` holds (this run's, and those of the run it went on from)."""
        try:
            with open(self.partial, encoding="utf-8", errors="replace", newline="") as f:
                return max(sum(1 for _ in csv.reader(f)) - 1, 0)     # a quoted newline in a name is one row
        except FileNotFoundError:
            return 0


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _safe_name(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text).strip("._") or "frame"


def _name_max(folder: Path) -> int:
    """The longest file name (bytes) of the file system of ``folder`` (or of its first existing ancestor)."""
    folder = existing_ancestor(folder)
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def _fit_name(stem: str, max_bytes: int, key: str) -> str:
    """``stem`` cut to ``max_bytes`` (UTF-8), ending in a hash of ``key`` so that cut names stay apart."""
    if len(stem.encode("utf-8")) <= max_bytes:
        return stem
    digest = hashlib.sha1(key.encode("utf-8", "surrogateescape")).hexdigest()[:8]
    head = stem.encode("utf-8")[:max(1, max_bytes - 9)].decode("utf-8", "ignore")
    return f"{head}_{digest}"


def _overlay_stems(sources, name_max: int) -> dict[str, str]:
    """The overlay name stem of each source: its file stem, numbered when two share one, cut to fit the folder."""
    stems: dict[str, list[str]] = {}
    for src in sources:
        stems.setdefault(_safe_name(Path(src.name).stem if not src.live else src.name), []).append(src.name)
    room = name_max - len("_0000000.png") - _TMP_NAME_EXTRA   # up to 10 million frames, and atomic_write's name
    out = {}
    for stem, names in stems.items():
        for name in names:  # same stem from two folders: tell them apart by their position
            out[name] = _fit_name(stem if len(names) == 1 else f"{stem}_{names.index(name) + 1}", room, name)
    return out


def _manifest(folder: Path) -> set[str]:
    """Names of the overlays rowlib wrote in ``folder`` (its :data:`OVERLAY_MANIFEST`, a JSON string a line)."""
    try:
        text = (folder / OVERLAY_MANIFEST).read_text(encoding="utf-8", errors="replace")
    except (FileNotFoundError, NotADirectoryError):
        return set()
    names = set()
    for line in text.splitlines():
        try:
            name = json.loads(line)
        except json.JSONDecodeError:  # a line cut by a killed run
            continue
        if isinstance(name, str):
            names.add(name)
    return names


def _claim(folder: Path, name: str, manifest: set):
    """Record in the folder's manifest that rowlib writes ``name`` (before writing it)."""
    if name not in manifest:
        with open(folder / OVERLAY_MANIFEST, "a", encoding="utf-8") as f:
            f.write(json.dumps(name) + "\n")
        manifest.add(name)


def _foreign_overlays(folder: Path, stems) -> list[str]:
    """Files of ``folder`` named as overlays of these stems that rowlib did not write there."""
    if not folder.is_dir():
        return []
    ours, wanted = _manifest(folder), set(stems)
    named = (re.fullmatch(r"(.*)_(\d{6,})\.png", e) for e in os.listdir(folder))
    return sorted(m.group(0) for m in named if m and m.group(1) in wanted and m.group(0) not in ours)


class _PngOverlays:
    """One PNG per frame in a folder, named after the source and the frame.

    With ``staged`` (rowlib measure) the PNGs go to the folder's
    :data:`OVERLAY_STAGING` subfolder and :meth:`commit` moves them into
    place when the run ends, as the CSV's ``OUT.partial`` is renamed: a
    stopped run leaves the overlays of the earlier run as they were, and
    ``--resume`` goes on with the staged ones (``fresh``: an earlier run's
    staged overlays are dropped first). Without it (rowlib calibrate, and
    rowlib measure --out -) each PNG is written in place, atomically.
    """

    def __init__(self, folder: Path, stems: dict[str, str], *, staged: bool = False, fresh: bool = False):
        self.folder, self.stems, self.fresh = folder, stems, fresh
        self.manifest = _manifest(folder)
        self.staging = folder / OVERLAY_STAGING if staged else None
        self._ready = False     # nothing on disk before the first overlay: a run that measures nothing leaves all

    def _prepare(self):
        self.folder.mkdir(parents=True, exist_ok=True)
        if self.staging is not None:
            if self.fresh:
                shutil.rmtree(self.staging, ignore_errors=True)
            self.staging.mkdir(exist_ok=True)
        self._ready = True

    def write(self, source: str, frame: int, bgr: np.ndarray):
        if not self._ready:
            self._prepare()
        ok, buf = cv2.imencode(".png", bgr)
        if not ok:
            raise RuntimeError("cv2.imencode could not encode the overlay as PNG")
        name = f"{self.stems[source]}_{frame:06d}.png"
        if name not in self.manifest and os.path.lexists(self.folder / name):  # appeared since the checks
            raise UsageError(f"--overlay {self.folder}: {name} was not written by rowlib: it is left as it is")
        _claim(self.folder, name, self.manifest)
        atomic_write((self.staging or self.folder) / name, lambda tmp: tmp.write_bytes(buf.tobytes()))

    def commit(self):
        """The run ended: the staged PNGs replace the folder's."""
        if self.staging is None or not self.staging.is_dir():
            return
        for name in sorted(os.listdir(self.staging)):
            if name in self.manifest:      # never a temporary file of a killed write
                os.replace(self.staging / name, self.folder / name)
        shutil.rmtree(self.staging, ignore_errors=True)

    def abandon(self):
        pass  # the folder's PNGs stay as they were; the staged ones wait for --resume


class _Mp4Overlay:
    """One MP4 (mp4v) of every measured frame, written to a temporary file and renamed when the run ends."""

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

    def commit(self):
        self.writer.release()
        if self.n:
            try:
                mode = stat.S_IMODE(self.path.stat().st_mode)
            except FileNotFoundError:
                mode = 0o666 & ~_umask()
            _claim(self.path.parent, self.path.name, _manifest(self.path.parent))
            os.chmod(self.tmp, mode)
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)

    def abandon(self):
        """The run stopped: an earlier video is kept as it was; with none, the frames written so far are kept."""
        if os.path.lexists(self.path):
            self.writer.release()
            self.tmp.unlink(missing_ok=True)
        else:
            self.commit()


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
def _one_line(text: str) -> str:
    """``text`` with every character that is not printable escaped (a newline in a file name shows as \\\\n)."""
    def shown(c):
        if c.isprintable():
            return c
        if 0xDC80 <= ord(c) <= 0xDCFF:  # a byte of a file name that is not UTF-8 (os.fsdecode's escape)
            return f"\\x{ord(c) - 0xDC00:02x}"
        return repr(c)[1:-1]
    return "".join(shown(c) for c in text)


def _err(msg: str, bar=None):
    msg = _one_line(msg)  # one message, one line: no file name can forge another
    if bar is not None:
        bar.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr, flush=True)


def _where(src, frame) -> str:
    if frame.frame is None or isinstance(src, ImageFile):
        return frame.source
    return f"{frame.source} frame {frame.frame}"


def _is_special(path: Path) -> bool:
    """A path in /dev or /proc (a device, /dev/stdout, a descriptor), as given or once resolved."""
    return any(p == q or p.startswith(q + os.sep) for p in (os.path.abspath(path), os.path.realpath(path))
               for q in ("/dev", "/proc"))


def _check_writable_folder(folder: Path, option: str, path: Path):
    """The folder an output goes in, or its first existing ancestor, is a folder this process can write in."""
    try:
        writable_folder(folder, option, path)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _check_file_output(path: Path, option: str, name_extra: int) -> Path:
    """Refuse an output file that rowlib cannot write beside and rename: return the file it replaces."""
    real = Path(os.path.realpath(path))  # a symbolic link: its target is replaced, the link kept
    if real.is_dir():
        raise UsageError(f"{option} {path} is a directory; give a file name")
    if _is_special(path) or (os.path.lexists(real) and not real.is_file()):
        raise UsageError(f"{option} {path} is not a regular file (a device, a fifo, a socket or a descriptor): "
                         f"rowlib writes a file beside its output and renames it"
                         + ("; --out - writes the CSV to standard output" if option == "--out" else ""))
    _check_writable_folder(real.parent, option, path)
    name_max = _name_max(real.parent)
    if len(os.fsencode(real.name)) + name_extra > name_max:
        raise UsageError(f"{option} {path}: the file name is {len(os.fsencode(real.name))} bytes; with the "
                         f"{name_extra} bytes rowlib adds to name its temporary files it must be at most "
                         f"{name_max - name_extra} on this file system")
    return real


def _input_places(inputs, sources) -> tuple[set, set]:
    """The inputs' files (real paths and (device, inode)) and their folders (real paths)."""
    files, folders = set(), set()
    for src in sources:
        if isinstance(src, (ImageFile, Video, RosBag)) and not src.live and os.path.exists(src.name):
            real = os.path.realpath(src.name)
            st = os.stat(real)
            files |= {real, (st.st_dev, st.st_ino)}
            folders.add(real if os.path.isdir(real) else os.path.dirname(real))
    folders |= {os.path.realpath(t) for t in map(str, inputs) if os.path.isdir(t)}
    return files, folders


def _is_input(path: Path, files: set) -> bool:
    if os.path.realpath(path) in files:
        return True
    try:
        st = os.stat(path)
    except OSError:
        return False
    return (st.st_dev, st.st_ino) in files


def _check_replaceable_csv(path: Path):
    """With --overwrite: ``path``, where it exists and is not empty, begins with rowlib's header line."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(_format_row(HEADER)))
    except FileNotFoundError:
        return
    except OSError as exc:
        raise UsageError(f"--overwrite: cannot read {path} ({exc.strerror or exc})") from None
    if head and head != _format_row(HEADER).encode():
        raise UsageError(f"--overwrite: {path} is not a rowlib measure CSV (it does not begin with the header line "
                         f"{_format_row(HEADER).strip()!r}): rowlib replaces only its own results; it is left as "
                         f"it is: move it or give another name")


def _check_outputs(args, out: Path | None, overlay: Path | None, sources) -> tuple[Path | None, Path | None, dict]:
    """Refuse outputs that would lose data or could not be written, before any file is created.

    Returns the CSV and overlay paths to write (a symbolic link's target) and the PNG overlays' name stems.
    """
    files, folders = _input_places(args.inputs, sources)
    if out is not None:
        out = _check_file_output(out, "--out", len(PARTIAL_SUFFIX) + len(SETTINGS_SUFFIX) + _TMP_NAME_EXTRA)
        partial = partial_path(out)
        for path in (out, partial):
            if _is_input(path, files):
                raise UsageError(f"--out {path} is one of the inputs: give another file name")
        if os.path.lexists(partial) and not partial.is_file():
            raise UsageError(f"--out {out}: {partial} is in the way and is not a regular file")
        if args.overwrite:
            for path in (out, partial):
                _check_replaceable_csv(path)
        if not (args.resume or args.overwrite):
            if out.exists():
                raise UsageError(f"{out} exists: pass --resume to measure only the frames it lacks, or --overwrite "
                                 f"to replace it")
            if partial.exists():
                raise UsageError(f"{partial} holds the rows of a run that did not end: pass --resume to go on with "
                                 f"it, or --overwrite to start again")
    stems = {}
    if overlay is None:
        return out, overlay, stems
    if out is not None and os.path.abspath(os.path.realpath(overlay)) in {
            str(p) for path in (out, partial_path(out)) for p in (path, settings_path(path))}:
        raise UsageError(f"--overlay {overlay} is the --out file or one rowlib writes beside it: give the overlays "
                         f"another name")
    if overlay.suffix.lower() in _OTHER_VIDEO_SUFFIXES:
        raise UsageError(f"--overlay {overlay}: rowlib writes a video overlay as .mp4 only; give a .mp4 name, or a "
                         f"folder name for one PNG per frame")
    if overlay.suffix.lower() == ".mp4":
        if args.resume:
            raise UsageError(f"--resume cannot append to the video {overlay}; use --overlay DIR for PNG frames")
        overlay = _check_file_output(overlay, "--overlay", _MP4_TMP_NAME_EXTRA)
        if _is_input(overlay, files):
            raise UsageError(f"--overlay {overlay} is one of the inputs: give another file name")
        if overlay.exists():
            if not args.overwrite:
                raise UsageError(f"{overlay} exists: pass --overwrite to replace it")
            if overlay.name not in _manifest(overlay.parent):
                raise UsageError(f"--overlay {overlay} exists and was not written by rowlib (it is not listed in "
                                 f"{overlay.parent / OVERLAY_MANIFEST}): rowlib replaces only its own overlays; "
                                 f"move it or give another file name")
        return out, overlay, stems
    if _is_special(overlay) or (os.path.lexists(overlay) and not overlay.is_dir()):
        raise UsageError(f"--overlay {overlay} is a file, not a folder (or give a .mp4 file name)")
    _check_writable_folder(overlay, "--overlay", overlay)
    if os.path.realpath(overlay) in folders:
        raise UsageError(f"--overlay {overlay} is a folder of the inputs: the overlays would mix with them; give "
                         f"another folder")
    if overlay.exists() and any(not e.startswith(".") for e in os.listdir(overlay)) and not (args.resume
                                                                                             or args.overwrite):
        raise UsageError(f"the overlay folder {overlay} already holds other files: pass --resume to add the "
                         f"missing frames, or --overwrite to replace the overlays rowlib wrote there")
    stems = _overlay_stems(sources, _name_max(overlay))
    foreign = _foreign_overlays(overlay, stems.values())
    if foreign:
        raise UsageError(f"the overlay folder {overlay} holds {len(foreign)} files named as this run's overlays "
                         f"that rowlib did not write (e.g. {foreign[0]}; {OVERLAY_MANIFEST} lists the ones it "
                         f"wrote): it replaces only its own; move them or give another folder")
    return out, overlay, stems


def _physical_memory_bytes() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _check_mask_frames(k: int, camera: Camera):
    """Refuse a --mask-frames whose masks (k bool masks and their int32 sum) cannot fit in this machine's memory."""
    need = (k + 4) * camera.height * camera.width
    have = _physical_memory_bytes()
    if have and need > have:
        raise UsageError(f"--mask-frames {k}: {k} masks of {camera.height}x{camera.width} px need "
                         f"{need / 1e9:.3g} GB, more than this machine's memory ({have / 1e9:.3g} GB)")


def _measure(args) -> int:
    out = None if args.out == "-" else Path(args.out)     # None: standard output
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
    if lines is not None and lines > camera.height:
        raise UsageError(f"--lines {lines}: the camera's frames have {camera.height} image rows: give at most "
                         f"{camera.height}, or --lines all")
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
        with warnings.catch_warnings(record=True) as caught:   # a method's warning is a note (none with --quiet)
            warnings.simplefilter("always")
            guidance = Guidance(camera, crop, method=args.method, target_ab=args.tint, **options)
        notes += [str(w.message) for w in caught]
    except ValueError as exc:
        raise UsageError(f"cannot set up the {args.method} method for this camera and crop: {exc}") from None

    if not (math.isfinite(args.fps) and args.fps > 0):
        raise UsageError(f"--fps must be a positive number, got --fps {args.fps!r}")
    _check_mask_frames(args.mask_frames, camera)
    if out is None and args.resume:
        raise UsageError("--resume goes on with a CSV file: it cannot with --out - (standard output)")
    # gate only ("none"): an IIR of gain 1 takes each accepted offset as it is and holds through the others
    model, alpha = ("iir", 1.0) if args.offset_filter == "none" else (args.offset_filter, 0.3)
    stream = TemporalGuidance(guidance, mask_frames=args.mask_frames,
                              offset_filter=OffsetFilter(1.0 / args.fps, model=model, alpha=alpha,
                                                         min_confidence=min_conf,
                                                         row_spacing_m=crop.row_spacing_m))

    try:
        sources, input_notes = open_inputs(args.inputs, topic=args.topic)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    notes += input_notes
    out, overlay_path, stems = _check_outputs(args, out, overlay_path, sources)
    done, kept, from_partial = {}, "", False
    settings = run_settings(camera, crop, method=args.method, lines="all" if lines is None else lines,
                            plant_size=args.plant_size, tint=args.tint, min_confidence=min_conf,
                            offset_filter=args.offset_filter, fps=args.fps, mask_frames=args.mask_frames,
                            overlay=None if overlay_path is None else os.path.realpath(overlay_path))
    if out is not None:
        for path in (out, partial_path(out)):
            read_settings(settings_path(path))      # refuses a file there that rowlib did not write
    if args.resume and out is not None:
        # go on with the rows of a run that did not end, else with OUT; both read and checked, never changed
        resumed = next((p for p in (partial_path(out), out) if p.exists()), None)
        if resumed is not None:
            done, kept = read_resume(resumed)
            from_partial = resumed != out
            _check_resumed_settings(resumed, settings, stopped=from_partial)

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

    csv_out = _CsvOut(out, kept=kept, settings=settings)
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
                # staged as the CSV's rows are; with --out - the rows are out as they are measured, and so are they
                overlay = _PngOverlays(overlay_path, stems, staged=out is not None, fresh=not from_partial)
        for src in sources:
            guidance.reset()            # the automatic tint (and plant volume) follow each input on its own
            stream.reset()              # and so do the masks averaged and the offset filter
            last_time_s = None
            seen = done.get(src.name, set())
            first = (max(seen) + 1) if (src.live and seen) else 0
            current = src.name
            started = False             # no frame accepted yet: no filtered offset to give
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
                started = started or not f.holding
                if overlay is not None:     # before the row: a row that --resume keeps has its overlay
                    overlay.write(frame.source, index, draw_overlay(rgb, camera, crop, m.offset_m, m.confidence,
                                                                    accepted))
                csv_out.write((_text_cell(frame.source), index, time_s, f"{m.offset_m:.4f}", f"{m.confidence:.4f}",
                               "true" if accepted else "false", f"{f.offset_m:.4f}" if started else "",
                               "true" if f.holding else "false"))
                n_ok += 1
                n_accepted += accepted
                if bar is not None:
                    bar.update()
                current = f"{src.name} after frame {index}"
            if not args.quiet:
                for note in src.notes:  # what reading the source found (a video shorter than it says, ...)
                    _err(f"rowlib measure: note: {note}", bar)
            current = None
    except UsageError:
        _close(csv_out, overlay, bar, clean=False)
        raise
    except KeyboardInterrupt as exc:
        return _interrupted(exc, csv_out, overlay, bar, out, n_ok)
    except Exception as exc:
        if isinstance(exc, SystemError) and isinstance(exc.__cause__, KeyboardInterrupt):
            # a Ctrl-C that landed in a compiled kernel comes back as "returned a result with an exception set"
            return _interrupted(exc.__cause__, csv_out, overlay, bar, out, n_ok)
        _close(csv_out, overlay, bar, clean=False)
        where = f" on {current}" if current else ""
        _err(f"rowlib measure: internal error{where}: {type(exc).__name__}: {exc}")
        if out is not None:
            _err(f"rowlib measure: {_stopped(csv_out, out, n_ok)}")
        if args.debug:
            traceback.print_exc()
        else:
            _err("rowlib measure: (run with --debug for the traceback)")
        return 1
    if n_ok == 0 and n_bad and not kept:
        # every input was unreadable (a typo in a path) and no run is gone on from: the earlier results are kept,
        # nothing is created (a --resume whose frames are all done ends its run, the unreadable ones named)
        _close(csv_out, overlay, bar, clean=False)
        _err(f"rowlib measure: no frame could be measured ({n_bad} not measured, named above): "
             f"{_stopped(csv_out, out, n_ok)}")
        return 2
    with signals_held() as held:    # the CSV and the overlays move into place together, whole
        _close(csv_out, overlay, bar, clean=True)
        if held:
            _err(f"rowlib measure: note: stopped as the run ended: {'standard output' if out is None else out} "
                 f"and the overlays are this run's, complete")
        if not args.quiet:
            _err(f"rowlib measure: {n_ok} frames measured, {n_accepted} accepted (confidence >= {min_conf:g}), "
                 f"{n_bad} not measured{' (named above)' if n_bad else ''}; wrote "
                 f"{'standard output' if out is None else out}")
    return 2 if n_bad else 0


def _interrupted(exc, csv_out, overlay, bar, out: Path | None, n_ok: int) -> int:
    """A stopped run: the outputs left as they were, what is where said, status 130 (143 for SIGTERM)."""
    _close(csv_out, overlay, bar, clean=False)
    what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
    _err(f"rowlib measure: {what}: {_stopped(csv_out, out, n_ok)}")
    return 143 if isinstance(exc, Terminated) else 130


def _stopped(csv_out, out: Path | None, n_ok: int) -> str:
    """What a stopped run left: the earlier output as it was, the rows measured in the .partial file."""
    if out is None:
        return f"standard output holds the {n_ok} frames measured so far, as whole rows"
    before = f"{out} is as it was" if out.exists() else f"{out} is not written"
    if not csv_out.kept_partial():
        return f"{before}; no frame was measured"
    return (f"{before}; {csv_out.partial} holds the {csv_out.rows_in_partial()} frames measured so far, as whole "
            f"rows (run again with --resume to go on)")


def _close(csv_out, overlay, bar, *, clean: bool):
    """End the outputs: renamed into place when the run ended (``clean``), else the earlier ones left as they were."""
    if bar is not None:
        bar.close()
    for output in (csv_out, overlay):
        if output is not None:
            output.commit() if clean else output.abandon()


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
exit status: 0 written from every frame read (the frames the fit leaves out,
an outlier or a frame without rows, are named in the summary); 2 some input
or frame could not be read (named on stderr; the camera file is written from
the others), no frame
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
    p.add_argument("--foliage-height", type=_metres, default=0.0, metavar="M",
                   help="height above the ground of the plants' green that the rows are seen by, metres, added "
                        "to the fitted height (default 0: seedlings, plants seen from above; upright plants seen "
                        "from the side: about half their height)")
    p.add_argument("--out", required=True, metavar="CAMERA.toml", help="the camera file to write (.toml or .json)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing camera file")
    p.add_argument("--overlay", metavar="DIR", help="draw the fitted rows and vanishing point on each frame: "
                   "one PNG per frame in DIR")
    p.add_argument("--topic", metavar="/NAME", help="image topic of the ROS bags (needed if a bag has several)")
    p.add_argument("--max-frames", type=_positive_int, default=50, metavar="N",
                   help="use at most the first N frames of each input (default 50)")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    return p


#: The first words of a TOML camera file that rowlib calibrate wrote (a JSON one holds only its keys).
_CALIBRATE_MARK = "# written by rowlib calibrate"
_CALIBRATE_KEYS = {"height_m", "tilt_deg", "fov_deg", "size", "dist"}


def _written_by_calibrate(path: Path) -> bool:
    """``path`` is a camera file of rowlib calibrate's: TOML beginning with its mark, or JSON of its keys only."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    if path.suffix.lower() == ".toml":
        return text.startswith(_CALIBRATE_MARK)
    try:
        data = json.loads(text)
    except ValueError:
        return False
    return isinstance(data, dict) and set(data) == _CALIBRATE_KEYS


def camera_file_text(camera: Camera, fit: MountFit, *, json_form: bool = False) -> str:
    """The camera file of a calibration: the keys :func:`load_camera` reads, the fit's uncertainty as comments (TOML)."""
    data = {"height_m": round(camera.height_m, 4), "tilt_deg": round(camera.tilt_deg, 3),
            "fov_deg": list(camera.fov_deg), "size": list(camera.size), "dist": list(camera.dist)}
    if json_form:
        return json.dumps(data, indent=2) + "\n"
    head = [f"{_CALIBRATE_MARK} from {len(fit.frames)} frames ({fit.n_used} used)",
            f"# height_m +- {fit.height_se_m:.4f}, tilt_deg +- {fit.tilt_se_deg:.3f} (standard errors); "
            f"rows' yaw {fit.yaw_deg:.2f} deg, roll {fit.roll_deg:.2f} deg (not in the camera)"]
    if fit.foliage_height_m:
        head.append(f"# height_m above the ground: the rows' green taken {fit.foliage_height_m:g} m above it")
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
    out = _check_file_output(out, "--out", _TMP_NAME_EXTRA)
    if out.exists():    # --overwrite: only a camera file that rowlib calibrate wrote is replaced
        try:
            load_camera(out)
        except UsageError as exc:
            raise UsageError(f"--overwrite: {out} is not a camera file rowlib reads ({exc}): rowlib replaces only "
                             f"files of the kind it writes; it is left as it is: move it or give another name") from None
        if not _written_by_calibrate(out):
            raise UsageError(f"--overwrite: {out} was not written by rowlib calibrate (it does not begin with "
                             f"{_CALIBRATE_MARK!r}, or holds other keys than it writes): a camera file of your own is "
                             f"left as it is: move it or give another name")
    overlay = Path(args.overlay) if args.overlay else None
    if overlay is not None and os.path.realpath(overlay) == str(out):
        raise UsageError(f"--overlay {overlay} is the --out file: give the overlays a folder of their own")
    if overlay is not None and (_is_special(overlay) or (os.path.lexists(overlay) and not overlay.is_dir())):
        raise UsageError(f"--overlay {overlay} is a file, not a folder")
    if overlay is not None and overlay.suffix.lower() in (".mp4",) + _OTHER_VIDEO_SUFFIXES:
        raise UsageError(f"--overlay {overlay}: rowlib calibrate draws one PNG per frame in a folder; give a folder "
                         f"name")
    if overlay is not None:
        _check_writable_folder(overlay, "--overlay", overlay)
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
    _, folders = _input_places(args.inputs, sources)
    if overlay is not None and os.path.realpath(overlay) in folders:
        raise UsageError(f"--overlay {overlay} is a folder of the inputs: the overlays would be read as frames by "
                         f"the next calibration; give another folder")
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
        fit = fit_mount(frames, crop.row_spacing_m, fov_deg=args.fov, dist=args.dist, names=names,
                        foliage_height_m=args.foliage_height)
    except ValueError as exc:
        raise UsageError(f"cannot calibrate from these frames: {exc}") from None
    camera = fit.camera
    text = camera_file_text(camera, fit, json_form=out.suffix.lower() == ".json")
    atomic_write(out, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    load_camera(out)  # what rowlib measure --camera will read: fail here, not there
    if overlay is not None:
        pngs = _PngOverlays(overlay, _overlay_stems(sources, _name_max(overlay)))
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
    with sigterm_interrupts():     # SIGTERM stops the run as Ctrl-C does
        try:
            return _calibrate(args) if args.command == "calibrate" else _measure(args)
        except UsageError as exc:
            _err(f"rowlib {args.command}: error: {exc}")
            return 2
        except KeyboardInterrupt as exc:  # before the loop: nothing written yet
            _err(f"rowlib {args.command}: interrupted before any frame was {args.command}d")
            return 143 if isinstance(exc, Terminated) else 130
        except Exception as exc:
            if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
                # a file system's refusal on a named file (a full disk): not a fault of rowlib's; the earlier
                # results stay as they were
                _err(f"rowlib {args.command}: error: {exc.strerror}: {exc.filename}")
                return 1
            _err(f"rowlib {args.command}: internal error: {type(exc).__name__}: {exc}")
            if args.debug:
                traceback.print_exc()
            else:
                _err(f"rowlib {args.command}: (run with --debug for the traceback)")
            return 1
