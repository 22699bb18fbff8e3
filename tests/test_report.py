"""Tests of rowlib.study.report: results/README.md from the results, and the run log."""

import csv
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from rowlib.study import report
from rowlib.study.check import check_report
from rowlib.study.results import REPO_ROOT, RESULTS_DIR
from test_check import paper_as_summary


def make_results(root: Path, summary: pd.DataFrame) -> Path:
    """A results tree whose comparison and summary come from ``summary``, plus a few files."""
    tables = root / "tables"
    tables.mkdir(parents=True)
    cells, _ = check_report(summary)
    cells = cells[cells["table"] != "claim"]
    cells.to_csv(tables / "comparison_with_paper.csv", index=False)
    summary.to_csv(tables / "summary_accuracy_confidence.csv")
    (root / "figures").mkdir()
    (root / "figures" / "fig29_time_per_frame.png").write_bytes(b"png")
    (root / "figures" / "mystery.png").write_bytes(b"png")
    (root / "figures" / ".fig30.png.abc.tmp").write_bytes(b"half")   # a write in progress
    (root / "cache").mkdir()
    (root / "cache" / "sweep.csv").write_text("x\n")
    return root


def test_readme_of_the_papers_own_numbers(tmp_path):
    root = make_results(tmp_path / "results", paper_as_summary())
    text = report.render_readme(root)
    assert "**Within tolerance: 230 of 230 (100 %)" in text
    assert "**The paper's claims on our numbers: 6 of 6 hold**" in text
    assert "**The bar is met.**" in text
    # the file map comes first, then the standing
    assert text.index("## The files") < text.index("## Where the reproduction stands")
    assert "- `fig29_time_per_frame.png` [07_timing]: Fig. 29: time per frame" in text
    assert "- `mystery.png`: (no description)" in text       # unknown files are listed, not hidden
    assert ".tmp" not in text and "sweep.csv" not in text       # half-written files and the cache's content
    # the outputs that show CRBD photographs are listed whether present or not, as not committed
    assert "- `08_real_images.ipynb` [make figures]:" in text and "(not committed: shows CRBD photographs)" in text


def test_readme_follows_the_cells_and_claims(tmp_path):
    summary = paper_as_summary()
    summary.loc[("maize", "weed_5", "Hist", "No Dist."), "precision_mm"] = 500.0   # breaks a cell and a claim
    summary.loc[("soybean", "weed_5", "Pattern", "All Lines"), "r2"] = 0.5          # breaks one more cell
    root = make_results(tmp_path / "results", summary)
    text = report.render_readme(root)
    assert "**Within tolerance: 228 of 230 (99 %)" in text
    assert "| maize | 145 of 146 (99 %) |" in text and "| soybean | 83 of 84 (99 %) |" in text
    assert "| 1 | maize | weed | precision_mm, r2 | yes | 55 of 56 (98 %) | 0 |" in text
    # 500 mm at the lowest weed level breaks three claims: trend, distortion correction, single vs bands
    assert "**The paper's claims on our numbers: 3 of 6 hold**" in text
    assert "- FAILS: correcting lens distortion improves both histogram methods" in text
    assert "- holds: Pattern/20 Lines is within 8 mm of All Lines for 5-40 % weeds" in text
    assert "**The bar is not met.**" in text    # 99 % of the cells, but a claim fails


def test_readme_reads_the_paper_preset_and_puts_the_field_preset_beside_it(tmp_path):
    root = make_results(tmp_path / "results", paper_as_summary())
    paper, _ = check_report(paper_as_summary())
    field, _ = check_report(paper_as_summary(scale_precision=3.0))
    both = pd.concat([paper.assign(preset="paper"), field.assign(preset="field")], ignore_index=True)
    both[both["table"] != "claim"].to_csv(root / "tables" / "comparison_with_paper.csv", index=False)
    text = report.render_readme(root)
    assert "On the paper preset" in text
    assert "**Within tolerance: 230 of 230 (100 %)" in text           # the paper preset's cells only
    assert "- calibration cells (the split's, Tables 1-8): 84 of 84 (100 %) within tolerance" in text
    field_ok = int(field[field["table"].isin([str(t) for t in (1, 2, 3, 5, 6, 7)]) & ~field["suspect"]]["ok"].sum())
    assert f"On the field preset (the twin calibrated on real rows), beside it: {field_ok} of 230" in text
    assert field_ok < 230


def test_readme_is_the_same_bytes_for_the_same_results(tmp_path):
    root = make_results(tmp_path / "results", paper_as_summary())
    first = report.write_readme(root).read_bytes()
    assert report.write_readme(root).read_bytes() == first    # README.md itself is in the map from the start
    assert not [p for p in root.iterdir() if p.name.startswith(".")]


def test_readme_without_the_comparison_says_what_to_run(tmp_path):
    (tmp_path / "tables").mkdir()
    assert "run notebook 05" in report.render_readme(tmp_path)


def test_every_committed_result_has_a_description():
    listed = subprocess.run(["git", "-C", str(REPO_ROOT), "ls-files", "results"], capture_output=True, text=True)
    if listed.returncode != 0:
        pytest.skip("not a git checkout: no committed results to check")
    files = [Path(p).relative_to("results").as_posix() for p in listed.stdout.split()]
    assert files, "no committed results"
    missing = [f for f in files if report.describe(f)[1] == "(no description)"]
    assert not missing, f"results without a description in rowlib.study.report.DESCRIPTIONS: {missing}"


