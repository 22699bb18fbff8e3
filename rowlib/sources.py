"""Frame sources for ``rowlib measure``: still images, videos, cameras and ROS bags.

Not a part of the paper: how a user's own frames reach :class:`~rowlib.Guidance`.
:func:`open_inputs` turns the command line's INPUT arguments into
:class:`Source` objects; iterating :meth:`Source.frames` yields one
:class:`Frame` per frame, in order: ``(source, frame, time_s, rgb, error)``,
where ``rgb`` is an ``(H, W, 3)`` uint8 RGB image, or None and ``error`` says
in a few words why that frame cannot be measured (unreadable, missing,
grayscale, too small, undecodable). A bad frame never stops a source; the
caller names it and goes on.

Inputs
------
- an image file (anything OpenCV decodes; EXIF orientation is applied);
- a folder: its image files (by extension, see :data:`IMAGE_EXTENSIONS`), in
  natural order (``2.png`` before ``10.png``); a folder holding
  ``metadata.yaml`` is a ROS 2 bag;
- a glob (``'frames/*.jpg'``, ``'**'`` recurses, never into a symbolic link
  to a folder), in natural order; a file reached by two paths is read once;
- a video file (by extension, :data:`VIDEO_EXTENSIONS`), read with
  ``cv2.VideoCapture``; ``time_s`` is ``frame / fps``;
- a camera index (an integer such as ``0``): ``cv2.VideoCapture(index)``,
  ``time_s`` the seconds since the first frame;
- a ROS 2 bag folder (or a ROS 1 ``.bag`` file), read with the pure-Python
  ``rosbags`` package: messages ``sensor_msgs/msg/Image`` (encodings rgb8,
  bgr8, rgba8, bgra8; mono8 and other single-channel encodings are refused as
  grayscale) and ``sensor_msgs/msg/CompressedImage`` on one topic;
  ``time_s`` is the record time since the start of the bag.

Grayscale frames (one channel, or three equal channels) are refused: the Lab
segmentation of section 2.1 needs colour. A video that ends before the frame
count it declares, or an animated image of which only the first frame is
read, adds a note to :attr:`Source.notes` saying how many frames were read.
"""

from __future__ import annotations

import glob
import math
import os
import re
import time
from pathlib import Path
from typing import Iterator, NamedTuple

import cv2
import numpy as np

__all__ = ["Frame", "Source", "ImageFile", "Video", "LiveCamera", "RosBag", "open_inputs",
           "decode_image", "check_frame", "IMAGE_EXTENSIONS", "VIDEO_EXTENSIONS", "MIN_SIZE_PX"]

#: File name endings read as still images in a folder.
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".jpe", ".bmp", ".dib", ".tif", ".tiff", ".webp", ".jp2",
                    ".pbm", ".pgm", ".ppm", ".pnm", ".sr", ".ras", ".avif")
#: File name endings read as videos.
VIDEO_EXTENSIONS = (".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm", ".mpg", ".mpeg", ".wmv", ".flv",
                    ".3gp", ".ogv", ".mts", ".m2ts", ".ts")
#: Smallest frame measured, (H, W) pixels: below this no method sees a row
#: pattern (the pattern method's median and dilation alone span 9 pixels).
MIN_SIZE_PX = (16, 16)
#: Largest camera index: OpenCV reads an index of 100 or more as a capture
#: backend (``cv2.CAP_*``, multiples of 100) plus a camera.
MAX_CAMERA_INDEX = 99

_GLOB_CHARS = re.compile(r"[*?\[]")


class Frame(NamedTuple):
    """One frame of a source.

    Attributes
    ----------
    source : str
        The file, folder entry, ``camera:N`` or bag the frame comes from.
    frame : int or None
        Index of the frame in its source (0 for a still image); None for an
        error about the whole source (a video or bag that cannot be opened).
    time_s : float or None
        Time of the frame in its source, seconds; None for still images.
    rgb : (H, W, 3) uint8 ndarray or None
        The frame, RGB; None when ``error`` is set.
    error : str or None
        Why the frame cannot be measured.
    """

    source: str
    frame: int | None
    time_s: float | None
    rgb: np.ndarray | None
    error: str | None = None


