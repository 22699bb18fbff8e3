"""Tests of rowlib.selfcal: the self-calibrating template search."""

import cv2
import numpy as np
import pytest

from rowlib.selfcal import RowFit, fit_rows, row_mask

H, W = 240, 320


def rows_mask(*, vp_x, vp_v, spacing_bottom, centre_bottom, width_ratio=0.1, curvature=0.0):
    """Plant mask of straight rows through (vp_x, vp_v): row i crosses the
    bottom line at centre_bottom + i * spacing_bottom; the band half-width is
    width_ratio times the local spacing; curvature (px at the top line) bends
    all rows alike, quadratically in (bottom - v)."""
    v = np.arange(H, dtype=float)[:, None]
    g = (v - vp_v) / (H - 1 - vp_v)
    d = spacing_bottom * g
    c = vp_x + (centre_bottom - vp_x) * g + curvature * ((H - 1 - v) / (H - 1)) ** 2
    x = np.arange(W, dtype=float)[None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        ph = (x - c) / d
        m = np.abs(ph - np.rint(ph)) <= width_ratio
    m[(v[:, 0] <= vp_v + 1)] = False
    return m


def truth_x(v, i, *, vp_x, vp_v, spacing_bottom, centre_bottom, curvature=0.0):
    g = (v - vp_v) / (H - 1 - vp_v)
    return vp_x + (centre_bottom + i * spacing_bottom - vp_x) * g + curvature * ((H - 1 - v) / (H - 1)) ** 2


CASES = [
    dict(vp_x=160, vp_v=-60, spacing_bottom=110, centre_bottom=150),
    dict(vp_x=190, vp_v=-20, spacing_bottom=90, centre_bottom=185),
    dict(vp_x=130, vp_v=-140, spacing_bottom=130, centre_bottom=120),
    dict(vp_x=175, vp_v=-40, spacing_bottom=70, centre_bottom=178),
]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("sign", [1, -1])
def test_fit_rows_recovers_straight_rows(case, sign):
    # Both signs of the lateral phase: the centre row left or right of the image centre.
    case = dict(case, centre_bottom=W / 2 + sign * abs(case["centre_bottom"] - W / 2) + sign * 7)
    fit = fit_rows(rows_mask(**case))
    assert isinstance(fit, RowFit)
    v = np.array(fit.lines_px, float)
    # Tolerance: 3% of the local spacing plus half a pixel on every analysed line.
    for i in (-1, 0, 1):
        got = fit.row_x(v, i)
        # the fit numbers its rows from the row nearest the image centre; match it
        k = int(np.rint((fit.row_x(H - 1, 0) - case["centre_bottom"]) / case["spacing_bottom"]))
        want = truth_x(v, i + k, **case)
        tol = 0.03 * fit.spacing(v) + 0.5
        assert np.all(np.abs(got - want) <= tol), (i, np.abs(got - want).max())
    assert abs(fit.spacing(H - 1) - case["spacing_bottom"]) <= 0.03 * case["spacing_bottom"]
    xv, vv = fit.vanishing_point
    assert abs(xv - case["vp_x"]) < 10 and abs(vv - case["vp_v"]) < 15
    assert fit.confidence > 0.5


def test_fit_rows_recovers_curvature():
    case = dict(vp_x=165, vp_v=-50, spacing_bottom=100, centre_bottom=150, curvature=12.0)
    fit = fit_rows(rows_mask(**case))
    v = np.array(fit.lines_px, float)
    err = np.abs(fit.row_x(v, 0) - truth_x(v, 0, **case))
    assert np.all(err <= 0.03 * fit.spacing(v) + 0.5), err.max()
    straight = fit_rows(rows_mask(**case), curvature=False)
    err_straight = np.abs(straight.row_x(v, 0) - truth_x(v, 0, **case))
    assert err.mean() < err_straight.mean()


def test_confidence_high_on_rows_low_on_noise_and_rotation():
    # Rows with CRBD's typical geometry (vanishing point 60 px above the
    # image). A frame rotated by 30 degrees keeps a partial fit (the rows on
    # one side match a template whose vanishing point sits at the edge of the
    # prior range), so its confidence falls to about 0.4 rather than to 0;
    # the random mask has none.
    clean = rows_mask(vp_x=160, vp_v=-60, spacing_bottom=100, centre_bottom=160)
    noise = np.random.default_rng(0).random((H, W)) < 0.2
    c_clean = fit_rows(clean).confidence
    assert c_clean > 0.9
    assert fit_rows(noise).confidence < 0.1
    for angle_deg in (30, -30):
        rot = cv2.getRotationMatrix2D((W / 2, H / 2), angle_deg, 1.0)
        rotated = cv2.warpAffine(clean.astype(np.uint8), rot, (W, H), borderMode=cv2.BORDER_REFLECT_101) > 0
        assert fit_rows(rotated).confidence < 0.5, angle_deg


def test_row_mask_matches_fit():
    case = dict(vp_x=160, vp_v=-60, spacing_bottom=110, centre_bottom=150)
    m = rows_mask(**case)
    fit = fit_rows(m)
    tmpl = row_mask(fit, band_ratio=0.1)
    lines = list(fit.lines_px)
    agree = (tmpl[lines] == m[lines]).mean()
    assert agree > 0.95


def test_row_x_exact():
    fit = RowFit((160.0, 10.0, 2.0, 0.0), (50.0, 20.0, 0.0), 120.0, 100.0, 1.0, 1.0, 0.1, (0,), (H, W))
    # t = 1 at v = 220: c = 172, d = 70
    assert fit.row_x(220, 0) == pytest.approx(172.0)
    assert fit.row_x(220, -2) == pytest.approx(32.0)
    assert fit.spacing(20) == pytest.approx(30.0)  # t = -1
    xv, vv = fit.vanishing_point  # d = 0 at t = -2.5, v = -130
    assert vv == pytest.approx(-130.0) and xv == pytest.approx(135.0)  # curvature left out


@pytest.mark.parametrize(
    "mask, match",
    [
        (np.zeros((H, W), np.uint8), "mask"),
        (np.zeros((H, W, 3), bool), "mask"),
        (np.zeros((H, W), float), "mask"),
        (np.zeros((4, 4), bool), "mask"),
    ],
)
def test_bad_mask(mask, match):
    with pytest.raises(ValueError, match=match):
        fit_rows(mask)


def test_bad_mask_type():
    with pytest.raises(TypeError, match="mask"):
        fit_rows([[True, False]])


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(band_ratios=(0.6,)), "band_ratios"),
        (dict(band_ratios=(0.0,)), "band_ratios"),
        (dict(confidence_band_ratio=0.5), "confidence_band_ratio"),
        (dict(n_rows=4), "n_rows"),
        (dict(lines=2), "lines"),
        (dict(lines=[1, 2, 1000]), "lines"),
        (dict(top_fraction=1.0), "top_fraction"),
        (dict(spacing_fraction=(0.5, 0.2)), "spacing_fraction"),
        (dict(vp_height=(-1, 2)), "vp_height"),
    ],
)
def test_bad_options(kwargs, name):
    with pytest.raises(ValueError, match=name):
        fit_rows(np.zeros((H, W), bool), **kwargs)


