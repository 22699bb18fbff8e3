import numpy as np
import pandas as pd
import pytest

from rowlib.study.metrics import METRICS, confidence_threshold, confidence_thresholds, error_tail, precision_mm, summarize


# ---------------------------------------------------------------- precision_mm
def test_precision_is_twice_the_sample_std_in_mm():
    assert precision_mm([0.0, 0.0, 0.0], [0.0, 0.001, 0.002]) == pytest.approx(2.0, abs=1e-9)  # ddof=1


def test_precision_averages_the_stds_of_the_displacements():
    true = [0.0, 0.0, 0.0, 0.1, 0.1, 0.1]
    est = [0.0, 0.001, 0.002, 0.1, 0.103, 0.106]  # stds 1 mm and 3 mm: mean 2 mm (not pooled)
    assert precision_mm(true, est) == pytest.approx(4.0, abs=1e-9)


def test_precision_ignores_a_constant_bias():
    assert precision_mm([0.0, 0.0, 0.1, 0.1], [0.05, 0.05, 0.15, 0.15]) == pytest.approx(0.0, abs=1e-9)


def test_precision_needs_two_estimates_at_every_displacement():
    with pytest.raises(ValueError, match="two estimates"):
        precision_mm([0.0, 0.0, 0.1], [0.0, 0.001, 0.1])


# ---------------------------------------------------------------- summarize
def sweep_frame():
    offsets = [-0.1, -0.1, 0.0, 0.0, 0.1, 0.1]
    perfect = dict(algorithm="perfect", offset_m=offsets, estimate_m=offsets, confidence=0.9)
    biased = dict(algorithm="biased", offset_m=offsets, estimate_m=[o + 0.003 for o in offsets], confidence=0.5)
    noisy = dict(algorithm="noisy", offset_m=[0.0, 0.0, 0.1, 0.1], estimate_m=[0.001, -0.003, 0.101, 0.097],
                 confidence=[0.2, 0.4, 0.6, 0.8])
    return pd.concat([pd.DataFrame(d) for d in (perfect, biased, noisy)], ignore_index=True)


def test_summarize_of_perfect_estimates():
    row = summarize(sweep_frame(), by=["algorithm"]).loc["perfect"]
    assert row["precision_mm"] == 0.0 and row["mae_mm"] == 0.0 and row["bias_mm"] == 0.0
    assert row["r2"] == pytest.approx(1.0, abs=1e-12)
    assert row["confidence"] == pytest.approx(0.9, abs=1e-12) and row["n_images"] == 6


def test_summarize_of_a_biased_line():
    row = summarize(sweep_frame(), by=["algorithm"]).loc["biased"]
    assert row["bias_mm"] == pytest.approx(3.0, abs=1e-9)
    assert row["mae_mm"] == pytest.approx(3.0, abs=1e-9)
    assert row["precision_mm"] == pytest.approx(0.0, abs=1e-9)
    assert row["r2"] == pytest.approx(1.0, abs=1e-12)


def test_summarize_of_noisy_estimates():
    df = sweep_frame()
    row = summarize(df, by=["algorithm"]).loc["noisy"]
    # errors +1, -3, +1, -3 mm; each displacement has a spread of 4 mm, std 4/sqrt(2) mm
    assert row["bias_mm"] == pytest.approx(-1.0, abs=1e-9)
    assert row["mae_mm"] == pytest.approx(2.0, abs=1e-9)
    assert row["precision_mm"] == pytest.approx(2 * 4 / np.sqrt(2), abs=1e-9)
    g = df[df["algorithm"] == "noisy"]
    assert row["r2"] == pytest.approx(np.corrcoef(g["offset_m"], g["estimate_m"])[0, 1] ** 2, abs=1e-12)
    assert 0.9 < row["r2"] < 1.0
    assert row["confidence"] == pytest.approx(0.5, abs=1e-12) and row["n_images"] == 4


def test_summarize_columns_and_single_index():
    out = summarize(sweep_frame(), by=["algorithm"])
    assert tuple(out.columns) == METRICS
    assert out.index.name == "algorithm" and list(out.index) == ["perfect", "biased", "noisy"]


def test_summarize_groups_by_several_columns():
    df = sweep_frame()
    df["crop"] = "maize"
    out = summarize(df, by=("crop", "algorithm"))
    assert isinstance(out.index, pd.MultiIndex) and out.index.names == ["crop", "algorithm"]
    assert out.loc[("maize", "biased"), "bias_mm"] == pytest.approx(3.0, abs=1e-9)


