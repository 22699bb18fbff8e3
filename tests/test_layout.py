"""The layout: the per-frame core never reaches the twin, the study code or pandas.

The core is every top-level module of ``rowlib`` (camera, crop, segmentation,
the three methods, guidance, the self-calibrating fit, ...). It may import the
standard library, numpy, OpenCV and scipy (and numba, optionally, for the
compiled kernels); the command line (``cli``, ``sources``, ``__main__``) may
add its own readers (tqdm, rosbags) but no more of the study than the core.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROWLIB = Path(__file__).resolve().parents[1] / "rowlib"
FRONT_END = {"cli", "sources", "__main__"}
CORE_THIRD_PARTY = {"numpy", "cv2", "scipy", "numba"}
FRONT_END_THIRD_PARTY = CORE_THIRD_PARTY | {"tqdm", "rosbags"}
FORBIDDEN = ("rowlib.twin", "rowlib.study", "pandas", "skimage", "matplotlib")


def imported_modules(path: Path) -> set:
    """Absolute names of every module ``path`` imports (at any depth of the file)."""
    package = ["rowlib"] + list(path.relative_to(ROWLIB).parent.parts)
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                if not base:
                    raise AssertionError(f"{path}: relative import beyond the package")
                stem = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:     # from . import x: x may be a module
                    found.update(f"{stem}.{alias.name}" for alias in node.names)
                else:
                    found.add(stem)
            else:
                found.add(node.module)
    return found


def top_level_modules():
    return sorted(p for p in ROWLIB.glob("*.py"))


def test_scan_sees_every_kind_of_import(tmp_path):
    # the scanner itself: absolute, relative, nested and "from . import" forms
    fake = ROWLIB / "_layout_probe_.py"
    source = ("import pandas as pd\nfrom .twin import FieldTwin\nfrom . import study\n"
              "def f():\n    from .study.sweeps import Sweep\n    import skimage.filters\n")
    fake.write_text(source)
    try:
        found = imported_modules(fake)
    finally:
        fake.unlink()
    assert {"pandas", "rowlib.twin", "rowlib.study", "rowlib.study.sweeps", "skimage.filters"} <= found


@pytest.mark.parametrize("path", top_level_modules(), ids=lambda p: p.name)
def test_core_imports_only_numpy_opencv_scipy(path):
    allowed = FRONT_END_THIRD_PARTY if path.stem in FRONT_END else CORE_THIRD_PARTY
    stdlib = sys.stdlib_module_names
    bad = []
    for name in sorted(imported_modules(path)):
        top = name.split(".")[0]
        if name.startswith(FORBIDDEN) or (top != "rowlib" and top not in stdlib and top not in allowed):
            bad.append(name)
    assert not bad, f"rowlib/{path.name} imports {bad}: the per-frame core must not"


def test_importing_the_core_loads_no_twin_study_or_pandas():
    code = ("import sys, rowlib, rowlib.guidance, rowlib.selfcal, rowlib._fast, rowlib.temporal;"
            "print(' '.join(sorted(sys.modules)))")
    loaded = set(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                                text=True, cwd=ROWLIB.parent).stdout.split())
    assert "rowlib.guidance" in loaded            # the probe did import the core
    assert not {m for m in loaded if m.startswith(FORBIDDEN)}
