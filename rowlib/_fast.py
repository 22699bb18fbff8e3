"""The fast engines of :class:`~rowlib.guidance.Guidance`: the reference's measurements, faster (section 3.4).

:class:`FastPath` gives, frame by frame and for a given tint, *exactly* the
masks, analysed rows, scores and measurements of the straightforward
implementation (``Guidance(..., engine="reference")``), and moves every piece
of work that does not change between frames to construction:

Segmentation by a table over every RGB colour
    :mod:`rowlib._colour_table` holds ``segment_lab``'s bit of every 8-bit
    colour for a (tint, radii), so a pixel's mask bit is one look-up of its
    colour code ``r | g << 8 | b << 16``. The numba engine reads the code from
    the frame's three bytes. For the numpy engine OpenCV widens the pixels to
    RGBA; read as a little-endian 32-bit word a pixel is then ``r | g << 8 |
    b << 16 | 255 << 24``, which as a *signed* word is its colour code minus
    2**24: a negative index that counts back from the end of the table, i.e.
    the code itself, with no masking pass.

Pattern method (section 2.3.4): only what the analysed lines need
    With ``lines`` set, :meth:`PatternMatcher.analysed` looks, for each
    analysed row ``v``, at the mask rows ``v - p .. v + p`` (``p = median // 2 +
    dilate // 2``, replicated at the image border). Only those rows are
    segmented, as one stack of windows (the numba engine reads their rows from
    the frame; for the numpy engine evenly spaced windows are a strided view of
    the frame, which OpenCV reads directly). The median of a 0/1
    window is 1 exactly when at least half of it (``(k*k + 1) // 2`` of
    ``k*k``) is 1, so the k x k median is a window sum and a threshold: the
    vertical sums by numpy, one running update per row, the horizontal ones by
    ``cv2.boxFilter`` with the border replicated, as ``medianBlur`` replicates
    it. The dilation is the OR of the median rows it reads and a horizontal
    dilation. The sums that reach the analysed row never leave its window (the
    reference's per-strip border handling does not reach them either), so the
    analysed rows are bit for bit the reference's. They are then packed into
    64-bit words and scored against the templates, packed once at
    construction, with XOR and ``numpy.bitwise_count``; the offset and
    confidence come from the reference matcher's own scoring (the numba engine
    repeats its float64 operations in the compiled call).

Histogram methods (sections 2.3.1, 2.3.2): the reference's calls
    The undistortion (nearest-neighbour remap of the mask) followed by the
    bilinear bird's-eye warp cannot be merged into one remap that gives the
    same bits: a bilinear sample of a nearest-neighbour remap is not a remap.
    So for these methods only the segmentation is replaced by the table; the
    mask then goes to the reference algorithm object (whose undistortion maps
    and homography are already computed once, at construction).

Two engines do the per-frame work:

``numba``
    :mod:`rowlib._kernels`: one compiled call per frame reads the analysed
    rows' windows from the frame and does the table look-up (the table as
    bits, 2 MB), the median, the dilation, the packing, the XOR popcount and,
    for :meth:`FastPath.measure`, the offset and confidence of the scores, on
    one thread. The numpy passes below each touch the whole window stack, and
    on a small frame those passes and the cost of each call set the time, not
    the arithmetic.
``numpy``
    numpy and OpenCV calls only, as described above, after OpenCV has widened
    the pixels to RGBA (the table as bools, 16 MB).

Both give the reference's bits; the tests check both engines. The tint comes
from :class:`~rowlib.guidance.Guidance` (fixed, or per frame from
:mod:`rowlib._tint`): :meth:`FastPath.set_tint` switches to its table.
"""

from __future__ import annotations

import cv2
import numpy as np

from . import _kernels
from ._colour_table import INDEX, colour_index, segmentation_bits, segmentation_lut
from .measurement import NO_PATTERN, Measurement

__all__ = ["FastPath"]


