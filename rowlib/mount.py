"""The camera's mount measured from the rows: height and tilt from frames of a field.

The paper's three methods (section 2.3) need the camera's height and tilt
(section 2.2); a machine builder rarely knows the tilt to a degree, and
photographs such as CRBD's come with no camera at all. On flat ground the rows
carry the mount: straight sowing lines ``X = x_k`` (ground frame of
:mod:`rowlib.camera`) of a camera with no roll meet at a vanishing point whose
height in the ideal (undistorted) image gives the tilt, and their spacing,
linear in the image line, vanishes there with a slope that gives the height
against the crop's row spacing. In normalised ideal coordinates
``x = (u - cx) / fx``, ``y = (v - cy) / fy``, row k crosses line y at::

    x_k(y) = c0 + c1 y + k (d0 + d1 y),   d(y) = (s / cos yaw) (sin tilt + y cos tilt) / height

so ``tan tilt = d0 / d1`` (the vanishing point at ``y = -tan tilt``),
``height = s cos tilt / (d1 cos yaw)``, and the vanishing point's x,
``tan yaw / cos tilt``, gives the yaw of the rows against the optical axis.

Per frame (our own; the paper assumes a known mount):

1. the rows are found by :func:`rowlib.selfcal.fit_rows` (the self-calibrating
   template search; curved rows and a distorting lens are within its model);
2. on the lower image, where the rows are resolved (spacing at least
   :data:`LOWER_SPACING_FRACTION` of the bottom line's) and the straight-row
   model holds best, both edges of every row are read on every line: the
   columns below which 15 % and 85 % of the plant pixels of a window of half a
   spacing around the row lie;
3. the edge points are undistorted (``cv2.undistortPoints``) and fitted by the
   straight-row model above, an edge term ``+- (e0 + e1 y)`` for the row's
   half-width, by iteratively reweighted least squares (Huber weights): the
   fit's vanishing point replaces the search's, which the curvature terms
   and the plant bands pull (on an independent twin a 35 deg mount read
   40 deg from the search's vanishing point alone); the edges are then read
   again in windows around the fitted rows, and fitted once more. A roll of the camera
   turns the lines of equal depth; it is fitted as a rotation of the points
   about the principal point (the best of a bounded 1-D search) and reported,
   while the tilt and height come from the de-rolled points.

The spacing gives the camera's height above the plane in which the rows'
green lies (a point z above the ground is seen as a ground point of a camera
z lower; the vanishing point, so the tilt, is the same for every plane): the
ground for seedlings and plants seen from above, about half their height for
upright plants seen from the side, which ``foliage_height_m`` adds back.

Frames are combined by their median, after rejecting frames more than
:data:`OUTLIER_Z` robust standard deviations (1.4826 times the median absolute
deviation, floored at :data:`OUTLIER_FLOOR`) from it in tilt or log-height.

Frames: ground X to the right, Y forward along the rows, Z up; image u to the
right, v down, pixel centres at integers, as :class:`~rowlib.camera.Camera`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import minimize_scalar

from ._validate import check_mask, check_non_negative, check_positive, check_rgb
from .camera import Camera
from .segmentation import excess_green, segment_index
from .selfcal import fit_rows, row_mask

__all__ = ["FrameMount", "MountFit", "fit_mount", "fit_frame", "frame_mask", "row_polylines", "rows_rotation",
           "align_to_rows", "from_aligned", "TILT_RANGE_DEG", "HEIGHT_RANGE_M",
           "MIN_ROW_CONFIDENCE"]

#: Tilts a fitted mount may have, degrees: outside, the rows give no usable geometry.
TILT_RANGE_DEG = (5.0, 85.0)
#: Heights a fitted mount may have, metres.
HEIGHT_RANGE_M = (0.2, 5.0)
#: A frame shows rows when the search's Eq. (2) confidence reaches this: the
#: threshold chosen on the twin's CRBD-like scenes for fits of CRDA >= 0.7
#: (results/tables/tuning_confidence.csv, 0.312; no real photograph).
MIN_ROW_CONFIDENCE = 0.31
#: ... and when at least this share of the plant pixels of the lower image lie
#: within a quarter spacing of the fitted rows: a crossed sowing or a view
#: rotated against the rows puts more than a quarter of them elsewhere (bands
#: crossed at 30-90 deg: 0.69-0.74), rows with 5 % weeds on the twin 0.8-0.9.
MIN_ROW_SHARE = 0.8
#: Rows with edge points a frame needs (a single row fixes no spacing).
MIN_ROWS = 2
#: Rows with edge points from which the roll is fitted (with fewer it is
#: confounded with the yaw and the spacing's slope, and taken as 0).
MIN_ROWS_ROLL = 4
#: Image lines with edge points a frame needs: fewer, and the vanishing point
#: is an extrapolation over a too short stretch of rows.
MIN_LINES = 24
#: Lines of the lower image: where the search's spacing is at least this
#: fraction of its spacing on the bottom line (farther up the rows merge).
LOWER_SPACING_FRACTION = 0.35
#: Smallest spacing, pixels, at which a row's edges are read.
MIN_SPACING_PX = 6.0
#: Quantiles of a window's plant pixels read as a row's left and right edges.
EDGE_QUANTILES = (0.15, 0.85)
#: Rolls searched, degrees (a camera mounted on a machine is level to a few degrees).
ROLL_RANGE_DEG = (-10.0, 10.0)
#: Frames further than this many robust standard deviations from the median are outliers.
OUTLIER_Z = 3.0
#: Floor of the robust standard deviation of the outlier test: tilt (deg) and log-height.
OUTLIER_FLOOR = (0.3, 0.02)

_HUBER_K = 1.345
_IRLS_STEPS = 6


@dataclass(frozen=True)
class FrameMount:
    """The mount one frame gives (see :func:`fit_frame`).

    Attributes
    ----------
    frame : str
        The frame's name (its index, or the name the caller gave).
    status : str
        ``"used"``, ``"outlier"`` (set by :func:`fit_mount`), or why the
        frame gave no mount (``"no rows: ..."``, ``"impossible geometry: ..."``).
    tilt_deg, height_m, yaw_deg, roll_deg : float
        The fitted mount (NaN when the frame shows no rows). ``yaw_deg`` is
        the rows' direction against the optical axis, positive when they
        run to the right.
    tilt_se_deg, height_se_m : float
        Standard errors of the frame's least squares (edge points taken as
        independent, so a lower bound).
    residual_px : float
        Robust RMS distance of the edge points from the straight-row fit, in
        ideal (undistorted) pixels.
    n_points, n_rows, n_lines : int
        Edge points, rows and image lines of the fit.
    confidence : float
        Eq. (2) confidence of :func:`rowlib.selfcal.fit_rows` on the frame.
    lines : tuple of float
        The straight-row fit in de-rolled normalised ideal coordinates,
        ``(c0, c1, d0, d1, e0, e1)`` (module docstring); empty without one.
    rows : (int, int)
        Lowest and highest row index with edge points.
    v_range_px : (float, float)
        Top and bottom image line of the edge points.
    """

    frame: str
    status: str
    tilt_deg: float = math.nan
    height_m: float = math.nan
    yaw_deg: float = math.nan
    roll_deg: float = math.nan
    tilt_se_deg: float = math.nan
    height_se_m: float = math.nan
    residual_px: float = math.nan
    n_points: int = 0
    n_rows: int = 0
    n_lines: int = 0
    confidence: float = math.nan
    lines: tuple = ()
    rows: tuple = ()
    v_range_px: tuple = ()

    @property
    def shows_rows(self) -> bool:
        """True when the frame gave a mount (used or outlier)."""
        return self.status in ("used", "outlier")


@dataclass(frozen=True)
class MountFit:
    """The mount fitted over frames (see :func:`fit_mount`).

    Attributes
    ----------
    camera : Camera
        The camera with the fitted height and tilt (the median of the used frames).
    frames : tuple of FrameMount
        Every frame, in input order, with its status.
    tilt_se_deg, height_se_m : float
        Uncertainty (standard error) of the tilt and height: over two or more
        used frames, the larger of the spread between frames (1.2533 x
        1.4826 x MAD / sqrt(n), the standard error of a median) and the
        frames' own least-squares errors combined; for one frame, its own.
    yaw_deg, roll_deg : float
        Median yaw of the rows and roll of the camera over the used frames,
        reported only: :class:`~rowlib.camera.Camera` has neither.
    foliage_height_m : float
        Height above the ground at which the rows' green was taken, metres
        (added to the fitted height; see :func:`fit_mount`).
    """

    camera: Camera
    frames: tuple
    tilt_se_deg: float
    height_se_m: float
    yaw_deg: float
    roll_deg: float
    foliage_height_m: float = 0.0

    @property
    def n_used(self) -> int:
        """Frames that entered the median."""
        return sum(f.status == "used" for f in self.frames)

    @property
    def rejected(self) -> tuple:
        """Frames left out: outliers, frames without rows, impossible geometries."""
        return tuple(f for f in self.frames if f.status != "used")

    def summary(self) -> str:
        """The fitted values with their uncertainty and the rejected frames, as text lines."""
        cam = self.camera
        above = (f" (the rows' green taken {self.foliage_height_m:.3f} m above the ground)"
                 if self.foliage_height_m else "")
        lines = [f"height_m = {cam.height_m:.3f} +- {self.height_se_m:.3f}{above}",
                 f"tilt_deg = {cam.tilt_deg:.2f} +- {self.tilt_se_deg:.2f}",
                 f"yaw_deg = {self.yaw_deg:.2f} (rows against the optical axis, median; not in the camera)",
                 f"roll_deg = {self.roll_deg:.2f} (median; not in the camera)",
                 f"frames used: {self.n_used} of {len(self.frames)}"]
        lines += [f"rejected {f.frame}: {f.status}" + (f" (tilt {f.tilt_deg:.1f} deg, height {f.height_m:.2f} m)"
                                                        if f.status == "outlier" else "") for f in self.rejected]
        return "\n".join(lines)


def frame_mask(frame) -> np.ndarray:
    """The plant mask the mount is fitted on: a bool mask as given, else excess green with Otsu's threshold.

    Parameters
    ----------
    frame : (H, W) bool ndarray or (H, W, 3) uint8 RGB ndarray

    Returns
    -------
    mask : (H, W) bool ndarray
    """
    if isinstance(frame, np.ndarray) and frame.dtype == np.bool_:
        return check_mask(frame, name="frame")
    return segment_index(excess_green(check_rgb(frame, "frame")))


def _edge_points(mask, fit):
    """Left and right edges of every row on the lower lines: (u, v, k, side) arrays, side -1 left, +1 right."""
    h, w = mask.shape
    v = np.arange(h, dtype=float)
    d = fit.spacing(v)
    d_bottom = float(d[-1])
    keep = (d >= max(LOWER_SPACING_FRACTION * d_bottom, MIN_SPACING_PX)) & (v >= min(fit.lines_px))
    lines = np.flatnonzero(keep)
    if lines.size == 0:
        return (np.empty(0),) * 4
    c, d = fit.centre_x(lines.astype(float)), d[lines]
    k_lo = int(np.floor(np.min((0.5 * d - c) / d))) - 1
    k_hi = int(np.ceil(np.max((w - 1.5 * d - c) / d))) + 1
    ks = np.arange(k_lo, k_hi + 1, dtype=float)
    return _window_edges(mask, lines, c[:, None] + ks[None, :] * d[:, None], 0.5 * d[:, None], ks)


def _refit_edges(mask, p, roll_deg, rows, optics, lines):
    """The edges read again in windows around the rows of a straight-row fit ``p`` (de-rolled normalised
    coordinates), taken back into the captured image: a search that placed a row a little off no longer
    decides where its edges are read."""
    c0, c1, d0, d1 = p[:4]
    ks = np.arange(rows[0] - 1, rows[1] + 2, dtype=float)
    # de-rolled y from above the top image line (below the vanishing point) to below the bottom one
    y_top = max(-d0 / d1 + 1e-3, (0.0 - optics.cy) / optics.fy - 0.2)
    yr = np.linspace(y_top, (optics.height - optics.cy) / optics.fy + 0.2, 200)
    centre = np.empty((lines.size, ks.size))
    for j, k in enumerate(ks):
        x, y = _rotate(c0 + c1 * yr + k * (d0 + d1 * yr), yr, -math.radians(roll_deg))
        pts = np.stack([x, y, np.ones_like(x)], axis=1).reshape(-1, 1, 3)
        uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), optics.K, optics.dist_coeffs)
        uv = uv.reshape(-1, 2)
        order = np.argsort(uv[:, 1])
        centre[:, j] = np.interp(lines, uv[order, 1], uv[order, 0], left=np.nan, right=np.nan)
    half = 0.25 * np.abs(np.gradient(centre, axis=1))          # half of the local spacing, from the neighbours
    centre, half, ks = centre[:, 1:-1], half[:, 1:-1], ks[1:-1]
    ok = np.isfinite(centre).all(axis=1) & np.isfinite(half).all(axis=1) & (half >= MIN_SPACING_PX / 4).all(axis=1)
    return _window_edges(mask, lines[ok], centre[ok], half[ok], ks)


def _window_edges(mask, lines, centre, half, ks):
    """Edges of the plant pixels in the windows ``centre +- half`` (L, K) of image lines ``lines`` (L,),
    rows ``ks`` (K,): (u, v, k, side) of the windows inside the image with three plant pixels or more."""
    w = mask.shape[1]
    if lines.size == 0:
        return (np.empty(0),) * 4
    inside = (centre - half >= 0) & (centre + half <= w)
    # Prefix sums along each line, offset per line so that one searchsorted serves all lines.
    # (cv2.integral sums over lines too: differenced over lines, the prefix sums along each line)
    cs = np.diff(cv2.integral(mask[lines].view(np.uint8)), axis=0).astype(np.float64)
    span = float(w + 1)
    offset = (np.arange(lines.size) * span)[:, None]
    a = np.clip(np.rint(centre - half), 0, w).astype(np.intp)
    b = np.clip(np.rint(centre + half), 0, w).astype(np.intp)
    rows_idx = np.arange(lines.size)[:, None]
    n = cs[rows_idx, b] - cs[rows_idx, a]
    ok = inside & (n >= 3)
    flat = (cs + offset).ravel()
    out_u, out_side = [], []
    for q, side in zip(EDGE_QUANTILES, (-1.0, 1.0)):
        target = cs[rows_idx, a] + q * n + offset
        idx = np.searchsorted(flat, target[ok], side="left")
        # flat index i is column x = i - line * span of the prefix; the pixel reached is x - 1
        out_u.append(idx - offset.repeat(ks.size, 1)[ok] - 1.0)
        out_side.append(np.full(idx.size, side))
    vv = np.broadcast_to(lines[:, None].astype(float), ok.shape)[ok]
    kk = np.broadcast_to(ks[None, :], ok.shape)[ok]
    return np.concatenate(out_u), np.concatenate([vv, vv]), np.concatenate([kk, kk]), np.concatenate(out_side)


def _design(y, k, side):
    """Columns of the straight-row model (see :func:`_irls`) on points (y, row k, side)."""
    return np.stack([np.ones_like(y), y, k, k * y, side, side * y], axis=1)


def _irls(x, y, k, side, *, scale=None, steps=_IRLS_STEPS):
    """Straight-row fit x = c0 + c1 y + k (d0 + d1 y) + side (e0 + e1 y), Huber-weighted.

    Returns parameters (6,), their covariance (6, 6), the robust residual scale
    (fixed to ``scale`` when given) and the weights."""
    A = _design(y, k, side)
    wts = np.ones_like(x)
    p = np.zeros(6)
    s = 1.0
    for _ in range(steps):
        sw = np.sqrt(wts)
        p, *_ = np.linalg.lstsq(A * sw[:, None], x * sw, rcond=None)
        r = x - A @ p
        s = 1.4826 * float(np.median(np.abs(r))) if scale is None else scale
        s = max(s, 1e-9)
        z = np.abs(r) / (_HUBER_K * s)
        wts = np.where(z <= 1, 1.0, 1.0 / np.maximum(z, 1e-12))
    r = x - A @ p
    s2 = float(np.sum(wts * r * r) / max(wts.sum() - 6, 1.0))
    try:
        cov = s2 * np.linalg.inv((A * wts[:, None]).T @ A)
    except np.linalg.LinAlgError:
        cov = np.full((6, 6), np.inf)
    return p, cov, s, wts


def _rotate(x, y, roll_rad):
    """Points rotated by -roll (de-rolled)."""
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    return c * x + s * y, -s * x + c * y


def _geometry(p, row_spacing_m):
    """(tilt_deg, height_m, yaw_deg) of straight-row parameters, NaN where impossible (d1 <= 0)."""
    c0, c1, d0, d1 = p[0], p[1], p[2], p[3]
    if not d1 > 0:
        return math.nan, math.nan, math.nan
    tan_tilt = d0 / d1
    tilt = math.atan(tan_tilt)
    x_vp = c0 - c1 * tan_tilt
    yaw = math.atan(x_vp * math.cos(tilt))
    height = row_spacing_m * math.cos(tilt) / (d1 * math.cos(yaw))
    return math.degrees(tilt), height, math.degrees(yaw)


def fit_frame(frame, optics: Camera, row_spacing_m: float, *, name="0", foliage_height_m: float = 0.0) -> FrameMount:
    """The mount one frame gives, or why it gives none.

    Parameters
    ----------
    frame : (H, W) bool ndarray or (H, W, 3) uint8 RGB ndarray
        A plant mask, or a frame segmented by :func:`frame_mask`.
    optics : Camera
        Field of view, lens and size of the camera (its height and tilt are not used).
    row_spacing_m : float
        Distance between adjacent rows, metres.
    name : str
        The frame's name in the result.
    foliage_height_m : float
        Height above the ground of the plants' green that the rows are seen
        by, metres (see :func:`fit_mount`); the height returned is above the
        ground.

    Returns
    -------
    FrameMount
        With status ``"used"``, or ``"no rows: ..."`` / ``"impossible geometry: ..."``.
    """
    foliage_height_m = check_non_negative(foliage_height_m, "foliage_height_m")
    mask = frame_mask(frame)
    if mask.shape != optics.size:
        raise ValueError(f"frame {name}: its size {mask.shape[0]}x{mask.shape[1]} (HxW) differs from the camera's "
                         f"size={optics.size}")
    name = str(name)
    if not mask.any():
        return FrameMount(name, "no rows: no plant pixel (bare soil?)", confidence=0.0)
    fit = fit_rows(mask)
    # Every check is made and the geometry computed where it can be, so that a
    # caller who must have some camera (a benchmark) still gets the frame's
    # numbers; the first failed check is the status.
    no_rows = []
    if fit.confidence < MIN_ROW_CONFIDENCE:
        no_rows.append(f"no rows: confidence {fit.confidence:.2f} < {MIN_ROW_CONFIDENCE} (bare soil, rotated or "
                       "crossed rows?)")
    spacing = fit.spacing(np.arange(mask.shape[0]))
    lower = int(np.argmax(spacing >= LOWER_SPACING_FRACTION * spacing[-1]))
    plants = mask[lower:]
    on_rows = np.count_nonzero(plants & row_mask(fit, band_ratio=0.25)[lower:])
    share = float(on_rows) / max(np.count_nonzero(plants), 1)
    if share < MIN_ROW_SHARE:
        no_rows.append(f"no rows: only {share:.0%} of the plant pixels lie on the rows found (need "
                       f"{MIN_ROW_SHARE:.0%}: a crossed or rotated pattern, or weeds everywhere?)")
    u, v, k, side = _edge_points(mask, fit)
    n_rows, n_lines = np.unique(k).size, np.unique(v).size
    if n_rows < MIN_ROWS or n_lines < MIN_LINES:
        return FrameMount(name, (no_rows + [f"no rows: edges of {n_rows} rows on {n_lines} lines (need {MIN_ROWS} "
                                            f"rows on {MIN_LINES} lines: a too short stretch of rows?)"])[0],
                          n_rows=n_rows, n_lines=n_lines, confidence=fit.confidence)
    pix = np.stack([u, v], axis=1).reshape(-1, 1, 2)
    xy = cv2.undistortPoints(pix, optics.K, optics.dist_coeffs).reshape(-1, 2)
    x, y = xy[:, 0], xy[:, 1]
    _, _, scale, _ = _irls(x, y, k, side)

    def cost(roll_deg):
        xr, yr = _rotate(x, y, math.radians(roll_deg))
        p, _, _, _ = _irls(xr, yr, k, side, scale=scale, steps=3)
        r = (xr - _design(yr, k, side) @ p) / (_HUBER_K * scale)
        return float(np.sum(np.where(np.abs(r) <= 1, 0.5 * r * r, np.abs(r) - 0.5)))

    roll = 0.0
    if n_rows >= MIN_ROWS_ROLL:
        roll = float(minimize_scalar(cost, bounds=ROLL_RANGE_DEG, method="bounded", options={"xatol": 0.05}).x)
    roll_limit = max(abs(b) for b in ROLL_RANGE_DEG)
    if abs(roll) >= roll_limit - 0.5:
        no_rows.append(f"no rows: the rows lie at {roll:+.0f} deg or more to the image's lines of equal depth (a "
                       f"rotated pattern, or a camera rolled beyond {roll_limit:g} deg?)")
    xr, yr = _rotate(x, y, math.radians(roll))
    p, cov, s, wts = _irls(xr, yr, k, side)
    if p[3] > 0:  # read the edges again around the fitted rows, and fit once more
        u2, v2, k2, side2 = _refit_edges(mask, p, roll, (int(k.min()), int(k.max())), optics,
                                         np.unique(v).astype(np.intp))
        if np.unique(k2).size >= MIN_ROWS:
            u, v, k, side = u2, v2, k2, side2
            pix = np.stack([u, v], axis=1).reshape(-1, 1, 2)
            xy = cv2.undistortPoints(pix, optics.K, optics.dist_coeffs).reshape(-1, 2)
            xr, yr = _rotate(xy[:, 0], xy[:, 1], math.radians(roll))
            p, cov, s, wts = _irls(xr, yr, k, side)
    tilt, height, yaw = _geometry(p, row_spacing_m)
    residual_px = s * optics.fx
    common = dict(roll_deg=roll, residual_px=float(residual_px), n_points=int(u.size), n_rows=int(n_rows),
                  n_lines=int(n_lines), confidence=fit.confidence)
    if not math.isfinite(tilt):
        return FrameMount(name, (no_rows + ["impossible geometry: the rows spread upwards (no vanishing point "
                                            "above them)"])[0], **common)
    # standard errors by the delta method, numerical derivatives of the geometry in the parameters
    jac = np.zeros((2, 4))
    for i in range(4):
        step = 1e-6 * max(abs(p[i]), 1e-3)
        q = p.copy()
        q[i] += step
        t2, h2, _ = _geometry(q, row_spacing_m)
        jac[:, i] = ((t2 - tilt) / step, (h2 - height) / step)
    var = np.diag(jac @ cov[:4, :4] @ jac.T)
    # the fit gives the camera's height above the plane of the rows' green: a point at height z is seen as a
    # ground point of a camera z lower (the vanishing point, and so the tilt, is the same for every plane)
    height += foliage_height_m
    common |= dict(lines=tuple(float(q) for q in p), rows=(int(k.min()), int(k.max())),
                   v_range_px=(float(v.min()), float(v.max())))
    common |= dict(tilt_deg=tilt, height_m=height, yaw_deg=yaw, tilt_se_deg=float(math.sqrt(max(var[0], 0.0))),
                   height_se_m=float(math.sqrt(max(var[1], 0.0))))
    lo_t, hi_t = TILT_RANGE_DEG
    lo_h, hi_h = HEIGHT_RANGE_M
    if not (lo_t <= tilt <= hi_t and lo_h <= height <= hi_h):
        no_rows.append(f"impossible geometry: tilt {tilt:.1f} deg, height {height:.2f} m (need tilt in "
                       f"[{lo_t:g}, {hi_t:g}] deg, height in [{lo_h:g}, {hi_h:g}] m)")
    return FrameMount(name, (no_rows + ["used"])[0], **common)


def _optics(frames, fov_deg, dist, size):
    if size is None:
        size = np.asarray(frames[0]).shape[:2]
    return Camera(1.0, 45.0, (45.0, 60.0) if fov_deg is None else fov_deg, size,
                  (0.0,) * 5 if dist is None else dist)


def fit_mount(frames, row_spacing_m: float, *, fov_deg=None, dist=None, size=None, names=None,
              foliage_height_m: float = 0.0) -> MountFit:
    """Height and tilt of a camera from frames of rows on flat ground.

    Parameters
    ----------
    frames : sequence of (H, W, 3) uint8 RGB ndarray or (H, W) bool ndarray
        Frames of one camera (plant masks are used as they are, see :func:`frame_mask`).
    row_spacing_m : float
        The crop's distance between adjacent rows, metres.
    fov_deg : (float, float), optional
        Field of view (vertical, horizontal), degrees; default the paper's (45, 60).
    dist : (float, float, float, float, float), optional
        Lens distortion (k1, k2, p1, p2, k3), OpenCV's order; default an ideal lens.
    size : (int, int), optional
        Image size (H, W); default the first frame's. Every frame must have it.
    names : sequence of str, optional
        Names of the frames in the report and the errors; default their index.
    foliage_height_m : float
        Height above the ground of the plants' green that the rows are seen
        by, metres; added to the fitted height (default 0: the rows lie on
        the ground, as seedlings and plants seen from above do). The rows'
        spacing gives the camera's height above that plane: upright plants
        seen from the side read a camera lower by about half their height
        (on the twin's upright plants, 0.36-0.63 times it), so give about
        half the plant height for them.

    Returns
    -------
    MountFit

    Raises
    ------
    ValueError
        On no frame, frames of another size, a bad option, when no frame shows
        rows (each frame is named with why), and when no frame gives a
        possible geometry (tilt in :data:`TILT_RANGE_DEG`, height in
        :data:`HEIGHT_RANGE_M`).

    Notes
    -----
    Beyond the paper, which assumes a known mount (section 2.2); see the
    module docstring for the model.
    """
    frames = list(frames)
    if not frames:
        raise ValueError("frames must hold at least one frame, got none")
    row_spacing_m = check_positive(row_spacing_m, "row_spacing_m")
    names = [str(i) for i in range(len(frames))] if names is None else [str(n) for n in names]
    if len(names) != len(frames):
        raise ValueError(f"names must name every frame: {len(names)} names for {len(frames)} frames")
    optics = _optics(frames, fov_deg, dist, size)
    foliage_height_m = check_non_negative(foliage_height_m, "foliage_height_m")
    fits = [fit_frame(f, optics, row_spacing_m, name=n, foliage_height_m=foliage_height_m)
            for f, n in zip(frames, names)]
    good = [f for f in fits if f.status == "used"]
    if not good:
        no_rows = all(f.status.startswith("no rows") for f in fits)
        what = "no frame shows rows" if no_rows else "no frame gives a possible mount"
        raise ValueError(f"{what}: " + "; ".join(f"frame {f.frame}: {f.status}" for f in fits))
    tilt = np.array([f.tilt_deg for f in good])
    log_h = np.log([f.height_m for f in good])
    outlier = np.zeros(len(good), bool)
    for values, floor in ((tilt, OUTLIER_FLOOR[0]), (log_h, OUTLIER_FLOOR[1])):
        med = np.median(values)
        sd = max(1.4826 * float(np.median(np.abs(values - med))), floor)
        outlier |= np.abs(values - med) > OUTLIER_Z * sd
    out_names = {f.frame for f, o in zip(good, outlier) if o}
    fits = [FrameMount(**(f.__dict__ | {"status": "outlier"})) if f.frame in out_names and f.status == "used" else f
            for f in fits]
    used = [f for f in fits if f.status == "used"]
    tilt = np.array([f.tilt_deg for f in used])
    height = np.array([f.height_m for f in used])
    tilt_deg, height_m = float(np.median(tilt)), float(np.median(height))
    n = len(used)
    own_t = 1.0 / math.sqrt(sum(1.0 / max(f.tilt_se_deg, 1e-12) ** 2 for f in used))
    own_h = 1.0 / math.sqrt(sum(1.0 / max(f.height_se_m, 1e-12) ** 2 for f in used))
    if n >= 2:
        k = 1.2533 * 1.4826 / math.sqrt(n)
        tilt_se = max(k * float(np.median(np.abs(tilt - tilt_deg))), own_t)
        height_se = max(k * float(np.median(np.abs(height - height_m))), own_h)
    else:
        tilt_se, height_se = own_t, own_h
    camera = Camera(height_m, tilt_deg, optics.fov_deg, optics.size, optics.dist)
    return MountFit(camera=camera, frames=tuple(fits), tilt_se_deg=float(tilt_se), height_se_m=float(height_se),
                    yaw_deg=float(np.median([f.yaw_deg for f in used])),
                    roll_deg=float(np.median([f.roll_deg for f in used])), foliage_height_m=foliage_height_m)


def row_polylines(frame: FrameMount, camera: Camera, *, n_points: int = 60):
    """The straight rows of a frame's fit in its captured image, and its vanishing point.

    Parameters
    ----------
    frame : FrameMount
        A frame that gave a mount (``frame.lines`` set).
    camera : Camera
        The camera's optics (field of view, lens, size).
    n_points : int
        Points per row, from the vanishing point's side of the image to the bottom.

    Returns
    -------
    rows : list of (n, 2) float ndarray
        (u, v) pixels of each row with edge points, captured (distorted) image,
        from the top image line (or the vanishing point) to the bottom line.
    vanishing_point : (float, float)
        (u, v) of the rows' vanishing point in the ideal (undistorted) image.
    """
    if not frame.lines:
        raise ValueError(f"frame {frame.frame} has no straight-row fit (status {frame.status!r})")
    c0, c1, d0, d1, _, _ = frame.lines
    roll = math.radians(frame.roll_deg)
    y_vp = -d0 / d1
    x_vp = c0 + c1 * y_vp

    def to_pixels(xr, yr, distorted):
        x, y = _rotate(xr, yr, -roll)  # back from the de-rolled frame
        pts = np.stack([x, y, np.ones_like(x)], axis=1).reshape(-1, 1, 3)
        dist = camera.dist_coeffs if distorted else np.zeros(5)
        uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), camera.K, dist)
        return uv.reshape(-1, 2)

    # de-rolled y of the top and bottom image lines (image centre), the top one below the vanishing point
    h = camera.height
    y_top = max((0.0 - camera.cy) / camera.fy, y_vp + 1e-3)
    y_bottom = (h - 1.0 - camera.cy) / camera.fy
    yr = np.linspace(y_top, y_bottom, n_points)
    rows = [to_pixels(c0 + c1 * yr + k * (d0 + d1 * yr), yr, True)
            for k in range(frame.rows[0], frame.rows[1] + 1)]
    vp = to_pixels(np.array([x_vp]), np.array([y_vp]), False)[0]
    return rows, (float(vp[0]), float(vp[1]))


def rows_rotation(frame: FrameMount) -> np.ndarray:
    """The rotation that turns a camera to look along its frame's rows, level: no yaw, no roll.

    Parameters
    ----------
    frame : FrameMount
        A frame with a fitted mount (``tilt_deg``, ``yaw_deg``, ``roll_deg``).

    Returns
    -------
    R : (3, 3) float ndarray
        Camera coordinates to the turned camera's (x right, y down, z along
        the optical axis), OpenCV's ``R`` of ``cv2.initUndistortRectifyMap``:
        the rows' vanishing point lands on the turned camera's centre column.
    """
    if not math.isfinite(frame.tilt_deg):
        raise ValueError(f"frame {frame.frame} has no fitted mount (status {frame.status!r})")
    c, s = math.cos(math.radians(frame.roll_deg)), math.sin(math.radians(frame.roll_deg))
    de_roll = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])   # as _rotate: the fit's de-rolled frame
    tilt = math.radians(frame.tilt_deg)
    up = np.array([0.0, -math.cos(tilt), -math.sin(tilt)])             # the ground's Z in the de-rolled frame
    de_yaw, _ = cv2.Rodrigues(up * math.radians(frame.yaw_deg))
    return de_yaw @ de_roll


def align_to_rows(rgb, frame: FrameMount, camera: Camera):
    """The frame as a camera of the same optics, turned to look along its rows, would see it (ideal lens).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray or (H, W) bool ndarray
        The captured frame, or its plant mask.
    frame : FrameMount
        Its fitted mount.
    camera : Camera
        Its optics (field of view, lens, size) and mount.

    Returns
    -------
    aligned : ndarray
        The frame (or mask) undistorted and turned by :func:`rows_rotation`
        (one ``cv2.remap``, bilinear; nearest for a mask); what no camera saw
        is black (False).
    R : (3, 3) float ndarray
        The rotation; :func:`from_aligned` takes pixels back.
    """
    is_mask = isinstance(rgb, np.ndarray) and rgb.dtype == np.bool_
    image = np.ascontiguousarray(check_mask(rgb, camera.size)).view(np.uint8) if is_mask else check_rgb(rgb)
    R = rows_rotation(frame)
    maps = cv2.initUndistortRectifyMap(camera.K, camera.dist_coeffs, R, camera.K, (camera.width, camera.height),
                                       cv2.CV_32FC1)
    out = cv2.remap(image, *maps, cv2.INTER_NEAREST if is_mask else cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    return (out.view(np.bool_) if is_mask else out), R


def from_aligned(u, v, R, camera: Camera):
    """Pixels (u, v) of an image of :func:`align_to_rows` back to the captured (distorted) frame.

    Returns
    -------
    u, v : ndarray
        NaN for pixels whose ray points behind the original camera.
    """
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    rays = np.stack([(u.ravel() - camera.cx) / camera.fx, (v.ravel() - camera.cy) / camera.fy,
                     np.ones(u.size)], axis=1) @ R       # R.T @ ray, row-wise: back to the original camera
    front = rays[:, 2] > 1e-9
    out = np.full((u.size, 2), np.nan)
    if front.any():
        uv, _ = cv2.projectPoints(rays[front].reshape(-1, 1, 3), np.zeros(3), np.zeros(3), camera.K,
                                  camera.dist_coeffs)
        out[front] = uv.reshape(-1, 2)
    return out[:, 0].reshape(u.shape), out[:, 1].reshape(u.shape)