def check_frame(rgb: np.ndarray) -> str | None:
    """Why the colour frame ``rgb`` (H, W, 3) cannot be measured, or None if it can."""
    h, w = rgb.shape[:2]
    if h < MIN_SIZE_PX[0] or w < MIN_SIZE_PX[1]:
        return f"too small: {h}x{w} px (HxW), the minimum is {MIN_SIZE_PX[0]}x{MIN_SIZE_PX[1]}"
    if _equal_channels(rgb):
        return "grayscale: its three colour channels are equal (the segmentation needs colour)"
    return None


def _equal_channels(img) -> bool:
    return bool(np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 1], img[..., 2]))


def decode_image(data: bytes) -> tuple[np.ndarray | None, str | None]:
    """Decode an encoded image (PNG, JPEG, ...) to RGB, or say why not.

    Decoded as colour (8 bits, EXIF orientation applied); a frame whose three
    channels come out equal is decoded again with ``cv2.IMREAD_UNCHANGED`` to
    tell a single-channel file from a colour file of gray pixels.

    Returns
    -------
    rgb : (H, W, 3) uint8 ndarray or None
    error : str or None
    """
    if len(data) == 0:
        return None, "undecodable: empty file"
    buf = np.frombuffer(data, np.uint8)
    try:
        bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    except cv2.error:
        bgr = None
    if bgr is None:
        return None, "undecodable: not an image OpenCV can read, or a damaged file"
    if _equal_channels(bgr):
        raw = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
        if raw is not None and (raw.ndim == 2 or raw.shape[2] <= 2):
            return None, "grayscale: a single-channel image (the segmentation needs colour)"
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    return rgb, check_frame(rgb)


def _natural_key(path: str):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path)]


def _read_error(exc: OSError) -> str:
    if isinstance(exc, FileNotFoundError):
        return "missing: no such file"
    if isinstance(exc, PermissionError):
        return "unreadable: permission denied"
    if isinstance(exc, IsADirectoryError):
        return "unreadable: is a directory"
    return f"unreadable: {exc.strerror or exc}"


class Source:
    """A sequence of frames: subclasses yield :class:`Frame` from :meth:`frames`.

    Attributes
    ----------
    name : str
        The ``source`` column of the frames.
    live : bool
        A camera: frames are not the same on another run.
    fps : float or None
        Frame rate, where the source has one.
    """

    name: str = ""
    live: bool = False
    fps: float | None = None

    @property
    def notes(self) -> list[str]:
        """What reading the frames found that the user should know (a video shorter than it says, ...)."""
        return self.__dict__.setdefault("_notes", [])

    def __len__(self) -> int:
        """Number of frames, 0 when unknown."""
        return 0

    def frames(self, *, skip=frozenset(), max_frames: int | None = None) -> Iterator[Frame]:
        """Yield the frames whose index is not in ``skip``, at most ``max_frames`` of the source."""
        raise NotImplementedError


class BadInput(Source):
    """An input that yields nothing but the reason it cannot be read."""

    def __init__(self, name: str, error: str):
        self.name, self.error = name, error

    def frames(self, *, skip=frozenset(), max_frames=None):
        yield Frame(self.name, None, None, None, self.error)


class ImageFile(Source):
    """One still image file (frame 0)."""

    def __init__(self, path: str):
        self.name = str(path)

    def __len__(self):
        return 1

    def frames(self, *, skip=frozenset(), max_frames=None):
        if 0 in skip or max_frames == 0:
            return
        try:
            data = Path(self.name).read_bytes()
        except OSError as exc:
            yield Frame(self.name, 0, None, None, _read_error(exc))
            return
        rgb, error = decode_image(data)
        n = _frame_count(self.name, data)
        if n > 1 and error is None:
            self.notes.append(f"{self.name}: an animated or multi-page image of {n} frames: only its first frame "
                              f"is read (1 of {n} frames)")
        yield Frame(self.name, 0, None, None if error else rgb, error)


