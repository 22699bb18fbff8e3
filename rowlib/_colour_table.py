"""The Lab-ellipse segmentation of every 8-bit RGB colour, as a table (sections 2.1, 3.4).

:func:`~rowlib.segmentation.segment_lab` is a per-pixel function: a pixel's
mask bit depends only on its colour (OpenCV's float RGB->Lab gives the same
value for a colour wherever it sits in the image; the tests check this on twin
frames and random images). So for one (target tint, radii) the mask of any
frame is a look-up in a table of the 2**24 colours, and the table holds
``segment_lab``'s own bits.

Building it by running ``segment_lab`` on all 2**24 colours takes 0.25 s or
more, too long for a tint that follows the light (:mod:`rowlib._tint`). The
build here is exact and costs about 10 ms with the numba kernels (0.1 s in
numpy), after one-time passes of about a second:

* once per process, :func:`colour_cells` converts every colour to Lab (the
  same OpenCV call as ``segment_lab``) and keeps, per colour, its *unit cell*
  ``(floor(a*), floor(b*))`` as one uint16 (32 MB); the numba engine also
  keeps the colours grouped by cell, :func:`colour_index` (64 MB more);
* per (tint, radii), each of the 256 x 256 cells is classified from its
  corners: wholly inside the ellipse, wholly outside, or on its boundary,
  with a safety margin of :data:`CELL_MARGIN` on the ellipse's equation
  ``((a - a0) / ra)**2 + ((b - b0) / rb)**2`` (float32 rounding moves it by
  less than 1e-6);
* a colour in an inside cell is plant, in an outside cell not; only the
  colours of boundary cells (a few per cent) go through ``segment_lab``
  itself. The numba engine starts from the cached table of the nearest tint
  with the same radii and rewrites only the colours of the cells whose
  status changed, and of the boundary cells.

So the table is the one ``segment_lab`` gives colour by colour (the tests
compare the two, whole tables, for several tints and radii, built from
nothing and from a neighbour). Tables are cached per (tint, radii) in this
process: :data:`BITS_CACHE` tables of 2 MB as bits (the numba engine) and
:data:`BOOL_CACHE` of 16 MB as bools (the numpy engine).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from functools import lru_cache

import cv2
import numpy as np

from . import _kernels
from ._validate import check_rgb
from .segmentation import rgb_to_lab, segment_lab

__all__ = ["LUT_SIZE", "CELL_MARGIN", "BITS_CACHE", "BOOL_CACHE", "table_key", "colour_cells",
           "colour_index", "segmentation_lut", "segmentation_bits", "clear_tables", "segment_lut", "codes_to_rgb",
           "INDEX"]

#: Entries of a table: every 8-bit RGB colour, code ``r | g << 8 | b << 16``.
LUT_SIZE = 1 << 24
#: Margin on the ellipse's equation (1 on the boundary) inside which a cell is evaluated colour by colour.
CELL_MARGIN = 1e-4
#: An RGBA pixel (alpha 255) read as one signed little-endian word: r | g << 8 | b << 16 | 255 << 24,
#: which is its colour code minus 2**24, a table index counted from the end (``numpy.take(mode="wrap")``).
INDEX = np.dtype("<i4")
#: Tables kept per process: as bits (2 MB each) and as bools (16 MB each).
BITS_CACHE, BOOL_CACHE = 16, 4
#: Columns of the image in which the colours of the boundary cells are converted to Lab.
_BOUNDARY_COLS = 4096
#: The tables as bits, key -> (bits, cells' status), least recently used first; one lock for all threads.
_BITS: OrderedDict = OrderedDict()
_BITS_LOCK = threading.Lock()


def table_key(target_ab, radius_ab) -> tuple:
    """``(a0, b0, ra, rb)`` as floats, validated with :func:`segment_lab`'s own messages."""
    try:
        a0, b0 = (float(v) for v in target_ab)
    except (TypeError, ValueError):
        raise ValueError(f"target_ab must be a pair (a, b), got target_ab={target_ab!r}") from None
    try:
        ra, rb = (float(v) for v in radius_ab)
    except (TypeError, ValueError):
        raise ValueError(f"radius_ab must be a pair (ra, rb), got radius_ab={radius_ab!r}") from None
    segment_lab(np.zeros((1, 1, 3), np.uint8), target_ab=(a0, b0), radius_ab=(ra, rb))
    return a0, b0, ra, rb


