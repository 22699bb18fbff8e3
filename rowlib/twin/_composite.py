"""The twin's per-frame arithmetic, by numba when it is installed: billboards placed and pasted, soil, light, noise.

A twin frame holds up to some 1,500 sprites (crop plants and weeds, section
2.4); each is warped by OpenCV and then pasted where it is opaque. With
numpy or plain Python, the placing and pasting cost a few calls per sprite,
and on these small patches the cost of the calls, not the arithmetic, sets
the time of a render. So a batch of billboards is handled at once: their
corners projected (:func:`billboard_corners`, with :func:`pinhole_projection`,
the camera's projection without the Jacobians of ``cv2.projectPoints``),
their pyramid level, warp and canvas window worked out
(:func:`billboard_geometry`), their patches warped into one buffer
(:class:`Billboards`) and pasted in one call (:func:`paste_patches`,
:func:`paste_patch_labels`); the canvas-wide steps are single compiled loops
too (:func:`soil_canvas`, :func:`shade_cool`, :func:`add_noise_u8`).

Every compiled function does the numpy or Python code's float operations,
one for one and in the same order (numba neither fuses a multiply and an add
nor reorders them), and draws the same random numbers in the same order, so
the frames are the same byte for byte with or without numba (the tests
compare both, and ``bench/render.py`` hashes them). OpenCV keeps the warps:
its bilinear warp rounds in ways that depend on the processor's vector
width, so no copy of it could promise the same bytes.

A pixel of a warped RGBA patch is opaque when its alpha is above 127.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

try:  # numba is optional: the numpy functions below give the same frames
    from numba import njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "Billboards", "add_noise_u8", "any_opaque", "billboard_corners", "billboard_geometry", "paste",
           "paste_label", "paste_patch_labels", "paste_patches", "pinhole_projection", "shade_cool", "soil_canvas"]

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


def _geometry(ub, vb, w_px, h_px, lean_px, angle, flip, pivot, sprite, level_h, level_w, level_n, ch, cw,
              level, M, box):
    """Where each billboard lands on a (ch, cw) canvas; fills ``level``, ``M`` and ``box`` in place.

    Billboard i uses pyramid level ``level[i]`` of its sprite ``sprite[i]``
    (the first level whose height is nearest to ``h_px[i]`` in ratio: a
    scale factor within 0.71-1.41, which keeps thin leaves), warped by the affine ``M[i]`` (2 x 3, sprite to
    canvas window) into the window ``box[i] = (x0, y0, width, height)``;
    width 0 when none of it reaches the canvas. Plain Python on scalars, so
    that numba compiles this very function and both give the same float64
    results, operation for operation (section 2.4: each billboard is rotated
    by ``angle`` about its sowing point, ``pivot`` of its height above its
    base, flipped left-right when ``flip``).
    """
    for i in range(ub.shape[0]):
        k = sprite[i]
        height_px = h_px[i]
        # the pyramid level nearest in ratio; the first of equal ratios
        best, best_ratio = 0, abs(math.log(level_h[k, 0] / height_px))
        for j in range(1, level_n[k]):
            ratio = abs(math.log(level_h[k, j] / height_px))
            if ratio < best_ratio:
                best, best_ratio = j, ratio
        level[i] = best
        sh, sw = level_h[k, best], level_w[k, best]
        a = math.radians(angle[i])
        ca, sa = math.cos(a), math.sin(a)
        fl = -1.0 if flip[i] else 1.0
        # sprite pixel (c, r), base at (sw/2, sh): across axis to image horizontal,
        # up axis along the plant's leaning vertical, then put at (ub, vb); then the
        # small random rotation about the point ``pivot`` of the height above the base
        up_u, up_v = lean_px[i], -math.sqrt(max(height_px * height_px - lean_px[i] * lean_px[i], 0.0))
        a00, a01, a11 = fl * w_px[i] / sw, -up_u / sh, -up_v / sh
        m00, m01 = ca * a00, ca * a01 - sa * a11
        m10, m11 = sa * a00, sa * a01 + ca * a11
        hw = sw / 2.0
        if pivot:
            fh = sh * (1.0 - pivot)
            at_u, at_v = ub[i] - a01 * sh * pivot, vb[i] - a11 * sh * pivot
        else:
            fh, at_u, at_v = float(sh), ub[i], vb[i]
        t0 = at_u - (m00 * hw + m01 * fh)
        t1 = at_v - (m10 * hw + m11 * fh)
        x0 = max(int(math.floor(min(t0, m00 * sw + t0, m00 * sw + m01 * sh + t0, m01 * sh + t0))), 0)
        x1 = min(int(math.ceil(max(t0, m00 * sw + t0, m00 * sw + m01 * sh + t0, m01 * sh + t0))) + 1, cw)
        y0 = max(int(math.floor(min(t1, m10 * sw + t1, m10 * sw + m11 * sh + t1, m11 * sh + t1))), 0)
        y1 = min(int(math.ceil(max(t1, m10 * sw + t1, m10 * sw + m11 * sh + t1, m11 * sh + t1))) + 1, ch)
        M[i, 0, 0], M[i, 0, 1], M[i, 0, 2] = m00, m01, t0 - x0
        M[i, 1, 0], M[i, 1, 1], M[i, 1, 2] = m10, m11, t1 - y0
        if x1 <= x0 or y1 <= y0:
            box[i, 0], box[i, 1], box[i, 2], box[i, 3] = 0, 0, 0, 0
        else:
            box[i, 0], box[i, 1], box[i, 2], box[i, 3] = x0, y0, x1 - x0, y1 - y0


def _soil_numpy(base, coarse, fine, haze):
    tex = 9.0 * coarse + 7.0 * fine
    rgb = base[None, None, :] * (1.0 + tex[..., None] / 100.0)
    return rgb * haze[:, None, None]


def _shade_cool_numpy(rgb, edge):
    # shade is lit by the blue sky: cooler
    rgb *= np.stack([1 - 0.10 * edge, 1 - 0.03 * edge, 1 + 0.12 * edge], axis=-1)


def _add_noise_u8_numpy(rgb, rng, sigma):
    noise = rng.normal(0.0, sigma, size=rgb.shape).astype(np.float32)
    return np.clip(rgb + noise, 0, 255).astype(np.uint8)


def _probe():   # a function of this file, for jit_options
    return 0


if HAVE_NUMBA:
    from .._kernels import jit_options

    _JIT = jit_options(_probe)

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

    _geometry_numba = njit(**_JIT)(_geometry)

    @njit(**_JIT)
    def _paste_patches_numba(rgb, label, flat, offsets, box, values, tints, order):
        for i in order:
            o, x0, y0, w, h = offsets[i], box[i, 0], box[i, 1], box[i, 2], box[i, 3]
            value, t0, t1, t2 = values[i], tints[i, 0], tints[i, 1], tints[i, 2]
            for r in range(h):
                for c in range(w):
                    p = o + 4 * (r * w + c)
                    if flat[p + 3] > _OPAQUE:
                        label[y0 + r, x0 + c] = value
                        rgb[y0 + r, x0 + c, 0] = np.float32(flat[p]) * t0
                        rgb[y0 + r, x0 + c, 1] = np.float32(flat[p + 1]) * t1
                        rgb[y0 + r, x0 + c, 2] = np.float32(flat[p + 2]) * t2

    @njit(**_JIT)
    def _paste_patch_labels_numba(label, flat, offsets, box, value, count_in):
        new = 0
        for i in range(offsets.shape[0]):
            o, x0, y0, w, h = offsets[i], box[i, 0], box[i, 1], box[i, 2], box[i, 3]
            for r in range(h):
                for c in range(w):
                    if flat[o + 4 * (r * w + c) + 3] > _OPAQUE:
                        if label[y0 + r, x0 + c] == 0 and count_in[y0 + r, x0 + c]:
                            new += 1
                        label[y0 + r, x0 + c] = value
        return new

    @njit(**_JIT)
    def _soil_numba(base, coarse, fine, haze, rgb):
        # the float32 operations of _soil_numpy, in its order
        for r in range(rgb.shape[0]):
            v = haze[r]
            for c in range(rgb.shape[1]):
                t = np.float32(1.0) + (np.float32(9.0) * coarse[r, c] + np.float32(7.0) * fine[r, c]) / np.float32(100.0)
                for k in range(3):
                    rgb[r, c, k] = (base[k] * t) * v

    @njit(**_JIT)
    def _shade_cool_numba(rgb, edge):
        for r in range(rgb.shape[0]):
            for c in range(rgb.shape[1]):
                e = edge[r, c]
                rgb[r, c, 0] *= np.float32(1.0) - np.float32(0.10) * e
                rgb[r, c, 1] *= np.float32(1.0) - np.float32(0.03) * e
                rgb[r, c, 2] *= np.float32(1.0) + np.float32(0.12) * e

    @njit(**_JIT)
    def _add_noise_u8_numba(rgb, rng, sigma, out):
        # numba's Generator.normal is numpy's (the same draws from the same bit generator, which it
        # advances), drawn here in the C order of rng.normal(size=rgb.shape)
        for r in range(rgb.shape[0]):
            for c in range(rgb.shape[1]):
                for k in range(3):
                    v = rgb[r, c, k] + np.float32(rng.normal(0.0, sigma))
                    # np.clip(v, 0, 255), then the truncating cast of astype(np.uint8)
                    v = min(max(v, np.float32(0.0)), np.float32(255.0))
                    out[r, c, k] = np.uint8(v)


def pinhole_projection(camera):
    """``project(X, Y, Z) -> (u, v)``: :meth:`Camera.ground_to_image` with ``distorted=False``, in numpy.

    The same float64 operations as OpenCV's ``projectPoints`` without
    distortion, in its order (the rotation from ``cv2.Rodrigues`` of the
    camera's rotation vector, each camera coordinate summed left to right,
    then multiplied by the reciprocal of the depth, then ``fx * x + cx``), so
    the pixels are the same bit for bit (the tests compare them), without
    the Jacobians that ``cv2.projectPoints`` works out for every point, which
    cost most of its time. NaN for points behind the camera, as there.
    ``project.params`` holds the numbers, for :func:`billboard_corners`.
    """
    rvec, tvec = camera._rvec_tvec
    R = np.ascontiguousarray(cv2.Rodrigues(rvec)[0], float)
    t = np.ascontiguousarray(np.asarray(tvec, float).ravel())
    K = camera.K
    fx, fy, cx, cy = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    axis, height_m = np.ascontiguousarray(camera.R[2], float), float(camera.height_m)

    def project(X, Y, Z):
        X, Y, Z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (X, Y, Z)))
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        if pts.size and not np.isfinite(pts).all():
            raise ValueError("ground_to_image: X, Y and Z must be finite")
        X, Y, Z = pts[:, 0], pts[:, 1], pts[:, 2]
        x = R[0, 0] * X + R[0, 1] * Y + R[0, 2] * Z + t[0]
        y = R[1, 0] * X + R[1, 1] * Y + R[1, 2] * Z + t[1]
        z = R[2, 0] * X + R[2, 1] * Y + R[2, 2] * Z + t[2]
        nonzero = z != 0
        inv_z = np.ones_like(z)
        np.divide(1.0, z, out=inv_z, where=nonzero)
        u, v = (x * inv_z) * fx + cx, (y * inv_z) * fy + cy
        behind = (pts - [0.0, 0.0, height_m]) @ axis <= 0
        u[behind] = np.nan
        v[behind] = np.nan
        return u, v

    project.params = (R, t, fx, fy, cx, cy, axis, height_m)
    return project


def _corners_numpy(xs, ys, h_m, w_m, flat, project, margin, canvas_shape):
    z0 = np.zeros(xs.size)
    if flat:
        X = np.concatenate([xs, xs, xs - w_m / 2, xs + w_m / 2])
        Y, Z = np.concatenate([ys - h_m / 2, ys + h_m / 2, ys, ys]), np.concatenate([z0] * 4)
    else:
        X = np.concatenate([xs, xs, xs - w_m / 2, xs + w_m / 2])
        Y, Z = np.concatenate([ys] * 4), np.concatenate([z0, h_m, h_m / 2, h_m / 2])
    u, v = project(X, Y, Z)
    u, v = u + margin[0], v + margin[1]
    (ub, ut, ul, ur), (vb, vt, _, _) = u.reshape(4, xs.size), v.reshape(4, xs.size)
    h_px, w_px = np.hypot(ut - ub, vb - vt), ur - ul
    ch, cw = canvas_shape
    ok = (np.isfinite(ub) & np.isfinite(vt) & np.isfinite(ul) & np.isfinite(ur)
          & (h_px >= 1.0) & (w_px >= 1.0)
          & (ub + w_px >= 0) & (ub - w_px <= cw) & (vb >= 0) & (vb - h_px <= ch))
    return ub, vb, w_px, h_px, ut - ub, ok


if HAVE_NUMBA:
    @njit(**_JIT)
    def _pixel(X, Y, Z, R, t, fx, fy, cx, cy, axis, height_m, mx, my):
        # _corners_numpy's projection of one point: pinhole_projection's operations, then the margin
        if X * axis[0] + Y * axis[1] + (Z - height_m) * axis[2] <= 0:
            return np.nan, np.nan
        x = R[0, 0] * X + R[0, 1] * Y + R[0, 2] * Z + t[0]
        y = R[1, 0] * X + R[1, 1] * Y + R[1, 2] * Z + t[1]
        z = R[2, 0] * X + R[2, 1] * Y + R[2, 2] * Z + t[2]
        inv_z = 1.0 / z if z != 0 else 1.0
        return (x * inv_z) * fx + cx + mx, (y * inv_z) * fy + cy + my

    @njit(**_JIT)
    def _corners_numba(xs, ys, h_m, w_m, flat, R, t, fx, fy, cx, cy, axis, height_m, mx, my, ch, cw,
                       ub, vb, w_px, h_px, lean_px, ok):
        for i in range(xs.shape[0]):
            x, y, h, w = xs[i], ys[i], h_m[i], w_m[i]
            if flat:
                u0, v0 = _pixel(x, y - h / 2, 0.0, R, t, fx, fy, cx, cy, axis, height_m, mx, my)
                u1, v1 = _pixel(x, y + h / 2, 0.0, R, t, fx, fy, cx, cy, axis, height_m, mx, my)
                ul, _ = _pixel(x - w / 2, y, 0.0, R, t, fx, fy, cx, cy, axis, height_m, mx, my)
                ur, _ = _pixel(x + w / 2, y, 0.0, R, t, fx, fy, cx, cy, axis, height_m, mx, my)
            else:
                u0, v0 = _pixel(x, y, 0.0, R, t, fx, fy, cx, cy, axis, height_m, mx, my)
                u1, v1 = _pixel(x, y, h, R, t, fx, fy, cx, cy, axis, height_m, mx, my)
                ul, _ = _pixel(x - w / 2, y, h / 2, R, t, fx, fy, cx, cy, axis, height_m, mx, my)
                ur, _ = _pixel(x + w / 2, y, h / 2, R, t, fx, fy, cx, cy, axis, height_m, mx, my)
            hp, wp = np.hypot(u1 - u0, v0 - v1), ur - ul
            ub[i], vb[i], w_px[i], h_px[i], lean_px[i] = u0, v0, wp, hp, u1 - u0
            ok[i] = (np.isfinite(u0) and np.isfinite(v1) and np.isfinite(ul) and np.isfinite(ur)
                     and hp >= 1.0 and wp >= 1.0
                     and u0 + wp >= 0 and u0 - wp <= cw and v0 >= 0 and v0 - hp <= ch)


def billboard_corners(xs, ys, h_m, w_m, flat: bool, project, margin, canvas_shape):
    """Base point, width, height and lean (canvas pixels) of n billboards, and which reach the canvas.

    A flat billboard lies on the ground, ``h_m`` along the row centred on
    (xs, ys) and ``w_m`` across; a standing one rises ``h_m`` from (xs, ys).
    ``project`` is a :func:`pinhole_projection`, ``margin`` the canvas's
    (mx, my) margin. Returns ``ub, vb, w_px, h_px, lean_px, ok``, (n,)
    arrays (``ok`` bool): those of the twin's ``_billboards``.
    """
    xs, ys, h_m, w_m = (np.ascontiguousarray(a, float) for a in (xs, ys, h_m, w_m))
    if not HAVE_NUMBA:
        return _corners_numpy(xs, ys, h_m, w_m, flat, project, margin, canvas_shape)
    n = xs.size
    out = tuple(np.empty(n) for _ in range(5)) + (np.empty(n, np.bool_),)
    _corners_numba(xs, ys, h_m, w_m, bool(flat), *project.params, float(margin[0]), float(margin[1]),
                   int(canvas_shape[0]), int(canvas_shape[1]), *out)
    return out


def billboard_geometry(ub, vb, w_px, h_px, lean_px, angle, flip, pivot: float, sprite, levels, canvas_shape):
    """Pyramid level, affine warp and canvas window of each of n billboards (see :func:`_geometry`).

    Parameters
    ----------
    ub, vb, w_px, h_px, lean_px, angle : (n,) float ndarray
        Base point (canvas pixels), width, height and lean (pixels) and
        rotation (degrees) of each billboard.
    flip : (n,) bool ndarray
    pivot : float
        Where along its height each billboard turns, from its base.
    sprite : (n,) int ndarray
        Index of each billboard's sprite in ``levels``.
    levels : tuple of (int ndarray, int ndarray, int ndarray)
        Heights and widths, (n_sprites, max_levels), and the number of
        levels of each sprite's pyramid.
    canvas_shape : (int, int)

    Returns
    -------
    level : (n,) int64 ndarray
    M : (n, 2, 3) float64 ndarray
    box : (n, 4) int64 ndarray
        ``(x0, y0, width, height)``; width 0 where nothing reaches the canvas.
    """
    n = len(ub)
    level, M, box = np.zeros(n, np.int64), np.zeros((n, 2, 3)), np.zeros((n, 4), np.int64)
    args = (np.ascontiguousarray(ub, float), np.ascontiguousarray(vb, float), np.ascontiguousarray(w_px, float),
            np.ascontiguousarray(h_px, float), np.ascontiguousarray(lean_px, float),
            np.ascontiguousarray(angle, float), np.ascontiguousarray(flip, bool), float(pivot),
            np.ascontiguousarray(sprite, np.int64)) + tuple(levels) + (int(canvas_shape[0]), int(canvas_shape[1]))
    (_geometry_numba if HAVE_NUMBA else _geometry)(*args, level, M, box)
    return level, M, box


def _read_only(a):
    a.flags.writeable = False
    return a


_NO_ROWS = tuple(_read_only(a) for a in (np.zeros(0), np.zeros(0, np.uint8), np.zeros((0, 4), np.int64),
                                         np.zeros((0, 3), np.float32), np.zeros(0, np.uint8), np.zeros(0, np.int64)))


class Billboards(Sequence):
    """Billboards (the twin's item tuples, in order) with their warped RGBA patches in one buffer.

    A sequence of the item tuples, as the twin's list of items was; beside
    it, one row per item: ``depth`` (ground distance), ``labels`` (1 crop, 2
    weed), ``box`` (x0, y0, width, height on the canvas; width 0 for a
    billboard none of which reaches it), ``tints`` (float32) and where its
    patch begins in ``flat``. The pastes read only the rows, so the tuples
    are made when first asked for. ``a + b`` of two joins them (:meth:`join`),
    so the pastes of many batches stay one call; with a list it gives a list.
    """

    __slots__ = ("depth", "labels", "box", "tints", "flat", "offsets", "_parts", "_items")

    def __init__(self):
        # no billboards: the rows of none (read-only arrays shared by every empty set)
        self.depth, self.labels, self.box, self.tints, self.flat, self.offsets = _NO_ROWS
        self._parts, self._items = [], None     # lists of items, or functions that make them

    @classmethod
    def warp(cls, sources, M, box, depth, label: int, tints, items):
        """The billboards with the patch of each of n warped from ``sources[i]`` by ``M[i]`` into ``box[i]``.

        Each patch is the ``cv2.warpAffine`` (bilinear, transparent outside)
        that the twin has always pasted, written straight into the shared
        buffer. ``items(patches)`` makes the n item tuples, given the list
        of patches ((h, w, 4) views of the buffer; None where ``sources[i]``
        is None), when they are first asked for.
        """
        out = cls()
        out.depth, out.box, out.tints = np.asarray(depth, float), np.asarray(box, np.int64), tints
        out.labels = np.full(len(sources), label, np.uint8)
        sizes = out.box[:, 2] * out.box[:, 3] * 4
        out.offsets = np.zeros(len(sources), np.int64)
        np.cumsum(sizes[:-1], out=out.offsets[1:])
        out.flat = np.empty(int(sizes.sum()), np.uint8)
        flat, warp, linear, constant = out.flat, cv2.warpAffine, cv2.INTER_LINEAR, cv2.BORDER_CONSTANT
        patches = []
        for src, m, (_, _, w, h), o in zip(sources, M, out.box.tolist(), out.offsets.tolist()):
            if src is None:
                patches.append(None)
            else:
                patches.append(warp(src, m, (w, h), flat[o:o + w * h * 4].reshape(h, w, 4), linear, constant, 0))
        out._parts = [lambda: items(patches)]
        return out

    @classmethod
    def join(cls, parts):
        """One :class:`Billboards` of ``parts`` (each a :class:`Billboards`), in order."""
        parts = [p for p in parts if len(p)]
        out = cls()
        if not parts:
            return out
        out._parts = [part for p in parts for part in ([p._items] if p._items is not None else p._parts)]
        starts = np.cumsum([0] + [p.flat.size for p in parts[:-1]])
        out.offsets = np.concatenate([p.offsets + start for p, start in zip(parts, starts)])
        for name in ("depth", "labels", "box", "tints", "flat"):
            setattr(out, name, np.concatenate([getattr(p, name) for p in parts]))
        return out

    @classmethod
    def of(cls, items):
        """A :class:`Billboards` of item tuples from several lists (their patches copied into one buffer)."""
        out = cls()
        items = list(items)
        n = len(items)
        placed = [it[12] for it in items]
        out.depth = np.array([it[0] for it in items], float).reshape(n)
        out.labels = np.array([it[1] for it in items], np.uint8).reshape(n)
        out.tints = np.array([it[10] for it in items], np.float32).reshape(n, 3)
        out.box = np.array([(0, 0, 0, 0) if p is None else (p[0], p[1], p[2].shape[1], p[2].shape[0])
                            for p in placed], np.int64).reshape(n, 4)
        patches = [p[2].reshape(-1) for p in placed if p is not None]
        out.flat = np.concatenate(patches) if patches else np.zeros(0, np.uint8)
        sizes = out.box[:, 2] * out.box[:, 3] * 4
        out.offsets = np.zeros(n, np.int64)
        np.cumsum(sizes[:-1], out=out.offsets[1:])
        out._parts = [items]
        return out

    def _list(self) -> list:
        if self._items is None:
            self._items = [it for part in self._parts for it in (part() if callable(part) else part)]
            self._parts = [self._items]
        return self._items

    def __len__(self):
        return self.depth.shape[0]

    def __getitem__(self, i):
        return self._list()[i]

    def __iter__(self):
        return iter(self._list())

    def __add__(self, other):
        if isinstance(other, Billboards):
            return Billboards.join([self, other])
        return self._list() + list(other)

    def __radd__(self, other):
        return list(other) + self._list()

    def patch(self, i: int):
        """The warped (h, w, 4) RGBA patch of billboard ``i``."""
        _, _, w, h = self.box[i].tolist()
        o = int(self.offsets[i])
        return self.flat[o:o + w * h * 4].reshape(h, w, 4)


def paste_patches(rgb, label, billboards: Billboards) -> None:
    """Paste ``billboards`` far to near into ``rgb`` and ``label``, each as :func:`paste` with its label and tint.

    Far to near: by decreasing depth, billboards of equal depth in their
    order (the stable sort of ``sorted(items, key=lambda it: -it[0])``).
    """
    if not len(billboards):
        return
    order = np.argsort(-billboards.depth, kind="stable")
    if HAVE_NUMBA:
        _paste_patches_numba(rgb, label, billboards.flat, billboards.offsets, billboards.box, billboards.labels,
                             billboards.tints, order)
        return
    for i in order.tolist():
        x0, y0, w, _ = billboards.box[i].tolist()
        if w:
            _paste_numpy(rgb, label, x0, y0, billboards.patch(i), billboards.labels[i], billboards.tints[i])


def paste_patch_labels(label, billboards: Billboards, value: int, count_in) -> int:
    """Paste ``billboards`` in their order into ``label`` as :func:`paste_label`; the newly covered total."""
    if not len(billboards):
        return 0
    if HAVE_NUMBA:
        return int(_paste_patch_labels_numba(label, billboards.flat, billboards.offsets, billboards.box, value,
                                             count_in))
    new = 0
    for i, (x0, y0, w, _) in enumerate(billboards.box.tolist()):
        if w:
            new += _paste_label_numpy(label, x0, y0, billboards.patch(i), value, count_in)
    return new


def soil_canvas(base, coarse, fine, haze):
    """The soil's colour: ``base`` (3 float32) times ``1 + (9 coarse + 7 fine) / 100``, times the row's ``haze``.

    ``coarse`` and ``fine`` are (ch, cw) float32 noise, ``haze`` (ch,)
    float32; returns a new (ch, cw, 3) float32 canvas.
    """
    if HAVE_NUMBA:
        rgb = np.empty(coarse.shape + (3,), np.float32)
        _soil_numba(base, coarse, fine, haze, rgb)
        return rgb
    return _soil_numpy(base, coarse, fine, haze)


def shade_cool(rgb, edge) -> None:
    """Multiply the (ch, cw, 3) float32 canvas in place by the blue-sky tint of shade ``edge`` (ch, cw float32, 0-1)."""
    if HAVE_NUMBA:
        _shade_cool_numba(rgb, edge)
    else:
        _shade_cool_numpy(rgb, edge)


def add_noise_u8(rgb, rng, sigma: float):
    """``rgb`` (float32, (h, w, 3)) plus ``rng.normal(0, sigma, rgb.shape)`` as float32, clipped to 0-255 and cast
    to uint8 (truncating): the sensor noise, drawn from ``rng`` as numpy would, without the float64 array."""
    if HAVE_NUMBA:
        out = np.empty(rgb.shape, np.uint8)
        _add_noise_u8_numba(rgb, rng, float(sigma), out)
        return out
    return _add_noise_u8_numpy(rgb, rng, sigma)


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
