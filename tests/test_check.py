import numpy as np
import pandas as pd
import pytest

from rowlib.study.variants import ORDER as ROW_ORDER
from rowlib.study.check import (COUNTED_TABLES, TABLE_SPECS, check_report, compare_with_paper, evaluate_claims,
                          paper_layout, paper_sweeps, tolerance)
from rowlib.study.check import main as check_main
from rowlib.study.sweeps import SERIES
from rowlib.study.paper import load_paper_tables


def paper_as_summary(scale_precision=1.0, shift_r2=0.0, shift_conf=0.0):
    """A summary whose values are the paper's (so the check must pass on it)."""
    paper = load_paper_tables()
    rows = {}
    for table, (crop, series, metrics) in TABLE_SPECS.items():
        if table in (4, 8):  # the paper's copy errors: use the tables they should repeat
            continue
        cells = paper[paper["table"] == table]
        for c in cells.itertuples():
            key = (crop, c.condition, c.algorithm, c.variant)
            v = c.value * scale_precision if c.metric == "precision_mm" else c.value
            v = v + shift_r2 if c.metric == "r2" else v
            v = v + shift_conf if c.metric == "confidence" else v
            rows.setdefault(key, {})[c.metric] = v
    # soybean missing series: reuse the soybean weed values shifted (not compared: suspect or counted elsewhere)
    for alg, var in ROW_ORDER:
        for cond_w, cond_m in zip(SERIES["weed"][1:], SERIES["missing"]):
            rows[("soybean", cond_m, alg, var)] = dict(rows[("soybean", cond_w, alg, var)])
    index = pd.MultiIndex.from_tuples(rows, names=["crop", "condition", "algorithm", "variant"])
    return pd.DataFrame(list(rows.values()), index=index)


def test_tolerances():
    assert tolerance("precision_mm", 10.0) == 8.0
    assert tolerance("precision_mm", 100.0) == pytest.approx(35.0)
    assert tolerance("r2", 0.9) == 0.03
    assert tolerance("confidence", 0.5) == 0.12
    with pytest.raises(ValueError, match="metric"):
        tolerance("time_ms", 1.0)


def test_the_paper_itself_passes_the_cell_check():
    report, verdict = check_report(paper_as_summary())
    cells = report[report["table"] != "claim"]
    counted = cells[cells["table"].astype(int).isin(COUNTED_TABLES) & ~cells["suspect"]]
    assert counted["ok"].all()
    assert verdict["fraction_within_tolerance"] == 1.0


def test_values_off_by_more_than_the_tolerance_fail():
    _, verdict = check_report(paper_as_summary(shift_r2=-0.05, shift_conf=0.2, scale_precision=2.0))
    assert verdict["fraction_within_tolerance"] < 0.2
    assert not verdict["passed"]


def test_suspect_cells_are_reported_but_not_counted():
    report = compare_with_paper(paper_as_summary())
    t8 = report[report["table"] == "8"]
    assert len(t8) == 21 and t8["suspect"].all()


def test_claims_on_the_papers_own_numbers():
    claims = evaluate_claims(paper_as_summary())
    # the claims are the paper's: its own tables must satisfy every one
    assert len(claims) == 6 and claims["ok"].all(), claims[["algorithm", "reason"]]


def test_a_broken_claim_is_caught():
    summary = paper_as_summary()
    key = ("maize", "weed_5", "Hist", "No Dist.")
    summary.loc[key, "precision_mm"] = 500.0  # correction now makes Hist worse on average
    claims = evaluate_claims(summary).set_index("algorithm")
    assert not claims.loc["distortion_correction_improves_histograms", "ok"]
    assert "Hist:" in claims.loc["distortion_correction_improves_histograms", "reason"]
    # claims that do not involve that cell are unaffected
    for name in ("pattern_all_best_precision", "pattern20_within_8mm_up_to_40pct_weeds",
                 "confidence_falls_with_disturbance"):
        assert claims.loc[name, "ok"]


def test_paper_layout_puts_cells_in_place():
    summary = paper_as_summary()
    t1 = paper_layout(summary, 1)
    assert t1.shape == (7, 8)
    assert t1.loc[("Pattern", "All Lines"), ("weed_5", "precision_mm")] == 18.0
    assert list(t1.index) == ROW_ORDER
    assert np.isfinite(t1.values).all()


