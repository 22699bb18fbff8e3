"""Tests for rowlib.study.paper: the transcription of Tables 1-9 and its loader."""

import pandas as pd
import pytest

from rowlib.study.paper import (
    ALGORITHM_ORDER,
    CONDITIONS,
    PAPER_TABLES,
    TABLES,
    load_paper_tables,
    paper_table,
)

KEY = ["table", "algorithm", "variant", "condition", "metric"]


@pytest.fixture(scope="module")
def df():
    return load_paper_tables()


def cell(df, table, algorithm, variant, condition, metric):
    row = df[
        (df["table"] == table)
        & (df["algorithm"] == algorithm)
        & (df["variant"] == variant)
        & (df["condition"] == condition)
        & (df["metric"] == metric)
    ]
    assert len(row) == 1, (table, algorithm, variant, condition, metric)
    return row.iloc[0]


def test_file_is_in_the_repo():
    assert PAPER_TABLES.is_file()
    assert PAPER_TABLES.parts[-3:] == ("data", "paper", "tables.csv")


def test_dtypes(df):
    assert df["table"].dtype == "int64"
    assert df["value"].dtype == "float64"
    assert df["suspect"].dtype == bool
    assert list(df.columns) == [
        "table", "crop", "algorithm", "variant", "condition",
        "metric", "value", "unit", "suspect", "reason",
    ]


@pytest.mark.parametrize("n", sorted(TABLES))
def test_each_table_is_complete(df, n):
    spec = TABLES[n]
    sub = df[df["table"] == n]
    conditions = CONDITIONS[spec["series"]]
    assert len(sub) == 7 * len(conditions) * len(spec["metrics"])
    assert set(sub["crop"]) == {spec["crop"]}
    assert set(zip(sub["algorithm"], sub["variant"])) == set(ALGORITHM_ORDER)
    assert set(sub["condition"]) == set(conditions)
    assert set(sub["metric"]) == set(spec["metrics"])


def test_cell_counts(df):
    counts = df.groupby("table").size().to_dict()
    assert counts == {1: 56, 2: 42, 3: 56, 4: 42, 5: 28, 6: 21, 7: 28, 8: 21, 9: 42}


def test_no_duplicate_keys(df):
    assert not df.duplicated(KEY).any()


def test_units_follow_metrics(df):
    units = {"precision_mm": "mm", "r2": "1", "confidence": "1", "time_ms": "ms", "flop": "flop"}
    assert (df["metric"].map(units) == df["unit"]).all()


def test_values_in_range(df):
    frac = df[df["metric"].isin(["r2", "confidence"])]["value"]
    assert frac.between(0, 1).all()
    assert (df["value"] > 0).all()


@pytest.mark.parametrize(
    "key, value",
    [
        ((1, "Pattern", "All Lines", "weed_5", "precision_mm"), 18.0),
        ((1, "Hists", "With Dist.", "weed_20", "r2"), 0.94440),
        ((2, "Hists", "With Dist.", "missing_5", "r2"), 0.94444),
        ((2, "Hists", "With Dist.", "missing_60", "precision_mm"), 112.0),
        ((3, "Hist", "No Dist.", "weed_60", "r2"), 0.98123),
        ((4, "Hist", "No Dist.", "missing_60", "r2"), 0.98132),
        ((4, "Hists", "With Dist.", "missing_60", "r2"), 0.66026),
        ((5, "Pattern", "20 Lines", "weed_20", "confidence"), 0.5832),
        ((7, "Hist", "No Dist.", "weed_5", "confidence"), 0.9581),
        ((9, "Pattern", "All Lines", "240x320", "time_ms"), 26.4),
        ((9, "Pattern", "All Lines", "240x320", "flop"), 19.1e6),
        ((9, "Pattern", "All Lines", "480x640", "time_ms"), 152.0),
        ((9, "Pattern", "All Lines", "600x800", "flop"), 120e6),
        ((9, "Hists", "With Dist.", "240x320", "flop"), 802e3),
        ((9, "Pattern", "10 Lines", "480x640", "flop"), 449e3),
    ],
)
def test_spot_values(df, key, value):
    assert cell(df, *key)["value"] == pytest.approx(value, rel=1e-12)