@pytest.mark.parametrize("drop", ["offset_m", "estimate_m", "confidence", "algorithm"])
def test_summarize_names_missing_columns(drop):
    with pytest.raises(ValueError, match=drop):
        summarize(sweep_frame().drop(columns=drop), by=["algorithm"])


def test_summarize_needs_two_estimates_per_displacement():
    df = sweep_frame().drop(index=0)  # "perfect" keeps a single estimate at -0.1
    with pytest.raises(ValueError, match="two estimates"):
        summarize(df, by=["algorithm"])


# ---------------------------------------------------------------- confidence_threshold
def test_confidence_threshold_separates_good_from_bad_frames():
    error = [0.0, -0.01, 0.05, -0.06]  # good, good, bad, bad at the default 3 cm
    conf = [0.9, 0.8, 0.3, 0.2]
    assert confidence_threshold(error, conf) == (0.8, 1.0, 1.0, 1.0)


def test_confidence_threshold_maximises_balanced_accuracy():
    error = [0.0, 0.0, 0.0, 0.1, 0.1]
    conf = [0.9, 0.7, 0.4, 0.5, 0.1]
    # no threshold is perfect; balanced accuracies: t=0.1: 1/2, 0.4: 3/4, 0.5: 7/12, 0.7: 5/6, 0.9: 2/3
    t, bacc, kept, rejected = confidence_threshold(error, conf)
    assert t == 0.7 and bacc == pytest.approx(5 / 6, abs=1e-12)
    assert kept == pytest.approx(2 / 3, abs=1e-12) and rejected == 1.0


@pytest.mark.parametrize("error", [[0.0, 0.01], [0.1, -0.2]], ids=["all good", "all bad"])
def test_confidence_threshold_needs_good_and_bad_frames(error):
    with pytest.raises(ValueError, match="good and bad"):
        confidence_threshold(error, [0.5, 0.6])


def test_confidence_thresholds_are_each_methods_own_in_the_order_of_the_rows():
    rows = pd.DataFrame(dict(algorithm=["Pattern"] * 4 + ["Hist"] * 4, variant="v", offset_m=0.1,
                             estimate_m=[0.1, 0.09, 0.15, 0.04, 0.1, 0.1, 0.1, 0.2],
                             confidence=[0.9, 0.8, 0.3, 0.2, 0.4, 0.5, 0.6, 0.1]))
    table = confidence_thresholds(rows)
    assert list(table.index) == [("Pattern", "v"), ("Hist", "v")]
    assert table.loc[("Pattern", "v"), "threshold"] == 0.8 and table.loc[("Pattern", "v"), "bad_fraction"] == 0.5
    hist = rows[rows.algorithm == "Hist"]
    assert tuple(table.loc[("Hist", "v"), ["threshold", "balanced_accuracy", "good_kept", "bad_rejected"]]) == \
        confidence_threshold(hist.estimate_m - hist.offset_m, hist.confidence)
    assert table.loc[("Hist", "v"), "bad_fraction"] == 0.25


def test_error_tail_separates_a_few_gross_errors_from_the_bulk():
    rng = np.random.default_rng(0)
    offsets = np.repeat([-0.1, 0.0, 0.1], 40)
    est = offsets + rng.normal(0, 0.005, offsets.size)
    clean = error_tail(pd.DataFrame(dict(g=1, offset_m=offsets, estimate_m=est)), by=["g"]).iloc[0]
    # normal scatter: the robust precision is the precision, give or take sampling
    assert clean["robust_precision_mm"] == pytest.approx(clean["precision_mm"], rel=0.25)
    assert clean["beyond_100mm"] == 0.0 and clean["beyond_200mm"] == 0.0
    est[::20] += 0.25                                  # 6 frames of 120 a quarter of a metre off
    tail = error_tail(pd.DataFrame(dict(g=1, offset_m=offsets, estimate_m=est)), by=["g"]).iloc[0]
    assert tail["precision_mm"] > 4 * clean["precision_mm"]
    assert tail["robust_precision_mm"] < 1.3 * clean["robust_precision_mm"]
    assert tail["beyond_100mm"] == tail["beyond_200mm"] == pytest.approx(6 / 120)
    assert tail["median_error_mm"] < 10.0


def test_error_tail_rejects_missing_columns_and_bad_thresholds():
    df = pd.DataFrame(dict(g=1, offset_m=[0.0, 0.0], estimate_m=[0.0, 0.001]))
    with pytest.raises(ValueError, match="missing columns"):
        error_tail(df.drop(columns="estimate_m"), by=["g"])
    for bad in ((), (-5.0,), (float("nan"),)):
        with pytest.raises(ValueError, match="gross_mm"):
            error_tail(df, by=["g"], gross_mm=bad)