def _frame_count(path: str, data: bytes) -> int:
    """Frames of an encoded image that may hold several (APNG, animated WebP, GIF, TIFF); 1 for the others."""
    head = data[:4096]
    maybe = ((head.startswith(b"\x89PNG") and b"acTL" in head) or (head[:4] == b"RIFF" and b"ANIM" in head[:64])
             or head[:4] in (b"II*\x00", b"MM\x00*") or head.startswith(b"GIF8"))
    if not maybe:
        return 1
    try:
        return int(cv2.imcount(path))
    except cv2.error:
        return 1


class Video(Source):
    """A video file read with ``cv2.VideoCapture``; ``time_s`` is ``frame / fps``."""

    def __init__(self, path: str):
        self.name = str(path)
        self._target = self.name
        self.fps = None
        self._count = 0
        cap = cv2.VideoCapture(self._target)
        try:
            if cap.isOpened():
                fps = cap.get(cv2.CAP_PROP_FPS)
                self.fps = float(fps) if fps and math.isfinite(fps) and fps > 0 else None
                count = cap.get(cv2.CAP_PROP_FRAME_COUNT)
                self._count = int(count) if count and math.isfinite(count) and count > 0 else 0
        finally:
            cap.release()

    def __len__(self):
        return self._count

    def _open(self):
        return cv2.VideoCapture(self._target)

    def _time(self, index, start):
        return index / self.fps if self.fps else None

    def _open_error(self):
        if not os.path.exists(self.name):
            return "missing: no such file"
        if os.path.isdir(self.name):
            return "unreadable: is a directory"
        if not os.access(self.name, os.R_OK):
            return "unreadable: permission denied"
        return "undecodable: OpenCV cannot open this video"

    def frames(self, *, skip=frozenset(), max_frames=None):
        cap = self._open()
        try:
            if not cap.isOpened():
                yield Frame(self.name, None, None, None, self._open_error())
                return
            index, start = 0, time.monotonic()
            while max_frames is None or index < max_frames:
                if not cap.grab():
                    break
                if index not in skip:
                    t = self._time(index, start)
                    ok, bgr = cap.retrieve()
                    if not ok or bgr is None:
                        yield Frame(self.name, index, t, None, "undecodable: OpenCV cannot decode this frame")
                    elif bgr.ndim == 2 or bgr.shape[2] == 1:
                        yield Frame(self.name, index, t, None, "grayscale: a single-channel frame")
                    else:
                        rgb = cv2.cvtColor(bgr[..., :3], cv2.COLOR_BGR2RGB)
                        error = check_frame(rgb)
                        yield Frame(self.name, index, t, None if error else rgb, error)
                index += 1
            if index == 0:
                yield Frame(self.name, None, None, None, "undecodable: the video has no frame OpenCV can read")
            elif index < self._count and (max_frames is None or index < max_frames):
                self.notes.append(f"{self.name}: the video ends after {index} frames, before the {self._count} "
                                  f"frames it declares (a cut or damaged file?): {index} frames read")
        finally:
            cap.release()


class LiveCamera(Video):
    """A camera by its index (``cv2.VideoCapture(index)``); ``time_s`` counts from the first frame."""

    live = True

    def __init__(self, index: int):
        self.name = f"camera:{index}"
        self._target = int(index)
        self.fps, self._count = None, 0

    def _time(self, index, start):
        return time.monotonic() - start

    def _open_error(self):
        return f"unreadable: OpenCV cannot open camera {self._target}"


