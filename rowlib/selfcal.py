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

Implementation (our own; it leaves the search as described). A compass step
scores all its moves, and those of all the starts of step 2 at once, in one
batch: the band edges of every candidate on every line are one matrix product
of the parameters with a precomputed basis, their look-ups in the
quarter-pixel prefix sums one ``cv2.remap`` (nearest entry, border
replicated: rounding and clipping in one pass), the score one product with
the edge signs. The prefix sums are rounded to multiples of 2**-16, so that
the sums are exact and a score does not depend on their order. What depends
only on the frame size and the options (lines, grid, look-up plans) is cached,
so that a stream of frames builds it once.
"""

from __future__ import annotations

import functools
import numbers
from dataclasses import dataclass

import cv2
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
    # The integral image of the lines, differenced over lines: the prefix sums
    # along each line (cv2.integral is several times faster than np.cumsum).
    s = cv2.integral(mask[lines].view(np.uint8))
    cm = (s[1:] - s[:-1]).astype(np.float32)
    return cm, cm[:, -1] / np.float32(mask.shape[1])


#: Sub-pixel resolution of the refinement's look-up tables (steps per pixel).
_SUB = 4
#: Coarse grid: spacings, vanishing-point x and heights, bottom-line step (px).
_GRID_SPACING, _GRID_VP_X, _GRID_VP_V, _GRID_STEP_PX = 12, 7, 6, 3.0
#: cv2.remap takes images and maps of fewer rows and columns than this (SHRT_MAX).
_REMAP_LIMIT = 32767
#: Quantum of the refinement's look-up tables (our own): the prefix sums are
#: rounded to multiples of 2**-16, so that their quarter-pixel interpolation
#: is exact on 2**-18 and the sums of a few thousand table entries are exact
#: in float64: a score does not depend on the order of the summation, and two
#: candidates with the same look-ups tie exactly.
_TABLE_QUANTUM = 2.0**-16


def _upsample_prefix(q, sub=_SUB):
    """Prefix sums ``q`` (L, W + 1), rounded to ``_TABLE_QUANTUM``, sampled
    every 1/sub pixel edge (linear interpolation: exact for the
    piecewise-constant mask line); returns the (L, W * sub + 1) float64 table."""
    n_lines, wp1 = q.shape
    q = np.rint(q * (1.0 / _TABLE_QUANTUM)) * _TABLE_QUANTUM
    left, step = q[:, :-1], q[:, 1:] - q[:, :-1]
    table = np.empty((n_lines, (wp1 - 1) * sub + 1))
    # One strided pass per sub-pixel offset (a broadcast over a trailing axis
    # of length sub is several times slower).
    table[:, 0:-1:sub] = left
    for s in range(1, sub):
        np.add(left, (s / sub) * step, out=table[:, s:-1:sub])
    table[:, -1] = q[:, -1]
    return table


def _legendre_p2_p3(t):
    """The Legendre polynomials P2 and P3 of t."""
    t2 = t * t
    return 1.5 * t2 - 0.5, t * (2.5 * t2 - 1.5)


def _legendre_basis(t):
    """Rows of the search parameters in c and d on lines t (L,): (7, L) each.

    The search works in Legendre polynomials of t (orthogonal on [-1, 1], so
    that a step in one coefficient hardly moves the best value of another):
    ``c = p0 + p1 t + p2 P2(t) + p6 P3(t)``, ``d = p3 + p4 t + p5 P2(t)``, with
    ``P2 = (3 t**2 - 1) / 2`` and ``P3 = (5 t**3 - 3 t) / 2``; so that
    ``c = params @ basis_c`` and ``d = params @ basis_d``.
    """
    p2, p3 = _legendre_p2_p3(t)
    one, zero = np.ones_like(t), np.zeros_like(t)
    basis_c = np.stack([one, t, p2, zero, zero, zero, p3])
    basis_d = np.stack([zero, zero, zero, one, t, p2, zero])
    return basis_c, basis_d


def _poly_lines(params, t):
    """c (N, L) and d (N, L) of candidate parameters (N, 7) on lines t (L,);
    see :func:`_legendre_basis`."""
    p2, p3 = _legendre_p2_p3(t)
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


# ---------------------------------------------------------------------------
# Coarse search over vanishing point, spacing and phase
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=4)
def _coarse_plan(w, vb, lines, spacing_px, vp_x_px, vp_v_px, n_phase, n_rows, band_ratio, step_px):
    """Look-up indices of the coarse grid, which depend only on the image
    size, the lines and the grid (our own: cached, so that a sequence of
    frames of one camera builds them once). Arguments are tuples / numbers;
    returns a dict of read-only arrays (see :func:`_coarse`)."""
    v = np.asarray(lines, np.float32)
    spacing_px = np.asarray(spacing_px, float)
    half = (n_rows // 2 + 1) * spacing_px.max()
    u = np.arange(w / 2 - half, w / 2 + half + step_px, step_px, dtype=np.float32)  # x on the bottom line
    xv = np.asarray(vp_x_px, np.float32)[:, None, None]
    vv = np.asarray(vp_v_px, np.float32)[None, :, None]
    g = (v[None, None, :] - vv) / (np.float32(vb) - vv)  # (1, Nv, L): scale of line l relative to bottom
    # Q[vp, u] = sum over lines of the chance-corrected prefix at the x of
    # bottom-coordinate u on that line, x = xv + (u - xv) g (nearest pixel
    # edge: edge = x + 0.5, rounded by adding another 0.5 and truncating).
    a = xv * (1 - g) + np.float32(1.0)  # (Nx, Nv, L)
    e = a[..., None] + g[..., None] * u  # (Nx, Nv, L, U)
    np.clip(e, 0, w + 0.5, out=e)
    idx = e.astype(np.intp)
    idx += (np.arange(len(lines), dtype=np.intp) * (w + 1))[None, None, :, None]
    # Layout (L, U, Nvp): the sum over lines adds contiguous rows, and Q
    # comes out as (U, Nvp), whose rows the second look-up gathers.
    n_lines = len(lines)
    line_idx = idx.reshape(-1, n_lines, len(u)).transpose(1, 2, 0).reshape(n_lines, -1)

    # Rows i = -R..R around a centre row placed on the bottom line at
    # w/2 + phase, phase in [-D/2, D/2).
    r = n_rows // 2
    ridx = np.arange(-r, r + 1, dtype=float)
    phase = (np.arange(n_phase) / n_phase - 0.5)[None, :]  # fraction of spacing
    d = spacing_px[:, None]
    centre = w / 2 + phase * d  # (ND, NP)
    rows = centre[..., None] + ridx * d[..., None]  # (ND, NP, R)
    hw = band_ratio * d[..., None]
    lo = np.clip(np.rint((rows - hw - u[0]) / step_px), 0, len(u) - 1).astype(np.intp)
    hi = np.clip(np.rint((rows + hw - u[0]) / step_px), 0, len(u) - 1).astype(np.intp)
    # Only the bottom-line positions that some band edge uses.
    u_lo, u_hi = int(lo.min()), int(hi.max()) + 1
    line_idx = np.ascontiguousarray(line_idx.reshape(n_lines, len(u), -1)[:, u_lo:u_hi])  # (L, U, Nvp)
    plan = dict(n_u=u_hi - u_lo)
    if line_idx.shape[0] * line_idx.shape[1] < _REMAP_LIMIT and w + 1 < _REMAP_LIMIT:
        # (x, line) of each look-up as a cv2.remap map, one map row per (line,
        # u): exact integer look-ups, faster than numpy's gather.
        plan["line_map"] = np.stack([line_idx % (w + 1), line_idx // (w + 1)], axis=-1).astype(np.int16).reshape(
            -1, line_idx.shape[2], 2)
    else:
        plan["line_idx"] = line_idx.reshape(n_lines, -1)
    plan.update(
        lo=(lo - u_lo).reshape(-1, len(ridx)).T.copy(),  # (R, ND * NP)
        hi=(hi - u_lo).reshape(-1, len(ridx)).T.copy(),
        centre=centre,
    )
    for value in plan.values():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return plan


def _coarse(mask, lines, *, spacing_px, vp_x_px, vp_v_px, n_phase, n_rows, band_ratio, step_px, n_keep):
    """Grid search over (vanishing point, bottom spacing, phase) on ``lines``.

    Returns up to ``n_keep`` starts, the best grid cells of distinct basins,
    as (n_keep, 5) straight-row parameters ``(c0, c1, 0, d0, d1)`` in the
    absolute line coordinate v (c = c0 + c1 v, d = d0 + d1 v), and their scores.
    """
    h, w = mask.shape
    vb = float(h - 1)
    plan = _coarse_plan(
        w, vb, tuple(int(x) for x in lines), tuple(spacing_px.tolist()), tuple(vp_x_px.tolist()),
        tuple(vp_v_px.tolist()), n_phase, n_rows, float(band_ratio), float(step_px),
    )
    cm, frac = _line_prefix(mask, lines)
    q_line = _excess_prefix(cm, frac)
    nx, nvv = len(vp_x_px), len(vp_v_px)
    # Q (U, Nvp): the chance-corrected prefix of every line at the x of each
    # bottom-line position u and vanishing point, summed over the lines.
    if "line_map" in plan:
        looked_up = cv2.remap(q_line, plan["line_map"], None, cv2.INTER_NEAREST)
    else:
        looked_up = q_line.ravel()[plan["line_idx"]]
    q = looked_up.reshape(len(lines), -1).sum(axis=0).reshape(plan["n_u"], nx * nvv)
    # Score of a cell: sum over its rows of Q at the band's upper edge minus
    # Q at its lower edge (the chance-corrected plant count of the band).
    score = (q[plan["hi"]] - q[plan["lo"]]).sum(axis=0)  # (ND * NP, Nvp)
    nd, nph = plan["centre"].shape
    score = score.T.reshape(nx * nvv, nd, nph)  # (Nvp, ND, NP)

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
    cb = plan["centre"][idd, iph]
    g_top = (float(np.min(lines)) - v0) / (vb - v0)
    ct = x0 + (cb - x0) * g_top  # centre row on the top line
    dt = dd * g_top
    # Python floats: the loop runs over up to 40 n_keep candidates.
    ldd, lcb, lct, ldt = np.log(dd).tolist(), cb.tolist(), ct.tolist(), np.maximum(dt, 1.0).tolist()
    ddl = dd.tolist()
    kept = []
    for k in range(n_cand):
        same = False
        for j in kept:
            db_ = (lcb[k] - lcb[j]) / ddl[j]
            dt_ = (lct[k] - lct[j]) / ldt[j]
            rb = round(db_)
            if abs(ldd[k] - ldd[j]) < 0.1 and abs(db_ - rb) < 0.25 and abs(dt_ - rb) < 0.25:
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
    times.

    ``p`` (7,) is one start, (S, 7) several (``steps`` (7,) or (S, 7)). Several
    starts are searched independently but in lockstep, so that one call of
    ``score_fn`` scores the moves of all of them (our own batching: the result
    is that of searching them one by one); the score of the starts themselves
    rides along with the first moves. Returns (p, score), shaped like the input.
    """
    p0 = np.array(p, float)
    single = p0.ndim == 1
    p0 = np.atleast_2d(p0)
    steps0 = np.broadcast_to(np.asarray(steps, float), p0.shape)
    ps = [row.copy() for row in p0]
    steps = [row.copy() for row in steps0]
    unit = _compass_moves(free, ks, p0.shape[1])
    n = len(unit)
    n_starts = len(ps)
    level, moves = [0] * n_starts, [0] * n_starts
    deltas = [unit * s for s in steps]
    best = None
    while True:
        act = [i for i in range(n_starts) if level[i] < n_levels]
        if not act:
            break
        cand = [ps[i] + deltas[i] for i in act]
        if best is None:
            s = score_fn(np.concatenate([p0] + cand))
            best, s = s[:n_starts].tolist(), s[n_starts:]
        else:
            s = score_fn(np.concatenate(cand) if len(cand) > 1 else cand[0])
        s = s.reshape(len(act), n)
        ks_best = s.argmax(axis=1).tolist()
        for j, i in enumerate(act):
            k = ks_best[j]
            sk = float(s[j, k])
            if sk > best[i]:
                ps[i], best[i] = cand[j][k], sk
                moves[i] += 1
                if moves[i] < max_moves:
                    continue
            level[i] += 1
            moves[i] = 0
            steps[i] = steps[i] / 2
            deltas[i] = unit * steps[i]
    if best is None:
        best = score_fn(p0).tolist()
    if single:
        return ps[0], float(best[0])
    return np.array(ps), np.array(best)


