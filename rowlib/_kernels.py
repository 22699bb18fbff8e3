"""Compiled per-frame kernels of the fast path (section 3.4), by numba when it is installed.

:mod:`rowlib._fast` runs the pattern method's per-frame work with numpy and
OpenCV calls, each of which reads and writes the whole window stack once. On
a small frame (240 x 320, 20 lines: 57,600 window pixels) those passes and the
cost of each call, not the arithmetic, set the time. The kernels here do the
same integer arithmetic in one compiled call per frame, by numba:

* :func:`segment_rgb`: the segmentation table look-up of a frame's pixels;
* :func:`window_scores`: for each analysed row, the table look-up of its
  window (read from the frame's rows), the binary k x k median (a window sum
  and a threshold), the d x d dilation, the packing into 64-bit words and the
  XOR popcount against every template (section 2.3.4);
* :func:`window_measure`: :func:`window_scores`, then the offset and
  confidence of the scores with the float64 operations, in the same order, of
  ``rowlib.pattern.PatternMatcher._from_scores`` (best bank, best offset,
  parabola, Eq. (2)), so that the fast path's ``measure`` is one call;
* :func:`vegetation`: the pixels of the automatic tint's grid above Otsu's
  level of chromatic green (:mod:`rowlib._tint`);
* :func:`cell_order`, :func:`update_bits` and :func:`set_bits`: a
  segmentation table built from the Lab cells of the colours
  (:mod:`rowlib._colour_table`).

They read the RGB frame itself, a pixel's colour code ``r | g << 8 | b << 16``
from its three bytes: no widened copy of the frame, and no OpenCV call (whose
thread pool would spread a large frame's conversion over the cores), so one
frame is one thread's work. They take the table as bits (2 MB instead of the
16 MB bool table, and faster to look up here). Everything but the last step
of :func:`window_measure` is integer arithmetic, and that step repeats the
reference's float64 operations, so the results are the reference's bit for
bit; the tests check that on twin frames for every variant and filter option.
The look-up, one scalar load per pixel, is most of :func:`window_scores`'
time; the filter passes are written to vectorise (see ``_filter_rows``).

``HAVE_NUMBA`` is False when numba cannot be imported; the fast path then keeps
its numpy engine. Compiled code is cached next to this file (``cache=True``,
see :func:`jit_options`), so only the first run on a machine pays the
compilation (about 8 s here).
"""

from __future__ import annotations

import numpy as np

from .pattern import CONTRAST_TOLERANCE as _CONTRAST_TOLERANCE   # a numba global: frozen at compile time

try:  # numba is optional: the numpy engine of rowlib._fast needs none of this
    from numba import njit, uint64
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "jit_options", "segment_rgb", "window_scores", "window_measure", "cell_order", "update_bits",
           "set_bits", "vegetation"]


