"""The paper twin's identification: its split, its space and an objective that reads calibration cells only."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from rowlib import Camera
from rowlib.study import identify
from rowlib.study.paper import load_paper_tables
from rowlib.study.sweeps import SERIES
from rowlib.study.variants import ORDER
from rowlib.twin.field import TwinConfig, paper_preset_values, parse_preset_value, pivot_for_fraction


def test_the_committed_split_is_the_pre_registered_rule():
    split = identify.load_split()
    rule = identify.split_rule()
    key = ["table", "crop", "algorithm", "variant", "condition", "metric", "role"]
    assert split[key].sort_values(key).reset_index(drop=True).equals(rule[key].sort_values(key).reset_index(drop=True))
    assert (split["role"] == "calibration").sum() == 84
    assert (split["role"] == "held_out").sum() == 164
    calibration = split[split["role"] == "calibration"]
    assert set(calibration["table"]) == {1, 3, 5, 7} and set(calibration["condition"]) == {"weed_5", "weed_60"}


def test_the_split_refuses_an_unknown_role(tmp_path):
    path = tmp_path / "split.csv"
    identify.load_split().assign(role="training").to_csv(path, index=False)
    with pytest.raises(ValueError, match="unknown roles"):
        identify.load_split(path)


def _fake_summary(values: dict, seed: int = 0) -> pd.DataFrame:
    """A summary of every table cell, a smooth function of the preset values (no twin: a test objective)."""
    rng = np.random.default_rng(seed)
    fill, k1, amp = values["plant_fill"], values["lens_k1"], values["vp_noise_deg"]
    rows = []
    for crop in ("maize", "soybean"):
        for cond in SERIES["weed"] + SERIES["missing"]:
            for alg, var in ORDER:
                base = 10 + 40 * abs(fill - 0.8) + 30 * abs(k1 + 0.2) + 4 * amp + rng.uniform(0, 20)
                rows.append(dict(crop=crop, condition=cond, algorithm=alg, variant=var, precision_mm=base,
                                 r2=1 - base / 1000, confidence=0.6 - base / 200))
    return pd.DataFrame(rows).set_index(["crop", "condition", "algorithm", "variant"])


def _with_held_out_changed(paper: pd.DataFrame, split: pd.DataFrame) -> pd.DataFrame:
    held = split.loc[split["role"] == "held_out", ["table", "crop", "algorithm", "variant", "condition", "metric"]]
    marked = paper.merge(held.assign(held=True), how="left", on=list(held.columns))["held"].fillna(False).astype(bool)
    changed = paper.copy()
    changed.loc[marked.to_numpy(), "value"] = changed.loc[marked.to_numpy(), "value"] * 3 + 7
    assert marked.sum() == 164
    return changed


def test_the_objective_reads_only_calibration_cells():
    paper, split = load_paper_tables(), identify.load_split()
    summary = _fake_summary(paper_preset_values(column="field"))
    before = identify.score_calibration(summary, paper, split)
    after = identify.score_calibration(summary, _with_held_out_changed(paper, split), split)
    assert before == after and before["n_cells"] == 84
    # ... and it does read the calibration cells: changing one of them moves it
    cal = identify.cells_of_role("calibration", paper, split).iloc[0]
    moved = paper.copy()
    hit = ((moved["table"] == cal["table"]) & (moved["algorithm"] == cal["algorithm"]) & (moved["variant"] == cal["variant"])
           & (moved["condition"] == cal["condition"]) & (moved["metric"] == cal["metric"]))
    moved.loc[hit, "value"] = moved.loc[hit, "value"] * 5 + 50
    assert identify.score_calibration(summary, moved, split)["mean_norm_error"] != before["mean_norm_error"]


def test_the_chosen_preset_does_not_move_with_the_held_out_values(tmp_path):
    paper, split = load_paper_tables(), identify.load_split()
    changed = _with_held_out_changed(paper, split)

    def search(folder, table_paper):
        return identify.run_search(6, folder=folder, table=folder / "trials.csv", progress=False,
                                   objective=lambda values: identify.score_calibration(
                                       _fake_summary(values), table_paper, split))

    a = search(tmp_path / "a", paper)
    b = search(tmp_path / "b", changed)
    pd.testing.assert_frame_equal(a.drop(columns="seconds"), b.drop(columns="seconds"))
    assert len(a) == 6 and a["trial"].tolist() == list(range(6))
    # trial 0 is the field twin's values
    field = paper_preset_values(column="field")
    assert {name: a.loc[0, name] for name in field} == {k: (str(v) if isinstance(v, str) else v) for k, v in field.items()}


def test_a_resumed_search_proposes_what_an_uninterrupted_one_would(tmp_path):
    paper, split = load_paper_tables(), identify.load_split()

    def objective(values):
        return identify.score_calibration(_fake_summary(values), paper, split)

    whole = identify.run_search(5, folder=tmp_path / "whole", table=tmp_path / "whole.csv", progress=False,
                                objective=objective)
    identify.run_search(2, folder=tmp_path / "cut", table=tmp_path / "cut.csv", progress=False, objective=objective)
    resumed = identify.run_search(5, folder=tmp_path / "cut", table=tmp_path / "cut.csv", progress=False,
                                  objective=objective)
    pd.testing.assert_frame_equal(whole.drop(columns="seconds"), resumed.drop(columns="seconds"))
    assert pd.read_csv(tmp_path / "cut.csv")["trial"].tolist() == list(range(5))


def test_the_field_column_is_the_field_twin():
    values = paper_preset_values(column="field")
    assert TwinConfig.preset("paper", values=values) == TwinConfig.preset("field") == TwinConfig()
    case = identify.preset_case(values)
    assert TwinConfig.from_settings(**case.twin) == TwinConfig() and case.sweep == {} and case.variants == {}


def test_every_setting_has_a_range_a_reason_and_at_most_fourteen_are_free():
    space = identify.preset_space()
    assert len(space) <= 14
    for row in space:
        assert row["reason"].strip() and row["target"] in {"twin", "sweep", "Hist", "Hist+Hists", "Pattern"}
        if row["kind"] == "float":
            assert float(row["low"]) < float(row["high"])
        else:
            assert row["kind"] == "categorical" and len(row["choices"].split(";")) >= 2
        parse_preset_value(row, row["field"])          # the field twin's value lies in the range


def test_a_preset_value_out_of_its_range_is_refused():
    row = next(r for r in identify.preset_space() if r["name"] == "vp_noise_deg")
    with pytest.raises(ValueError, match="vp_noise_deg"):
        parse_preset_value(row, "7.5")
    row = next(r for r in identify.preset_space() if r["name"] == "plants")
    with pytest.raises(ValueError, match="plants"):
        parse_preset_value(row, "lying")


def test_preset_case_hands_the_methods_options_only():
    values = dict(paper_preset_values(column="field"), hist_window="centre", hist_estimator="ours",
                  template_height_factor=0.25, plant_fill=0.7, lens_k1=-0.3, weed_cover_basis="crop", n_rows="4",
                  yaw_pivot_fraction=0.0)
    case = identify.preset_case(values)
    assert case.variants == {"Hist": {"window": "centre", "peak": "fundamental"},
                             "Hists": {"peak": "fundamental", "average": "circular"},
                             "Pattern": {"plant_height_factor": 0.25}}
    assert case.sweep == {"twin_plant_scale": 0.7, "lens_dist": (-0.3, 0.05, 0.0, 0.0, 0.0)}
    assert case.twin["weed_cover_basis"] == "crop" and case.twin["n_rows"] == 4
    cam = Camera.paper()
    assert case.twin["yaw_pivot_m"] == pytest.approx(float(cam.image_to_ground(cam.cx, cam.size[0] - 1,
                                                                               distorted=False)[1]))
    sweeps = identify.calibration_sweeps(values, per_offset=2, step_m=0.1)
    assert {(s.crop, s.condition) for s in sweeps} == {(c, w) for c in ("maize", "soybean") for w in ("weed_5", "weed_60")}
    assert all(s.twin.n_rows == 4 and s.twin_plant_scale == 0.7 for s in sweeps)


def test_the_pivot_fraction_runs_from_the_bottom_row_to_the_top_row():
    cam = Camera.paper()
    near, far = pivot_for_fraction(cam, 0.0), pivot_for_fraction(cam, 1.0)
    assert pivot_for_fraction(cam, 0.5) is None
    assert near < pivot_for_fraction(cam, 0.25) < float(cam.image_to_ground(cam.cx, cam.cy, distorted=False)[1]) \
        < pivot_for_fraction(cam, 0.75) < far


def test_the_paper_preset_is_refused_until_it_is_identified(tmp_path):
    table = pd.read_csv(identify.PAPER_PRESET_FILE, dtype=str, keep_default_na=False).assign(value="")
    path = tmp_path / "preset.csv"
    table.to_csv(path, index=False)
    with pytest.raises(ValueError, match="not identified"):
        paper_preset_values(path)


def test_written_preset_values_read_back(tmp_path):
    path = tmp_path / "preset.csv"
    pd.read_csv(identify.PAPER_PRESET_FILE, dtype=str, keep_default_na=False).to_csv(path, index=False)
    values = dict(paper_preset_values(column="field"), plants="standing", vp_noise_deg=2.5)
    identify.write_preset_values(values, path)
    assert paper_preset_values(path) == values
    with pytest.raises(ValueError, match="every preset setting"):
        identify.write_preset_values({"plants": "flat"}, path)


def test_history_and_importances_read_the_search(tmp_path):
    paper, split = load_paper_tables(), identify.load_split()
    identify.run_search(12, folder=tmp_path, table=tmp_path / "trials.csv", progress=False,
                        objective=lambda values: identify.score_calibration(_fake_summary(values), paper, split))
    history = identify.search_history(tmp_path / "trials.csv")
    assert history["trial"].tolist() == list(range(12))
    assert (history["best_within"].diff().dropna() >= 0).all()
    assert history["best_within"].iloc[-1] == history["n_within"].max()
    importances = identify.search_importances(tmp_path)
    assert set(importances["setting"]) <= {row["name"] for row in identify.preset_space()}
    assert importances["importance"].sum() == pytest.approx(1.0)


def test_a_trial_cut_off_is_proposed_again_as_it_was(tmp_path):
    paper, split = load_paper_tables(), identify.load_split()
    calls = []

    def objective(values):
        calls.append(values)
        if len(calls) == 3:
            raise KeyboardInterrupt       # the session ends during the third trial
        return identify.score_calibration(_fake_summary(values), paper, split)

    with pytest.raises(KeyboardInterrupt):
        identify.run_search(4, folder=tmp_path / "cut", table=tmp_path / "cut.csv", progress=False,
                            objective=objective)
    resumed = identify.run_search(4, folder=tmp_path / "cut", table=tmp_path / "cut.csv", progress=False,
                                  objective=objective)
    assert calls[3] == calls[2]          # the trial cut off, proposed again
    whole = identify.run_search(4, folder=tmp_path / "whole", table=tmp_path / "whole.csv", progress=False,
                                objective=lambda v: identify.score_calibration(_fake_summary(v), paper, split))
    columns = [c for c in whole.columns if c not in ("seconds", "trial")]
    pd.testing.assert_frame_equal(whole[columns].reset_index(drop=True), resumed[columns].reset_index(drop=True))


def test_the_state_says_how_far_the_search_is(tmp_path):
    preset = tmp_path / "preset.csv"
    pd.read_csv(identify.PAPER_PRESET_FILE, dtype=str, keep_default_na=False).assign(value="").to_csv(preset, index=False)
    assert "not started" in identify.identification_state(table=tmp_path / "none.csv", folder=tmp_path)["text"]
    paper, split = load_paper_tables(), identify.load_split()
    identify.run_search(3, folder=tmp_path, table=tmp_path / "trials.csv", progress=False,
                        objective=lambda values: identify.score_calibration(_fake_summary(values), paper, split))
    state = identify.identification_state(table=tmp_path / "trials.csv", folder=tmp_path, n_trials=300,
                                          preset_file=preset)
    assert state["trials_done"] == 3 and "3 of 300 trials" in state["text"] and len(state["best"]) == 3


# ---------------------------------------------------------------- the diagnosis about the preset
def test_one_at_a_time_cases_move_one_setting_and_keep_the_others():
    values = paper_preset_values()
    space = identify.preset_space()
    cases = identify.oat_cases(values, points=3)
    assert cases[0] == ("preset", "", values)
    floats = [r for r in space if r["kind"] == "float"]
    others = sum(len(r["choices"].split(";")) - 1 for r in space if r["kind"] != "float")
    assert len(cases) == 1 + 3 * len(floats) + others     # identified floats lie inside, not on, the grid
    for setting, value, case in cases[1:]:
        moved = [name for name in values if case[name] != values[name]]
        assert moved == [setting] and str(case[setting]) == value
    lens = [float(v) for s, v, _ in cases if s == "lens_k1"]
    assert lens == [-0.35, -0.25, -0.15]
    with pytest.raises(ValueError, match="points"):
        identify.oat_cases(values, points=1)


def test_cell_needs_name_the_changes_that_bring_a_cell_within_tolerance():
    key = dict(table="1", crop="maize", algorithm="Pattern", variant="All Lines", condition="weed_5",
               metric="precision_mm", role="calibration", paper=18.0, tolerance=8.0)
    other = key | dict(condition="weed_60", paper=30.0, tolerance=10.5)

    def row(cell, setting, value, ours):
        ok = abs(ours - cell["paper"]) <= cell["tolerance"]
        return cell | dict(setting=setting, value=value, reproduced=ours, ok=ok,
                           norm_error=abs(ours - cell["paper"]) / cell["tolerance"])

    cells = pd.DataFrame([row(key, "preset", "", 36.0), row(key, "lens_k1", "-0.35", 24.0),
                          row(key, "n_rows", "4", 30.0), row(key, "plants", "top", 50.0),
                          row(other, "preset", "", 116.0), row(other, "lens_k1", "-0.35", 90.0),
                          row(other, "n_rows", "4", float("nan"))])
    needs = identify._cell_needs(cells).set_index("condition")
    assert needs.loc["weed_5", "passes_with"] == "lens_k1=-0.35"
    assert needs.loc["weed_5", "closest"] == "lens_k1=-0.35"
    assert needs.loc["weed_60", "passes_with"] == ""                 # no single change gets there
    assert needs.loc["weed_60", "closest"] == "lens_k1=-0.35"
    assert needs.loc["weed_60", "closest_norm_error"] == pytest.approx(60 / 10.5)
    assert needs.loc["weed_5", "preset"] == 36.0 and needs.loc["weed_5", "role"] == "calibration"
