import os
import stat

import pandas as pd
import pytest

from rowlib.study.results import atomic_write, save_table


def _mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_atomic_write_replaces_the_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "table.csv"
    atomic_write(target, lambda p: p.write_text("first\n"))
    atomic_write(target, lambda p: p.write_text("second\n"))
    assert target.read_text() == "second\n"
    assert sorted(p.name for p in target.parent.iterdir()) == ["table.csv"]


def test_a_failed_write_keeps_the_earlier_file(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("good\n")

    def half_then_fail(p):
        p.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(target, half_then_fail)
    assert target.read_text() == "good\n"
    assert [p.name for p in tmp_path.iterdir()] == ["table.csv"]


def test_a_new_file_gets_the_mode_a_plain_open_gives(tmp_path, umask_022):
    target = atomic_write(tmp_path / "fig.png", lambda p: p.write_bytes(b"png"))
    plain = tmp_path / "plain.png"
    plain.write_bytes(b"png")
    assert _mode(target) == _mode(plain) == 0o644


def test_a_replaced_file_keeps_its_mode(tmp_path, umask_022):
    target = tmp_path / "table.csv"
    target.write_text("old\n")
    target.chmod(0o640)
    atomic_write(target, lambda p: p.write_text("new\n"))
    assert _mode(target) == 0o640 and target.read_text() == "new\n"


def test_save_table_gives_the_same_bytes_for_the_same_data(tmp_path):
    df = pd.DataFrame({"precision_mm": [12.3456789, 1e-7], "r2": [0.99, 0.5]}, index=["a", "b"])
    first = save_table(df, "t", folder=tmp_path).read_bytes()
    second = save_table(df.copy(), "t", folder=tmp_path).read_bytes()
    assert first == second == b",precision_mm,r2\na,12.3457,0.99\nb,1e-07,0.5\n"