@pytest.mark.parametrize("argv, name", [(["--per-offset", "1"], "argument --per-offset"),
                                        (["--step-m", "-0.01"], "argument --step-m"),
                                        (["--step-m", "nan"], "argument --step-m"),
                                        (["--preset", "field", "--beside", "field"], "--beside"),
                                        (["--deviations", "/nonexistent/list.csv"], "no deviations list")])
def test_the_command_line_refuses_a_bad_option_before_running(tmp_path, capsys, argv, name):
    try:
        status = check_main(argv + ["--out", str(tmp_path)])
    except SystemExit as stop:                                      # argparse's refusal of a value
        status = stop.code
    assert status == 2                                              # 1 is kept for a failed check
    assert f"error: {name}" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_paper_sweeps_pass_their_options_to_every_sweep():
    sweeps = paper_sweeps(per_offset=2, step_m=0.1, twin=dict(plant_dither_m=0.0, vp_noise_deg=0), lens_dist=None)
    assert len(sweeps) == 12 and all(s.twin.plant_dither_m == 0.0 and s.twin.vp_noise_deg == 0.0 for s in sweeps)
    assert all(s.lens_dist is None and s.twin.plant_rotation_deg == 8.0 for s in sweeps)   # None keeps the default
    with pytest.raises(TypeError, match="plant_ditherm"):
        paper_sweeps(twin=dict(plant_ditherm=0.0))
    with pytest.raises(TypeError, match="plant_dither_m"):
        paper_sweeps(plant_dither_m=0.0)                 # a twin setting goes in twin=


def test_paper_sweeps_refuses_a_step_that_gives_no_displacements():
    with pytest.raises(ValueError, match="step_m"):
        paper_sweeps(step_m=0.0)


# ---------------------------------------------------------------- the listed deviations
from rowlib.study.check import DEVIATIONS, compare_with_deviations, load_deviations  # noqa: E402


def _report(cells, claims):
    rows = [dict(table=t, crop="maize", algorithm=a, variant=v, condition=c, metric=m, ok=ok, suspect=s)
            for t, a, v, c, m, ok, s in cells]
    rows += [dict(table="claim", crop="", algorithm=name, variant="", condition="", metric="", ok=ok, suspect=False)
             for name, ok in claims]
    return pd.DataFrame(rows)


def _deviations(keys):
    return pd.DataFrame([dict(table=t, algorithm=a, variant=v, condition=c, metric=m, cause="measured")
                         for t, a, v, c, m in keys])


def test_the_check_holds_the_reproduction_to_the_list():
    report = _report([("1", "Hist", "No Dist.", "weed_5", "r2", False, False),
                      ("1", "Hist", "No Dist.", "weed_20", "r2", True, False),
                      ("1", "Hist", "No Dist.", "weed_40", "r2", False, True),     # suspect: not counted
                      ("4", "Hist", "No Dist.", "missing_5", "r2", False, False)],  # Table 4: not counted
                     [("claim_a", False), ("claim_b", True)])
    exact = _deviations([("1", "Hist", "No Dist.", "weed_5", "r2"), ("claim", "claim_a", "", "", "")])
    assert compare_with_deviations(report, exact).empty
    # a new deviation, a listed cell back within tolerance, a claim that changed, a key of nothing
    wrong = _deviations([("1", "Hist", "No Dist.", "weed_20", "r2"), ("claim", "claim_b", "", "", ""),
                         ("2", "Hist", "No Dist.", "weed_5", "r2")])
    kinds = compare_with_deviations(report, wrong)["kind"].tolist()
    assert sorted(kinds) == sorted(["new deviation", "back within tolerance", "claim changed", "claim changed",
                                    "not in the report"])


@pytest.mark.parametrize("preset", ["paper", "field"])
def test_the_committed_list_gives_a_cause_for_counted_cells_of_the_paper(preset):
    deviations = load_deviations(DEVIATIONS[preset])
    paper = load_paper_tables()
    cells = deviations[deviations["table"] != "claim"]
    assert set(cells["table"].astype(int)) <= set(COUNTED_TABLES)
    keys = {tuple(str(v) for v in k) for k in paper[["table", "algorithm", "variant", "condition", "metric"]]
            .itertuples(index=False)}
    assert all(tuple(k) in keys for k in cells[["table", "algorithm", "variant", "condition", "metric"]]
               .itertuples(index=False))
    assert (deviations["cause"].str.len() > 40).all()


