"""The study's and benches' command lines refuse bad options with status 2 before any work (rowlib/_args.py).

Each case failed on 6e0c73e with a traceback (status 1), a silently odd result (status 0) or a refusal only after
minutes of work.
"""

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rowlib import Crop
from rowlib.study import check, default_plant_size, identify, report, scenes, tuning
from rowlib.study import crbd
from rowlib._args import fraction, int_at_least, output_file, output_folder, positive_float
from rowlib.study.sweeps import Sweep, offsets_for

REPO = Path(__file__).resolve().parents[1]


def test_argument_types_name_what_they_expect():
    assert int_at_least(2)("3") == 3 and positive_float("0.5") == 0.5 and fraction("1") == 1.0
    for parse, text in ((int_at_least(1), "0"), (int_at_least(0), "x"), (positive_float, "nan"),
                        (positive_float, "-1"), (fraction, "1.5"), (fraction, "nan")):
        with pytest.raises(argparse.ArgumentTypeError, match=repr(text)):
            parse(text)


def test_outputs_are_checked_before_the_work(tmp_path):
    (tmp_path / "a_file").write_text("x")
    assert output_file(tmp_path / "new" / "t.csv", "--out") == tmp_path / "new" / "t.csv"
    assert output_folder(tmp_path / "new", "--out") == tmp_path / "new"
    with pytest.raises(ValueError, match="--out .* is a folder; give a file name"):
        output_file(tmp_path, "--out")
    with pytest.raises(ValueError, match="--out .*: .*a_file is a file, not a folder"):
        output_file(tmp_path / "a_file" / "t.csv", "--out")
    with pytest.raises(ValueError, match="--table-dir .* is a file, not a folder"):
        output_folder(tmp_path / "a_file", "--table-dir")


def _scenes(tmp_path, n=3):
    folder = tmp_path / "scenes"
    (folder / "Images").mkdir(parents=True, exist_ok=True)
    for k in range(1, n + 1):
        (folder / "Images" / f"crop_row_{k:03d}.JPG").write_bytes(b"")
    return folder


@pytest.mark.parametrize("extra, message", [
    (["--n-search", "0"], "argument --n-search: expected an integer >= 1, got '0'"),
    (["--top", "-1"], "argument --top: expected an integer >= 1"),
    (["--folds", "1"], "argument --folds: expected an integer >= 2"),
    (["--n-search", "50"], "--n-search 50: the 3 scenes of .* leave none held out"),
])
def test_tuning_refuses_its_options_before_the_search(tmp_path, capsys, extra, message):
    with pytest.raises(SystemExit) as stop:
        tuning.main([str(_scenes(tmp_path)), "--tables-dir", str(tmp_path / "t"), *extra])
    assert stop.value.code == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize("args, message", [
    (["--step-m", "0.2"], "step_m=0.2 gives a single displacement within \\+-0.135 m \\(soybean\\)"),
    (["--out", "README.md"], "--out README.md is a file, not a folder"),
])
def test_check_refuses_a_single_displacement_and_an_unwritable_out_before_the_sweeps(capsys, args, message,
                                                                                    monkeypatch):
    monkeypatch.chdir(REPO)
    assert check.main(["--preset", "field", *args]) == 2
    assert re.search(message, capsys.readouterr().err)


@pytest.mark.parametrize("argv, message", [
    (["--seed", "-1"], "argument --seed: expected an integer >= 0"),
    (["--workers", "0"], "argument --workers: expected an integer >= 1"),
])
def test_check_refuses_seeds_and_workers_it_cannot_use(capsys, argv, message):
    with pytest.raises(SystemExit) as stop:
        check.main(argv)
    assert stop.value.code == 2 and message in capsys.readouterr().err


def test_sweeps_refuse_a_negative_seed_and_a_single_displacement_in_the_parent():
    # the seed was first checked by the twin in a worker process, a traceback of the pool
    with pytest.raises(ValueError, match="seed must be an int >= 0"):
        Sweep("maize", "weed_5", (0.0,), seed=-1)
    with pytest.raises(ValueError, match="single displacement"):
        offsets_for(Crop.maize(), step_m=0.3)
    assert offsets_for(Crop.maize(), step_m=0.2) == (-0.2, 0.0, 0.2)


def test_identify_refuses_its_counts(capsys):
    for argv in (["confirm", "--top", "0"], ["search", "--trials", "0"], ["diagnose", "--points", "1"]):
        with pytest.raises(SystemExit) as stop:
            identify.main(argv)
        assert stop.value.code == 2 and "expected an integer" in capsys.readouterr().err


def test_crbd_confidence_refuses_two_roots_of_one_name_and_thresholds_a_bad_out(tmp_path, capsys):
    # two roots named "set" wrote one table, the second over the first
    status = crbd.main(["confidence", str(tmp_path / "x" / "set"), str(tmp_path / "y" / "set"), "--table-dir",
                        str(tmp_path / "tables")])
    assert status == 2 and "two roots end in the same folder name (set)" in capsys.readouterr().err
    assert not (tmp_path / "tables").exists()
    assert crbd.main(["thresholds", str(_scenes(tmp_path)), "--out", str(tmp_path)]) == 2
    assert "--out " in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        crbd.main(["thresholds", str(_scenes(tmp_path)), "--n-search", "0"])
    assert stop.value.code == 2


def test_default_plant_size_checks_the_benchmark_and_out_before_the_sweeps(tmp_path, capsys):
    assert default_plant_size.main(["--crbd-dir", str(tmp_path / "none"), "--out", str(tmp_path / "t.csv")]) == 2
    assert "crbd_dir must hold an Images/ folder" in capsys.readouterr().err
    assert default_plant_size.main(["--out", str(tmp_path)]) == 2


def test_report_refuses_a_results_folder_that_is_not_one(tmp_path, capsys):
    # a missing folder was created and given a README of results that do not exist
    for results in (tmp_path / "none", tmp_path):
        with pytest.raises(SystemExit) as stop:
            report.main(["readme", "--results", str(results)])
        assert stop.value.code == 2
    assert not (tmp_path / "none").exists() and not (tmp_path / "README.md").exists()
    with pytest.raises(SystemExit) as stop:
        report.main(["run", "t", "--log", str(tmp_path), "--", "true"])
    assert stop.value.code == 2 and "--log" in capsys.readouterr().err


def test_scenes_refuses_an_out_dir_that_is_a_file(tmp_path, capsys):
    (tmp_path / "a_file").write_text("x")
    assert scenes.main([str(tmp_path / "a_file"), "--n", "1"]) == 2
    assert "out_dir " in capsys.readouterr().err


@pytest.mark.parametrize("script, args, message", [
    ("bench.py", ["--smoke", "--size", "0x0"], "sizes must be at least 16x16"),
    ("bench.py", ["--frames", "0"], "argument --frames: expected an integer >= 1"),
    ("plant_size_auto.py", ["--step-m", "nan"], "argument --step-m: expected a finite number > 0"),
    ("plant_size_auto.py", ["--crop", "wheat"], "invalid choice: 'wheat'"),
])
def test_benches_refuse_bad_options(script, args, message):
    done = subprocess.run([sys.executable, str(REPO / "bench" / script), *args], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr
