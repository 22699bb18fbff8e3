"""Figures for the real-image results (section 3.5, Fig. 31; the CRBD benchmark).

Drawing only: the numbers come from :mod:`rowlib.selfcal` and :mod:`rowlib.study.crbd`.
Functions take a matplotlib ``Axes`` and return it, so that a notebook lays
out the figure and these fill the panels.
"""

from __future__ import annotations

import numpy as np

from .._validate import check_rgb
from .crbd import GroundTruth, cumulative_histogram
from ..selfcal import RowFit

__all__ = ["plot_rows", "plot_cumulative_crda"]


def plot_rows(ax, rgb, fit: RowFit, *, confidence_threshold=None, gt: GroundTruth | None = None,
              rows=(-1, 0, 1), title=None):
    """Fig. 31-like overlay: the image, the rows found and the confidence.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    rgb : (H, W, 3) uint8 ndarray
        The image the fit was made on.
    fit : RowFit
    confidence_threshold : float, optional
        When given, rows of a fit below it are drawn dashed in red (rejected)
        and the label says so.
    gt : GroundTruth, optional
        Ground truth, drawn as thin white lines (rows -4 .. 4).
    rows : sequence of int
        Row indices of the fit to draw (0 = the row nearest the image centre
        on the bottom line); all rows crossing the image are drawn thin.
    title : str, optional

    Returns
    -------
    ax : matplotlib.axes.Axes
    """
    check_rgb(rgb)
    h, w = rgb.shape[:2]
    ax.imshow(rgb)
    v = np.arange(h, dtype=float)
    d_bottom = float(fit.spacing(h - 1))
    rejected = confidence_threshold is not None and fit.confidence < confidence_threshold
    color = "red" if rejected else "yellow"
    style = "--" if rejected else "-"
    if gt is not None:
        for i in range(-4, 5):
            ax.plot(gt.row_x(i), gt.v, color="white", lw=0.6, alpha=0.8)
    # Every row of the template that crosses the image, thin; the central ones thick.
    n_side = int(np.ceil(w / max(float(np.min(fit.spacing(v[v >= fit.lines_px[0]]))), 1.0))) + 1
    for i in range(-n_side, n_side + 1):
        x = fit.row_x(v, i)
        inside = (x >= 0) & (x <= w - 1) & (v >= min(fit.lines_px))
        if inside.any():
            ax.plot(x[inside], v[inside], style, color=color, lw=2.0 if i in rows else 0.6,
                    alpha=1.0 if i in rows else 0.6)
    label = f"confidence {fit.confidence:.2f}" + (" (rejected)" if rejected else "")
    ax.text(4, 14, label, color=color, fontsize=8, bbox=dict(facecolor="black", alpha=0.5, lw=0))
    ax.text(4, h - 6, f"d = {d_bottom:.0f} px", color="white", fontsize=7)
    ax.set_xlim(0, w - 1)
    ax.set_ylim(h - 1, 0)
    ax.set_axis_off()
    if title:
        ax.set_title(title, fontsize=8)
    return ax


def plot_cumulative_crda(ax, scores: dict, *, n_bins=100, title=None):
    """The benchmark's normalised cumulative CRDA histogram, one curve per method.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    scores : dict of str to array_like
        CRDA per image, by method (or group) label.

    Returns
    -------
    ax : matplotlib.axes.Axes
    """
    for label, values in scores.items():
        values = np.asarray(values, float)
        levels, frac = cumulative_histogram(values, n_bins=n_bins)
        ax.plot(levels, frac, label=f"{label} (n={values.size}, mean {values.mean():.3f})")
    ax.set_xlabel("CRDA")
    ax.set_ylabel("fraction of images with CRDA >= x")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    if title:
        ax.set_title(title, fontsize=9)
    return ax