class FastPath:
    """The per-frame work of one fast engine, for one algorithm object.

    Parameters
    ----------
    algorithm : PatternMatcher, SingleHistogram or MultiBandHistogram
        The reference's algorithm object (its templates, maps and scoring are used).
    method : {"pattern", "single", "multiband"}
    radius_ab : (float, float)
        Radii of the ellipse, CIE units.
    numba : bool
        The numba engine (else numpy).

    Notes
    -----
    Frames are assumed checked (uint8, the camera's size). The per-frame
    buffers are allocated once, in the object: use one object per thread.
    With numba, the kernels are compiled (or loaded from numba's cache) at
    construction, not on the first frame.
    """

    def __init__(self, algorithm, method: str, *, radius_ab, numba: bool):
        self.algorithm, self.method, self.radius_ab, self.numba = algorithm, method, radius_ab, numba
        self.tint_ab = None
        self.lut = self._bits = None
        self._fused = False          # numba engine, pattern method: the fused kernel (see _setup_pattern)
        h, w = algorithm.camera.size
        if numba:   # compile (or load) the kernel, and group the colours by cell for the tables, now
            for frame in _warm_frames((1, 1)):
                _kernels.segment_rgb(frame, _readonly(np.zeros(1 << 21, np.uint8)), np.empty(1, np.uint8))
            colour_index()
        else:
            self._rgba = np.empty((h, w, 4), np.uint8)
            self._index = self._rgba.view(INDEX)[..., 0]       # (H, W): colour code - 2**24
        if method == "pattern":
            self._setup_pattern()

    def set_tint(self, tint_ab):
        """Segment with the table of ``tint_ab`` from now on (cached per tint and radii)."""
        if tint_ab == self.tint_ab:
            return
        if self.numba:
            self._bits = segmentation_bits(tint_ab, self.radius_ab)
            if self._fused:     # the kernel's arguments after the frame, gathered once per tint
                self._measure_args = (self._window_rows, self._bits, self._kernel_k, self._kernel_d,
                                      self._templates64, self._kernel_rows, self._kernel_xor, self._kernel_offsets,
                                      self._kernel_uniform, self._kernel_banks)
        else:
            self.lut = segmentation_lut(tint_ab, self.radius_ab)
        self.tint_ab = tint_ab

    # ------------------------------------------------------------------ set-up
    def _setup_pattern(self):
        pm = self.algorithm
        h, w = pm.camera.size
        filtered = pm.median > 0 or pm.dilate > 1
        self._filter_full = pm.lines is None and filtered    # whole mask: the reference's filter calls
        if not self._filter_full and pm.median > 255:
            # both engines count the k x k median windows in 16 bits
            raise ValueError(f"median must be <= 255 on the fast path's analysed lines, got median={pm.median!r}")
        # Each analysed row v needs mask rows v - p .. v + p (replicated at the border).
        p = (pm.median // 2 + pm.dilate // 2) if filtered else 0
        dk = pm.dilate if pm.dilate > 1 else 1
        self._p, self._dk = p, dk
        self._med_lo = p - dk // 2                           # window rows whose median the dilation reads
        self._med_hi = p + dk - 1 - dk // 2
        self._k = pm.median // 2
        self._majority = (pm.median * pm.median + 1) // 2   # 0/1 median: at least half the window is 1
        self._hkernel = np.ones((1, dk), np.uint8) if dk > 1 else None
        rows = np.asarray(pm.rows, np.intp)
        n_rows, n_win = rows.size, 2 * p + 1
        self._window_rows = np.clip(rows[:, None] + np.arange(-p, p + 1)[None, :], 0, h - 1)
        step = int(rows[1] - rows[0]) if n_rows > 1 else 1
        uniform = (rows[0] - p >= 0 and rows[-1] + p <= h - 1 and step >= 1
                   and np.array_equal(rows, rows[0] + step * np.arange(n_rows)))
        self._fused = self.numba and not self._filter_full
        if not self.numba:
            # numpy engine: evenly spaced windows inside the frame are one strided view of it, (n_rows,
            # n_win * W, 3) pixels, that OpenCV widens to RGBA directly; otherwise the window rows are
            # gathered first
            self._rgb_view = ((rows[0] - p) * w * 3, (step * w * 3, 3, 1)) if uniform else None
            self._gathered = np.empty((n_rows * n_win, w, 3), np.uint8)
            self._win_rgba = np.empty((n_rows, n_win * w, 4), np.uint8)
            # alpha is 255, so each pixel read as a little-endian int32 is its colour code minus 2**24:
            # a negative index that counts from the end of the table, i.e. the code itself
            self._win_index = self._win_rgba.view(INDEX)[..., 0]
            self._seg = np.empty((n_rows, n_win, w), np.bool_)
        # the window sums of a 0/1 median fit in uint8 up to a 15 x 15 median
        sum_dtype = np.uint8 if pm.median ** 2 <= 255 else np.uint16
        n_med = self._med_hi - self._med_lo + 1
        self._vsum = np.empty((n_rows, n_med, w), sum_dtype)
        self._hsum = np.empty((n_rows * n_med, w), sum_dtype)
        # templates packed into 64-bit words once; padding bits are 0 in both operands
        n_off = pm.templates.shape[0]                    # offsets, times the banks of plant_size="auto"
        n_bits = n_rows * w
        n_words = -(-n_bits // 64)
        packed = np.zeros((n_off, n_words * 8), np.uint8)
        packed[:, :-(-n_bits // 8)] = np.packbits(pm.templates.reshape(n_off, -1), axis=1)
        self._templates64 = packed.view("<u8")             # little-endian words, as the kernel reads them
        self._n_bits, self._n_bytes = n_bits, -(-n_bits // 8)
        self._mask_bytes = np.zeros(n_words * 8, np.uint8)
        self._mask64 = self._mask_bytes.view(np.uint64)
        self._xor = np.empty_like(self._templates64)
        self._count = np.empty(self._templates64.shape, np.uint8)
        if self._fused:
            # numba engine: the kernel's parameters and outputs (it scores the same packed templates)
            self._kernel_k = max(pm.median, 1)             # 1: no median
            self._kernel_d = dk                            # 1: no dilation
            self._kernel_rows = np.empty((n_rows, w), np.uint8)
            self._kernel_xor = np.empty(n_off, np.int64)
            # ... and the matcher's offsets, for the offset and confidence in the same call (measure)
            self._kernel_offsets = np.ascontiguousarray(pm.offsets_m, np.float64)
            self._kernel_uniform = np.ascontiguousarray(pm._uniform, np.bool_)
            self._kernel_banks = len(pm.size_factors)
            zeros = _readonly(np.zeros(1 << 21, np.uint8))    # compile or load now, for the tables' read-only bits
            for frame in _warm_frames((h, w)):
                _kernels.window_scores(frame, self._window_rows, zeros, self._kernel_k, self._kernel_d,
                                       self._templates64, self._kernel_rows, self._kernel_xor)
                _kernels.window_measure(frame, self._window_rows, zeros, self._kernel_k, self._kernel_d,
                                        self._templates64, self._kernel_rows, self._kernel_xor, self._kernel_offsets,
                                        self._kernel_uniform, self._kernel_banks)

    # ------------------------------------------------------------------ per frame
    def segment(self, rgb) -> np.ndarray:
        """The plant mask of one frame, equal to ``segment_lab`` with the tint set."""
        if not self.numba:
            return np.take(self.lut, self._load(rgb), mode="wrap")  # mode="wrap": code - 2**24 -> code
        mask = np.empty(rgb.shape[:2], np.bool_)
        _kernels.segment_rgb(_contiguous(rgb), self._bits, mask.view(np.uint8).reshape(-1))
        return mask

    def analysed(self, rgb) -> np.ndarray:
        """The analysed rows of the pattern method, equal to ``algorithm.analysed(mask)``.

        Returns
        -------
        rows : (n_rows, W) bool ndarray
        """
        if self._filter_full:
            return self.algorithm.analysed(self.segment(rgb))
        if self._fused:
            self._kernel(rgb)
            return self._kernel_rows.astype(np.bool_)
        self._windows(rgb)
        # mode="wrap" maps the negative indices (code - 2**24) to the codes
        seg = np.take(self.lut, self._win_index.reshape(self._seg.shape), out=self._seg, mode="wrap")
        if self._p == 0:
            return seg[:, 0]
        return self._filter_windows(seg.view(np.uint8))

    def measure(self, rgb) -> Measurement:
        """Offset and confidence of one frame, equal to ``algorithm.measure(mask)``."""
        if self.method != "pattern":
            return self.algorithm.measure(self.segment(rgb))
        if self._fused:
            # one compiled call from the windows to the offset and confidence (_from_scores' own arithmetic)
            n_on, offset, conf = _kernels.window_measure(_contiguous(rgb), *self._measure_args)
            if n_on == 0 or n_on == self._n_bits:
                return NO_PATTERN
            return Measurement(offset, conf)
        return self._score(self.analysed(rgb))

    def measure_with(self, rgb, follower) -> Measurement:
        """Offset and confidence of one frame read with ``follower`` (a :class:`~rowlib.pattern.VolumeFollower`
        of the algorithm), equal to ``follower.measure(mask)``; the follower is updated."""
        if not self._fused:
            return self._score(self.analysed(rgb), follower.from_scores)
        n_on = self._kernel(rgb)
        if n_on == 0 or n_on == self._n_bits:
            return NO_PATTERN
        return follower.from_scores(self._n_bits - self._kernel_xor)

    def scores(self, rgb) -> np.ndarray:
        """XNOR scores of every template (pattern method), equal to ``algorithm.scores_reference(mask)``.

        Returns
        -------
        scores : (n_templates,) int64 ndarray
        """
        if self._fused:
            self._kernel(rgb)
            return self._n_bits - self._kernel_xor
        self._pack(self.analysed(rgb))
        return self._scores_packed()

    # ------------------------------------------------------------------ internals
    def _load(self, rgb):
        """Widen the frame to RGBA in the preallocated buffer; return the table indices."""
        cv2.cvtColor(rgb if rgb.flags.c_contiguous else np.ascontiguousarray(rgb),
                     cv2.COLOR_RGB2RGBA, dst=self._rgba)
        return self._index

    def _windows(self, rgb):
        """numpy engine: widen the analysed rows' windows to RGBA in ``self._win_rgba``; return it."""
        n_rows, n_win, w = self._seg.shape
        if self._rgb_view is not None and rgb.flags.c_contiguous:
            offset, strides = self._rgb_view
            src = np.ndarray((n_rows, n_win * w, 3), np.uint8, buffer=rgb, offset=offset, strides=strides)
        else:
            src = np.take(rgb, self._window_rows.ravel(), axis=0, out=self._gathered).reshape(n_rows, n_win * w, 3)
        cv2.cvtColor(src, cv2.COLOR_RGB2RGBA, dst=self._win_rgba)
        return self._win_rgba

    def _kernel(self, rgb):
        """numba engine: analysed rows and XOR counts of the frame's windows; the number of 1s."""
        return _kernels.window_scores(_contiguous(rgb), self._window_rows, self._bits, self._kernel_k,
                                      self._kernel_d, self._templates64, self._kernel_rows, self._kernel_xor)

    def _filter_windows(self, st):
        """Median then dilation of each window's centre row, as the reference's per-strip calls.

        ``st`` is (n_rows, 2p + 1, W) uint8 0/1, the windows; returns (n_rows, W) bool.
        """
        lo, hi, k = self._med_lo, self._med_hi, self._k
        if self.algorithm.median:
            # k x k window sums of the rows lo..hi, which read only their own window:
            # vertical sums, one running update per row ...
            vs = self._vsum
            np.sum(st[:, lo - k:lo + k + 1], axis=1, dtype=vs.dtype, out=vs[:, 0])
            for j in range(1, hi - lo + 1):
                np.add(vs[:, j - 1], st[:, lo + j + k], out=vs[:, j])
                np.subtract(vs[:, j], st[:, lo + j - k - 1], out=vs[:, j])
            # ... then horizontal sums, the border replicated as medianBlur replicates it
            sums = cv2.boxFilter(vs.reshape(self._hsum.shape), -1, (2 * k + 1, 1), dst=self._hsum,
                                 normalize=False, borderType=cv2.BORDER_REPLICATE).reshape(vs.shape)
            thresh = self._majority
        else:
            sums, thresh = st[:, lo:hi + 1], 1
        # vertical part of the dilation: OR of the rows, i.e. max before the threshold
        top = sums.max(axis=1) if hi > lo else sums[:, 0]
        on = (top >= thresh).view(np.uint8)
        if self._hkernel is not None:
            on = cv2.dilate(on, self._hkernel, borderType=cv2.BORDER_REPLICATE)
        return on.view(np.bool_)

    def _pack(self, rows):
        self._mask_bytes[:self._n_bytes] = np.packbits(rows.reshape(-1))

    def _scores_packed(self):
        np.bitwise_xor(self._templates64, self._mask64, out=self._xor)
        np.bitwise_count(self._xor, out=self._count)
        return self._n_bits - self._count.sum(axis=1, dtype=np.int64)

    def _score(self, rows, from_scores=None) -> Measurement:
        """NO_PATTERN for empty or full rows, else ``from_scores`` (the matcher's by default) of their scores."""
        n_on = np.count_nonzero(rows)
        if n_on == 0 or n_on == self._n_bits:
            return NO_PATTERN
        self._pack(rows)
        return (from_scores or self.algorithm._from_scores)(self._scores_packed())


def _readonly(array):
    """``array``, read-only: numba compiles a kernel once per array type, and read-only is a type of its own."""
    array.flags.writeable = False
    return array


def _warm_frames(size):
    """Zero frames of ``size`` (H, W), writable and read-only (``np.asarray`` of a PIL image, a memory map), so
    that both kinds of frame find the kernels compiled at construction."""
    return np.zeros(size + (3,), np.uint8), _readonly(np.zeros(size + (3,), np.uint8))


def _contiguous(rgb):
    """The frame as a C-contiguous array, as the compiled kernels are built for (a copy only when needed)."""
    return rgb if rgb.flags.c_contiguous else np.ascontiguousarray(rgb)