def _compass_moves(free, ks, n_params):
    """Unit moves of the compass search: row r moves parameter
    ``free[r // len(ks)]`` by ``ks[r % len(ks)]`` steps."""
    n = len(free) * len(ks)
    unit = np.zeros((n, n_params))
    unit[np.arange(n), np.repeat(list(free), len(ks))] = np.tile(np.asarray(ks, float), len(free))
    return unit


def _phase_counts(cm, t, params, band_ratio, width, n_phase):
    """Correlation of the full template (every row inside the image) with the
    mask, the template shifted by a fraction phi of the local spacing
    (vanishing point fixed, as a lateral displacement of the camera does).

    Returns the AND counts (plant pixels inside the bands) and the XNOR counts
    (pixels where template and mask agree), both (n_phase,), summed over lines.
    The plant pixels of a band are ``cm`` linearly interpolated at its edges
    (exact for the piecewise-constant line), the edges clipped to the image.
    """
    c, d = _poly_lines(params[None], t)
    c, d = c[0], d[0]
    d = np.maximum(d, 1.0)
    # On each line only the rows that cross the image (plus one each side;
    # the others add exactly 0), flattened over (line, row): the top lines
    # hold many rows, the bottom ones few (our own layout).
    i_lo = np.floor(-c / d) - 1
    count = (np.ceil((width - c) / d) + 1 - i_lo + 1).astype(np.intp)
    line = np.repeat(np.arange(len(t)), count)
    m = line.size
    ridx = i_lo[line] + (np.arange(m) - np.repeat(np.cumsum(count) - count, count))
    dl = d[line]
    hw = band_ratio * dl
    # Edge coordinates e = x + 0.5 of the lower edges (columns :m) and the
    # upper ones (m:) of row ridx shifted by phi, x = c + (phi + ridx) d.
    e = np.empty((n_phase, 2 * m))
    np.multiply((np.arange(n_phase) / n_phase)[:, None] + ridx, dl, out=e[:, :m])
    e[:, :m] += c[line] - hw + 0.5
    np.add(e[:, :m], 2 * hw, out=e[:, m:])
    np.clip(e, 0, width, out=e)
    i0 = np.floor(e)
    frac = e - i0
    i0 += np.tile(line * float(cm.shape[1]), 2)  # index into the flattened lines
    i0 = i0.astype(np.intp)
    cm = cm.astype(float)
    pixel = np.zeros_like(cm)  # pixel[l, j] = cm[l, j + 1] - cm[l, j], 0 at the right edge
    np.subtract(cm[:, 1:], cm[:, :-1], out=pixel[:, :-1])
    at = cm.ravel()[i0]
    at += frac * pixel.ravel()[i0]
    at = at.reshape(n_phase, 2, m).sum(axis=2)
    e = e.reshape(n_phase, 2, m).sum(axis=2)
    plant, area = at[:, 1] - at[:, 0], e[:, 1] - e[:, 0]
    # XNOR = agreements = pixels - plant outside bands - soil inside bands.
    xnor = width * len(t) - float(cm[:, -1].sum()) - area + 2 * plant
    return plant, xnor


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