def test_descriptions_name_the_notebook_that_writes_each_literal_file():
    # every save_table/save_figure call with a literal name: the description must name that notebook
    import json
    import re

    wrong, checked = [], 0
    for nb_path in sorted((REPO_ROOT / "notebooks").glob("*.ipynb")):
        source = "\n".join("".join(c["source"]) for c in json.loads(nb_path.read_text())["cells"]
                           if c["cell_type"] == "code")
        for kind, name, folder in re.findall(r'save_(table|figure)\([^,]+, "(\w+)"(, folder=out)?', source):
            sub = f"{nb_path.stem}/" if folder else ("tables/" if kind == "table" else "figures/")
            rel = f"{sub}{name}.{'csv' if kind == 'table' else 'png'}"
            checked += 1
            if report.describe(rel)[0] != nb_path.stem:
                wrong.append((rel, report.describe(rel)[0], nb_path.stem))
    assert not wrong
    assert checked >= 35, f"only {checked} literal names found: has the save_table/save_figure call changed?"


def test_committed_readme_is_what_the_generator_writes():
    # the committed results/README.md is generated: the same results give the same bytes
    assert (RESULTS_DIR / "README.md").read_text(encoding="utf-8") == report.render_readme(RESULTS_DIR)


# --- the run log -------------------------------------------------------------


@pytest.mark.parametrize("time_bin", [None, "/usr/bin/time"])
def test_run_logged_appends_one_row_per_run(tmp_path, time_bin):
    if time_bin is not None and not Path(time_bin).is_file():
        pytest.skip(f"{time_bin} not installed (Debian package time)")
    log = tmp_path / "runs.csv"
    grow = "b = bytearray(60 * 2**20); b[::4096] = b'x' * len(b[::4096])"   # touch 60 MB
    assert report.run_logged([sys.executable, "-c", grow], target="first", log_path=log, time_bin=time_bin) == 0
    assert report.run_logged([sys.executable, "-c", "raise SystemExit(3)"], target="second", log_path=log,
                             time_bin=time_bin) == 3
    rows = list(csv.DictReader(log.open()))
    assert list(rows[0]) == list(report.RUN_COLUMNS)
    assert [r["target"] for r in rows] == ["first", "second"]
    assert [r["exit_status"] for r in rows] == ["0", "3"]
    assert int(rows[0]["max_rss_mb"]) >= 60
    assert float(rows[0]["wall_s"]) >= 0 and rows[0]["started_utc"].endswith("Z")
    commit, dirty = report.git_state()
    assert rows[0]["commit"] == commit and rows[0]["dirty"] == dirty
    assert not [p for p in tmp_path.iterdir() if p.name != "runs.csv"]   # no temporary or lock file left


def test_run_log_refuses_a_row_without_every_column(tmp_path):
    with pytest.raises(ValueError, match="missing"):
        report.append_run(tmp_path / "runs.csv", dict(target="x"))
    assert not (tmp_path / "runs.csv").exists()
    with pytest.raises(ValueError, match="command"):
        report.run_logged([], target="x", log_path=tmp_path / "runs.csv")


def test_run_command_line_passes_the_exit_status(tmp_path):
    log = tmp_path / "runs.csv"
    r = subprocess.run([sys.executable, "-m", "rowlib.study.report", "run", "demo", "--log", str(log), "--",
                        sys.executable, "-c", "raise SystemExit(5)"], cwd=REPO_ROOT, capture_output=True, text=True)
    assert r.returncode == 5, r.stderr
    assert list(csv.DictReader(log.open()))[0]["target"] == "demo"


def test_the_twins_verdict_counts_each_presets_cells_by_role(tmp_path):
    (tmp_path / "tables").mkdir()
    rows = [dict(table="1", crop="maize", algorithm="Hist", variant="No Dist.", condition=c, metric="r2", role=r,
                 paper=0.9, paper_preset=0.9, paper_ok=po, field_preset=0.5, field_ok=fo)
            for c, r, po, fo in [("weed_5", "calibration", True, False), ("weed_60", "calibration", False, False),
                                 ("weed_20", "held_out", True, True), ("weed_40", "held_out", True, False)]]
    rows.append(dict(table="claim", crop="", algorithm="single_beats_multiple_bands", variant="", condition="",
                     metric="", role="claim", paper=None, paper_preset=None, paper_ok=True, field_preset=None,
                     field_ok=False))
    pd.DataFrame(rows).to_csv(tmp_path / "tables" / "twin_presets.csv", index=False)
    text = report.twins_verdict(tmp_path)
    paper_line, field_line = text.strip().splitlines()
    assert "held-out cells 2 of 2 (100 %)" in paper_line and "calibration cells 1 of 2 (50 %)" in paper_line
    assert "claims 1 of 1" in paper_line
    assert "held-out cells 1 of 2 (50 %)" in field_line and "calibration cells 0 of 2" in field_line
    assert "claims 0 of 1" in field_line