def codes_to_rgb(codes) -> np.ndarray:
    """The colours of codes ``r | g << 8 | b << 16`` as a ``(1, n, 3)`` uint8 image."""
    codes = np.asarray(codes, np.int64)
    return np.stack([codes & 255, (codes >> 8) & 255, codes >> 16], axis=-1).astype(np.uint8)[None]


@lru_cache(maxsize=1)
def colour_cells():
    """The unit Lab cell of every colour, computed once per process.

    Returns
    -------
    cells : (2**24,) uint16 ndarray, read-only
        ``(floor(a*) + 128) << 8 | (floor(b*) + 128)`` of colour code
        ``r | g << 8 | b << 16``, with a* and b* as :func:`rgb_to_lab` gives them.
    counts : (65536,) int64 ndarray, read-only
        Colours per cell.
    """
    level = np.arange(256, dtype=np.uint8)
    img = np.empty((256, 256, 3), np.uint8)
    img[..., 0] = level[None, :]   # r: the low byte of the code
    img[..., 1] = level[:, None]   # g: the middle byte
    cells = np.empty(LUT_SIZE, np.uint16)
    for b in range(256):
        img[..., 2] = b
        lab = rgb_to_lab(img)
        # sRGB's a* and b* lie within [-108, 99]: the floors fit in a byte after + 128
        fa = np.floor(lab[..., 1]).astype(np.int32) + 128
        fb = np.floor(lab[..., 2]).astype(np.int32) + 128
        cells[b << 16:(b + 1) << 16] = (fa << 8 | fb).ravel()
    counts = np.bincount(cells, minlength=1 << 16)
    cells.setflags(write=False)
    counts.setflags(write=False)
    return cells, counts


def _cell_status(a0, b0, ra, rb) -> np.ndarray:
    """Per unit cell: 0 wholly outside the ellipse, 1 wholly inside, 2 on its boundary (65536 uint8)."""
    # the operands segment_lab uses, in float32, then the cell's extremes of the equation in float64
    a0f, b0f = float(np.float32(a0)), float(np.float32(b0))
    ia, ib = float(np.float32(1 / ra)), float(np.float32(1 / rb))
    lo = np.arange(256, dtype=np.float64) - 128          # the cell [lo, lo + 1) of floor value lo
    hi = lo + 1

    def extremes(c, inv):
        near = (np.clip(c, lo, hi) - c) * inv
        far = np.maximum(np.abs(lo - c), np.abs(hi - c)) * inv
        return near * near, far * far

    na, fa = extremes(a0f, ia)
    nb, fb = extremes(b0f, ib)
    q_min = na[:, None] + nb[None, :]
    q_max = fa[:, None] + fb[None, :]
    status = np.full((256, 256), 2, np.uint8)
    status[q_max <= 1.0 - CELL_MARGIN] = 1
    status[q_min >= 1.0 + CELL_MARGIN] = 0
    return status.ravel()


def _boundary_bits(key, codes) -> np.ndarray:
    """``segment_lab`` itself on the colours ``codes`` (bool per code)."""
    a0, b0, ra, rb = key
    if len(codes) == 0:
        return np.zeros(0, bool)
    return segment_lab(codes_to_rgb(codes), target_ab=(a0, b0), radius_ab=(ra, rb))[0]


def segmentation_lut(target_ab, radius_ab) -> np.ndarray:
    """The Lab-ellipse mask of every 8-bit RGB colour, exactly :func:`segment_lab`'s.

    Parameters
    ----------
    target_ab : (float, float)
        Target tint (a*, b*), CIE units.
    radius_ab : (float, float)
        Ellipse radii (ra, rb), CIE units.

    Returns
    -------
    lut : (2**24,) bool ndarray, read-only
        ``lut[r | g << 8 | b << 16]`` is ``segment_lab`` of the colour (r, g, b);
        cached per (tint, radii), up to :data:`BOOL_CACHE` tables.

    Examples
    --------
    >>> lut = segmentation_lut((-50.0, 45.0), (15.0, 40.0))
    >>> bool(lut[40 | 160 << 8 | 40 << 16]), bool(lut[0])
    (True, False)
    """
    return _cached_lut(table_key(target_ab, radius_ab))


def segmentation_bits(target_ab, radius_ab) -> np.ndarray:
    """:func:`segmentation_lut` as bits: code ``c`` is bit ``c & 7`` of byte ``c >> 3`` (2 MB, read-only).

    Built by the numba kernels (:func:`rowlib._kernels.update_bits`) from the
    cached table of the nearest tint with the same radii; cached per (tint,
    radii), up to :data:`BITS_CACHE` tables (the least recently used goes).
    """
    key = table_key(target_ab, radius_ab)
    with _BITS_LOCK:
        hit = _BITS.get(key)
        if hit is None:
            hit = _BITS[key] = _build_bits(key)
            if len(_BITS) > BITS_CACHE:
                _BITS.popitem(last=False)
        else:
            _BITS.move_to_end(key)
        return hit[0]