#: ceil(2**32 / s) for the channel sums s = 1 .. 765 (0 for s = 0): for n = 256 g < 2**16,
#: (n * ceil(2**32 / s)) >> 32 is n // s, since the product exceeds n / s by less than
#: n / 2**32 < 2**-16 and n / s is at least 1 / s >= 1 / 765 below the next integer.
#: A division costs tens of cycles; the tint's estimate divides once per pixel of its grid.
_RECIPROCAL = np.array([0] + [-(-(1 << 32) // s) for s in range(1, 766)], np.int64)



def jit_options(probe) -> dict:
    """numba's options for the kernels of ``probe``'s module: no GIL, no bounds checks, compiled code cached.

    The compiled code is cached on disk (``cache=True``) where numba finds a
    folder for ``probe``'s module (its ``__pycache__``, or the user's cache
    folder); without one (a read-only install run by a user with no writable
    home) numba refuses ``cache=True`` at once, and the kernels are compiled
    anew in each process instead.
    """
    try:
        njit(cache=True)(probe)
    except RuntimeError:    # "cannot cache function ...: no locator available"
        return dict(nogil=True, cache=False, boundscheck=False)
    return dict(nogil=True, cache=True, boundscheck=False)


def _probe():   # a function of this file, for jit_options
    return 0


if HAVE_NUMBA:
    _JIT = jit_options(_probe)

    @njit(inline="always", **_JIT)
    def _popcount(x):
        # the classic SWAR count; LLVM turns it into the popcnt instruction where there is one
        x = x - ((x >> uint64(1)) & uint64(0x5555555555555555))
        x = (x & uint64(0x3333333333333333)) + ((x >> uint64(2)) & uint64(0x3333333333333333))
        x = (x + (x >> uint64(4))) & uint64(0x0F0F0F0F0F0F0F0F)
        return (x * uint64(0x0101010101010101)) >> uint64(56)

    @njit(inline="always", **_JIT)
    def _words(bits):
        # the table (bit c & 7 of byte c >> 3) as little-endian 32-bit words: bit c & 31 of word c >> 5
        return bits.view(np.uint32)

    @njit(inline="always", **_JIT)
    def _bit(words, row, x):
        # the table bit of pixel x of an (W, 3) RGB row, colour code c = r | g << 8 | b << 16, from the
        # table's words (_words): in 32-bit arithmetic the shift takes c itself as its bit index (x86
        # shifts count mod 32), a few instructions per pixel fewer than bytes, and the look-up of the
        # analysed rows' windows is most of a frame's time
        c = np.uint32(row[x, 0]) | (np.uint32(row[x, 1]) << np.uint32(8)) | (np.uint32(row[x, 2]) << np.uint32(16))
        return (words[c >> np.uint32(5)] >> (c & np.uint32(31))) & np.uint32(1)

    @njit(**_JIT)
    def cell_order(cells, by_cell):
        """The colour codes grouped by their cell (:mod:`rowlib._colour_table`), ascending within a cell.

        A stable sort of the codes by ``cells[c]`` (uint16), written to
        ``by_cell``: a counting pass on the low byte, then one on the high
        byte (carried beside the codes, so that both passes read in order),
        each writing to 256 places that move forward, where one pass over
        the 65536 cells would write all over the 64 MB.
        """
        n = cells.shape[0]
        low, high = np.zeros(257, np.int64), np.zeros(257, np.int64)
        for c in range(n):
            low[(cells[c] & 255) + 1] += 1
            high[(cells[c] >> 8) + 1] += 1
        for i in range(256):
            low[i + 1] += low[i]
            high[i + 1] += high[i]
        codes, hi = np.empty(n, np.int32), np.empty(n, np.uint8)
        for c in range(n):
            k = cells[c] & 255
            codes[low[k]] = c
            hi[low[k]] = cells[c] >> 8
            low[k] += 1
        for j in range(n):
            k = hi[j]
            by_cell[high[k]] = codes[j]
            high[k] += 1

    @njit(**_JIT)
    def update_bits(by_cell, starts, status, old_status, bits, boundary, boundary_rgb):
        """Turn the segmentation table of the cells' status ``old_status`` into that of ``status``.

        ``bits`` holds the table of ``old_status`` (code ``c`` is bit ``c & 7``
        of byte ``c >> 3``; all zeros for the status of no cell inside,
        ``old_status`` all 0). From the colours grouped by cell
        (:func:`cell_order`), the colours of each cell whose status changed to
        inside (1) or outside (0) get that bit; the codes of the colours of
        boundary cells (status 2, whatever they were) are written, cell by
        cell, to ``boundary`` and their (r, g, b) to the rows of
        ``boundary_rgb`` (``(n, 3)`` uint8), for the caller to set. Returns
        their number n. A cell of the same status in both is not read: from
        the table of a nearby tint, most of the colours never are.
        """
        n = 0
        for k in range(status.shape[0]):
            s = status[k]
            if s == 2:
                for j in range(starts[k], starts[k + 1]):
                    c = by_cell[j]
                    boundary[n] = c
                    boundary_rgb[n, 0] = c & 255
                    boundary_rgb[n, 1] = (c >> 8) & 255
                    boundary_rgb[n, 2] = c >> 16
                    n += 1
            elif s != old_status[k]:
                for j in range(starts[k], starts[k + 1]):
                    c = by_cell[j]
                    if s == 1:
                        bits[c >> 3] |= np.uint8(1 << (c & 7))
                    else:
                        bits[c >> 3] &= np.uint8(~(1 << (c & 7)) & 0xFF)
        return n

    @njit(**_JIT)
    def set_bits(bits, codes, values):
        """Set bit ``codes[j]`` of the table to ``values[j]`` (0 or 1)."""
        for j in range(codes.shape[0]):
            c = codes[j]
            if values[j]:
                bits[c >> 3] |= np.uint8(1 << (c & 7))
            else:
                bits[c >> 3] &= np.uint8(~(1 << (c & 7)) & 0xFF)

    @njit(**_JIT)
    def vegetation(grid, out):
        """The pixels of ``grid`` above Otsu's level of chromatic green, as :func:`rowlib._tint.vegetation`.

        ``grid`` is ``(ny, nx, 3)`` uint8 (any strides); the pixels whose green
        level ``min(256 * G // (R + G + B), 255)`` (85 for black) is above the
        level of the largest between-class variance are copied, in row-major
        order, to the first rows of ``out`` (``(ny * nx, 3)`` uint8). Returns
        their number, 0 when every pixel has the same level.
        """
        ny, nx = grid.shape[0], grid.shape[1]
        n = ny * nx
        bins = np.empty(n, np.uint8)
        hist = np.zeros(256, np.int64)
        for y in range(ny):
            for x in range(nx):
                r, g, b = np.int64(grid[y, x, 0]), np.int64(grid[y, x, 1]), np.int64(grid[y, x, 2])
                # 256 g // s by a multiplication, exactly the integer floor division of the numpy
                # engine (see _RECIPROCAL), and 85 for black (s = 0, whose reciprocal is 0)
                v = min((256 * g * _RECIPROCAL[r + g + b]) >> 32, 255) if r + g + b else 85
                bins[y * nx + x] = v
                hist[v] += 1
        total = 0
        for i in range(256):
            total += i * hist[i]
        best, level, w1, s1 = -1.0, -1, 0, 0
        for i in range(255):
            w1 += hist[i]
            s1 += i * hist[i]
            if w1 == 0 or w1 == n:
                continue
            num = np.float64(s1 * n - total * w1)
            var = num * num / np.float64(w1 * (n - w1))
            if var > best:
                best, level = var, i
        if level < 0:
            return 0
        k = 0
        for y in range(ny):
            for x in range(nx):
                if bins[y * nx + x] > level:
                    out[k, 0], out[k, 1], out[k, 2] = grid[y, x, 0], grid[y, x, 1], grid[y, x, 2]
                    k += 1
        return k

    @njit(**_JIT)
    def segment_rgb(rgb, bits, out):
        """``out[y * W + x] = table bit of pixel (y, x)`` ((H, W, 3) uint8 RGB in, 1-D uint8 0/1 out)."""
        h, w = rgb.shape[0], rgb.shape[1]
        words = _words(bits)
        for y in range(h):
            row, base = rgb[y], y * w
            for x in range(w):
                out[base + x] = _bit(words, row, x)
        return out

    @njit(**_JIT)
    def window_scores(rgb, win_rows, bits, k, d, templates, rows_out, xor_out):
        """Analysed rows and XOR counts of one frame's windows.

        ``rgb`` is the ``(H, W, 3)`` uint8 frame and ``win_rows`` ``(n_rows,
        n_win)`` integers, ``n_win >= k + d - 1``: the frame rows of each
        analysed row's window (rows ``v - p .. v + p``, ``p = k // 2 + d // 2``,
        clipped to the frame: replicated at its border as the reference
        replicates them). Row ``i`` of ``rows_out`` (C-contiguous
        uint8 0/1) becomes the k x k median (a 0/1 median is 1 when at least
        ``(k*k + 1) // 2`` of the window is 1; columns replicated at the left
        and right edges, as ``cv2.medianBlur`` does) followed by the d x d
        dilation (columns replicated, as the reference's ``cv2.dilate``,
        anchored at ``d // 2``) at the window's centre; ``k = 1`` and ``d = 1``
        switch either off. ``xor_out[t]`` becomes the number of analysed pixels
        where template ``t`` differs; ``templates`` is ``(n, n_words)`` uint64,
        each row the bytes of ``numpy.packbits`` of the template's analysed
        pixels (zero-padded to whole words) read as little-endian words, as
        :class:`~rowlib._fast.FastPath` packs them once for both engines.
        Returns the number of 1s in the rows.
        """
        n_rows, w = win_rows.shape[0], rgb.shape[1]
        n = n_rows * w
        out = rows_out.reshape(n)
        if k == 1 and d == 1:
            words = _words(bits)
            for i in range(n_rows):
                row, base = rgb[win_rows[i, 0]], i * w
                for x in range(w):
                    out[base + x] = _bit(words, row, x)
        else:
            _filter(rgb, win_rows, bits, k, d, out)
        return _score(out, templates, xor_out)

    @njit(**_JIT)
    def window_measure(rgb, win_rows, bits, k, d, templates, rows_out, xor_out, offsets, uniform, n_banks):
        """:func:`window_scores`, then the offset and confidence of the scores.

        The scores are ``n_bits - xor_out``; ``offsets`` (float64) and ``uniform``
        (bool) are :class:`~rowlib.pattern.PatternMatcher`'s ``offsets_m`` and
        ``_uniform``, ``n_banks`` its number of size factors. Returns
        ``(n_on, offset_m, confidence)``, the last two exactly those of
        ``PatternMatcher._from_scores`` (the same float64 operations in the same
        order; meaningless when ``n_on`` is 0 or every pixel, where the fast
        path returns ``NO_PATTERN``).
        """
        n_on = window_scores(rgb, win_rows, bits, k, d, templates, rows_out, xor_out)
        offset, conf = _offset_confidence(rows_out.size - xor_out, offsets, uniform, n_banks)
        return n_on, offset, conf

    @njit(**_JIT)
    def _offset_confidence(scores, offsets, uniform, n_banks):
        # PatternMatcher._from_scores: the bank of choose_bank (of those whose contrast, best minus worst
        # score, is within tolerance of the largest, the best score; the first on a tie, as numpy.argmax),
        # in it the first best offset, the parabola through it and its neighbours where the steps are
        # uniform, and Eq. (2)
        n = offsets.shape[0]
        bank = 0
        if n_banks > 1:
            his = np.empty(n_banks, np.float64)
            contrasts = np.empty(n_banks, np.float64)
            for b in range(n_banks):
                hi_b, lo_b = scores[b * n], scores[b * n]
                for j in range(b * n, (b + 1) * n):
                    hi_b = max(hi_b, scores[j])
                    lo_b = min(lo_b, scores[j])
                his[b], contrasts[b] = np.float64(hi_b), np.float64(hi_b - lo_b)
            level = (1.0 - _CONTRAST_TOLERANCE) * contrasts.max()
            top = -np.inf
            for b in range(n_banks):
                if contrasts[b] >= level and his[b] > top:
                    bank, top = b, his[b]
        s = scores[bank * n:(bank + 1) * n]
        k, lo = 0, s[0]
        for j in range(n):
            if s[j] > s[k]:
                k = j
            lo = min(lo, s[j])
        hi, lo = np.float64(s[k]), np.float64(lo)
        offset = offsets[k]
        if uniform[k]:
            a, c = np.float64(s[k - 1]), np.float64(s[k + 1])
            den = a - 2 * hi + c
            if den < 0:
                offset += 0.5 * (a - c) / den * (offsets[k + 1] - offsets[k])
        conf = (hi - lo) / (hi + lo) if hi + lo > 0 else 0.0
        return offset, conf

    @njit(**_JIT)
    def _filter(rgb, win_rows, bits, k, d, out):
        # the k x k window sums fit in uint8 up to k = 15 (the paper's 7: at most 49), else in uint16
        n_rows, w = win_rows.shape[0], rgb.shape[1]
        q = max(k // 2, d // 2)
        n = n_rows * (w + 2 * q)
        majority = (k * k + 1) // 2
        if k * k <= 255:
            _filter_rows(rgb, win_rows, bits, k, d, out, np.zeros(n, np.uint8), np.uint8(majority))
        else:
            _filter_rows(rgb, win_rows, bits, k, d, out, np.zeros(n, np.uint16), np.uint16(majority))

    @njit(**_JIT)
    def _filter_rows(rgb, win_rows, bits, k, d, out, box_pad, majority):
        # The analysed rows lie side by side in rows of n = n_rows * (w + 2q) bytes, each row's w
        # columns between q slack columns on either side (q = max(k // 2, d // 2)). Every pass is
        # then one long loop over all analysed rows (long loops vectorise, short ones much less
        # well), and the border replication of medianBlur and dilate is the slack filled with the
        # edge column: no edge columns to redo. Two things keep the loops vectorised: explicit
        # loops rather than numba slice assignments (those are element by element), and array
        # indices that are sums of non-negative terms (a possibly negative index gets numba's
        # wrap-around test, which the vectoriser cannot lift). The sums are uint8 (uint16 when
        # k * k > 255) and ``majority`` has their type, so the compare stays narrow as well.
        n_rows, w = win_rows.shape[0], rgb.shape[1]
        kk, dd = k // 2, d // 2
        q = max(kk, dd)
        s = w + 2 * q                              # stride of the analysed rows
        n = n_rows * s
        # 1. table look-up of window rows 0 .. k + d - 2 of every analysed row, into the padded layout
        seg = np.empty((k + d - 1, n), np.uint8)
        words = _words(bits)
        for i in range(n_rows):
            for r in range(k + d - 1):
                row, dst = rgb[win_rows[i, r]], seg[r, i * s + q:i * s + q + w]
                for x in range(w):
                    dst[x] = _bit(words, row, x)
        # 2. for each median row j = 0 .. d - 1 (window row kk + j): vertical k-sums (a running
        #    update from row j - 1), the edge columns replicated into the slack, horizontal k-sums,
        #    the majority threshold, ORed into ``on`` (the vertical part of the dilation)
        col = np.empty(n, np.uint8)                # vertical sums: at most k <= 255
        on = np.zeros(n, np.uint8)
        box = box_pad[kk:]                         # box[m] is the k x k sum centred on column m + kk
        row = seg[0]
        for m in range(n):
            col[m] = row[m]
        for r in range(1, k):
            row = seg[r]
            for m in range(n):
                col[m] += row[m]
        for j in range(d):
            if j > 0:
                add, sub = seg[j + k - 1], seg[j - 1]
                for m in range(n):
                    col[m] = col[m] + add[m] - sub[m]
            for i in range(n_rows):
                lo, hi = i * s + q, i * s + q + w - 1
                for t in range(1, kk + 1):
                    col[lo - t] = col[lo]
                    col[hi + t] = col[hi]
            for m in range(n - 2 * kk):
                box[m] = col[m]
            for t in range(1, k):
                for m in range(n - 2 * kk):
                    box[m] += col[m + t]
            for m in range(n):
                on[m] |= box_pad[m] >= majority
        # 3. horizontal part of the dilation, anchored at dd: the edge columns replicated into the
        #    slack, then out[x] = OR of on[x - dd .. x + d - 1 - dd], written compactly per row
        for i in range(n_rows):
            lo, hi = i * s + q, i * s + q + w - 1
            for t in range(1, q + 1):
                on[lo - t] = on[lo]
                on[hi + t] = on[hi]
        for i in range(n_rows):
            src, dst = on[i * s + q - dd:], out[i * w:(i + 1) * w]
            for x in range(w):
                dst[x] = src[x]
            for t in range(1, d):
                for x in range(w):
                    dst[x] |= src[x + t]

    @njit(**_JIT)
    def _score(flat, templates, xor_out):
        # pack as numpy.packbits does, read as little-endian 64-bit words: pixel j of the
        # rows is bit 7 - (j & 7) of byte j >> 3, i.e. bit (j & 63) ^ 7 of word j >> 6
        n_bits = flat.shape[0]
        n_words = templates.shape[1]
        packed = np.zeros(n_words, np.uint64)
        n_on = 0
        for j in range(n_bits):
            n_on += flat[j]
        for j in range(n_bits // 64):
            acc = uint64(0)
            for b in range(64):
                acc |= uint64(flat[64 * j + b]) << uint64(b ^ 7)
            packed[j] = acc
        if n_bits % 64:
            acc = uint64(0)
            for b in range(n_bits % 64):
                acc |= uint64(flat[64 * (n_bits // 64) + b]) << uint64(b ^ 7)
            packed[n_bits // 64] = acc
        for t in range(templates.shape[0]):
            count = uint64(0)
            for j in range(n_words):
                count += _popcount(templates[t, j] ^ packed[j])
            xor_out[t] = count
        return n_on