class RosBag(Source):
    """The images of one topic of a ROS 2 bag folder (or ROS 1 ``.bag`` file), read with ``rosbags``.

    Parameters
    ----------
    path : str
        The bag.
    topic : str, optional
        The image topic; needed only when the bag has several.

    Raises
    ------
    ValueError
        When the bag cannot be opened or the topic is missing or ambiguous.
    """

    IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")

    def __init__(self, path: str, topic: str | None = None):
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore

        self.name = str(path)
        self._typestore = get_typestore(Stores.LATEST)
        try:
            with AnyReader([Path(path)], default_typestore=self._typestore) as reader:
                topics = {c.topic: c.msgtype for c in reader.connections}
                self._start_ns = reader.start_time
                images = sorted(t for t, m in topics.items() if m in self.IMAGE_TYPES)
                if topic is None:
                    if len(images) != 1:
                        raise ValueError(f"the bag has {len(images)} image topics {images}: choose one with --topic")
                    topic = images[0]
                elif topic not in topics:
                    raise ValueError(f"the bag has no topic {topic!r}; its image topics: {images}")
                elif topics[topic] not in self.IMAGE_TYPES:
                    raise ValueError(f"topic {topic!r} holds {topics[topic]}, not one of {list(self.IMAGE_TYPES)}")
                self._count = sum(c.msgcount for c in reader.connections if c.topic == topic)
        except (AnyReaderError, OSError) as exc:
            raise ValueError(f"not a readable ROS bag: {exc}") from None
        self.topic = topic

    def __len__(self):
        return self._count

    def frames(self, *, skip=frozenset(), max_frames=None):
        from rosbags.highlevel import AnyReader

        with AnyReader([Path(self.name)], default_typestore=self._typestore) as reader:
            conns = [c for c in reader.connections if c.topic == self.topic]
            for index, (conn, stamp_ns, raw) in enumerate(reader.messages(connections=conns)):
                if max_frames is not None and index >= max_frames:
                    break
                if index in skip:
                    continue
                t = (stamp_ns - self._start_ns) / 1e9
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except Exception as exc:  # rosbags raises its own serde errors
                    yield Frame(self.name, index, t, None, f"undecodable: message cannot be read ({exc})")
                    continue
                if conn.msgtype.endswith("CompressedImage"):
                    rgb, error = decode_image(bytes(msg.data))
                else:
                    rgb, error = image_message_to_rgb(msg)
                yield Frame(self.name, index, t, None if error else rgb, error)


def image_message_to_rgb(msg) -> tuple[np.ndarray | None, str | None]:
    """A ``sensor_msgs/msg/Image`` as an RGB array, or why not (see :func:`decode_image`)."""
    enc = str(msg.encoding).lower()
    channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4}
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if enc in ("mono8", "mono16", "8uc1", "16uc1", "32fc1") or enc.startswith("bayer"):
        return None, f"grayscale: a single-channel image (encoding {msg.encoding})"
    if enc not in channels:
        return None, f"undecodable: unsupported image encoding {msg.encoding!r} (rgb8, bgr8, rgba8, bgra8)"
    n = channels[enc]
    data = np.asarray(msg.data, dtype=np.uint8)
    if h == 0 or w == 0 or step < w * n or data.size < h * step:
        return None, f"undecodable: {data.size} bytes for a {h}x{w} {msg.encoding} image with step {step}"
    img = data[: h * step].reshape(h, step)[:, : w * n].reshape(h, w, n)
    if enc.startswith("bgr"):
        img = img[..., 2::-1]
    rgb = np.ascontiguousarray(img[..., :3])
    return rgb, check_frame(rgb)


def _is_bag(path: Path) -> bool:
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or (path.is_file() and path.suffix == ".bag")


def _source_for_path(path: Path, topic) -> Source:
    if _is_bag(path):
        try:
            return RosBag(str(path), topic)
        except ValueError as exc:
            return BadInput(str(path), f"unreadable: {exc}")
    if path.suffix.lower() in VIDEO_EXTENSIONS and not path.is_dir():
        return Video(str(path))
    return ImageFile(str(path))


