import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import rowlib.study.check as check
import rowlib.study.whatif as whatif_module
from rowlib import Camera, Crop
from rowlib.camera import PAPER_DIST
from rowlib.single_histogram import SingleHistogram
from rowlib.study.variants import VARIANTS
from rowlib.study.whatif import (Case, WhatIf, case_options, centre_column_y, ground_yaw_for_image_angle,
                                 run_whatif, whatif_sets)
from rowlib.twin import WEED_DIAMETER_M, FieldTwin, TwinConfig

TABLES = Path(__file__).resolve().parents[1] / "results" / "tables"


@pytest.fixture(scope="module")
def sets():
    return whatif_sets()


def test_every_set_names_its_table_and_builds_valid_sweeps(sets):
    assert set(sets) == {"pivots", "yaw", "estimators", "lens", "width", "volume", "combined", "noise", "weeds", "sizes",
                         "plants"}
    for whatif in sets.values():
        assert whatif.table.startswith("beyond_")
        for case in whatif.cases.values():
            sweeps = check.paper_sweeps(per_offset=2, step_m=0.1, **case_options(case))
            assert len(sweeps) == 12


@pytest.mark.parametrize("name", ["pivots", "yaw", "estimators", "lens", "width", "combined", "noise",
                                  "weeds", "sizes", "plants"])
def test_each_set_has_the_cases_and_columns_of_its_committed_table(sets, name):
    # the data of the what-if and the table make check whatif wrote must agree: same cases, same leading columns
    whatif = sets[name]
    committed = pd.read_csv(TABLES / f"{whatif.table}.csv")
    leading = [whatif.label] + list(next(iter(whatif.cases.values())).columns)
    assert list(committed.columns[:len(leading)]) == leading
    assert committed[whatif.label].tolist() == list(whatif.cases)
    for column in leading[1:]:
        values = [case.columns[column] for case in whatif.cases.values()]
        if all(isinstance(v, str) for v in values):
            assert committed[column].tolist() == values
        else:
            assert committed[column].tolist() == pytest.approx(values, rel=1e-5)


def test_the_default_cases_change_nothing(sets):
    defaults = {"pivots": "image centre (default)", "yaw": "5 deg on the ground (default)",
                "estimators": "the paper's words (default)", "lens": "default",
                "width": "the crop's plant width (default)", "combined": "default", "noise": "as drawn (default)",
                "weeds": "0.05-0.30 m (default)", "sizes": "as the crop's (default)", "plants": "flat (default)"}
    for name, case_name in defaults.items():
        assert case_options(sets[name].cases[case_name]) == {}, name


def test_pivots_run_from_the_camera_foot_to_the_image_top(sets):
    ys = [c.columns["yaw_pivot_m"] for c in sets["pivots"].cases.values()]
    assert ys[0] == 0.0 and ys == sorted(ys) and len(set(ys)) == 5
    camera = Camera.paper()
    assert sets["pivots"].cases["image centre (default)"].columns["yaw_pivot_m"] == centre_column_y(camera, camera.cy)


def test_estimator_cases_set_only_the_histogram_options_they_name(sets):
    cases = sets["estimators"].cases
    flags = {name: tuple(int(case.columns[k]) for k in ("fundamental", "circular_mean", "centred_window"))
             for name, case in cases.items()}
    assert flags["the paper's words (default)"] == (0, 0, 0) and flags["all three of ours"] == (1, 1, 1)
    assert sorted(flags.values())[1:4] == [(0, 0, 1), (0, 1, 0), (1, 0, 0)]   # one at a time
    ours = [dict(v.options) for v in case_options(cases["all three of ours"])["variants"]]
    assert ours[:2] == [dict(peak="fundamental", average="circular")] * 2            # Hists
    assert ours[2:4] == [dict(peak="fundamental", window="centre")] * 2              # Hist
    assert ours[4:] == [{}] * 3                                                      # Pattern untouched
    for name, case in cases.items():                                 # every option builds a method
        for variant in case_options(case).get("variants", ()):
            if variant.algorithm == "Hist" and variant.options:
                SingleHistogram(Camera.paper(), Crop.soybean(), **dict(variant.options))


def test_variant_options_reach_only_the_named_algorithms(sets):
    options = case_options(sets["width"].cases["0.5 of it"])
    for default, variant in zip(VARIANTS, options["variants"]):
        expected = {"plant_width_factor": 0.5} if default.algorithm == "Pattern" else {}
        assert dict(variant.options) == expected
    peak = case_options(sets["estimators"].cases["phase of the fundamental"])["variants"]
    assert [dict(v.options).get("peak") for v in peak] == ["fundamental"] * 4 + [None] * 3


def test_lens_sizes_weeds_and_noise_cases(sets):
    lens = sets["lens"].cases
    assert case_options(lens["ideal lens"]) == {"lens_dist": (0.0,) * 5}
    assert case_options(lens["1.5 times the default"])["lens_dist"][:2] == tuple(1.5 * k for k in PAPER_DIST[:2])
    assert case_options(sets["sizes"].cases["1.25 of it"]) == {"plant_scale": 1.25}
    weeds = sets["weeds"].cases
    assert (weeds["0.05-0.30 m (default)"].columns["weed_diameter_min_m"],
            weeds["0.05-0.30 m (default)"].columns["weed_diameter_max_m"]) == WEED_DIAMETER_M
    assert case_options(weeds["small: 0.02-0.10 m"]) == {"twin": {"weed_diameter_m": (0.02, 0.10)}}
    noise = sets["noise"].cases["none of the three, and no yaw"]
    assert noise.columns == dict(plant_dither_m=0.0, plant_rotation_deg=0.0, mirrored_plants=True, vp_noise_deg=0.0)
    combined = sets["combined"].cases["no yaw, templates 0.8 wide"]
    assert case_options(combined)["twin"] == {"vp_noise_deg": 0.0}


