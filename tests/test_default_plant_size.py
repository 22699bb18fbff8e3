import cv2
import numpy as np
import pandas as pd
import pytest

from rowlib import Camera, Crop, Guidance
from rowlib.study import crbd
from rowlib.study.default_plant_size import COLUMNS, decide, default_plant_size_study, main
from rowlib.study.results import REPO_ROOT

SMALL = dict(crops=("soybean",), scales=(1.3,), conditions=("weed_5",), per_offset=2, step_m=0.1,
             timing_frames_n=2, timing_repeats=2)


@pytest.fixture(scope="module")
def tiny_crbd(tmp_path_factory):
    """A CRBD folder of one twin photograph (soybean, an unseen mount, ideal lens) and its ground truth."""
    from rowlib.study.scenes import scene_ground_truth
    from rowlib.twin import FieldTwin, TwinConfig

    root = tmp_path_factory.mktemp("crbd")
    (root / "Images").mkdir()
    (root / "GT").mkdir()
    twin = FieldTwin(Camera(1.0, 40.0, (45.0, 60.0), (240, 320), (0.0,) * 5), Crop.soybean(),
                     TwinConfig(plants="top", vp_noise_deg=0.0, distorted=False, seed=5))
    frame = twin.render(0.05, index=0)
    cv2.imwrite(str(root / "Images" / "crop_row_001.png"), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
    crbd.write_ground_truth(root / "GT" / "crop_row_001.crp", scene_ground_truth(twin, 0.05, 0.0))
    return root


@pytest.fixture(scope="module")
def table(tiny_crbd):
    return default_plant_size_study(crbd_dir=tiny_crbd, **SMALL)


def test_the_study_measures_every_part_and_marks_what_the_rule_reads(table, tiny_crbd):
    assert tuple(table.columns) == COLUMNS
    assert list(table.part.unique()) == ["twin", "sample", "crbd", "cost"]
    twin = table[table.part == "twin"].set_index("metric")
    assert list(twin.index) == ["precision_mm", "mae_mm", "bias_mm", "accepted_share"]
    assert (twin.case == "soybean plants x1.3 weed_5").all()
    assert list(twin.rule) == ["accuracy", "accuracy", "accuracy", ""]
    for metric in ("precision_mm", "mae_mm"):
        row = twin.loc[metric]
        assert row.auto_ok == (row.auto <= row.nominal)
    ratio = table[table.metric == "cost_ratio"].iloc[0]
    per_frame = table[table.metric == "per_frame_us"].iloc[0]
    assert ratio.rule == "cost" and ratio.auto == pytest.approx(per_frame.auto / per_frame.nominal)
    assert ratio.auto_ok == (ratio.auto <= 1.5)
    # the CRBD row is the mean CRDA of predict_with_method's rows with each plant size
    rgb = crbd.read_image(tiny_crbd / "Images" / "crop_row_001.png")
    gt = crbd.read_ground_truth(tiny_crbd / "GT" / "crop_row_001.crp")
    mean = table[table.metric == "mean_crda"].iloc[0]
    for size in ("nominal", "auto"):
        pred = crbd.predict_with_method(rgb, "pattern", lines=20, plant_size=size)
        assert mean[size] == pytest.approx(crbd.crda(pred.rows_x, gt))


def test_the_samples_are_read_against_the_offset_in_their_name(table):
    samples = table[table.part == "sample"].set_index("case")
    assert list(samples.index) == ["maize_offset_+50mm.png", "soybean_offset_-40mm.png"]
    bgr = cv2.imread(str(REPO_ROOT / "data" / "samples" / "soybean_offset_-40mm.png"))
    m = Guidance(Camera.paper(), Crop.soybean()).measure(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    assert samples.loc["soybean_offset_-40mm.png", "nominal"] == pytest.approx(1e3 * (m.offset_m + 0.04))


def test_the_study_is_deterministic_apart_from_the_times(table, tiny_crbd):
    again = default_plant_size_study(crbd_dir=tiny_crbd, **SMALL)
    measured = table.part != "cost"
    pd.testing.assert_frame_equal(table[measured], again[measured])


def test_decide_applies_the_rule():
    rows = pd.DataFrame(dict(rule=["accuracy", "accuracy", "", "cost"], auto_ok=[True, True, None, True]))
    assert decide(rows) == "auto"
    assert decide(rows.assign(auto_ok=[True, False, None, True])) == "nominal"
    assert decide(rows.assign(auto_ok=[True, True, None, False])) == "nominal"
    with pytest.raises(ValueError, match="cost rows"):
        decide(rows[rows.rule != "cost"])


@pytest.mark.parametrize("change, name", [(dict(per_offset=1), "per_offset"), (dict(step_m=0.0), "step_m"),
                                          (dict(crops=("rice",)), "rice"), (dict(scales=()), "scales"),
                                          (dict(timing_repeats=1), "timing_repeats")])
def test_the_study_refuses_bad_sizes_before_any_work(change, name):
    with pytest.raises(ValueError, match=name):
        default_plant_size_study(crbd=False, **(SMALL | change))


def test_the_study_names_a_samples_folder_without_the_samples(tmp_path):
    with pytest.raises(ValueError, match="samples_dir"):
        default_plant_size_study(crbd=False, samples_dir=tmp_path, **SMALL)


def test_main_refuses_an_output_that_is_not_csv(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "table.txt")]) == 2
    assert "--out must end in .csv" in capsys.readouterr().err and not list(tmp_path.iterdir())