@pytest.mark.parametrize("text, match", [("table,algorithm,variant,condition,metric,cause\n1,Hist,No Dist.,weed_5,r2,\n",
                                          "give no cause"),
                                         ("table,algorithm,variant,condition,metric\n", "missing columns"),
                                         ("table,algorithm,variant,condition,metric,cause\n1,Hist,No Dist.,weed_5,r2,a\n"
                                          "1,Hist,No Dist.,weed_5,r2,b\n", "repeat")])
def test_a_bad_list_is_refused(tmp_path, text, match):
    path = tmp_path / "deviations.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_deviations(path)
    with pytest.raises(FileNotFoundError, match="no deviations list"):
        load_deviations(tmp_path / "none.csv")
    assert {p: path.name for p, path in DEVIATIONS.items()} == {"paper": "deviations_paper.csv",
                                                                "field": "deviations_field.csv"}


def test_the_report_gives_each_cell_its_role_in_the_split():
    report, verdict = check_report(paper_as_summary())
    cells = report[report["table"] != "claim"]
    assert (cells["role"] == "calibration").sum() == verdict["calibration_cells"] == 84
    assert (cells["role"] == "held_out").sum() == verdict["held_out_cells"] == 164
    assert (cells["role"] == "uncounted").sum() == cells["suspect"].sum() == 46
    assert verdict["calibration_share"] == 1.0
    # (the fixture's soybean missing-plant series is the weed series shifted, not Table 4: not all held-out cells pass)
    assert verdict["held_out_within"] >= 160
    # a miss in a held-out cell moves the held-out share only
    summary = paper_as_summary()
    summary.loc[("maize", "weed_20", "Hist", "No Dist."), "precision_mm"] = 500.0
    _, moved = check_report(summary)
    assert moved["calibration_share"] == 1.0 and moved["held_out_within"] == verdict["held_out_within"] - 1


def test_presets_table_puts_the_presets_side_by_side():
    ours, _ = check_report(paper_as_summary())
    other, _ = check_report(paper_as_summary(scale_precision=3.0))
    from rowlib.study.check import presets_table

    table = presets_table({"paper": ours, "field": other})
    assert len(table) == len(ours)
    row = table[(table["table"] == "1") & (table["condition"] == "weed_5") & (table["variant"] == "All Lines")
                & (table["metric"] == "precision_mm")].iloc[0]
    assert row["paper"] == row["paper_preset"] == 18.0 and row["field_preset"] == 54.0
    assert row["paper_ok"] and not row["field_ok"] and row["role"] == "calibration"


def test_the_check_holds_each_preset_to_its_own_list(tmp_path, capsys):
    # a tiny run: both presets differ from their lists (which are of the check's size), and each is named
    args = ["--per-offset", "2", "--step-m", "0.1", "--workers", "1", "--out", str(tmp_path / "check"),
            "--presets-table", str(tmp_path / "presets.csv")]
    assert check_main(args + ["--preset", "paper", "--beside", "field"]) == 1
    out = capsys.readouterr().out
    assert "reproduction check on the paper preset" in out and "reproduction check on the field preset" in out
    assert "FAIL: the paper and field presets differ from their lists" in out
    files = sorted(p.name for p in (tmp_path / "check").iterdir())
    assert {"report.csv", "report_field.csv", "deviation_problems.csv", "deviation_problems_field.csv"} <= set(files)
    table = pd.read_csv(tmp_path / "presets.csv")
    assert {"paper_preset", "paper_ok", "field_preset", "field_ok", "role"} <= set(table.columns)
    # a list that says exactly what the tiny run gives makes the preset pass
    report = pd.read_csv(tmp_path / "check" / "report_field.csv", dtype=str, keep_default_na=False)
    cells = report[report["table"] != "claim"]
    counted = cells[cells["table"].astype(int).isin(COUNTED_TABLES) & (cells["suspect"] != "True")]
    failing = pd.concat([counted[counted["ok"] != "True"],
                         report[(report["table"] == "claim") & (report["ok"] != "True")]])
    exact = failing[["table", "algorithm", "variant", "condition", "metric"]].assign(cause="measured in this test")
    exact.to_csv(tmp_path / "exact.csv", index=False)
    assert check_main(args + ["--preset", "field", "--deviations", str(tmp_path / "exact.csv")]) == 0
    assert "PASS: the tables on the field preset are exactly as its list of deviations says" in capsys.readouterr().out