@functools.lru_cache(maxsize=16)
def _scorer_geometry(t, rows, ridx, band_ratios, sub):
    """The parts of a :class:`_Scorer` that depend only on the lines and the
    template, not on the mask (our own: cached, so that a sequence of frames
    builds them once). Arguments are tuples / numbers; returns read-only arrays."""
    t = np.asarray(t, np.float32)
    ridx = np.asarray(ridx, float)
    offs, signs = _band_offsets(ridx, band_ratios)
    outer = np.abs(np.tile(ridx, 2 * len(band_ratios))) > 1
    basis_c, basis_d = _legendre_basis(t)
    geometry = (
        # Edge e = x * sub (+ sub / 2 from the parameters: see _Scorer) of
        # edge k of line l, x = c + d * offs[k], at column l * K + k; then the
        # spacing d of each line (for the validity test), in the same product.
        np.concatenate([(sub * (basis_c[:, :, None] + basis_d[:, :, None] * offs)).reshape(7, -1), basis_d], axis=1),
        # The table row of each column, for cv2.remap (one row per candidate).
        np.repeat(np.repeat(np.asarray(rows, np.float32), len(offs))[None, :], 64, axis=0),
        np.stack([np.tile(np.where(outer, 0.0, signs), len(t)), np.tile(np.where(outer, signs, 0.0), len(t))], axis=1),
    )
    for a in geometry:
        a.flags.writeable = False
    return geometry


