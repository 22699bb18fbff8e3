"""A plain (not editable) install works: the wheel holds what the package needs, found with importlib.resources.

The wheel is built from a copy of the files it is made of, installed into a fresh virtual environment
without pip's dependencies (they come from this environment's site-packages through a ``.pth`` file, so the
test needs no index), and run from outside the package's source: the README's quick start and one twin
render, which must give the bytes the source tree gives.
"""

import hashlib
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

from test_readme import quick_start

from rowlib import Camera, Crop
from rowlib.twin import FieldTwin

ROOT = Path(__file__).resolve().parents[1]

RENDER = """
import hashlib, rowlib
from rowlib import Camera, Crop
from rowlib.twin import FieldTwin
im = FieldTwin(Camera.paper(), Crop.maize(), seed=3).render(0.05, index=1)
print("render", hashlib.sha256(im.rgb.tobytes() + im.mask_crop.tobytes()).hexdigest())
print("module", rowlib.__file__)
"""


def _run(*args, **kwargs):
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, **kwargs)
    assert done.returncode == 0, f"{args}\n{done.stdout}\n{done.stderr}"
    return done.stdout


def test_the_wheel_installs_and_runs_the_quick_start_and_the_twin(tmp_path):
    src = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "rowlib", src / "rowlib", ignore=ignore)
    shutil.copytree(ROOT / "data" / "plants", src / "data" / "plants")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    _run(sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
         "--wheel-dir", str(tmp_path / "dist"), str(src))
    (wheel,) = (tmp_path / "dist").glob("rowlib-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    # every package of the source tree, and every sprite, is in the wheel
    for init in (ROOT / "rowlib").rglob("__init__.py"):
        assert init.relative_to(ROOT).as_posix() in names
    sprites = sorted(p.relative_to(ROOT / "data" / "plants").as_posix() for p in (ROOT / "data" / "plants").rglob("*")
                     if p.is_file())
    assert sorted(n.removeprefix("rowlib/_plants/") for n in names if n.startswith("rowlib/_plants/")) == sprites

    venv = tmp_path / "venv"
    _run(sys.executable, "-m", "venv", "--without-pip", str(venv))
    python = venv / "bin" / "python"
    purelib = Path(_run(str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").strip())
    # the dependencies of this environment, without its (editable) rowlib: a path in a .pth file is added
    # to sys.path, but the .pth files in that folder (the editable install's finder) are not read
    (purelib / "_rowlib_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run(sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps", "--no-index",
         str(wheel))

    # -I: neither the current folder nor PYTHONPATH on sys.path, so rowlib comes from the new environment;
    # the repo root as the current folder, for the quick start's sample image
    out = _run(str(python), "-I", "-c", quick_start() + RENDER, cwd=ROOT)
    assert "rows " in out and "confidence" in out, out
    module = Path(out.split("module ", 1)[1].strip())
    assert module.is_relative_to(purelib), module
    im = FieldTwin(Camera.paper(), Crop.maize(), seed=3).render(0.05, index=1)
    expected = hashlib.sha256(im.rgb.tobytes() + im.mask_crop.tobytes()).hexdigest()
    assert f"render {expected}" in out, out
