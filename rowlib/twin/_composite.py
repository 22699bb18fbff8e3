"""Pasting the twin's warped billboard sprites into its canvas, by numba when it is installed.

A twin frame holds up to some 1,500 sprites (crop plants and weeds, section
2.4); each is warped by OpenCV (:meth:`FieldTwin._place`) and then pasted
where it is opaque. With numpy the paste costs a few array calls per sprite,
and on these small patches the cost of the calls, not the copying, sets the
time of a render. The compiled paste here does the same copy and the same
float32 product in one call, so the frames are the same byte for byte with
or without numba (the tests compare both).

A pixel of a warped RGBA patch is opaque when its alpha is above 127.
"""

from __future__ import annotations

import numpy as np

try:  # numba is optional: the numpy functions below give the same frames
    from numba import njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "any_opaque", "paste", "paste_label"]

_OPAQUE = 127


def _any_opaque_numpy(patch):
    return bool((patch[..., 3] > _OPAQUE).any())


def _paste_numpy(rgb, label, x0, y0, patch, value, tint):
    alpha = patch[..., 3] > _OPAQUE
    h, w = alpha.shape
    np.copyto(label[y0:y0 + h, x0:x0 + w], value, where=alpha)
    colour = patch[..., :3].astype(np.float32)
    colour *= tint
    np.copyto(rgb[y0:y0 + h, x0:x0 + w], colour, where=alpha[..., None])


def _paste_label_numpy(label, x0, y0, patch, value, count_in):
    alpha = patch[..., 3] > _OPAQUE
    h, w = alpha.shape
    window = label[y0:y0 + h, x0:x0 + w]
    new = int(np.count_nonzero(alpha & (window == 0) & count_in[y0:y0 + h, x0:x0 + w]))
    np.copyto(window, value, where=alpha)
    return new


if HAVE_NUMBA:
    _JIT = dict(nogil=True, cache=True, boundscheck=False)

    @njit(**_JIT)
    def _any_opaque_numba(patch):
        for r in range(patch.shape[0]):
            for c in range(patch.shape[1]):
                if patch[r, c, 3] > _OPAQUE:
                    return True
        return False

    @njit(**_JIT)
    def _paste_numba(rgb, label, x0, y0, patch, value, tint):
        t0, t1, t2 = tint[0], tint[1], tint[2]
        for r in range(patch.shape[0]):
            for c in range(patch.shape[1]):
                if patch[r, c, 3] > _OPAQUE:
                    label[y0 + r, x0 + c] = value
                    # float32 times float32, as numpy's product of the same arrays
                    rgb[y0 + r, x0 + c, 0] = np.float32(patch[r, c, 0]) * t0
                    rgb[y0 + r, x0 + c, 1] = np.float32(patch[r, c, 1]) * t1
                    rgb[y0 + r, x0 + c, 2] = np.float32(patch[r, c, 2]) * t2

    @njit(**_JIT)
    def _paste_label_numba(label, x0, y0, patch, value, count_in):
        new = 0
        for r in range(patch.shape[0]):
            for c in range(patch.shape[1]):
                if patch[r, c, 3] > _OPAQUE:
                    if label[y0 + r, x0 + c] == 0 and count_in[y0 + r, x0 + c]:
                        new += 1
                    label[y0 + r, x0 + c] = value
        return new


def any_opaque(patch: np.ndarray) -> bool:
    """Whether a warped (h, w, 4) uint8 RGBA patch has an opaque pixel."""
    if HAVE_NUMBA:
        return bool(_any_opaque_numba(patch))
    return _any_opaque_numpy(patch)


def paste(rgb, label, x0: int, y0: int, patch, value: int, tint) -> None:
    """Paste ``patch`` at (x0, y0): ``rgb`` (float32, H x W x 3) gets its colour times ``tint``
    (3 float32) and ``label`` (uint8, H x W) gets ``value``, where the patch is opaque.

    The patch must lie inside the canvas (:meth:`FieldTwin._place` crops it so).
    """
    tint = np.asarray(tint, np.float32)
    if HAVE_NUMBA:
        _paste_numba(rgb, label, x0, y0, patch, value, tint)
    else:
        _paste_numpy(rgb, label, x0, y0, patch, value, tint)


def paste_label(label, x0: int, y0: int, patch, value: int, count_in) -> int:
    """Set ``label`` to ``value`` where ``patch`` is opaque; return how many of those pixels were 0
    before and are True in ``count_in`` (a bool mask of the canvas): the newly covered ones."""
    if HAVE_NUMBA:
        return int(_paste_label_numba(label, x0, y0, patch, value, count_in))
    return _paste_label_numpy(label, x0, y0, patch, value, count_in)