def test_empty_mask_gives_zero_confidence():
    fit = fit_rows(np.zeros((H, W), bool))
    assert fit.confidence == 0.0


def test_fit_rows_deterministic_across_calls():
    # The look-up plans are cached per frame size and options: fitting another
    # mask in between (and a differently sized one) must not change a result.
    a = rows_mask(vp_x=160, vp_v=-60, spacing_bottom=110, centre_bottom=150)
    b = rows_mask(vp_x=190, vp_v=-20, spacing_bottom=90, centre_bottom=185, curvature=8.0)
    first = fit_rows(a)
    fit_rows(b)
    fit_rows(a[:, :200])
    assert fit_rows(a) == first


def test_scorer_look_up_paths_agree():
    # The refinement looks its tables up with cv2.remap, or with numpy where a
    # table is too wide for cv2.remap; both must give the same scores.
    from rowlib import selfcal

    m = rows_mask(vp_x=175, vp_v=-40, spacing_bottom=70, centre_bottom=178) | (
        np.random.default_rng(3).random((H, W)) < 0.05
    )
    lines = np.unique(np.rint(np.linspace(0, H - 1, 32)).astype(int))
    cm, frac = selfcal._line_prefix(m, lines)
    table = selfcal._upsample_prefix(selfcal._excess_prefix(cm, frac))
    t = (lines - 119.5) / 119.5
    scorer = selfcal._Scorer(table, np.arange(len(lines)), t, np.arange(-2.0, 3.0), (0.05, 0.1, 0.2), 0.5, (80, 240))
    p = np.array([178.0, 10.0, 0.0, 50.0, 20.0, 0.0, 0.0]) + np.random.default_rng(4).normal(0, 20, (300, 7))
    via_remap = scorer(p)
    scorer.use_remap = False
    assert np.array_equal(scorer(p), via_remap)
    assert 100 < np.isfinite(via_remap).sum() < len(p)  # valid candidates, and some out of the prior range


def test_fit_rows_wider_than_cv2_remap():
    # 8200 px: the refinement's quarter-pixel tables (4 W + 1 columns) and the
    # coarse grid's look-ups exceed what cv2.remap takes; numpy takes over.
    h, w = 40, 8200
    v = np.arange(h, dtype=float)[:, None]
    g = (v + 30) / (h - 1 + 30)  # vanishing point 30 lines above the image
    d = 0.2 * w * g
    c = w / 2 + 15 * g  # centre row 15 px right of the image centre on the bottom line
    ph = (np.arange(w, dtype=float)[None, :] - c) / d
    fit = fit_rows(np.abs(ph - np.rint(ph)) <= 0.1)
    assert abs(float(fit.row_x(h - 1, 0)) - (w / 2 + 15)) <= 0.03 * 0.2 * w
    assert abs(float(fit.spacing(h - 1)) - 0.2 * w) <= 0.03 * 0.2 * w
    assert fit.confidence > 0.9
