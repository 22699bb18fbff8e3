"""Self-calibrating template search: the pattern method for an unknown camera.

The paper's pattern method (sections 2.3.3-2.3.4) knows the camera and the
sowing geometry, builds binary templates of the rows for a set of lateral
displacements, scores each against the segmented frame by counting the pixels
where template and mask agree (XNOR) on a few tens of image lines, and takes
Eq. (2), ``(max - min) / (max + min)`` of the scores over the displacements,
as its confidence. With a hand-held or uncalibrated camera (the CRBD
benchmark; the first frames of a field before the camera is calibrated) the
geometry is unknown, so the search runs over the geometry as well.

Row model (pixel coordinates of the mask, pixel centres at integers): row i on
image line v lies at ``x_i(v) = c(v) + i d(v)``, with ``t`` the line
normalised to [-1, 1] over the analysed span,

- ``d(v) = d0 + d1 t + d2 t**2``: the spacing; linear for straight rows on flat
  ground (it vanishes at the vanishing point), the quadratic term bends the
  outer rows more than the inner ones (lens distortion, rolling ground);
- ``c(v) = c0 + c1 t + c2 t**2 + c3 t**3``: the centre row; linear for straight
  rows (their vanishing point is where d = 0), the higher terms bend all rows
  alike (curved rows, which are the rule in CRBD).

Template and score. The template of a geometry is True within a band of
half-width ``r d(v)`` around each row line (plants scale with the spacing
under perspective). The number of plant pixels in any band of a line is two
look-ups in the line's prefix sums, so the XNOR count of a template on the
analysed lines costs two look-ups per row and line, whatever the band width,
and thousands of candidate geometries cost a few milliseconds. Templates of
different geometries cover different areas, and a plain XNOR count favours
large or small templates depending on whether the mask is more or less than
half plant; the search therefore ranks templates by their XNOR count minus
the count a template of the same area gets by chance on the same lines
(``2 * (plant pixels in the bands - line plant fraction * band area)``). The
fine search sums this score over three band widths (r = 0.05, 0.1, 0.2 of the
spacing: a template that is peaked on thin seedlings and still centred on wide
rows), and weighs the rows beyond the three central ones by one half.

Coarse to fine:

1. a grid over the vanishing point (x, height), the spacing on the bottom line
   and the lateral phase, on a dozen lines. For a fixed vanishing point the
   rows are equally spaced along their crossing of the bottom line, so the
   scores of every (spacing, phase) pair come from one cumulative profile per
   vanishing point;
2. a compass (pattern) search from the best few grid cells over the straight
   model on half the lines, then from the best of them over the full model,
   curvature included, on all the lines, with quarter-pixel band edges. The
   vanishing point stays inside its prior range throughout: the camera looks
   along the rows, so a frame rotated against them fits badly;
3. Eq. (2) over the lateral phase (the rows shifted by a fraction of the local
   spacing, vanishing point fixed, as a lateral displacement of the camera
   shifts them), with the correlation taken as the number of plant pixels
   inside the bands (the AND part of XNOR): the soil outside thin rows
   agrees with every shifted template alike and would only compress Eq. (2)
   towards 0.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from ._validate import check_fraction, check_mask, check_positive

__all__ = ["RowFit", "fit_rows", "row_mask"]


@dataclass(frozen=True)
class RowFit:
    """Rows found by :func:`fit_rows`, in the pixel coordinates of the mask.

    Row i on image line v (x to the right, v down, pixel centres at integers)::

        x_i(v) = c(v) + i d(v),   t = (v - v_ref_px) / v_scale_px
        c(v) = c_px[0] + c_px[1] t + c_px[2] t**2 + c_px[3] t**3
        d(v) = d_px[0] + d_px[1] t + d_px[2] t**2

    Attributes
    ----------
    c_px : tuple of 4 float
        Centre row polynomial in t (pixels); row 0 is the row nearest the
        image centre on the bottom line.
    d_px : tuple of 3 float
        Row spacing polynomial in t (pixels); the quadratic term bends the
        outer rows more than the inner ones (lens distortion, a rolling field).
    v_ref_px, v_scale_px : float
        Normalisation of the image line: t = -1 at the top analysed line, +1
        at the bottom one.
    confidence : float
        Eq. (2) of the paper, ``(max - min) / (max + min)`` over the lateral
        phase (the rows shifted by a fraction of the local spacing, vanishing
        point fixed) of the template's correlation with the mask, taken as
        the plant pixels inside its bands; in [0, 1], 1 for a clean sowing,
        low for a frame that shows no regular sowing (rotated, crossed,
        bare or fully covered).
    score : float
        Fraction of the pixels of the confidence lines where the fitted
        template (bands of half-width ``band_ratio``) and the mask agree
        (XNOR count / number of pixels), in [0, 1].
    band_ratio : float
        Band half-width of the confidence templates, as a fraction of the
        local spacing.
    lines_px : tuple of int
        The image lines the fit analysed.
    shape : tuple of int
        (H, W) of the mask.
    """

    c_px: tuple[float, float, float, float]
    d_px: tuple[float, float, float]
    v_ref_px: float
    v_scale_px: float
    confidence: float
    score: float
    band_ratio: float
    lines_px: tuple[int, ...]
    shape: tuple[int, int]

    def _t(self, v):
        return (np.asarray(v, float) - self.v_ref_px) / self.v_scale_px

    def centre_x(self, v) -> np.ndarray:
        """x of the centre row (row 0) on image line(s) ``v``."""
        t = self._t(v)
        return self.c_px[0] + t * (self.c_px[1] + t * (self.c_px[2] + t * self.c_px[3]))

    def spacing(self, v) -> np.ndarray:
        """Row spacing d(v) in pixels on image line(s) ``v``."""
        t = self._t(v)
        return self.d_px[0] + self.d_px[1] * t + self.d_px[2] * t * t

    def row_x(self, v, i) -> np.ndarray:
        """x of row ``i`` (0 = centre, negative to the left) on image line(s) ``v``.

        Examples
        --------
        >>> fit = RowFit((160.0, 0.0, 0.0, 0.0), (50.0, 0.0, 0.0), 120.0, 100.0, 1.0, 1.0, 0.2, (0,), (240, 320))
        >>> float(fit.row_x(239, -1)), float(fit.row_x(0, 2))
        (110.0, 260.0)
        """
        return self.centre_x(v) + np.asarray(i, float) * self.spacing(v)

    @property
    def vanishing_point(self) -> tuple[float, float]:
        """(x, v) where the straight part of the rows meets (d(v) = 0).

        The curvature terms (c_px[2], c_px[3], d_px[2]) are left out;
        ``(nan, nan)`` for parallel rows.
        """
        if self.d_px[1] == 0:
            return (float("nan"), float("nan"))
        t0 = -self.d_px[0] / self.d_px[1]
        return (self.c_px[0] + self.c_px[1] * t0, self.v_ref_px + self.v_scale_px * t0)

    @property
    def curvature_px(self) -> float:
        """Lateral bend of the rows at the ends of the analysed span (c_px[2]), pixels."""
        return self.c_px[2]


# ---------------------------------------------------------------------------
# Scoring machinery
# ---------------------------------------------------------------------------


def _line_prefix(mask, lines):
    """Prefix sums of the plant pixels of each analysed line.

    Returns ``cm`` (L, W + 1) with ``cm[l, x]`` = plant pixels in columns
    ``0 .. x-1`` of line l, so a band [a, b) (pixel edges) holds
    ``cm[l, b] - cm[l, a]`` plant pixels; and the plant fraction per line.
    Pixel j covers [j - 0.5, j + 0.5): edge coordinate e = x + 0.5.
    """
    rows = mask[lines].astype(np.float32)
    cm = np.zeros((len(lines), mask.shape[1] + 1), np.float32)
    np.cumsum(rows, axis=1, out=cm[:, 1:])
    return cm, rows.mean(axis=1)


def _interp(cm, x):
    """``cm`` of each line at edge positions x (..., L, ...) linearly interpolated.

    ``x`` has shape (N, L, K) in pixel-centre coordinates; returns (N, L, K).
    """
    n_lines, wp1 = cm.shape
    e = np.minimum(np.maximum(x + 0.5, 0.0), wp1 - 1.0)
    i0 = np.minimum(e.astype(np.int32), wp1 - 2)
    frac = e - i0
    idx = i0 + (np.arange(n_lines, dtype=np.int32) * wp1)[None, :, None]
    flat = cm.ravel()
    a = np.take(flat, idx)
    return a + frac * (np.take(flat, idx + 1) - a)


#: Sub-pixel resolution of the refinement's look-up tables (steps per pixel).
_SUB = 4
#: Coarse grid: spacings, vanishing-point x and heights, bottom-line step (px).
_GRID_SPACING, _GRID_VP_X, _GRID_VP_V, _GRID_STEP_PX = 12, 7, 6, 3.0


def _upsample_prefix(q, sub=_SUB):
    """Prefix sums ``q`` (L, W + 1) sampled every 1/sub pixel edge (linear
    interpolation: exact for the piecewise-constant mask line), flattened,
    with the row stride."""
    n_lines, wp1 = q.shape
    e = np.arange((wp1 - 1) * sub + 1, dtype=np.float32) / sub
    i0 = np.minimum(e.astype(np.int32), wp1 - 2)
    f = e - i0
    up = q[:, i0] + f[None, :] * (q[:, i0 + 1] - q[:, i0])
    return up.astype(np.float32).ravel(), up.shape[1]


def _band_counts(cm, centres, half_width):
    """Plant pixels and band area (inside the image) of bands around ``centres``.

    centres: (N, L, K); half_width: (N, L, 1). Returns (plant (N, L), area (N, L)).
    """
    w = cm.shape[1] - 1
    lo = centres - half_width
    hi = centres + half_width
    plant = (_interp(cm, hi) - _interp(cm, lo)).sum(axis=2)
    area = (np.minimum(np.maximum(hi + 0.5, 0), w) - np.minimum(np.maximum(lo + 0.5, 0), w)).sum(axis=2)
    return plant, area


def _poly_lines(params, t):
    """c (N, L) and d (N, L) of candidate parameters (N, 7) on lines t (L,).

    The search works in Legendre polynomials of t (orthogonal on [-1, 1], so
    that a step in one coefficient hardly moves the best value of another):
    ``c = p0 + p1 t + p2 P2(t) + p6 P3(t)``, ``d = p3 + p4 t + p5 P2(t)``, with
    ``P2 = (3 t**2 - 1) / 2`` and ``P3 = (5 t**3 - 3 t) / 2``.
    """
    t2 = t * t
    p2 = 1.5 * t2 - 0.5
    p3 = t * (2.5 * t2 - 1.5)
    c = params[:, 0:1] + params[:, 1:2] * t + params[:, 2:3] * p2 + params[:, 6:7] * p3
    d = params[:, 3:4] + params[:, 4:5] * t + params[:, 5:6] * p2
    return c, d


def _to_monomial(p):
    """Legendre search parameters (7,) to the monomial coefficients of RowFit:
    (c0, c1, c2, c3), (d0, d1, d2)."""
    a0, a1, a2, b0, b1, b2, a3 = (float(x) for x in p)
    return (a0 - 0.5 * a2, a1 - 1.5 * a3, 1.5 * a2, 2.5 * a3), (b0 - 0.5 * b2, b1, 1.5 * b2)


def _excess_prefix(cm, frac):
    """Chance-corrected prefix sums ``q[l, e] = cm[l, e] - frac[l] * e``.

    The chance-corrected XNOR gain of a band [a, b) on line l is
    ``2 (q[l, b] - q[l, a])`` (plant pixels minus the plant fraction times
    the band area), and clipping the edges to [0, W] clips the band to the
    image for both terms at once.
    """
    edges = np.arange(cm.shape[1], dtype=np.float32)
    return (cm - frac[:, None] * edges[None, :]).astype(np.float32)


def _band_offsets(ridx, band_ratios):
    """Edge offsets (in units of the local spacing) and signs of the bands of
    rows ``ridx`` for each half-width ratio: (K,), (K,)."""
    offs, signs = [], []
    for r in band_ratios:
        offs += [ridx - r, ridx + r]
        signs += [-np.ones_like(ridx), np.ones_like(ridx)]
    return np.concatenate(offs).astype(np.float32), np.concatenate(signs).astype(np.float32)


def _excess_score(table, stride, t, params, offs, signs, sub=_SUB):
    """Chance-corrected XNOR score of candidates (N, 7), summed over lines.

    Each band edge x (pixel-centre coordinates) is looked up at the nearest
    1/sub pixel of the upsampled prefix sums ``table`` (edge coordinate
    x + 0.5), clipped to the image. Invalid geometries (spacing <= 1 px on an
    analysed line) get -inf.
    """
    c, d = _poly_lines(params.astype(np.float32), t)
    # e = (x + 0.5) * sub, +0.5 so that truncation rounds.
    e = (c * sub + (0.5 * sub + 0.5))[:, :, None] + (d * sub)[:, :, None] * offs[None, None, :]
    np.clip(e, 0, stride - 1, out=e)
    idx = e.astype(np.int32)
    idx += (np.arange(e.shape[1], dtype=np.int32) * stride)[None, :, None]
    per_line = np.take(table, idx) @ signs
    s = 2.0 * per_line.sum(axis=1, dtype=np.float64)
    s[(d <= 1.0).any(axis=1)] = -np.inf
    return s


# ---------------------------------------------------------------------------
# Coarse search over vanishing point, spacing and phase
# ---------------------------------------------------------------------------


def _coarse(mask, lines, *, spacing_px, vp_x_px, vp_v_px, n_phase, n_rows, band_ratio, step_px, n_keep):
    """Grid search over (vanishing point, bottom spacing, phase) on ``lines``.

    Returns up to ``n_keep`` starts, the best grid cells of distinct basins,
    as (n_keep, 5) straight-row parameters ``(c0, c1, 0, d0, d1)`` in the
    absolute line coordinate v (c = c0 + c1 v, d = d0 + d1 v), and their scores.
    """
    h, w = mask.shape
    vb = float(h - 1)
    cm, frac = _line_prefix(mask, lines)
    q_line = _excess_prefix(cm, frac)
    v = np.asarray(lines, np.float32)

    half = (n_rows // 2 + 1) * spacing_px.max()
    u = np.arange(w / 2 - half, w / 2 + half + step_px, step_px, dtype=np.float32)  # x on the bottom line
    xv = vp_x_px.astype(np.float32)[:, None, None]
    vv = vp_v_px.astype(np.float32)[None, :, None]
    g = (v[None, None, :] - vv) / (np.float32(vb) - vv)  # (1, Nv, L): scale of line l relative to bottom
    # Q[vp, u] = sum over lines of the chance-corrected prefix at the x of
    # bottom-coordinate u on that line, x = xv + (u - xv) g (nearest pixel
    # edge: edge = x + 0.5, rounded by adding another 0.5 and truncating).
    nx, nvv = len(vp_x_px), len(vp_v_px)
    a = xv * (1 - g) + np.float32(1.0)  # (Nx, Nv, L)
    e = a[..., None] + g[..., None] * u  # (Nx, Nv, L, U)
    np.clip(e, 0, w + 0.5, out=e)
    idx = e.astype(np.int32)
    idx += (np.arange(len(lines), dtype=np.int32) * (w + 1))[None, None, :, None]
    q = np.take(q_line.ravel(), idx).sum(axis=2).reshape(nx * nvv, len(u))  # (Nvp, U)

    # Rows i = -R..R around a centre row placed on the bottom line at
    # w/2 + phase, phase in [-D/2, D/2).
    r = n_rows // 2
    ridx = np.arange(-r, r + 1, dtype=float)
    phase = (np.arange(n_phase) / n_phase - 0.5)[None, :]  # fraction of spacing
    d = spacing_px[:, None]
    centre = w / 2 + phase * d  # (ND, NP)
    rows = centre[..., None] + ridx * d[..., None]  # (ND, NP, R)
    hw = band_ratio * d[..., None]
    lo = np.clip(np.rint((rows - hw - u[0]) / step_px), 0, len(u) - 1).astype(np.int32)
    hi = np.clip(np.rint((rows + hw - u[0]) / step_px), 0, len(u) - 1).astype(np.int32)
    score = (np.take(q, hi, axis=1) - np.take(q, lo, axis=1)).sum(axis=-1)  # (Nvp, ND, NP)

    # The best cells, but only one per basin: a cell whose rows lie within a
    # quarter spacing of an already kept cell's rows, at the bottom and at the
    # top line, with a spacing within 10%, adds nothing as a start.
    flat = score.ravel()
    n_cand = min(max(40 * n_keep, n_keep), flat.size)
    top = np.argpartition(-flat, n_cand - 1)[:n_cand]
    top = top[np.argsort(-flat[top])]
    ivp, idd, iph = np.unravel_index(top, score.shape)
    ix, iv = np.unravel_index(ivp, (nx, nvv))
    x0, v0 = vp_x_px[ix], vp_v_px[iv]
    dd = spacing_px[idd]
    cb = centre[idd, iph]
    g_top = (float(v.min()) - v0) / (vb - v0)
    ct = x0 + (cb - x0) * g_top  # centre row on the top line
    dt = dd * g_top
    kept = []
    for k in range(n_cand):
        same = False
        for j in kept:
            db_ = (cb[k] - cb[j]) / dd[j]
            dt_ = (ct[k] - ct[j]) / max(dt[j], 1.0)
            if (abs(np.log(dd[k] / dd[j])) < 0.1 and abs(db_ - np.rint(db_)) < 0.25
                    and abs(dt_ - np.rint(db_)) < 0.25):
                same = True
                break
        if not same:
            kept.append(k)
            if len(kept) == n_keep:
                break
    out = []
    for k in kept:
        # Linear in v: d(v) = dd (v - v0) / (vb - v0); c(v) = x0 + (cb - x0) (v - v0) / (vb - v0).
        sd = dd[k] / (vb - v0[k])
        sc = (cb[k] - x0[k]) / (vb - v0[k])
        out.append((x0[k] - sc * v0[k], sc, 0.0, -sd * v0[k], sd))
    return np.array(out), flat[top[kept]]


# ---------------------------------------------------------------------------
# Refinement
# ---------------------------------------------------------------------------


def _to_normalised(p_abs, v_ref, v_scale):
    """Linear-in-v parameters (c0 + c1 v, d0 + d1 v) to t = (v - v_ref)/v_scale."""
    c0, c1, c2, d0, d1 = p_abs
    return np.array([c0 + c1 * v_ref, c1 * v_scale, c2, d0 + d1 * v_ref, d1 * v_scale, 0.0, 0.0])


def _pattern_search(score_fn, p, steps, *, n_levels, free, max_moves=6, ks=(-2.0, -1.0, 1.0, 2.0)):
    """Compass search: every free parameter moved by +-1 and +-2 steps, all
    candidates scored in one batch; the best move is taken while it improves,
    then (or after ``max_moves`` moves) the steps are halved, ``n_levels``
    times. Returns (p, score)."""
    free = list(free)
    ks = np.asarray(ks, float)
    best = score_fn(p[None])[0]
    steps = np.array(steps, float)
    n = len(free) * len(ks)
    rows = np.repeat(np.arange(len(free)), len(ks))
    cols = np.array(free)[rows]
    mult = np.tile(ks, len(free))
    for _ in range(n_levels):
        for _ in range(max_moves):
            cand = np.repeat(p[None], n, axis=0)
            cand[np.arange(n), cols] += mult * steps[cols]
            s = score_fn(cand)
            k = int(np.argmax(s))
            if not s[k] > best:
                break
            best, p = s[k], cand[k]
        steps = steps / 2
    return p, best


def _phase_counts(cm, t, params, band_ratio, width, n_phase):
    """Correlation of the full template (every row inside the image) with the
    mask, the template shifted by a fraction phi of the local spacing
    (vanishing point fixed, as a lateral displacement of the camera does).

    Returns the AND counts (plant pixels inside the bands) and the XNOR counts
    (pixels where template and mask agree), both (n_phase,), summed over lines.
    """
    c, d = _poly_lines(params[None], t)
    c, d = c[0], d[0]
    d = np.maximum(d, 1.0)
    # Only the rows that cross the image on some line (plus one each side).
    i_lo = int(np.floor((-c / d).min())) - 1
    i_hi = int(np.ceil(((width - c) / d).max())) + 1
    ridx = np.arange(i_lo, i_hi + 1, dtype=float)
    phi = np.arange(n_phase) / n_phase
    centres = (c[None, :] + phi[:, None] * d[None, :])[:, :, None] + d[None, :, None] * ridx[None, None, :]
    plant, area = _band_counts(cm, centres, (band_ratio * d)[None, :, None])
    n_plant = cm[:, -1]
    # XNOR = agreements = pixels - plant outside bands - soil inside bands.
    xnor = (width - n_plant[None, :] - area + 2 * plant).sum(axis=1)
    return plant.sum(axis=1), xnor


def _centre_row_index(params, v_bottom_t, width):
    """Index k of the row nearest the image centre on the bottom line."""
    c, d = _poly_lines(params[None], np.array([v_bottom_t]))
    return int(np.rint((width / 2 - 0.5 - c[0, 0]) / d[0, 0]))


def _check_pair(value, name, lo=None):
    try:
        a, b = (float(x) for x in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {name}={value!r}") from None
    if not (np.isfinite(a) and np.isfinite(b) and a < b):
        raise ValueError(f"{name} must be finite with low < high, got {name}={value!r}")
    if lo is not None and a <= lo:
        raise ValueError(f"{name} must be > {lo}, got {name}={value!r}")
    return a, b


def _check_int(value, name, minimum):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {name}={value!r}")
    return int(value)


def _lines_from(lines, h, v_top):
    """Analysed line indices from a count or an explicit sequence."""
    if isinstance(lines, numbers.Integral) and not isinstance(lines, bool):
        lines = _check_int(lines, "lines", 3)
        return np.unique(np.rint(np.linspace(v_top, h - 1, lines)).astype(int))
    try:
        lines_px = np.unique(np.asarray(lines, dtype=int).ravel())
    except (TypeError, ValueError):
        raise ValueError(f"lines must be an int or a sequence of line indices, got {lines=!r}") from None
    if lines_px.size < 3 or lines_px.min() < 0 or lines_px.max() >= h:
        raise ValueError(f"lines must hold >= 3 distinct indices in [0, {h}), got {lines=!r}")
    return lines_px


class _Scorer:
    """Chance-corrected XNOR scores of row models on a set of lines.

    Candidates whose vanishing point (of the straight part) leaves the prior
    range get -inf: the camera looks along the rows.
    """

    def __init__(self, mask, lines_px, v_ref, v_scale, ridx, band_ratios, outer_weight, vp_range_px):
        cm, frac = _line_prefix(mask, lines_px)
        self.table, self.stride = _upsample_prefix(_excess_prefix(cm, frac))
        self.t = ((lines_px - v_ref) / v_scale).astype(np.float32)
        offs, signs = _band_offsets(ridx, band_ratios)
        row_of_edge = np.tile(ridx, 2 * len(band_ratios))
        self.offs = offs
        self.signs = (signs * np.where(np.abs(row_of_edge) > 1, outer_weight, 1.0)).astype(np.float32)
        self.vp_lo, self.vp_hi = vp_range_px

    def every_other_line(self):
        """The same scorer on every other line (a cheaper first pass)."""
        half = object.__new__(_Scorer)
        half.__dict__.update(self.__dict__)
        half.table = self.table.reshape(-1, self.stride)[::2].ravel()
        half.t = self.t[::2]
        return half

    def __call__(self, p):
        s = _excess_score(self.table, self.stride, self.t, p, self.offs, self.signs)
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = -p[:, 3] / p[:, 4]
            xv = p[:, 0] + p[:, 1] * t0
        s[(p[:, 4] > 0) & ((xv < self.vp_lo) | (xv > self.vp_hi))] = -np.inf
        return s


def fit_rows(
    mask,
    *,
    lines=32,
    coarse_lines=12,
    top_fraction=0.0,
    spacing_fraction=(0.12, 0.6),
    vp_x_fraction=(-0.25, 0.25),
    vp_height=(0.9, 2.2),
    band_ratios=(0.05, 0.1, 0.2),
    outer_weight=0.5,
    n_rows=5,
    coarse_band_ratio=0.2,
    confidence_band_ratio=0.25,
    curvature=True,
    n_starts=3,
    n_phase=24,
):
    """Fit crop rows to a plant mask with an unknown camera (self-calibrating search).

    Parameters
    ----------
    mask : (H, W) bool ndarray
        Plant mask (True = plant), e.g. from :func:`rowlib.crbd.segment_crbd`.
    lines : int or sequence of int
        Image lines analysed by the fine search: a count (spread evenly from
        ``top_fraction * H`` to the bottom line) or explicit line indices.
    coarse_lines : int
        Number of lines of the coarse grid search (same span), >= 3.
    top_fraction : float
        Lines above ``top_fraction * (H - 1)`` are not analysed, in [0, 1).
    spacing_fraction : (float, float)
        Range of the row spacing on the bottom line, as fractions of W.
    vp_x_fraction : (float, float)
        Range of the vanishing point's x relative to the image centre, as
        fractions of W: the camera looks roughly along the rows. Rows that
        converge outside this range (a frame rotated against the rows) get a
        poor fit and a low confidence, as in section 3.5.
    vp_height : (float, float)
        Range of the vanishing point's height above the bottom line, in units
        of H (both > 0; 1 = the top of the image).
    band_ratios : sequence of float
        Half-widths of the template bands of the fine search, as fractions of
        the local spacing, each in (0, 0.5). Several widths (an octave
        series) make a template that is peaked for thin seedlings and still
        centred on wide rows, where a single narrow band would slide freely.
    outer_weight : float
        Weight of the rows beyond the three central ones in the fine search,
        in [0, 1]: they fix the spacing and the vanishing point, but the
        three central rows are the ones to place exactly.
    n_rows : int
        Rows in the template of the geometry search (odd, centred); the
        confidence uses every row in the image.
    coarse_band_ratio : float
        Band half-width (fraction of the spacing) of the coarse grid, in (0, 0.5).
    confidence_band_ratio : float
        Band half-width of the templates of Eq. (2), in (0, 0.5).
    curvature : bool
        Fit the curvature terms (quadratic and cubic in the centre row,
        quadratic in the spacing); ``False`` gives straight rows through a
        vanishing point.
    n_starts : int
        Best coarse candidates refined (the best of them is kept), >= 1.
    n_phase : int
        Phase steps per spacing in the coarse grid and for the confidence, >= 4.

    Returns
    -------
    fit : RowFit

    Raises
    ------
    ValueError
        On a mask that is not an (H, W) bool array or is smaller than 8 x 8,
        or on an option out of range (the message names it).
    TypeError
        If ``mask`` is not a numpy array.

    Notes
    -----
    Sections 2.3.3-2.3.4 (binary templates, XNOR counts on a subset of lines)
    and Eq. (2) (confidence), extended to an unknown geometry; see the module
    docstring for the search. Coordinates: pixel centres at integers.

    Examples
    --------
    >>> m = np.zeros((120, 160), bool)
    >>> for v in range(120):
    ...     d = 30 * (v + 60) / 180; c = 80 + 0.1 * (v - 119)
    ...     for i in range(-6, 7):
    ...         x = int(round(c + i * d)); m[v, max(x - 2, 0):max(x + 3, 0)] = True
    >>> fit = fit_rows(m)
    >>> abs(float(fit.row_x(119, 0)) - 80) < 1.5, abs(float(fit.spacing(119)) - 30) < 1.5
    (True, True)
    """
    check_mask(mask)
    h, w = mask.shape
    if h < 8 or w < 8:
        raise ValueError(f"mask must be at least 8 x 8 pixels, got shape {mask.shape}")
    top_fraction = check_fraction(top_fraction, "top_fraction")
    if top_fraction >= 1:
        raise ValueError(f"top_fraction must be in [0, 1), got {top_fraction=}")
    sp = _check_pair(spacing_fraction, "spacing_fraction", lo=0.0)
    vpx = _check_pair(vp_x_fraction, "vp_x_fraction")
    vph = _check_pair(vp_height, "vp_height", lo=0.0)
    try:
        band_ratios = tuple(float(r) for r in np.atleast_1d(band_ratios))
    except (TypeError, ValueError):
        raise ValueError(f"band_ratios must be a sequence of floats in (0, 0.5), got {band_ratios=!r}") from None
    if not band_ratios or not all(0 < r < 0.5 for r in band_ratios):
        raise ValueError(f"band_ratios must be a sequence of floats in (0, 0.5), got {band_ratios=!r}")
    outer_weight = check_fraction(outer_weight, "outer_weight")
    for name, value in (("coarse_band_ratio", coarse_band_ratio), ("confidence_band_ratio", confidence_band_ratio)):
        value = check_positive(value, name)
        if value >= 0.5:
            raise ValueError(f"{name} must be in (0, 0.5), got {name}={value!r}")
    n_rows = _check_int(n_rows, "n_rows", 1)
    if n_rows % 2 == 0:
        raise ValueError(f"n_rows must be odd, got {n_rows=}")
    coarse_lines = _check_int(coarse_lines, "coarse_lines", 3)
    n_starts = _check_int(n_starts, "n_starts", 1)
    n_phase = _check_int(n_phase, "n_phase", 4)
    lines_px = _lines_from(lines, h, int(np.floor(top_fraction * (h - 1))))
    coarse_px = np.unique(np.rint(np.linspace(lines_px.min(), lines_px.max(), coarse_lines)).astype(int))

    # (1) Coarse grid: spacing and vanishing-point height log-spaced (the
    # rows' angles vary as 1 / height), vanishing-point x linear.
    vb = h - 1.0
    spacing_px = w * np.geomspace(sp[0], sp[1], _GRID_SPACING)
    vp_x_px = w / 2 + w * np.linspace(vpx[0], vpx[1], _GRID_VP_X)
    vp_v_px = vb - h * np.geomspace(vph[0], vph[1], _GRID_VP_V)
    vp_v_px = vp_v_px[vp_v_px < lines_px.min() - 2]
    if vp_v_px.size == 0:
        raise ValueError(f"vp_height={vp_height!r} puts every vanishing point below the top analysed line")
    starts, _ = _coarse(
        mask, coarse_px, spacing_px=spacing_px, vp_x_px=vp_x_px, vp_v_px=vp_v_px,
        n_phase=n_phase, n_rows=n_rows, band_ratio=coarse_band_ratio, step_px=_GRID_STEP_PX, n_keep=n_starts,
    )

    # (2) Refinement, sub-pixel band edges: each start on half the lines with
    # the straight-row parameters, then the best one on all lines with the
    # curvature terms. Parameters (c0, c1, c2, d0, d1, d2, c3) in t, the line
    # normalised to [-1, 1] over the analysed span.
    v_ref = (lines_px.min() + lines_px.max()) / 2.0
    v_scale = max((lines_px.max() - lines_px.min()) / 2.0, 1.0)
    ridx = np.arange(-(n_rows // 2), n_rows // 2 + 1, dtype=float)
    vp_range = (w / 2 + w * vpx[0], w / 2 + w * vpx[1])
    score_all = _Scorer(mask, lines_px, v_ref, v_scale, ridx, band_ratios, outer_weight, vp_range)
    score_half = score_all.every_other_line()
    best_p, best_s = None, -np.inf
    for p_abs in starts:
        p = _to_normalised(p_abs, v_ref, v_scale)
        d0 = p[3]
        steps = np.array([0.08, 0.08, 0.0, 0.04, 0.04, 0.0, 0.0]) * d0
        p, _ = _pattern_search(score_half, p, steps, n_levels=2, free=(0, 3, 1, 4), max_moves=3)
        s = score_all(p[None])[0]
        if s > best_s:
            best_p, best_s = p, s
    p = best_p
    steps = np.array([0.02, 0.02, 0.05, 0.01, 0.01, 0.01, 0.03]) * p[3]
    free = (0, 3, 1, 4, 2, 5, 6) if curvature else (0, 3, 1, 4)
    p, _ = _pattern_search(score_half, p, steps, n_levels=1, free=free, max_moves=6)
    p, best_s = _pattern_search(score_all, p, steps / 2, n_levels=3, free=free, max_moves=6)

    # Renumber so that row 0 is the row nearest the image centre on the bottom line.
    k = _centre_row_index(p, (vb - v_ref) / v_scale, w)
    p = p.copy()
    p[0:3] += k * p[3:6]

    # (3) Confidence, Eq. (2), over the lateral phase with the geometry fixed,
    # on the lines where the rows are resolved (d >= 3% of W; near the
    # vanishing point they merge and would only add noise).
    t = (lines_px - v_ref) / v_scale
    _, d_fit = _poly_lines(p[None], t)
    keep = d_fit[0] >= 0.03 * w
    if keep.sum() < 3:
        keep = d_fit[0] >= np.sort(d_fit[0])[-3]
    cm, _ = _line_prefix(mask, lines_px[keep])
    corr, xnor = _phase_counts(cm, t[keep], p, confidence_band_ratio, w, n_phase)
    lo, hi = float(corr.min()), float(corr.max())
    confidence = (hi - lo) / (hi + lo) if hi + lo > 0 else 0.0
    score = float(xnor[0]) / (w * int(keep.sum()))
    c_px, d_px = _to_monomial(p)
    return RowFit(
        c_px=c_px,
        d_px=d_px,
        v_ref_px=float(v_ref),
        v_scale_px=float(v_scale),
        confidence=float(min(max(confidence, 0.0), 1.0)),
        score=min(max(score, 0.0), 1.0),
        band_ratio=float(confidence_band_ratio),
        lines_px=tuple(int(v) for v in lines_px),
        shape=(h, w),
    )


def row_mask(fit: RowFit, *, band_ratio=None) -> np.ndarray:
    """The binary template of a fit: True within the bands around every row.

    Parameters
    ----------
    fit : RowFit
    band_ratio : float, optional
        Band half-width as a fraction of the local spacing; the fit's own by default.

    Returns
    -------
    template : (H, W) bool ndarray
        Lines where the spacing is not positive are all False.
    """
    band_ratio = fit.band_ratio if band_ratio is None else check_positive(band_ratio, "band_ratio")
    h, w = fit.shape
    v = np.arange(h, dtype=float)
    c = fit.centre_x(v)[:, None]
    d = fit.spacing(v)[:, None]
    x = np.arange(w, dtype=float)[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        phase = (x - c) / d
        dist = np.abs(phase - np.rint(phase))
        out = dist <= band_ratio
    out[(d[:, 0] <= 0)] = False
    return out