@lru_cache(maxsize=BOOL_CACHE)
def _cached_lut(key):
    cells, _ = colour_cells()
    status = _cell_status(*key)
    by_colour = np.take(status, cells)
    lut = by_colour == 1
    codes = np.flatnonzero(by_colour == 2)
    lut[codes] = _boundary_bits(key, codes)
    lut.setflags(write=False)
    return lut


@lru_cache(maxsize=1)
def colour_index():
    """The colour codes grouped by unit cell (numba engine), computed once per process from :func:`colour_cells`.

    Returns
    -------
    by_cell : (2**24,) int32 ndarray, read-only
        Every colour code once, cell after cell, ascending within a cell.
    starts : (65537,) int64 ndarray, read-only
        The codes of cell ``k`` are ``by_cell[starts[k]:starts[k + 1]]``.
    """
    cells, counts = colour_cells()
    starts = np.zeros((1 << 16) + 1, np.int64)
    np.cumsum(counts, out=starts[1:])
    by_cell = np.empty(LUT_SIZE, np.int32)
    _kernels.cell_order(cells, by_cell)
    by_cell.setflags(write=False)
    starts.setflags(write=False)
    return by_cell, starts


def _build_bits(key):
    """The table of ``key`` as bits, and its cells' status, from the cached table of the nearest tint."""
    by_cell, starts = colour_index()
    _, counts = colour_cells()
    status = _cell_status(*key)
    a0, b0, ra, rb = key
    # the base: the cached table of the same radii whose tint is nearest, counted in radii (its cells
    # that keep their status are not read); without one, the table of no colour inside
    near = [(abs(k[0] - a0) / ra + abs(k[1] - b0) / rb, k) for k in _BITS if k[2:] == key[2:]]
    if near:
        base_bits, base_status = _BITS[min(near)[1]]
        bits = base_bits.copy()
    else:
        # filled, not np.zeros: every page of the table is written here, none faulted in by a first look-up
        bits, base_status = np.empty(LUT_SIZE // 8, np.uint8), np.zeros_like(status)
        bits.fill(0)
    n = int(counts[status == 2].sum())
    # the boundary colours in an image of rows (OpenCV spreads the rows' conversion over the cores;
    # a colour's Lab does not depend on where it sits), black after the last
    rgb = np.zeros((max(-(-n // _BOUNDARY_COLS), 1), _BOUNDARY_COLS, 3), np.uint8)
    codes = np.empty(n, np.int32)
    found = _kernels.update_bits(by_cell, starts, status, base_status, bits, codes, rgb.reshape(-1, 3))
    assert found == n
    if n:   # segment_lab itself on the colours of the boundary cells
        inside = segment_lab(rgb, target_ab=(a0, b0), radius_ab=(ra, rb)).ravel()[:n]
        _kernels.set_bits(bits, codes, inside.view(np.uint8))
    bits.setflags(write=False)
    status.setflags(write=False)
    return bits, status


def clear_tables():
    """Forget every cached table of both engines (to time their builds)."""
    with _BITS_LOCK:
        _BITS.clear()
    _cached_lut.cache_clear()


def segment_lut(rgb, lut) -> np.ndarray:
    """Plant mask of an RGB image through a table of :func:`segmentation_lut`.

    Equal to ``segment_lab(rgb, target_ab=..., radius_ab=...)`` for the table's
    tint and radii.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
    lut : (2**24,) bool ndarray

    Returns
    -------
    mask : (H, W) bool ndarray

    Examples
    --------
    >>> lut = segmentation_lut((-50.0, 45.0), (15.0, 40.0))
    >>> img = np.zeros((1, 2, 3), np.uint8); img[0, 0] = (40, 160, 40)
    >>> segment_lut(img, lut)
    array([[ True, False]])
    """
    check_rgb(rgb)
    lut = np.asarray(lut)
    if lut.shape != (LUT_SIZE,) or lut.dtype != np.bool_:
        raise ValueError(f"lut must be a ({LUT_SIZE},) bool array, got {lut.dtype} {lut.shape}")
    index = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2RGBA).view(INDEX)[..., 0]
    return np.take(lut, index, mode="wrap")   # code - 2**24 -> code