class _Scorer:
    """Chance-corrected XNOR scores of row models on a set of lines.

    ``table`` holds the upsampled chance-corrected prefix sums of the lines
    (:func:`_upsample_prefix`), ``rows`` the rows of it to score on, ``t``
    their normalised line coordinate. Each band edge x (pixel-centre
    coordinates) is looked up at the nearest 1/sub pixel (edge coordinate
    x + 0.5), clipped to the image. Invalid geometries (spacing <= 1 px on an
    analysed line) get -inf, and so do candidates whose vanishing point (of
    the straight part) leaves the prior range: the camera looks along the rows.

    Our own vectorisation: the edge positions of all candidates are one
    matrix product of the parameters with a precomputed (7, lines x edges)
    basis; ``cv2.remap`` (nearest neighbour, border replicated) looks them
    up in the table, which rounds and clips in one pass; the score is one
    product with the edge signs (the three central rows and the outer ones
    summed apart, which keeps the sums exact; see ``_TABLE_QUANTUM``).
    """

    def __init__(self, table, rows, t, ridx, band_ratios, outer_weight, vp_range_px, sub=_SUB):
        self.table, self.rows, self.t = table, tuple(int(r) for r in rows), tuple(np.asarray(t, float).tolist())
        self.ridx, self.band_ratios, self.sub = tuple(np.asarray(ridx, float).tolist()), tuple(band_ratios), sub
        self.outer_weight, self.vp_range_px = float(outer_weight), vp_range_px
        self.vp_lo, self.vp_hi = vp_range_px
        self.edge_basis, self.edge_rows, self.edge_signs = _scorer_geometry(
            self.t, self.rows, self.ridx, self.band_ratios, sub
        )
        self.n_edges = self.edge_rows.shape[1]
        self.use_remap = table.shape[1] < _REMAP_LIMIT and self.n_edges < _REMAP_LIMIT

    def _look_up(self, e):
        """Table entries at the edge coordinates e (N, lines x edges), rounded
        to the nearest entry (half to even) and clipped to the table."""
        n = len(e)
        if self.use_remap and n < _REMAP_LIMIT:
            if n > len(self.edge_rows):
                self.edge_rows = np.repeat(self.edge_rows[:1], 2 * n, axis=0)
            return cv2.remap(self.table, e, self.edge_rows[:n], cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        # The same in numpy, for tables wider than cv2.remap takes.
        idx = np.clip(np.rint(e), 0, self.table.shape[1] - 1).astype(np.intp)
        idx += (self.edge_rows[0] * self.table.shape[1]).astype(np.intp)
        return self.table.ravel()[idx]

    def every_other_line(self):
        """The same scorer on every other line (a cheaper first pass)."""
        return _Scorer(self.table, self.rows[::2], self.t[::2], self.ridx, self.band_ratios,
                       self.outer_weight, self.vp_range_px, self.sub)

    def __call__(self, p):
        p32 = p.astype(np.float32)
        # Edge coordinate (x + 0.5) * sub, in table steps: c0 + 0.5 shifts every edge by half a pixel.
        p32[:, 0] += 0.5
        e_and_d = p32 @ self.edge_basis
        inner_outer = self._look_up(e_and_d[:, : self.n_edges]) @ self.edge_signs
        s = 2.0 * (inner_outer[:, 0] + self.outer_weight * inner_outer[:, 1])
        s[e_and_d[:, self.n_edges :].min(axis=1) <= 1.0] = -np.inf
        # Vanishing point x = c0 + c1 t0 at d(t0) = 0, t0 = -d0 / d1 (straight part).
        converging = p[:, 4] > 0
        xv = p[:, 0] - p[:, 1] * np.divide(p[:, 3], p[:, 4], out=np.zeros(len(p)), where=converging)
        s[converging & ((xv < self.vp_lo) | (xv > self.vp_hi))] = -np.inf
        return s


@functools.lru_cache(maxsize=16)
def _grids(h, w, lines, v_top, coarse_lines, sp, vpx, vph):
    """Analysed lines, coarse lines and the coarse grid of a frame size and
    options (hashable arguments; cached, read-only arrays).

    The coarse grid: spacing and vanishing-point height log-spaced (the rows'
    angles vary as 1 / height), vanishing-point x linear; vanishing points
    below the top analysed line are dropped.
    """
    lines_px = _lines_from(lines, h, v_top)
    coarse_px = np.unique(np.rint(np.linspace(lines_px.min(), lines_px.max(), coarse_lines)).astype(int))
    vb = h - 1.0
    spacing_px = w * np.geomspace(sp[0], sp[1], _GRID_SPACING)
    vp_x_px = w / 2 + w * np.linspace(vpx[0], vpx[1], _GRID_VP_X)
    vp_v_px = vb - h * np.geomspace(vph[0], vph[1], _GRID_VP_V)
    vp_v_px = vp_v_px[vp_v_px < lines_px.min() - 2]
    grids = (lines_px, coarse_px, spacing_px, vp_x_px, vp_v_px)
    for a in grids:
        a.flags.writeable = False
    return grids


def fit_rows(
    mask,
    *,
    lines=48,
    coarse_lines=12,
    top_fraction=0.0,
    spacing_fraction=(0.12, 0.6),
    vp_x_fraction=(-0.25, 0.25),
    vp_height=(0.9, 2.2),
    band_ratios=(0.05, 0.1, 0.2, 0.3),
    outer_weight=0.5,
    n_rows=7,
    coarse_band_ratio=0.1,
    confidence_band_ratio=0.25,
    curvature=True,
    n_starts=5,
    n_phase=24,
):
    """Fit crop rows to a plant mask with an unknown camera (self-calibrating search).

    Parameters
    ----------
    mask : (H, W) bool ndarray
        Plant mask (True = plant), e.g. from :func:`rowlib.study.crbd.segment_crbd`.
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

    The defaults of ``lines``, ``band_ratios``, ``outer_weight``, ``n_rows``,
    ``coarse_band_ratio``, ``top_fraction``, ``n_starts`` and ``vp_height``
    are the best configuration on the twin's CRBD-like scenes, chosen
    without any real photograph (:mod:`rowlib.study.tuning`, ``make tune``,
    table ``tuning_moved.csv``).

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
    v_top = int(np.floor(top_fraction * (h - 1)))
    if not (isinstance(lines, numbers.Integral) and not isinstance(lines, bool)):
        lines = tuple(_lines_from(lines, h, v_top).tolist())
    lines_px, coarse_px, spacing_px, vp_x_px, vp_v_px = _grids(h, w, lines, v_top, coarse_lines, sp, vpx, vph)
    if vp_v_px.size == 0:
        raise ValueError(f"vp_height={vp_height!r} puts every vanishing point below the top analysed line")
    vb = h - 1.0

    # (1) Coarse grid over (vanishing point, bottom spacing, phase).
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
    cm, frac = _line_prefix(mask, lines_px)
    table = _upsample_prefix(_excess_prefix(cm, frac))
    t = (lines_px - v_ref) / v_scale
    score_all = _Scorer(table, np.arange(len(lines_px)), t, ridx, band_ratios, outer_weight, vp_range)
    score_half = score_all.every_other_line()
    starts = np.array([_to_normalised(p_abs, v_ref, v_scale) for p_abs in starts])
    steps = np.array([0.08, 0.08, 0.0, 0.04, 0.04, 0.0, 0.0]) * starts[:, 3:4]
    ends, _ = _pattern_search(score_half, starts, steps, n_levels=2, free=(0, 3, 1, 4), max_moves=3)
    p = ends[int(np.argmax(score_all(ends)))]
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
    _, d_fit = _poly_lines(p[None], t)
    keep = d_fit[0] >= 0.03 * w
    if keep.sum() < 3:
        keep = d_fit[0] >= np.sort(d_fit[0])[-3]
    corr, xnor = _phase_counts(cm[keep], t[keep], p, confidence_band_ratio, w, n_phase)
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