def test_table_8_all_suspect(df):
    t8 = df[df["table"] == 8]
    assert t8["suspect"].all()
    assert (t8["reason"] != "").all()


def test_table_8_repeats_table_6(df):
    assert (paper_table(8).to_numpy() == paper_table(6).to_numpy()).all()


def test_reason_iff_suspect(df):
    assert ((df["reason"] != "") == df["suspect"]).all()


@pytest.mark.parametrize("n", [1, 2, 3, 5, 6, 7, 9])
def test_other_tables_mostly_clean(df, n):
    assert df.loc[df["table"] == n, "suspect"].sum() <= 1


def test_table_2_baseline_typo_is_the_only_suspect(df):
    t2 = df[(df["table"] == 2) & df["suspect"]]
    assert list(zip(t2["algorithm"], t2["variant"], t2["condition"], t2["metric"])) == [
        ("Hists", "With Dist.", "missing_5", "r2")
    ]


def test_table_4_suspects_equal_table_3_shifted(df):
    t4 = paper_table(4)
    t3 = paper_table(3)
    flagged = df[(df["table"] == 4) & df["suspect"]]
    assert len(flagged) == 24  # 28 cells in missing_40/60, 4 differ from Table 3
    for row in flagged.itertuples():
        weed = row.condition.replace("missing", "weed")
        assert row.condition != "missing_5"
        assert t3.loc[(row.algorithm, row.variant), (weed, row.metric)] == row.value
        assert f"{weed}" in row.reason
    # the baseline column is not marked, and matches Table 3 weed_20 everywhere
    assert not df[(df["table"] == 4) & (df["condition"] == "missing_5")]["suspect"].any()
    assert (t4["missing_5"].to_numpy() == t3["weed_20"].to_numpy()).all()


def test_paper_table_layout():
    t1 = paper_table(1)
    assert t1.shape == (7, 8)
    assert list(t1.index) == ALGORITHM_ORDER
    assert list(t1.columns) == [
        (c, m) for c in CONDITIONS["weed"] for m in ["precision_mm", "r2"]
    ]
    assert t1.loc[("Pattern", "All Lines"), ("weed_5", "precision_mm")] == 18.0
    assert paper_table(6).shape == (7, 3)
    t9 = paper_table(9)
    assert list(t9.columns) == [
        (c, m) for c in CONDITIONS["timing"] for m in ["time_ms", "flop"]
    ]


@pytest.mark.parametrize("n", [0, 10, True, "1"])
def test_paper_table_bad_number(n):
    with pytest.raises(ValueError, match="table number"):
        paper_table(n)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.csv"
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        load_paper_tables(path)


def test_missing_column(tmp_path):
    path = tmp_path / "t.csv"
    pd.read_csv(PAPER_TABLES, dtype=str, keep_default_na=False).drop(columns="unit").to_csv(
        path, index=False
    )
    with pytest.raises(ValueError, match=r"t\.csv.*missing columns \['unit'\]"):
        load_paper_tables(path)


def test_bad_suspect_flag(tmp_path):
    path = tmp_path / "t.csv"
    raw = pd.read_csv(PAPER_TABLES, dtype=str, keep_default_na=False)
    raw.loc[0, "suspect"] = "maybe"
    raw.to_csv(path, index=False)
    with pytest.raises(ValueError, match="suspect"):
        load_paper_tables(path)


def test_duplicate_key(tmp_path):
    path = tmp_path / "t.csv"
    raw = pd.read_csv(PAPER_TABLES, dtype=str, keep_default_na=False)
    pd.concat([raw, raw.iloc[:1]]).to_csv(path, index=False)
    with pytest.raises(ValueError, match="share a key"):
        load_paper_tables(path)


def test_incomplete_table(tmp_path):
    path = tmp_path / "t.csv"
    raw = pd.read_csv(PAPER_TABLES, dtype=str, keep_default_na=False)
    raw.iloc[1:].to_csv(path, index=False)
    with pytest.raises(ValueError, match="table 1 lacks 1 cells"):
        paper_table(1, path=path)
    assert paper_table(2, path=path).shape == (7, 6)
