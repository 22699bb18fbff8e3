"""The twin's per-frame arithmetic, by numba when it is installed: billboards placed and pasted, soil, light, noise.

A twin frame holds up to some 1,500 sprites (crop plants and weeds, section
2.4); each is warped by OpenCV (:meth:`FieldTwin._place`) and then pasted
where it is opaque. With numpy the paste costs a few array calls per sprite,
and on these small patches the cost of the calls, not the copying, sets the
time of a render. The compiled functions here do the same float64 geometry
(:func:`billboard_geometry`, for a whole batch of billboards), the same copy
and the same float32 products (:func:`paste_patches` and
:func:`paste_patch_labels`, for many patches in one call; :func:`soil_canvas`,
:func:`shade_cool` and :func:`add_noise_u8` over the canvas) as the numpy and
Python code beside them, operation for operation and in the same order, so
the frames are the same byte for byte with or without numba (the tests
compare both). OpenCV keeps the warps: its bilinear warp rounds in ways that
depend on the processor's vector width, so no copy of it could promise the
same bytes.

A pixel of a warped RGBA patch is opaque when its alpha is above 127.
"""

from __future__ import annotations

import math

import numpy as np

try:  # numba is optional: the numpy functions below give the same frames
    from numba import njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "add_noise_u8", "any_opaque", "billboard_geometry", "paste", "paste_label", "paste_patches",
           "paste_patch_labels", "pinhole_projection", "shade_cool", "soil_canvas"]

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
    (the first level whose height is nearest to ``h_px[i]`` in ratio, as
    ``_Sprite.level_for``), warped by the affine ``M[i]`` (2 x 3, sprite to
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


def _add_noise_u8_numpy(rgb, noise):
    return np.clip(rgb + noise.astype(np.float32), 0, 255).astype(np.uint8)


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

    _geometry_numba = njit(**_JIT)(_geometry)

    @njit(**_JIT)
    def _paste_patches_numba(rgb, label, flat, offsets, box, values, tints):
        for i in range(offsets.shape[0]):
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
    def _add_noise_u8_numba(rgb, noise, out):
        for r in range(rgb.shape[0]):
            for c in range(rgb.shape[1]):
                for k in range(3):
                    v = rgb[r, c, k] + np.float32(noise[r, c, k])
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
    """
    import cv2

    rvec, tvec = camera._rvec_tvec
    R = cv2.Rodrigues(rvec)[0]
    t = np.asarray(tvec, float).ravel()
    K = camera.K
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    axis, height_m = camera.R[2], camera.height_m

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

    return project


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


def _flatten(patches):
    """One uint8 buffer of RGBA patches and where each begins."""
    sizes = np.fromiter((p.size for p in patches), np.int64, len(patches))
    offsets = np.zeros(len(patches), np.int64)
    np.cumsum(sizes[:-1], out=offsets[1:])
    flat = np.concatenate([p.reshape(-1) for p in patches]) if patches else np.zeros(0, np.uint8)
    return flat, offsets


def paste_patches(rgb, label, patches, box, values, tints) -> None:
    """Paste RGBA ``patches`` in turn, each as :func:`paste` at ``box[i, :2]`` with ``values[i]`` and ``tints[i]``.

    ``patches`` is a list of (h, w, 4) uint8 arrays, ``box`` an (n, 4) int
    array ``(x0, y0, w, h)``, ``values`` (n,) uint8, ``tints`` (n, 3)
    float32; later patches cover earlier ones.
    """
    if not len(patches):
        return
    if HAVE_NUMBA:
        flat, offsets = _flatten(patches)
        _paste_patches_numba(rgb, label, flat, offsets, np.ascontiguousarray(box, np.int64),
                             np.ascontiguousarray(values, np.uint8), np.ascontiguousarray(tints, np.float32))
        return
    for patch, (x0, y0, _, _), value, tint in zip(patches, box, values, tints):
        _paste_numpy(rgb, label, x0, y0, patch, value, np.asarray(tint, np.float32))


def paste_patch_labels(label, patches, box, value: int, count_in) -> int:
    """Paste the opaque pixels of ``patches`` in turn into ``label`` as :func:`paste_label`; the newly covered total."""
    if not len(patches):
        return 0
    if HAVE_NUMBA:
        flat, offsets = _flatten(patches)
        return int(_paste_patch_labels_numba(label, flat, offsets, np.ascontiguousarray(box, np.int64), value,
                                             count_in))
    return sum(_paste_label_numpy(label, x0, y0, patch, value, count_in)
               for patch, (x0, y0, _, _) in zip(patches, box))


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


def add_noise_u8(rgb, noise):
    """``rgb`` (float32) plus ``noise`` (float64, as float32), clipped to 0-255 and cast to uint8 (truncating)."""
    if HAVE_NUMBA:
        out = np.empty(rgb.shape, np.uint8)
        _add_noise_u8_numba(rgb, noise, out)
        return out
    return _add_noise_u8_numpy(rgb, noise)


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