def open_inputs(inputs, *, topic: str | None = None) -> tuple[list[Source], list[str]]:
    """The sources of the command line's INPUT arguments, in order.

    Parameters
    ----------
    inputs : list of str
        Image files, folders, globs, video files, camera indices, ROS bags.
    topic : str, optional
        Image topic of the ROS bags.

    Returns
    -------
    sources : list of Source
        One per file, camera or bag; an input that cannot be read is a source
        that yields only its error, so that it is reported with the frames.
    notes : list of str
        What the caller should tell the user (skipped files, a file given
        twice or reached by two paths: measured once). What reading a
        source finds later is in its :attr:`Source.notes`.

    Raises
    ------
    ValueError
        For a folder that cannot be listed, or a number that is neither a
        file nor a camera index (0 to :data:`MAX_CAMERA_INDEX`): nothing of
        such an input could be measured.
    """
    sources, notes, seen = [], [], {}

    def add(src):
        key = _identity(src.name) if not src.live else src.name
        if src.name in seen or key in seen:
            first = seen.get(src.name) or seen[key]
            notes.append(f"{src.name} is given more than once: measured once" if first == src.name else
                         f"{src.name} is the file {first}, reached by another path: measured once, as {first}")
            return
        seen[src.name] = seen[key] = src.name
        sources.append(src)

    for text in inputs:
        text = str(text)
        path = Path(text)
        if text.isascii() and text.isdigit() and not path.exists():
            if int(text) > MAX_CAMERA_INDEX:
                raise ValueError(f"INPUT {text}: no such file, and not a camera index (0 to {MAX_CAMERA_INDEX})")
            add(LiveCamera(int(text)))
        elif path.is_dir() and not _is_bag(path):
            try:
                entries = sorted(os.listdir(path), key=_natural_key)
            except OSError as exc:
                raise ValueError(f"INPUT {text}: cannot list the folder ({exc.strerror or exc})") from None
            images = [e for e in entries if Path(e).suffix.lower() in IMAGE_EXTENSIONS]
            others = [e for e in entries if e not in images and not e.startswith(".")]
            if others:
                notes.append(f"{text}: skipped {len(others)} entries that are not images by their name "
                             f"(e.g. {others[0]!r}); name them as inputs to measure them")
            if not images:
                add(BadInput(text, "missing: the folder holds no image file"))
            for e in images:
                add(_source_for_path(path / e, topic))
        elif path.exists():
            add(_source_for_path(path, topic))
        elif _GLOB_CHARS.search(text):
            matches = sorted(_glob(text), key=_natural_key)
            matches = [m for m in matches if not Path(m).is_dir() or _is_bag(Path(m))]
            if not matches:
                add(BadInput(text, "missing: no file matches this pattern"))
            for m in matches:
                add(_source_for_path(Path(m), topic))
        else:
            add(BadInput(text, "missing: no such file or directory"))
    return sources, notes


def _identity(name: str):
    """The file ``name`` is, whatever the path: (device, inode), or the name when it cannot be looked at."""
    try:
        st = os.stat(name)
    except (OSError, ValueError):
        return name
    return st.st_dev, st.st_ino


def _glob(pattern: str) -> list[str]:
    """``glob.glob(pattern, recursive=True)``, except that ``**`` never enters a symbolic link to a folder.

    (``glob.glob`` follows them, so that a link to a parent folder repeats the tree until the paths grow too
    long: an endless-looking run and every image many times.)
    """
    if "**" not in pattern:
        return glob.glob(pattern)
    absolute = pattern.startswith(os.sep)
    bases = [os.sep] if absolute else [""]
    for part in pattern.split(os.sep)[1 if absolute else 0:]:
        if part != "**":
            bases = [m for base in bases for m in glob.glob(os.path.join(glob.escape(base), part) if base else part)]
            continue
        found = []  # every folder and file below the bases, as glob's "**" (no hidden names), links not entered
        for base in bases:
            if not os.path.isdir(base or os.curdir):
                continue
            for root, dirs, files in os.walk(base or os.curdir, followlinks=False):
                dirs[:] = sorted(d for d in dirs if not d.startswith(".") and not os.path.islink(os.path.join(root, d)))
                rel = "" if root == os.curdir else (root if base else os.path.relpath(root))
                found.append(rel)
                found += [os.path.join(rel, f) for f in files if not f.startswith(".")]
        bases = found
    return [b for b in dict.fromkeys(bases) if b]
