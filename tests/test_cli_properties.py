"""Property-based tests of rowlib measure's readers (rowlib/cli.py): random bytes and values in, a clear error out.

The contract of issue 29: a reader given anything returns a valid result or
raises the command line's UsageError (exit status 2, a message naming the
file), never another exception; --resume never changes the file it reads.
"""

import json
import string
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rowlib import Camera, Crop
from rowlib.cli import HEADER, UsageError, _format_row, _text_cell, load_camera, load_crop, main, read_resume

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: Anything a JSON file can hold, biased toward what the readers look at (numbers, lists of numbers).
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10 ** 30, 10 ** 30),
                    st.sampled_from([0, 1, -1, 0.5, 45.0, 90.0, 170.0, 240, 320, 1e-300, 1e300]))
VALUES = st.recursive(st.one_of(NUMBERS, st.booleans(), st.none(), st.text(max_size=5)),
                      lambda inner: st.lists(inner, max_size=4), max_leaves=12)


def _file(data: bytes, suffix: str) -> Path:
    f = tempfile.NamedTemporaryFile(suffix=suffix, delete=False)
    f.write(data)
    f.close()
    return Path(f.name)


def _check_camera(path: Path):
    try:
        camera = load_camera(path)
    except UsageError as exc:
        assert str(path) in str(exc)
        return
    assert isinstance(camera, Camera)


@SETTINGS
@given(st.binary(max_size=400), st.sampled_from([".json", ".toml"]))
def test_camera_file_of_random_bytes(data, suffix):
    path = _file(data, suffix)
    try:
        _check_camera(path)
    finally:
        path.unlink()


def _camera_data(draw, keys):
    data = {}
    for key in keys:
        if draw(st.integers(0, 9)) == 0:      # now and then a key is missing
            continue
        if key == "K":
            rows = st.lists(st.lists(NUMBERS, min_size=3, max_size=3), min_size=3, max_size=3)
            data[key] = draw(st.one_of(rows, VALUES))
        elif key in ("size", "image_size", "fov_deg"):
            data[key] = draw(st.one_of(st.lists(NUMBERS, min_size=2, max_size=2), VALUES))
        elif key == "dist":
            data[key] = draw(st.one_of(st.lists(NUMBERS, min_size=0, max_size=8), VALUES))
        else:
            data[key] = draw(st.one_of(NUMBERS, VALUES))
    if draw(st.integers(0, 9)) == 0:
        data[draw(st.text(string.ascii_lowercase, min_size=1, max_size=6))] = 1
    return data


@st.composite
def camera_values(draw):
    keys = draw(st.sampled_from([("height_m", "tilt_deg", "fov_deg", "size", "dist"),
                                 ("K", "dist", "image_size", "height_m", "tilt_deg")]))
    return _camera_data(draw, keys)


@SETTINGS
@given(camera_values())
def test_camera_file_of_random_values(data):
    path = _file(json.dumps(data).encode(), ".json")   # NaN and Infinity too: Python's json reads them
    try:
        _check_camera(path)
    finally:
        path.unlink()


@SETTINGS
@given(st.one_of(st.binary(max_size=300),
                 st.dictionaries(st.sampled_from(["name", "row_spacing_m", "plant_spacing_m", "plant_height_m",
                                                  "plant_width_m", "x"]), VALUES).map(
                     lambda d: json.dumps(d).encode())))
def test_crop_file_of_random_bytes_and_values(data):
    path = _file(data, ".json")
    try:
        try:
            crop = load_crop(str(path))
        except UsageError as exc:
            assert str(path) in str(exc)
        else:
            assert isinstance(crop, Crop)
    finally:
        path.unlink()


def _check_resume(data: bytes):
    path = _file(data, ".csv")
    try:
        try:
            done, text = read_resume(path)
        except UsageError as exc:
            assert "--resume" in str(exc) and str(path) in str(exc)
            done, text = None, None
        assert path.read_bytes() == data                  # read, never changed
        return done, text
    finally:
        path.unlink()


@SETTINGS
@given(st.binary(max_size=600))
def test_resume_reader_of_random_bytes(data):
    done, text = _check_resume(data)
    if done is not None:
        assert data.decode("utf-8").startswith(text)
        assert all(isinstance(s, str) and all(isinstance(n, int) and n >= 0 for n in f) for s, f in done.items())


ROW = st.tuples(st.text(min_size=1, max_size=12), st.integers(0, 10 ** 6),
                st.sampled_from(["", "0.100000"]), st.floats(-1, 1, allow_nan=False).map(lambda x: f"{x:.4f}"),
                st.floats(0, 1).map(lambda x: f"{x:.4f}"), st.sampled_from(["true", "false"]),
                st.sampled_from(["", "-0.0123"]), st.sampled_from(["true", "false"]))


@SETTINGS
@given(st.lists(ROW, max_size=6), st.data())
def test_resume_reader_reads_back_what_rowlib_writes_even_with_a_cut_last_row(rows, data):
    """Any file names (quotes, newlines, a leading = or '), any last row cut at any byte: the whole rows read back."""
    lines = [_format_row(HEADER)] + [_format_row((_text_cell(r[0]), *r[1:])) for r in rows]
    whole = "".join(lines).encode()
    cut = data.draw(st.integers(len(whole) - len(lines[-1].encode()), len(whole))) if rows else len(whole)
    done, text = _check_resume(whole[:cut])
    kept = rows if cut == len(whole) else rows[:-1]
    expected = {}
    for r in kept:
        expected.setdefault(r[0], set()).add(r[1])
    assert done == expected and text == "".join(lines[:len(kept) + 1])


@settings(max_examples=15, deadline=None)
@given(st.binary(max_size=200))
def test_the_command_line_exits_2_on_a_random_camera_file(data):
    path = _file(data, ".toml")
    try:
        status = main(["measure", "no_such_input.png", "--camera", str(path), "--crop", "maize", "--out",
                       str(path.with_suffix(".csv")), "--quiet"])
        assert status == 2
        assert not path.with_suffix(".csv").exists()
    finally:
        path.unlink()