def test_plant_model_cases_change_only_how_the_twins_plants_lie(sets):
    cases = sets["plants"].cases
    assert list(cases) == ["flat (default)", "standing", "top"]
    assert [c.columns["plants"] for c in cases.values()] == ["flat", "standing", "top"]
    assert case_options(cases["standing"]) == {"twin": {"plants": "standing"}}
    assert case_options(cases["top"]) == {"twin": {"plants": "top"}}


def test_a_case_column_named_as_the_label_is_refused():
    with pytest.raises(ValueError, match="label='plants' is also a column"):
        WhatIf("beyond_x", "plants", {"flat (default)": Case({"plants": "flat"})})


def test_a_bad_case_is_refused_by_name():
    with pytest.raises(TypeError, match="plant_ditherm"):
        Case({}, twin=dict(plant_ditherm=0.0))
    with pytest.raises(ValueError, match="plant_dither_m"):
        Case({}, twin=dict(plant_dither_m=-1.0))
    with pytest.raises(ValueError, match="lens"):
        Case({}, sweep=dict(lens=None))
    with pytest.raises(ValueError, match="Patern"):
        Case({}, variants={"Patern": {}})
    with pytest.raises(ValueError, match="at least one case"):
        WhatIf("beyond_x", "case", {})
    with pytest.raises(ValueError, match="extra"):
        WhatIf("beyond_x", "case", {"a": Case({})}, extra="nope")


def test_the_runner_gives_one_row_per_case_in_order(monkeypatch):
    seen = []

    def fake_groups(groups, **run):
        # one frame of rows per group (case), each row carrying its sweep's yaw noise
        seen.append(groups)
        return [pd.DataFrame({"vp": [s.twin.vp_noise_deg for s in sweeps]}) for sweeps in groups]

    def fake_report(summary):
        ok = summary["vp"] == {0.0}
        report = pd.DataFrame({"table": ["claim"], "algorithm": ["some_claim"], "ok": [ok]})
        return report, {"fraction_within_tolerance": 0.5, "per_table": {1: 0.25, 3: 0.75}, "passed": False}

    monkeypatch.setattr(whatif_module, "run_sweep_groups", fake_groups)
    monkeypatch.setattr(check, "summarize_tables", lambda rows: {"vp": set(rows["vp"])})
    monkeypatch.setattr(check, "check_report", fake_report)
    whatif = WhatIf("beyond_probe", "case", {"default": Case({"vp_noise_deg": 5.0}),
                                             "no yaw": Case({"vp_noise_deg": 0.0}, twin={"vp_noise_deg": 0.0})})
    table = run_whatif(whatif, per_offset=3, step_m=0.05)
    assert list(table.columns) == ["case", "vp_noise_deg", "within_tolerance", "table_1", "table_3", "some_claim",
                                   "passed"]
    assert table["case"].tolist() == ["default", "no yaw"] and table["some_claim"].tolist() == [False, True]
    # one run for both cases (one pool), with the reduced check's sizes and each case's twin
    assert len(seen) == 1 and len(seen[0]) == 2
    assert {s.per_offset for group in seen[0] for s in group} == {3}
    assert all(s.twin.vp_noise_deg != 0.0 for s in seen[0][0]) and all(s.twin.vp_noise_deg == 0.0 for s in seen[0][1])


@pytest.mark.parametrize("image_angle_deg", [2.0, 5.0, 12.0])
def test_ground_yaw_turns_the_row_image_by_the_image_angle(image_angle_deg):
    camera = Camera.paper(distorted=False)
    yaw_deg = ground_yaw_for_image_angle(camera, image_angle_deg)
    assert 0.0 < yaw_deg < image_angle_deg                       # the 45 deg view stretches the yaw
    twin = FieldTwin(camera, Crop.soybean(), distorted=False)
    # the row the offset puts through the pivot (the image centre's ground point), drawn by the twin
    (line,) = [p for p in twin.row_lines(-0.225, yaw_deg) if np.abs(p[:, 0] - camera.cx).min() < 5]
    du, dv = np.polyfit(line[:, 1], line[:, 0], 1)[0], 1.0
    assert math.degrees(math.atan2(-du, dv)) == pytest.approx(image_angle_deg, abs=1e-6)
    assert ground_yaw_for_image_angle(camera, 0.0) == 0.0
    with pytest.raises(ValueError, match="image_angle_deg"):
        ground_yaw_for_image_angle(camera, 50.0)


def test_twin_config_is_checked_in_one_place_and_replace_keeps_every_setting():
    config = TwinConfig(weed_diameter_m=[0.1, 0.4], plant_dither_m=0)
    assert config.weed_diameter_m == (0.1, 0.4) and type(config.plant_dither_m) is float
    twin = FieldTwin(Camera.paper(), Crop.maize(), config)
    # the bug the one description fixed: a replaced twin kept the default weeds
    assert twin.replace(shading=False).weed_diameter_m == (0.1, 0.4)
    assert {d["name"] for d in TwinConfig.describe()} == set(TwinConfig.__dataclass_fields__)
    with pytest.raises(ValueError, match="mirrored_plants"):
        TwinConfig(mirrored_plants="yes")
