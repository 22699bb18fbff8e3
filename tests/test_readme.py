"""The README's quick start runs as written, from the repo root, on the sample the repo ships."""

import contextlib
import io
import os
import re
from pathlib import Path

from rowlib.twin.samples import SAMPLES, write_samples

ROOT = Path(__file__).resolve().parents[1]


def quick_start() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Quick start", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_quick_start_is_short_and_measures_the_sample(monkeypatch):
    code = quick_start()
    assert len(code.strip().splitlines()) <= 15
    monkeypatch.chdir(ROOT)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    printed = out.getvalue()
    offset_mm = float(re.search(r"rows ([+-]\d+) mm", printed).group(1))
    # the sample's rows are 40 mm to the left: the pattern method finds them there, within a few cm
    assert -80 <= offset_mm <= 0, printed


def test_the_shipped_samples_are_what_the_twin_renders(tmp_path):
    for path in write_samples(tmp_path):
        assert path.read_bytes() == (ROOT / "data" / "samples" / path.name).read_bytes(), path.name
    assert sorted(p.name for p in (ROOT / "data" / "samples").iterdir()) == sorted(SAMPLES)
