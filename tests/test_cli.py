"""rowlib measure: inputs, CSV, overlays, bad input, resume and interrupts (rowlib/cli.py, rowlib/sources.py).

The command line runs in-process through ``rowlib.cli.main([...])`` (once in a
subprocess as ``python -m rowlib``). Frames come from the twin, written as PNG,
as a short MP4 and into a ROS 2 bag. Tests run as root, where ``chmod 000``
does not stop reading: an unreadable file is simulated by a directory named
like an image and by a monkeypatched ``Path.read_bytes`` that raises
PermissionError.
"""

import csv
import os
import signal
import stat
import dataclasses
import io
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowlib import Camera, Crop, Guidance
from rowlib.cli import (ALL_LINES_MIN_CONFIDENCE, DEFAULT_MIN_CONFIDENCE, FEW_LINES_MIN_CONFIDENCE, HEADER, main,
                        row_polylines)
from rowlib.twin import FieldTwin

REPO = Path(__file__).resolve().parents[1]
# no yaw: a single frame's offset is then within a few cm of its truth
OFFSETS = (0.05, -0.10, 0.15)


@pytest.fixture(scope="module")
def twin():
    return FieldTwin(Camera.paper(), Crop.maize(), seed=1, vp_noise_deg=0.0)


@pytest.fixture(scope="module")
def frames(twin):
    return [twin.render(o).rgb for o in OFFSETS]


@pytest.fixture(scope="module")
def tint(twin):
    return twin.crop_tint()


@pytest.fixture(scope="module")
def guidance(tint):
    return Guidance(Camera.paper(), Crop.maize(), method="pattern", lines=20, target_ab=tint)


def tint_arg(tint):
    return f"--tint={tint[0]},{tint[1]}"


def write_png(path, rgb):
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return path


def write_mp4(path, frames, fps=5.0):
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    assert writer.isOpened()
    for rgb in frames:
        writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def read_rows(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == HEADER
    return [dict(zip(HEADER, r)) for r in rows[1:]]


def run(args, capsys):
    status = main(["measure", *map(str, args)])
    out, err = capsys.readouterr()
    return status, err


def test_folder_of_images_gives_guidance_offsets_in_natural_order(tmp_path, frames, tint, guidance, capsys):
    folder = tmp_path / "shots"
    folder.mkdir()
    names = ["img10.png", "img2.png", "img1.png"]        # natural order: img1, img2, img10
    for name, rgb in zip(names, frames):
        write_png(folder / name, rgb)
    out = tmp_path / "out.csv"
    status, err = run([folder, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet"], capsys)
    assert status == 0, err
    rows = read_rows(out)
    assert [Path(r["source"]).name for r in rows] == ["img1.png", "img2.png", "img10.png"]
    truth = {"img10.png": OFFSETS[0], "img2.png": OFFSETS[1], "img1.png": OFFSETS[2]}
    for r in rows:
        rgb = frames[names.index(Path(r["source"]).name)]
        m = guidance.measure(rgb)
        assert r["frame"] == "0" and r["time_s"] == ""
        assert float(r["offset_m"]) == pytest.approx(m.offset_m, abs=5e-5)
        assert float(r["confidence"]) == pytest.approx(m.confidence, abs=5e-5)
        assert r["accepted"] == ("true" if m.confidence >= DEFAULT_MIN_CONFIDENCE["pattern"] else "false")
    first = next(r for r in rows if r["source"].endswith("img10.png"))
    assert float(first["offset_m"]) == pytest.approx(truth["img10.png"], abs=0.03)


def test_min_confidence_sets_accepted(tmp_path, frames, tint, guidance, capsys):
    write_png(tmp_path / "a.png", frames[0])
    conf = guidance.measure(frames[0]).confidence
    for threshold, expected in ((conf - 0.01, "true"), (conf + 0.01, "false")):
        out = tmp_path / f"{expected}.csv"
        status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--quiet",
                           "--min-confidence", f"{threshold:.4f}"], capsys)
        assert status == 0, err
        assert read_rows(out)[0]["accepted"] == expected


def test_python_m_rowlib_in_a_subprocess(tmp_path, frames):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "out.csv"
    proc = subprocess.run([sys.executable, "-m", "rowlib", "measure", str(tmp_path / "a.png"), "--crop", "maize",
                           "--out", str(out)], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert "no --camera given: using the paper's camera" in proc.stderr
    assert "1 frames measured" in proc.stderr and "Traceback" not in proc.stderr
    assert len(read_rows(out)) == 1


def test_cli_loads_no_pandas_or_study():
    code = "import sys, rowlib.cli, rowlib.sources; print(' '.join(sorted(sys.modules)))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                            cwd=REPO).stdout.split()
    assert "rowlib.cli" in loaded
    assert not [m for m in loaded if m.startswith(("pandas", "rowlib.study", "rowlib.twin"))]


def test_video_rows_times_and_mp4_overlay(tmp_path, frames, tint, capsys):
    video = write_mp4(tmp_path / "clip.mp4", frames, fps=5.0)
    out, overlay = tmp_path / "clip.csv", tmp_path / "clip_overlay.mp4"
    status, err = run([video, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--overlay", overlay],
                      capsys)
    assert status == 0, err
    rows = read_rows(out)
    assert [r["frame"] for r in rows] == ["0", "1", "2"]
    assert [float(r["time_s"]) for r in rows] == pytest.approx([0.0, 0.2, 0.4])
    # mp4v is lossy: the offsets stay near the truth, not equal to the PNG's
    assert [float(r["offset_m"]) for r in rows] == pytest.approx(OFFSETS, abs=0.06)
    cap = cv2.VideoCapture(str(overlay))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 3 and (cap.get(cv2.CAP_PROP_FRAME_HEIGHT), cap.get(cv2.CAP_PROP_FRAME_WIDTH)) == (240, 320)
    cap.release()
    assert not list(tmp_path.glob(".*tmp*"))              # the temporary file was renamed


def test_png_overlays_are_named_after_source_and_frame(tmp_path, frames, tint, capsys):
    video = write_mp4(tmp_path / "clip.mp4", frames[:2])
    write_png(tmp_path / "still.png", frames[0])
    overlay = tmp_path / "over"
    status, err = run([video, tmp_path / "still.png", "--crop", "maize", "--out", tmp_path / "o.csv",
                       tint_arg(tint), "--quiet", "--overlay", overlay], capsys)
    assert status == 0, err
    names = ["clip_000000.png", "clip_000001.png", "still_000000.png"]
    assert sorted(p.name for p in overlay.iterdir()) == [".rowlib-overlays"] + names
    # the folder's manifest lists what rowlib wrote: the only files it may replace
    assert sorted(json.loads(line) for line in (overlay / ".rowlib-overlays").read_text().splitlines()) == names
    img = cv2.imread(str(overlay / "still_000000.png"))
    assert img.shape == (240, 320, 3)


def test_overlay_draws_the_rows_where_the_twin_has_them(twin, frames):
    # the drawn sowing lines (the camera's projection) against the twin's own projection of its rows
    cam, crop = Camera.paper(), Crop.maize()
    drawn = row_polylines(cam, crop, OFFSETS[0])
    truth = twin.row_lines(OFFSETS[0])
    assert len(drawn) >= 2
    for line in truth:
        v = line[len(line) // 2, 1]
        u_true = line[len(line) // 2, 0]
        u_drawn = [np.interp(v, d[::-1, 1], d[::-1, 0]) for d in drawn
                   if d[:, 1].min() <= v <= d[:, 1].max()]
        assert min(abs(u - u_true) for u in u_drawn) < 0.5


def _fake_camera(frames):
    class FakeCapture:
        def __init__(self, target):
            assert target == 0, target
            self.frames = list(frames)

        def isOpened(self):
            return True

        def grab(self):
            return bool(self.frames)

        def retrieve(self):
            return True, cv2.cvtColor(self.frames.pop(0), cv2.COLOR_RGB2BGR)

        def get(self, prop):
            return 0.0

        def release(self):
            pass

    return FakeCapture


def test_camera_index_with_max_frames(tmp_path, frames, tint, guidance, monkeypatch, capsys):
    monkeypatch.setattr(cv2, "VideoCapture", _fake_camera(frames))
    out = tmp_path / "live.csv"
    status, err = run(["0", "--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--max-frames", "2"], capsys)
    assert status == 0, err
    rows = read_rows(out)
    assert [(r["source"], r["frame"]) for r in rows] == [("camera:0", "0"), ("camera:0", "1")]
    assert all(float(r["time_s"]) >= 0 for r in rows)
    assert float(rows[1]["offset_m"]) == pytest.approx(guidance.measure(frames[1]).offset_m, abs=5e-5)
    # resuming a live camera numbers the new frames after the old ones
    monkeypatch.setattr(cv2, "VideoCapture", _fake_camera(frames))
    status, err = run(["0", "--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--max-frames", "1",
                       "--resume"], capsys)
    assert status == 0, err
    assert [r["frame"] for r in read_rows(out)] == ["0", "1", "2"]


def _image_msg(ts, rgb, encoding):
    Image = ts.types["sensor_msgs/msg/Image"]
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    data = rgb[..., ::-1] if encoding == "bgr8" else rgb
    h, w = rgb.shape[:2]
    n = 1 if encoding == "mono8" else 3
    data = data[..., 0] if n == 1 else data
    return Image(header=Header(stamp=Time(sec=0, nanosec=0), frame_id="cam"), height=h, width=w,
                 encoding=encoding, is_bigendian=0, step=w * n, data=np.ascontiguousarray(data).reshape(-1))


@pytest.fixture(scope="module")
def bag(tmp_path_factory, frames):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.LATEST)
    path = tmp_path_factory.mktemp("bags") / "field_bag"
    Comp = ts.types["sensor_msgs/msg/CompressedImage"]
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9) as writer:
        raw = writer.add_connection("/cam/image", "sensor_msgs/msg/Image", typestore=ts)
        mono = writer.add_connection("/cam/mono", "sensor_msgs/msg/Image", typestore=ts)
        comp = writer.add_connection("/cam/compressed", Comp.__msgtype__, typestore=ts)
        t0 = 10**18
        for i, (rgb, enc) in enumerate(zip(frames[:2], ("rgb8", "bgr8"))):
            t = t0 + i * 100_000_000                                  # 10 Hz
            writer.write(raw, t, ts.serialize_cdr(_image_msg(ts, rgb, enc), "sensor_msgs/msg/Image"))
            writer.write(mono, t, ts.serialize_cdr(_image_msg(ts, rgb, "mono8"), "sensor_msgs/msg/Image"))
            ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
            msg = Comp(header=Header(stamp=Time(sec=0, nanosec=0), frame_id="cam"), format="png",
                       data=buf.reshape(-1))
            writer.write(comp, t, ts.serialize_cdr(msg, Comp.__msgtype__))
    return path


@pytest.mark.parametrize("topic", ["/cam/image", "/cam/compressed"])
def test_ros2_bag_topics(tmp_path, bag, frames, tint, guidance, topic, capsys):
    out = tmp_path / "bag.csv"
    status, err = run([bag, "--topic", topic, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet"], capsys)
    assert status == 0, err
    rows = read_rows(out)
    assert [(r["source"], r["frame"]) for r in rows] == [(str(bag), "0"), (str(bag), "1")]
    assert [float(r["time_s"]) for r in rows] == pytest.approx([0.0, 0.1])
    # rgb8 and bgr8 (raw topic) and PNG (compressed) all reach the method as the same RGB frames
    for r, rgb in zip(rows, frames):
        assert float(r["offset_m"]) == pytest.approx(guidance.measure(rgb).offset_m, abs=5e-5)


def test_ros2_bag_refuses_grayscale_and_asks_for_a_topic(tmp_path, bag, tint, capsys):
    status, err = run([bag, "--topic", "/cam/mono", "--crop", "maize", "--out", tmp_path / "m.csv",
                       tint_arg(tint), "--quiet"], capsys)
    assert status == 2
    assert f"{bag} frame 0: grayscale: a single-channel image (encoding mono8)" in err
    assert not (tmp_path / "m.csv").exists()      # no frame measured: nothing written
    status, err = run([bag, "--crop", "maize", "--out", tmp_path / "n.csv", tint_arg(tint), "--quiet"], capsys)
    assert status == 2
    assert "3 image topics" in err and "'/cam/image'" in err and "--topic" in err
    status, err = run([bag, "--topic", "/nope", "--crop", "maize", "--out", tmp_path / "p.csv", "--quiet"], capsys)
    assert status == 2 and "no topic '/nope'" in err


def test_every_bad_input_is_named_and_the_rest_measured(tmp_path, frames, tint, monkeypatch, capsys):
    d = tmp_path / "mixed"
    d.mkdir()
    write_png(d / "good.png", frames[0])
    cv2.imwrite(str(d / "gray1.png"), frames[0][..., 1])                          # single channel
    write_png(d / "gray3.png", np.repeat(frames[0][..., 1:2], 3, axis=2))         # three equal channels
    write_png(d / "tiny.png", frames[0][:10, :12])
    write_png(d / "other_size.png", cv2.resize(frames[0], (300, 200)))
    (d / "broken.png").write_bytes(b"\x89PNG not really")
    (d / "empty.jpg").write_bytes(b"")
    (d / "folder.png").mkdir()                                                   # unreadable: a directory
    write_png(d / "locked.png", frames[0])
    (d / "notes.txt").write_text("not an image")
    real_read = Path.read_bytes

    def read_bytes(self):
        if self.name == "locked.png":  # root reads through chmod 000: simulate the refusal
            raise PermissionError(13, "Permission denied", str(self))
        return real_read(self)

    monkeypatch.setattr(Path, "read_bytes", read_bytes)
    out = tmp_path / "mixed.csv"
    status, err = run([d, tmp_path / "absent.png", str(tmp_path / "none_*.png"), "--crop", "maize", "--out", out,
                       tint_arg(tint), "--quiet"], capsys)
    assert status == 2
    expected = {
        "gray1.png": "grayscale: a single-channel image",
        "gray3.png": "grayscale: its three colour channels are equal",
        "tiny.png": "too small: 10x12 px (HxW), the minimum is 16x16",
        "other_size.png": "wrong size: the frame is 200x300 px (HxW), the camera's is 240x320: pass --resize",
        "broken.png": "undecodable: not an image OpenCV can read",
        "empty.jpg": "undecodable: empty file",
        "folder.png": "unreadable: is a directory",
        "locked.png": "unreadable: permission denied",
        "absent.png": "missing: no such file or directory",
        "none_*.png": "missing: no file matches this pattern",
    }
    lines = err.strip().splitlines()
    for name, reason in expected.items():
        assert any(name in line and reason in line for line in lines), (name, err)
    assert "size = [200, 300]" in err
    assert "Traceback" not in err
    assert [Path(r["source"]).name for r in read_rows(out)] == ["good.png"]
    # --resize measures the frame of another size too (the bad ones stay bad)
    status, err = run([d, "--crop", "maize", "--out", tmp_path / "resized.csv", tint_arg(tint), "--quiet",
                       "--resize"], capsys)
    assert status == 2
    assert sorted(Path(r["source"]).name for r in read_rows(tmp_path / "resized.csv")) == ["good.png",
                                                                                          "other_size.png"]


def test_video_that_cannot_be_opened(tmp_path, tint, capsys):
    (tmp_path / "bad.mp4").write_bytes(b"not a video at all" * 10)
    status, err = run([tmp_path / "bad.mp4", "--crop", "maize", "--out", tmp_path / "v.csv", tint_arg(tint)], capsys)
    assert status == 2 and "bad.mp4" in err and "undecodable" in err


def test_refuses_existing_outputs_then_resume_and_overwrite(tmp_path, frames, tint, monkeypatch, capsys):
    d = tmp_path / "in"
    d.mkdir()
    write_png(d / "a.png", frames[0])
    write_png(d / "b.png", frames[1])
    out = tmp_path / "out.csv"
    args = [d, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet"]
    assert run(args, capsys)[0] == 0
    before = out.read_bytes()
    status, err = run(args, capsys)
    assert status == 2
    assert str(out) in err and "--resume" in err and "--overwrite" in err
    assert out.read_bytes() == before
    # --resume measures only what the CSV lacks
    write_png(d / "c.png", frames[2])
    calls = []
    real = Guidance.measure
    monkeypatch.setattr(Guidance, "measure", lambda self, rgb: calls.append(1) or real(self, rgb))
    assert run(args + ["--resume"], capsys)[0] == 0
    assert len(calls) == 1
    assert out.read_bytes().startswith(before)
    assert [Path(r["source"]).name for r in read_rows(out)] == ["a.png", "b.png", "c.png"]
    # a partial last line (a killed run) is cut off and measured again
    out.write_bytes(out.read_bytes()[:-12])
    calls.clear()
    assert run(args + ["--resume"], capsys)[0] == 0
    assert len(calls) == 1 and [Path(r["source"]).name for r in read_rows(out)] == ["a.png", "b.png", "c.png"]
    # --overwrite measures everything again
    calls.clear()
    assert run(args + ["--overwrite"], capsys)[0] == 0
    assert len(calls) == 3 and len(read_rows(out)) == 3
    # an overlay folder that holds other files
    over = tmp_path / "over"
    over.mkdir()
    (over / "keep.txt").write_text("mine")
    status, err = run([d, "--crop", "maize", "--out", tmp_path / "new.csv", tint_arg(tint), "--quiet",
                       "--overlay", over], capsys)
    assert status == 2 and str(over) in err and "--resume" in err and "--overwrite" in err
    assert not (tmp_path / "new.csv").exists() and sorted(p.name for p in over.iterdir()) == ["keep.txt"]


def test_overwrite_replaces_only_rowlibs_own_csv(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    for name, text in (("keep.txt", "x\n"), ("keep.csv", "precious,data\n")):
        out = tmp_path / name
        out.write_text(text)
        status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--overwrite"],
                          capsys)
        assert status == 2 and "not a rowlib measure CSV" in err and str(out) in err
        assert out.read_text() == text
    # a foreign file where the run's .partial goes is not replaced either
    out = tmp_path / "mine.csv"
    assert run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--quiet"], capsys)[0] == 0
    (tmp_path / "mine.csv.partial").write_text("notes\n")
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--overwrite"], capsys)
    assert status == 2 and "mine.csv.partial" in err and (tmp_path / "mine.csv.partial").read_text() == "notes\n"


def test_overlay_named_as_the_csv_is_refused_before_anything_is_written(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "o.csv"
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--overlay", out],
                      capsys)
    assert status == 2 and "is the --out file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]
    # ... and so are the settings files rowlib writes beside it (an overlay folder of that name broke the run)
    for name in ("o.csv.settings.json", "o.csv.partial.settings.json"):
        status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--overlay",
                           tmp_path / name], capsys)
        assert status == 2 and "one rowlib writes beside it" in err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]


def _four_frames(tmp_path, frames) -> Path:
    """A folder of four twin frames, f0.png to f3.png."""
    d = tmp_path / "in"
    d.mkdir()
    for i in range(4):
        write_png(d / f"f{i}.png", frames[i % 3])
    return d


def _interrupt_the_third_frame(monkeypatch) -> list:
    """Ctrl-C on the third frame Guidance measures; returns the list of calls (clear it to count again)."""
    real, calls = Guidance.measure, []

    def measure(self, rgb):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, rgb)

    monkeypatch.setattr(Guidance, "measure", measure)
    return calls


def test_a_stopped_run_leaves_the_earlier_overlays_and_resume_completes_the_new_ones(tmp_path, frames, tint,
                                                                                     monkeypatch, capsys):
    # the PNGs of a run that has not ended wait in the folder's .rowlib-partial/, as its rows in OUT.partial
    d = _four_frames(tmp_path, frames)
    over, out = tmp_path / "over", tmp_path / "o.csv"
    common = ["--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--overlay", over]
    assert run([d, *common], capsys)[0] == 0
    earlier = {p.name: p.read_bytes() for p in over.glob("*.png")}
    assert len(earlier) == 4
    real, calls = Guidance.measure, _interrupt_the_third_frame(monkeypatch)
    assert run([d, *common, "--method", "single", "--overwrite"], capsys)[0] == 130
    assert {p.name: p.read_bytes() for p in over.glob("*.png")} == earlier       # the kept CSV's overlays
    assert len(list((over / ".rowlib-partial").glob("*.png"))) == 2
    assert run([d, *common, "--method", "single", "--resume"], capsys)[0] == 0
    monkeypatch.setattr(Guidance, "measure", real)
    assert run([d, "--crop", "maize", "--out", tmp_path / "ref.csv", tint_arg(tint), "--quiet", "--overlay",
                tmp_path / "ref", "--method", "single"], capsys)[0] == 0
    resumed = {p.name: p.read_bytes() for p in over.glob("*.png")}
    assert resumed == {p.name: p.read_bytes() for p in (tmp_path / "ref").glob("*.png")} and resumed != earlier
    assert not (over / ".rowlib-partial").exists()
    # with --out - the rows are out as they are measured, and so are their overlays: none staged
    _interrupt_the_third_frame(monkeypatch)
    assert run([d, "--crop", "maize", "--out", "-", tint_arg(tint), "--quiet", "--overlay", tmp_path / "live"],
               capsys)[0] == 130
    assert len(list((tmp_path / "live").glob("*.png"))) == 2 and not (tmp_path / "live" / ".rowlib-partial").exists()


def test_a_stopped_runs_work_survives_a_run_that_measures_nothing_and_is_resumed_only_with_its_overlays(
        tmp_path, frames, tint, monkeypatch, capsys):
    d = _four_frames(tmp_path, frames)
    over, out = tmp_path / "over", tmp_path / "o.csv"
    common = ["--crop", "maize", "--out", out, tint_arg(tint), "--quiet"]
    calls = _interrupt_the_third_frame(monkeypatch)
    assert run([d, *common, "--overlay", over], capsys)[0] == 130
    partial, staged = tmp_path / "o.csv.partial", over / ".rowlib-partial"
    kept = partial.read_bytes(), sorted(p.name for p in staged.iterdir())
    assert len(kept[1]) == 2
    # a mistyped input with --overwrite deleted the stopped run's rows and overlays
    status, err = run([tmp_path / "nope.png", *common[:-1], "--overlay", over, "--overwrite"], capsys)
    assert status == 2 and f"{partial} holds the 2 frames measured so far" in err
    assert (partial.read_bytes(), sorted(p.name for p in staged.iterdir())) == kept
    # ... and created the overlay folder it was given
    assert run([tmp_path / "nope.png", *common, "--overlay", tmp_path / "a" / "b"], capsys)[0] == 2
    assert not (tmp_path / "a").exists()
    # going on with the stopped run's rows needs its overlay folder, where their overlays wait
    status, err = run([d, *common, "--overlay", tmp_path / "elsewhere", "--resume"], capsys)
    assert status == 2 and "other settings (overlay: " in err and partial.read_bytes() == kept[0]
    calls.clear()
    assert run([d, *common, "--overlay", over, "--resume"], capsys)[0] == 0
    assert len(calls) == 2 and len(list(over.glob("*.png"))) == 4 and not staged.exists()
    monkeypatch.undo()      # no more Ctrl-C
    # a run that ended: the next may put its overlays elsewhere
    write_png(d / "f4.png", frames[0][::-1].copy())
    assert run([d, *common, "--overlay", tmp_path / "elsewhere", "--resume"], capsys)[0] == 0
    assert len(read_rows(out)) == 5 and len(list((tmp_path / "elsewhere").glob("*.png"))) == 1


def test_resume_ends_a_stopped_run_whose_other_input_is_unreadable(tmp_path, frames, tint, monkeypatch, capsys):
    # every readable frame measured before the stop: --resume measured none, and refused to end the run
    d = _four_frames(tmp_path, frames)
    (d / "zbad.png").write_bytes(b"not an image")
    over, out = tmp_path / "over", tmp_path / "o.csv"
    common = ["--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--overlay", over]
    real_commit = __import__("rowlib.cli", fromlist=["_CsvOut"])._CsvOut.commit

    def stop_instead(self):
        raise KeyboardInterrupt

    monkeypatch.setattr("rowlib.cli._CsvOut.commit", stop_instead)   # Ctrl-C once every frame is measured
    assert run([d, *common], capsys)[0] == 130
    monkeypatch.setattr("rowlib.cli._CsvOut.commit", real_commit)
    assert not out.exists() and (tmp_path / "o.csv.partial").exists()
    status, err = run([d, *common, "--resume"], capsys)
    assert status == 2 and "zbad.png" in err and len(read_rows(out)) == 4
    assert len(list(over.glob("*.png"))) == 4 and not (over / ".rowlib-partial").exists()


def test_resume_knows_the_overlay_folder_by_its_place_not_its_spelling(tmp_path, frames, tint, monkeypatch, capsys):
    d = _four_frames(tmp_path, frames)
    _interrupt_the_third_frame(monkeypatch)
    monkeypatch.chdir(tmp_path)
    common = ["--crop", "maize", "--out", tmp_path / "o.csv", tint_arg(tint), "--quiet"]
    assert run([d, *common, "--overlay", "over"], capsys)[0] == 130
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")             # "over" from here is another folder
    status, err = run([d, *common, "--overlay", "over", "--resume"], capsys)
    assert status == 2 and "other settings (overlay: " in err
    monkeypatch.undo()
    assert run([d, *common, "--overlay", tmp_path / "over", "--resume"], capsys)[0] == 0    # the same, spelt out
    assert len(list((tmp_path / "over").glob("*.png"))) == 4


def test_a_stop_while_the_outputs_move_into_place_waits_for_them(tmp_path, frames, tint, monkeypatch, capsys):
    # a Ctrl-C among the renames left a CSV of the new run beside overlays half old, half new
    import signal

    import rowlib.cli as cli

    d = _four_frames(tmp_path, frames)
    over, out = tmp_path / "over", tmp_path / "o.csv"
    common = ["--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--overlay", over]
    assert run([d, *common], capsys)[0] == 0
    real_commit = cli._CsvOut.commit

    def commit(self):      # Ctrl-C after the CSV is in place, before the overlays are
        real_commit(self)
        signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(cli._CsvOut, "commit", commit)
    status, err = run([d, "--crop", "maize", "--out", out, tint_arg(tint), "--overlay", over, "--method", "single",
                       "--overwrite"], capsys)
    monkeypatch.setattr(cli._CsvOut, "commit", real_commit)
    assert status == 0 and "stopped as the run ended" in err
    assert run([d, "--crop", "maize", "--out", tmp_path / "ref.csv", tint_arg(tint), "--quiet", "--overlay",
                tmp_path / "ref", "--method", "single"], capsys)[0] == 0
    assert {p.name: p.read_bytes() for p in over.glob("*.png")} == {
        p.name: p.read_bytes() for p in (tmp_path / "ref").glob("*.png")}
    assert out.read_bytes() == (tmp_path / "ref.csv").read_bytes().replace(b"ref.csv", b"o.csv")


def test_inputs_that_give_no_frame_leave_the_earlier_csv_and_create_nothing(tmp_path, frames, tint, capsys):
    # a typo in the input path replaced a good CSV with a header-only one
    write_png(tmp_path / "a.png", frames[0])
    good = tmp_path / "good.csv"
    assert run([tmp_path / "a.png", "--crop", "maize", "--out", good, tint_arg(tint), "--quiet"], capsys)[0] == 0
    before = good.read_bytes()
    (tmp_path / "text.png").write_text("not an image")
    for missing in (tmp_path / "nope.png", tmp_path / "text.png"):
        status, err = run([missing, "--crop", "maize", "--out", good, tint_arg(tint), "--overwrite"], capsys)
        assert status == 2 and "no frame could be measured" in err and f"{good} is as it was" in err
        assert good.read_bytes() == before
        status, err = run([missing, "--crop", "maize", "--out", tmp_path / "new.csv", tint_arg(tint)], capsys)
        assert status == 2 and not any(p.name.startswith("new.csv") for p in tmp_path.iterdir())


def test_lines_beyond_the_frame_name_the_option(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", tmp_path / "o.csv", "--lines", "100000"],
                      capsys)
    assert status == 2 and "--lines 100000: the camera's frames have 240 image rows" in err


def test_a_full_disk_is_named_not_an_internal_error(tmp_path, frames, tint, monkeypatch, capsys):
    import errno

    write_png(tmp_path / "a.png", frames[0])

    class Full(io.StringIO):
        def write(self, text):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sys, "stdout", Full())
    status = main(["measure", str(tmp_path / "a.png"), "--crop", "maize", "--out", "-", tint_arg(tint)])
    err = capsys.readouterr().err
    assert status == 1 and "No space left on device: standard output" in err and "internal error" not in err


def test_a_methods_warning_is_a_note_and_quiet_silences_it(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    # maize from the paper's camera: "auto" cannot search its whole range of sizes and warns once
    args = [tmp_path / "a.png", "--crop", "maize", "--plant-size", "auto", tint_arg(tint)]
    status, err = run([*args, "--out", tmp_path / "o.csv"], capsys)
    assert status == 0 and "rowlib measure: note: plant_size='auto'" in err and "UserWarning" not in err
    status, err = run([*args, "--out", tmp_path / "q.csv", "--quiet"], capsys)
    assert status == 0 and err == ""


def test_resume_goes_on_only_with_the_settings_the_rows_were_measured_with(tmp_path, frames, tint, capsys):
    d = tmp_path / "in"
    d.mkdir()
    for i in range(3):
        write_png(d / f"f{i}.png", frames[i])
    out = tmp_path / "run.csv"
    common = ["--out", out, tint_arg(tint), "--quiet"]
    assert run([d, "--crop", "maize", "--max-frames", "2", *common], capsys)[0] == 0
    settings = json.loads((tmp_path / "run.csv.settings.json").read_text())
    assert settings["crop"]["row_spacing_m"] == 0.75 and settings["method"] == "pattern" and settings["lines"] == 20
    before = out.read_bytes()
    status, err = run([d, "--crop", "soybean", *common, "--resume"], capsys)
    assert status == 2 and "other settings (crop: " in err and "--overwrite" in err and out.read_bytes() == before
    status, err = run([d, "--crop", "maize", "--min-confidence", "0.5", *common, "--resume"], capsys)
    assert status == 2 and "min_confidence: " in err and out.read_bytes() == before
    assert run([d, "--crop", "maize", *common, "--resume"], capsys)[0] == 0
    assert len(read_rows(out)) == 3
    # a CSV without its settings (an earlier rowlib, or a file made by hand) cannot be checked: refused
    (tmp_path / "run.csv.settings.json").unlink()
    write_png(d / "f3.png", frames[0][::-1].copy())   # one frame more
    before = out.read_bytes()
    status, err = run([d, "--crop", "maize", "--out", out, tint_arg(tint), "--resume"], capsys)
    assert status == 2 and "are not recorded" in err and out.read_bytes() == before
    # a file in the settings' place that rowlib did not write is refused, and left as it is
    (tmp_path / "run.csv.settings.json").write_text("my notes\n")
    status, err = run([d, "--crop", "maize", *common, "--overwrite"], capsys)
    assert status == 2 and "not a rowlib measure settings file" in err
    assert (tmp_path / "run.csv.settings.json").read_text() == "my notes\n"


def test_resume_refuses_a_foreign_csv(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "other.csv"
    out.write_text("x,y\n1,2\n")
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--resume"], capsys)
    assert status == 2 and "not a rowlib measure CSV" in err
    assert out.read_text() == "x,y\n1,2\n"


def test_interrupt_leaves_whole_rows_and_status_130(tmp_path, frames, tint, monkeypatch, capsys):
    d = _four_frames(tmp_path, frames)
    calls = _interrupt_the_third_frame(monkeypatch)
    out = tmp_path / "out.csv"
    status, err = run([d, "--crop", "maize", "--out", out, tint_arg(tint)], capsys)
    assert status == 130
    assert "Traceback" not in err
    partial = tmp_path / "out.csv.partial"
    assert [line for line in err.splitlines() if "interrupted" in line] == [
        f"rowlib measure: interrupted: {out} is not written; {partial} holds the 2 frames measured so far, as "
        f"whole rows (run again with --resume to go on)"]
    assert not out.exists()
    text = partial.read_text()
    assert text.endswith("\n")
    rows = list(csv.reader(text.splitlines()))
    assert len(rows) == 3 and all(len(r) == len(HEADER) for r in rows)
    # --resume goes on with the partial file and renames it when the run ends
    calls.clear()
    assert run([d, "--crop", "maize", "--out", out, tint_arg(tint), "--resume", "--quiet"], capsys)[0] == 0
    assert len(calls) == 2 and not partial.exists()
    assert [Path(r["source"]).name for r in read_rows(out)] == ["f0.png", "f1.png", "f2.png", "f3.png"]


def test_a_ctrl_c_inside_a_compiled_kernel_is_an_interrupt_not_an_internal_error(tmp_path, frames, tint,
                                                                                 monkeypatch, capsys):
    # numba hands a Ctrl-C back as "SystemError: ... returned a result with an exception set", its cause the
    # KeyboardInterrupt: it was reported as an internal error, exit 1
    write_png(tmp_path / "a.png", frames[0])

    def measure(self, rgb):
        raise SystemError("CPUDispatcher(<function window_measure>) returned a result with an exception set") \
            from KeyboardInterrupt()

    monkeypatch.setattr(Guidance, "measure", measure)
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", tmp_path / "o.csv", tint_arg(tint)], capsys)
    assert status == 130 and "rowlib measure: interrupted" in err and "internal error" not in err


def test_internal_error_names_the_frame_traceback_only_with_debug(tmp_path, frames, tint, monkeypatch, capsys):
    write_png(tmp_path / "a.png", frames[0])

    def boom(self, rgb):
        raise RuntimeError("boom")

    monkeypatch.setattr(Guidance, "measure", boom)
    args = [tmp_path / "a.png", "--crop", "maize", "--out", tmp_path / "o.csv", tint_arg(tint), "--overwrite"]
    status, err = run(args, capsys)
    assert status == 1
    assert f"internal error on {tmp_path / 'a.png'} frame 0: RuntimeError: boom" in err
    assert "Traceback" not in err and "--debug" in err
    status, err = run(args + ["--debug"], capsys)
    assert status == 1 and "Traceback" in err


def _camera_files(tmp_path):
    cam = Camera.paper()
    toml = tmp_path / "cam.toml"
    toml.write_text("height_m = 1.1\ntilt_deg = 45.0\nfov_deg = [45.0, 60.0]\nsize = [240, 320]\n"
                    "dist = [-0.25, 0.05, 0.0, 0.0, 0.0]\n")
    js = tmp_path / "cam.json"
    js.write_text(json.dumps({"K": cam.K.tolist(), "dist": list(cam.dist), "image_size": [320, 240],
                              "height_m": 1.1, "tilt_deg": 45.0}))
    return toml, js


def test_camera_files_toml_and_opencv_json_give_the_paper_camera(tmp_path, frames, tint, guidance, capsys):
    from rowlib.cli import load_camera

    toml, js = _camera_files(tmp_path)
    for path in (toml, js):
        cam = load_camera(path)
        assert cam.size == (240, 320) and cam.dist == Camera.paper().dist
        assert (cam.fx, cam.fy, cam.cx, cam.cy) == pytest.approx((Camera.paper().fx, Camera.paper().fy,
                                                                   159.5, 119.5))
    write_png(tmp_path / "a.png", frames[0])
    status, err = run([tmp_path / "a.png", "--camera", toml, "--crop", "maize", "--out", tmp_path / "o.csv",
                       tint_arg(tint)], capsys)
    assert status == 0 and "no --camera given" not in err
    assert float(read_rows(tmp_path / "o.csv")[0]["offset_m"]) == pytest.approx(
        guidance.measure(frames[0]).offset_m, abs=5e-5)


@pytest.mark.parametrize("text, message", [
    ("height_m = 1.1\ntilt_deg = 45\nfov_deg = [45, 60]\nsize = [240, 320]\nfocal = 3\n", "unknown key 'focal'"),
    ("height_m = 1.1\ntilt_deg = 45\nsize = [240, 320]\n", "missing key 'fov_deg'"),
    ("height_m = 1.1\ntilt_deg = 45\nfov_deg = [45, 175]\nsize = [240, 320]\n", "must be in [5, 170]"),
    ("height_m = 1.1\ntilt_deg = 45\nfov_deg = [45, 60]\nsize = [240, 320]\ndist = [-0.5, 0.1, 0, 0, 0]\n",
     "folds the image back"),
    ("height_m = 1.1\ntilt_deg = 45\nfov_deg = [45, 60]\nsize = [8, 8]\n", "below the minimum 16x16"),
    ("K = [[277, 0, 250], [0, 290, 119.5], [0, 0, 1]]\nimage_size = [240, 320]\nheight_m = 1.1\ntilt_deg = 45\n",
     "lies outside the image"),
    ("K = [[277, 0, 159.5], [0, 290, 119.5], [0, 0, 1]]\nimage_size = [320, 240]\nheight_m = 1.1\ntilt_deg = 45\n"
     "size = [240, 320]\n", "unknown key 'size'"),
    ("height_m = = 1\n", "not valid TOML"),
    ("height_m = 1.1\ntilt_deg = 45\nfov_deg = 0.01\nsize = [240, 320]\n",
     "fov_deg must be a list [vertical, horizontal] degrees, got fov_deg=0.01"),
    ("height_m = 1.1\ntilt_deg = 45\nfov_deg = [45, 60]\nsize = [240, 320]\ndist = 0.0\n", "dist must be a list"),
    ("height_m = 1.1\ntilt_deg = 45\nfov_deg = [0.01, 0.01]\nsize = [240, 320]\n", "must be in [5, 170]"),
])
def test_bad_camera_files_are_refused_by_name(tmp_path, text, message, capsys):
    path = tmp_path / "cam.toml"
    path.write_text(text)
    status, err = run([tmp_path, "--camera", path, "--crop", "maize", "--out", tmp_path / "o.csv"], capsys)
    assert status == 2
    assert f"camera file {path}" in err and message in err and "Traceback" not in err
    assert not (tmp_path / "o.csv").exists()


def test_swapped_image_size_gets_a_note(tmp_path, capsys):
    from rowlib.cli import load_camera

    path = tmp_path / "cam.toml"
    path.write_text("K = [[277, 0, 159.5], [0, 290, 119.5], [0, 0, 1]]\nimage_size = [240, 320]\n"
                    "height_m = 1.1\ntilt_deg = 45\n")
    notes = []
    assert load_camera(path, notes=notes).size == (320, 240)
    assert len(notes) == 1 and "image_size is [W, H]" in notes[0]
    path.write_text("K = [[277, 0, 159.5], [0, 290, 119.5], [0, 0, 1]]\nimage_size = [320, 240]\n"
                    "height_m = 1.1\ntilt_deg = 45\n")
    load_camera(path, notes=notes)
    assert len(notes) == 1


def test_crop_file_and_plant_size(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    crop_file = tmp_path / "mine.json"
    crop_file.write_text(json.dumps({"row_spacing_m": 0.75, "plant_spacing_m": 0.2, "plant_height_m": 0.5,
                                     "plant_width_m": 0.3}))
    out = tmp_path / "o.csv"
    status, err = run([tmp_path / "a.png", "--crop", crop_file, "--out", out, tint_arg(tint), "--quiet"], capsys)
    assert status == 0, err
    narrow = Crop("mine", 0.75, 0.2, 0.5, 0.3)
    expected = Guidance(Camera.paper(), narrow, lines=20, target_ab=tint).measure(frames[0])
    assert float(read_rows(out)[0]["offset_m"]) == pytest.approx(expected.offset_m, abs=5e-5)
    # --plant-size on the maize preset gives the same plants as that file
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--plant-size", "0.5x0.3", "--out", out,
                       "--overwrite", tint_arg(tint), "--quiet"], capsys)
    assert status == 0, err
    assert float(read_rows(out)[0]["offset_m"]) == pytest.approx(expected.offset_m, abs=5e-5)
    assert dataclasses.replace(Crop.maize(), plant_width_m=0.3) == dataclasses.replace(narrow, name="maize")
    crop_file.write_text(json.dumps({"row_spacing_m": 0.75, "plant_spacing_m": 0.2, "plant_height_m": 0.5,
                                     "plant_width_m": 0.3, "colour": "green"}))
    status, err = run([tmp_path / "a.png", "--crop", crop_file, "--out", tmp_path / "p.csv"], capsys)
    assert status == 2 and "unknown key 'colour'" in err


def test_plant_size_auto_measures_as_guidance_with_automatic_templates(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "o.csv"
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--plant-size", "auto", "--out", out, tint_arg(tint),
                       "--quiet"], capsys)
    assert status == 0, err
    expected = Guidance(Camera.paper(), Crop.maize(), lines=20, target_ab=tint, plant_size="auto").measure(frames[0])
    assert float(read_rows(out)[0]["offset_m"]) == pytest.approx(expected.offset_m, abs=5e-5)


@pytest.mark.parametrize("args, message", [
    (["--method", "single", "--plant-size", "auto"], "--plant-size auto is for the pattern method"),
    (["--lines", "0"], "--lines"),
    (["--tint", "green"], "--tint"),
    (["--plant-size", "big"], "--plant-size"),
    (["--min-confidence", "1.5"], "--min-confidence"),
    (["--method", "single", "--lines", "10"], "--lines is for the pattern method"),
    (["--plant-size", "0.5x0.9"], "plant_width_m must be smaller than row_spacing_m"),
    (["--resume", "--overwrite"], "not allowed with argument"),
    (["--tint", "1000,1000"], "lie within [-128, 128]"),
    (["--overlay", "ov.avi"], "as .mp4 only"),
])
def test_bad_arguments_exit_2(tmp_path, frames, args, message, capsys):
    write_png(tmp_path / "a.png", frames[0])
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", tmp_path / "o.csv", *args], capsys)
    assert status == 2 and message in err and "Traceback" not in err


@pytest.mark.parametrize("method", ["single", "multiband"])
def test_histogram_methods_run_with_their_default_threshold(tmp_path, frames, tint, method, capsys):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "o.csv"
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--method", method, "--out", out, tint_arg(tint)],
                      capsys)
    assert status == 0, err
    m = Guidance(Camera.paper(), Crop.maize(), method=method, target_ab=tint).measure(frames[0])
    row = read_rows(out)[0]
    assert float(row["offset_m"]) == pytest.approx(m.offset_m, abs=5e-5)
    assert f"confidence >= {DEFAULT_MIN_CONFIDENCE[method]:g}" in err


def test_default_thresholds_follow_the_study_table():
    # results/tables/confidence_thresholds.csv, read with the csv module (the CLI itself does not read it)
    with open(REPO / "results" / "tables" / "confidence_thresholds.csv", newline="") as f:
        table = {(r["algorithm"], r["variant"]): float(r["threshold"]) for r in csv.DictReader(f)}
    assert DEFAULT_MIN_CONFIDENCE["multiband"] == pytest.approx(table["Hists", "With Dist."], abs=0.005)
    assert DEFAULT_MIN_CONFIDENCE["single"] == pytest.approx(table["Hist", "With Dist."], abs=0.005)
    assert DEFAULT_MIN_CONFIDENCE["pattern"] == pytest.approx(table["Pattern", "20 Lines"], abs=0.005)
    assert FEW_LINES_MIN_CONFIDENCE == pytest.approx(table["Pattern", "10 Lines"], abs=0.005)
    assert ALL_LINES_MIN_CONFIDENCE == pytest.approx(table["Pattern", "All Lines"], abs=0.005)


def test_help_lists_the_options(capsys):
    assert main(["measure", "--help"]) == 0
    text = capsys.readouterr().out
    for option in ("--camera", "--crop", "--method", "--lines", "--plant-size", "--min-confidence", "--tint",
                   "--resize", "--overlay", "--topic", "--max-frames", "--resume", "--overwrite", "--quiet",
                   "--debug", "exit status"):
        assert option in text
    assert "auto" in text.split("--plant-size")[1].split("\n  --")[0]


# ---------------------------------------------------------------- temporal filters (section 3.6)
def test_without_a_filter_the_controller_follows_accepted_frames_and_holds_through_the_others(
        tmp_path, frames, tint, capsys):
    soil = np.zeros_like(frames[0]) + np.array([120, 90, 70], np.uint8)   # bare soil: no pattern, confidence 0
    video = write_mp4(tmp_path / "drive.mp4", [frames[0], soil, frames[1]], fps=5.0)
    out = tmp_path / "out.csv"
    status, err = run([video, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--min-confidence", "0.1"],
                      capsys)
    assert status == 0, err
    rows = read_rows(out)
    assert [r["holding"] for r in rows] == ["false", "true", "false"]
    assert rows[0]["filtered_offset_m"] == rows[0]["offset_m"]
    assert rows[1]["filtered_offset_m"] == rows[0]["offset_m"]          # held through the rejected frame
    assert rows[2]["filtered_offset_m"] == rows[2]["offset_m"]


def test_kalman_filter_and_mask_averaging_are_options_of_the_command_line(tmp_path, frames, tint, capsys):
    video = write_mp4(tmp_path / "drive.mp4", frames, fps=5.0)
    out = tmp_path / "out.csv"
    status, err = run([video, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--min-confidence", "0.1",
                       "--offset-filter", "kalman", "--mask-frames", "2"], capsys)
    assert status == 0, err
    rows = read_rows(out)
    assert rows[0]["filtered_offset_m"] == rows[0]["offset_m"]          # the filter starts at the first frame
    # afterwards it smooths: the filtered value lies between the previous one and the new measurement
    prev, new, filt = (float(rows[0]["filtered_offset_m"]), float(rows[1]["offset_m"]),
                       float(rows[1]["filtered_offset_m"]))
    assert min(prev, new) - 1e-4 <= filt <= max(prev, new) + 1e-4 and filt != pytest.approx(new, abs=1e-4)
    for bad in (["--mask-frames", "0"], ["--offset-filter", "median"], ["--fps", "0"]):
        status, err = run([video, "--crop", "maize", "--out", tmp_path / "x.csv", *bad], capsys)
        assert status == 2 and bad[0] in err


def test_lines_all_analyses_every_row_with_its_own_threshold(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "o.csv"
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--lines", "all", "--out", out, tint_arg(tint)], capsys)
    assert status == 0, err
    every_row = Guidance(Camera.paper(), Crop.maize(), lines=None, target_ab=tint).measure(frames[0])
    twenty = Guidance(Camera.paper(), Crop.maize(), lines=20, target_ab=tint).measure(frames[0])
    row = read_rows(out)[0]
    assert float(row["offset_m"]) == pytest.approx(every_row.offset_m, abs=5e-5)
    assert float(row["confidence"]) == pytest.approx(every_row.confidence, abs=5e-5)
    assert every_row.confidence != twenty.confidence                  # not the default 20 lines
    assert f"confidence >= {ALL_LINES_MIN_CONFIDENCE:g}" in err


def test_ten_lines_use_their_own_threshold(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--lines", "10", "--out", tmp_path / "o.csv",
                       tint_arg(tint)], capsys)
    assert status == 0, err
    assert f"confidence >= {FEW_LINES_MIN_CONFIDENCE:g}" in err
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--lines", "12", "--out", tmp_path / "p.csv",
                       tint_arg(tint)], capsys)
    assert status == 0, err
    assert f"confidence >= {DEFAULT_MIN_CONFIDENCE['pattern']:g}" in err


# ---------------------------------------------------------------- nothing lost (issue 29)
def _stop_on(n, what):
    """A Guidance.measure that stops the run on its n-th call (1-based) with ``what``."""
    real, calls = Guidance.measure, []

    def measure(self, rgb):
        calls.append(1)
        if len(calls) == n:
            what()
        return real(self, rgb)
    return measure


def _raise(exc):
    def go():
        raise exc
    return go


@pytest.mark.parametrize("stop, status", [
    (_raise(KeyboardInterrupt), 130),                              # Ctrl-C on the third frame
    (lambda: os.kill(os.getpid(), signal.SIGTERM), 143),           # SIGTERM on the third frame
    (_raise(RuntimeError("boom")), 1),                             # an internal error on the first frame
])
def test_a_run_that_stops_leaves_the_previous_output_as_it_was(tmp_path, frames, tint, monkeypatch, capsys,
                                                               stop, status):
    d = _four_frames(tmp_path, frames)
    out = tmp_path / "out.csv"
    args = [d, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet"]
    assert run(args, capsys)[0] == 0
    before = out.read_bytes()
    first_frame = status == 1
    monkeypatch.setattr(Guidance, "measure", _stop_on(1 if first_frame else 3, stop))
    got, err = run(args + ["--overwrite"], capsys)
    assert got == status and "Traceback" not in err
    assert out.read_bytes() == before
    partial = tmp_path / "out.csv.partial"
    if first_frame:                          # nothing measured: no partial file either
        assert not partial.exists() and f"{out} is as it was; no frame was measured" in err
    else:
        assert f"{out} is as it was; {partial} holds the 2 frames measured so far" in err
        assert [Path(r["source"]).name for r in read_rows(partial)] == ["f0.png", "f1.png"]
    # each CSV with the settings of its rows beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["in", "out.csv", "out.csv.settings.json"]
        + ([] if first_frame else ["out.csv.partial", "out.csv.partial.settings.json"]))


def test_a_replaced_output_keeps_its_permissions(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "out.csv"
    out.write_text(",".join(HEADER) + "\n")      # an earlier run's CSV, without rows
    out.chmod(0o640)
    assert run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--overwrite"],
               capsys)[0] == 0
    assert len(read_rows(out)) == 1 and stat.S_IMODE(out.stat().st_mode) == 0o640


def test_a_partial_file_is_refused_without_resume_or_overwrite(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "out.csv"
    partial = tmp_path / "out.csv.partial"
    partial.write_text(",".join(HEADER) + "\n")
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint)], capsys)
    assert status == 2 and str(partial) in err and "--resume" in err and not out.exists()


PNG_BYTES = cv2.imencode(".png", np.zeros((4, 4, 3), np.uint8))[1].tobytes()


@pytest.mark.parametrize("content", [
    b"x,y\n1,2\n",                                                  # another CSV
    b"my notes, not a table",                                       # plain text without a newline
    PNG_BYTES,                                                      # an image
    (",".join(HEADER) + "\na.png,zero,,0.1,0.5,true,0.1,false\n").encode(),   # rowlib's header, a foreign row
], ids=["other-header", "text-without-newline", "png", "foreign-row"])
def test_resume_refuses_a_file_that_is_not_rowlib_csv_and_leaves_it_untouched(tmp_path, frames, tint, capsys,
                                                                               content):
    write_png(tmp_path / "a.png", frames[0])
    out = tmp_path / "other.csv"
    out.write_bytes(content)
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--resume"], capsys)
    assert status == 2 and str(out) in err and "left as it is" in err and "Traceback" not in err
    assert out.read_bytes() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "other.csv"]


def test_resume_of_a_cut_row_leaves_the_file_untouched_until_the_run_ends(tmp_path, frames, tint, monkeypatch,
                                                                           capsys):
    d = tmp_path / "in"
    d.mkdir()
    write_png(d / "a.png", frames[0])
    write_png(d / "b.png", frames[1])
    out = tmp_path / "out.csv"
    args = [d, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet"]
    assert run(args, capsys)[0] == 0
    cut = out.read_bytes()[:-12]                     # a killed run: its last row is cut
    out.write_bytes(cut)
    monkeypatch.setattr(Guidance, "measure", _stop_on(1, _raise(KeyboardInterrupt)))
    assert run(args + ["--resume"], capsys)[0] == 130
    assert out.read_bytes() == cut                   # not even the cut row was taken away
    monkeypatch.undo()
    assert run(args + ["--resume"], capsys)[0] == 0
    assert [Path(r["source"]).name for r in read_rows(out)] == ["a.png", "b.png"]


def test_overlays_never_replace_a_file_rowlib_did_not_write(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    over = tmp_path / "over"
    over.mkdir()
    (over / "a_000000.png").write_bytes(b"the user's own picture")
    for mode in ("--overwrite", "--resume"):
        status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", tmp_path / "o.csv", tint_arg(tint),
                           "--quiet", "--overlay", over, mode], capsys)
        assert status == 2 and "a_000000.png" in err and "did not write" in err
        assert (over / "a_000000.png").read_bytes() == b"the user's own picture"
        assert not (tmp_path / "o.csv").exists()
    # rowlib's own overlays (listed in the folder's manifest) are replaced with --overwrite
    (over / "a_000000.png").unlink()
    args = [tmp_path / "a.png", "--crop", "maize", "--out", tmp_path / "o.csv", tint_arg(tint), "--quiet",
            "--overlay", over]
    assert run(args, capsys)[0] == 0
    assert run(args + ["--overwrite"], capsys)[0] == 0
    # an MP4 that rowlib did not write is not replaced either
    (tmp_path / "video.mp4").write_bytes(b"someone's film")
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", tmp_path / "p.csv", tint_arg(tint),
                       "--overlay", tmp_path / "video.mp4", "--overwrite"], capsys)
    assert status == 2 and "not written by rowlib" in err
    assert (tmp_path / "video.mp4").read_bytes() == b"someone's film"


def test_an_output_that_is_an_input_is_refused_before_anything_is_read(tmp_path, frames, tint, monkeypatch,
                                                                        capsys):
    d = tmp_path / "in"
    d.mkdir()
    write_png(d / "a.png", frames[0])
    video = write_mp4(tmp_path / "clip.mp4", frames[:2])
    before = {p: p.read_bytes() for p in (d / "a.png", video)}
    monkeypatch.setattr(Guidance, "measure", _stop_on(1, _raise(AssertionError("a frame was measured"))))
    cases = [([d, "--out", d / "a.png"], "--out"),
             ([video, "--out", tmp_path / "o.csv", "--overlay", video], "--overlay"),
             ([d, "--out", tmp_path / "o.csv", "--overlay", d], "--overlay"),
             ([str(d / "*.png"), "--out", tmp_path / "o.csv", "--overlay", d], "--overlay")]
    for args, option in cases:
        status, err = run([*args, "--crop", "maize", tint_arg(tint), "--overwrite"], capsys)
        assert status == 2 and option in err and "input" in err, err
    assert {p: p.read_bytes() for p in before} == before
    assert sorted(p.name for p in d.iterdir()) == ["a.png"] and not (tmp_path / "o.csv").exists()


def test_outputs_that_are_not_regular_files_are_refused(tmp_path, frames, tint, capsys):
    write_png(tmp_path / "a.png", frames[0])
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    for out, mode in ((fifo, "--overwrite"), ("/dev/null", "--resume"), ("/dev/stdout", None)):
        status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", out, tint_arg(tint), "--quiet",
                           *([mode] if mode else [])], capsys)
        assert status == 2 and f"--out {out} is not a regular file" in err and "--out -" in err
    assert stat.S_ISFIFO(fifo.stat().st_mode)
    status, err = run([tmp_path / "a.png", "--crop", "maize", "--out", tmp_path / "o.csv", tint_arg(tint),
                       "--overlay", "/dev/null"], capsys)
    assert status == 2 and "--overlay /dev/null" in err


def test_out_dash_writes_the_csv_to_standard_output(tmp_path, frames, tint, monkeypatch, capsys):
    write_png(tmp_path / "a.png", frames[0])
    monkeypatch.chdir(tmp_path)
    status = main(["measure", "a.png", "--crop", "maize", "--out", "-", tint_arg(tint)])
    out, err = capsys.readouterr()
    assert status == 0
    rows = list(csv.reader(out.splitlines()))
    assert tuple(rows[0]) == HEADER and [r[0] for r in rows[1:]] == ["a.png"]
    assert "wrote standard output" in err and "a.png" not in out.splitlines()[0]
    assert sorted(os.listdir(tmp_path)) == ["a.png"]
    assert main(["measure", "a.png", "--crop", "maize", "--out", "-", "--resume"]) == 2


# ---------------------------------------------------------------- user errors before any file (issue 29)
USER_ERRORS = {   # the arguments (t: the test's folder) and what the message says
    "unwritable-out": (lambda t: [t / "a.png", "--out", t / "locked" / "o.csv"],
                       lambda t: f"--out {t / 'locked' / 'o.csv'}: cannot write in the folder {t / 'locked'}"),
    "unwritable-new-folder": (lambda t: [t / "a.png", "--out", t / "locked" / "new" / "o.csv"],
                              lambda t: f"cannot write in the folder {t / 'locked'}"),
    "unwritable-overlay": (lambda t: [t / "a.png", "--out", t / "o.csv", "--overlay", t / "locked" / "over"],
                           lambda t: f"--overlay {t / 'locked' / 'over'}: cannot write in the folder"),
    "out-under-a-file": (lambda t: [t / "a.png", "--out", t / "file.txt" / "o.csv"],
                         lambda t: f"{t / 'file.txt'} is a file, not a folder"),
    "unreadable-folder": (lambda t: [t / "photos", "--out", t / "o.csv"],
                          lambda t: f"INPUT {t / 'photos'}: cannot list the folder (Permission denied)"),
    "camera-index": (lambda t: ["100000", "--out", t / "o.csv"],
                     lambda t: "INPUT 100000: no such file, and not a camera index (0 to 99)"),
    "out-name-too-long": (lambda t: [t / "a.png", "--out", t / ("x" * 240 + ".csv")],
                          lambda t: "the file name is 244 bytes"),
    "mask-frames-memory": (lambda t: [t / "a.png", "--out", t / "o.csv", "--mask-frames", str(10 ** 9)],
                           lambda t: "--mask-frames 1000000000: 1000000000 masks of 240x320 px need"),
}


@pytest.mark.parametrize("case", USER_ERRORS)
def test_user_errors_exit_2_naming_the_path_before_any_file_is_created(tmp_path, frames, tint, monkeypatch,
                                                                       capsys, case):
    write_png(tmp_path / "a.png", frames[0])
    (tmp_path / "file.txt").write_text("a file")
    locked, photos = tmp_path / "locked", tmp_path / "photos"
    locked.mkdir()
    photos.mkdir()
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    real_access, real_listdir = os.access, os.listdir
    # root writes and reads through any mode bits: simulate the refusals
    monkeypatch.setattr(os, "access", lambda p, mode, **kw: Path(p) != locked and real_access(p, mode, **kw))
    monkeypatch.setattr(os, "listdir", lambda p=".": (_ for _ in ()).throw(PermissionError(13, "Permission denied"))
                        if Path(p) == photos else real_listdir(p))
    args, message = USER_ERRORS[case]
    status, err = run([*args(tmp_path), "--crop", "maize", tint_arg(tint), "--quiet"], capsys)
    assert status == 2 and message(tmp_path) in err, err
    assert "Traceback" not in err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before      # no file created


def test_an_overlay_name_too_long_for_the_file_system_is_shortened(tmp_path, frames, tint, capsys):
    long = tmp_path / ("field_" + "a" * 240 + ".png")
    short = tmp_path / ("field_" + "a" * 240 + "b.png")     # cut to the same prefix: told apart by a hash
    write_png(long, frames[0])
    write_png(short, frames[1])
    over = tmp_path / "over"
    status, err = run([long, short, "--crop", "maize", "--out", tmp_path / "o.csv", tint_arg(tint), "--quiet",
                       "--overlay", over], capsys)
    assert status == 0, err
    names = sorted(p.name for p in over.glob("*.png"))
    assert len(names) == 2 and all(n.startswith("field_aaa") and n.endswith("_000000.png") for n in names)
    assert all(len(n.encode()) + 14 <= os.pathconf(over, "PC_NAME_MAX") for n in names)


def test_file_names_are_printed_escaped_and_csv_text_cells_cannot_be_formulas(tmp_path, frames, tint, monkeypatch,
                                                                                capsys):
    (tmp_path / "x\nrowlib measure: error: forged.png").write_bytes(b"not an image")
    names = ["=1+2.png", "-3.png", "@sum.png", "+4.png", "'quote.png"]
    for name in names:
        write_png(tmp_path / name, frames[0])
    monkeypatch.chdir(tmp_path)          # the source cells are then the bare names
    args = [".", "--crop", "maize", "--out", "out.csv", tint_arg(tint), "--quiet"]
    status, err = run(args, capsys)
    assert status == 2
    assert not any(line.startswith("rowlib measure: error: forged") for line in err.splitlines())
    assert "x\\nrowlib measure: error: forged.png: undecodable" in err
    rows = read_rows(tmp_path / "out.csv")
    assert sorted(r["source"] for r in rows) == sorted("'" + n for n in names)
    assert all(r["offset_m"] == f"{float(r['offset_m']):.4f}" for r in rows)   # numbers stay numbers
    # --resume reads the escaped names back: nothing is measured again
    assert run(args + ["--resume"], capsys)[0] == 2
    assert len(read_rows(tmp_path / "out.csv")) == len(names)


def test_before_the_first_accepted_frame_the_filtered_offset_is_empty(tmp_path, frames, tint, capsys):
    soil = np.zeros_like(frames[0]) + np.array([120, 90, 70], np.uint8)   # bare soil: no pattern, confidence 0
    video = write_mp4(tmp_path / "drive.mp4", [soil, frames[0], soil], fps=5.0)
    for extra in ([], ["--offset-filter", "kalman"]):
        out = tmp_path / f"out{len(extra)}.csv"
        status, err = run([video, "--crop", "maize", "--out", out, tint_arg(tint), "--quiet", "--min-confidence",
                           "0.1", *extra], capsys)
        assert status == 0, err
        rows = read_rows(out)
        assert [r["holding"] for r in rows] == ["true", "false", "true"]
        assert rows[0]["filtered_offset_m"] == ""                         # nothing to follow yet: not 0
        assert rows[2]["filtered_offset_m"] == rows[1]["filtered_offset_m"] != ""


def test_a_video_shorter_than_it_says_gets_a_note(tmp_path, frames, tint, capsys):
    path = tmp_path / "cut.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (320, 240))
    for rgb in frames * 2:
        writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    writer.release()
    path.write_bytes(path.read_bytes()[: path.stat().st_size * 2 // 3])
    out = tmp_path / "o.csv"
    status, err = run([path, "--crop", "maize", "--out", out, tint_arg(tint)], capsys)
    n = len(read_rows(out))
    assert status == 0 and 0 < n < 6
    assert f"rowlib measure: note: {path}: the video ends after {n} frames, before the 6 frames it declares" in err


# --- rowlib calibrate ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def unseen_mount(tmp_path_factory):
    """Ten calibration frames and sixteen frames at known offsets of a mount no default is built on
    (0.9 m, 35 deg, the paper's field of view and lens), soybean drawn as top views."""
    from rowlib import PAPER_DIST
    from rowlib.twin import TwinConfig

    cam = Camera(0.9, 35.0, (45.0, 60.0), (240, 320), PAPER_DIST)
    twin = FieldTwin(cam, Crop.soybean(), TwinConfig(plants="top", seed=21))
    root = tmp_path_factory.mktemp("mount")
    (root / "field").mkdir()
    (root / "run").mkdir()
    for i in range(10):
        write_png(root / "field" / f"f{i:02d}.png", twin.render(0.0, index=i).rgb)
    truth = {}
    for i, offset in enumerate(np.linspace(-0.15, 0.15, 16)):
        truth[f"r{i:02d}.png"] = float(offset)
        write_png(root / "run" / f"r{i:02d}.png", twin.render(float(offset), index=100 + i).rgb)
    return cam, root, truth


def calibrate(args, capsys):
    status = main(["calibrate", *map(str, args)])
    out, err = capsys.readouterr()
    return status, out, err


def test_calibrate_writes_the_camera_that_measure_follows_the_offset_with(tmp_path, unseen_mount, capsys):
    cam, root, truth = unseen_mount
    out = tmp_path / "camera.toml"
    status, text, err = calibrate([root / "field", "--crop", "soybean", "--fov", "45,60",
                                   "--dist=-0.25,0.05,0,0,0", "--out", out, "--overlay", tmp_path / "ov"], capsys)
    assert status == 0, err
    written = load_camera_file(out)
    assert abs(written.tilt_deg - 35.0) < 1.0 and abs(written.height_m / 0.9 - 1) < 0.05
    assert written.dist == cam.dist and written.fov_deg == cam.fov_deg and written.size == cam.size
    assert "height_m = " in text and "tilt_deg = " in text and "+-" in text and "frames used: " in text
    assert len(list((tmp_path / "ov").glob("*.png"))) == 10
    status, err = run([root / "run", "--camera", out, "--crop", "soybean", "--out", tmp_path / "run.csv",
                       "--quiet"], capsys)
    assert status == 0, err
    rows = read_rows(tmp_path / "run.csv")
    measured = [float(r["offset_m"]) for r in rows]
    true = [truth[Path(r["source"]).name] for r in rows]
    assert len(rows) == 16 and np.corrcoef(true, measured)[0, 1] >= 0.95


def load_camera_file(path):
    from rowlib.cli import load_camera

    return load_camera(path)


def test_calibrate_foliage_height_raises_the_written_camera_by_it_and_says_so(tmp_path, unseen_mount, capsys):
    _, root, _ = unseen_mount
    frames = sorted((root / "field").glob("*.png"))[:3]
    heights = []
    for name, extra in (("ground.toml", []), ("raised.toml", ["--foliage-height", "0.15"])):
        status, text, err = calibrate([*frames, "--crop", "soybean", "--out", tmp_path / name, *extra], capsys)
        assert status == 0, err
        heights.append(load_camera_file(tmp_path / name).height_m)
    assert heights[1] - heights[0] == pytest.approx(0.15, abs=1e-3)
    assert "taken 0.15 m above" in (tmp_path / "raised.toml").read_text() and "taken 0.150 m above" in text
    assert "above the ground" not in (tmp_path / "ground.toml").read_text()


def test_calibrate_never_replaces_a_camera_file_without_overwrite(tmp_path, unseen_mount, capsys):
    _, root, _ = unseen_mount
    out = tmp_path / "camera.toml"
    earlier = 'height_m = 1.0\ntilt_deg = 40.0\nfov_deg = [45.0, 60.0]\nsize = [240, 320]\n'
    out.write_text(earlier)
    frames = sorted((root / "field").glob("*.png"))[:3]
    status, text, err = calibrate([*frames, "--crop", "soybean", "--out", out], capsys)
    assert status == 2 and "exists: pass --overwrite" in err and out.read_text() == earlier
    # a camera file of the user's own (no mark of rowlib calibrate) is not replaced, even with --overwrite
    status, text, err = calibrate([*frames, "--crop", "soybean", "--out", out, "--overwrite"], capsys)
    assert status == 2 and "was not written by rowlib calibrate" in err and out.read_text() == earlier
    out.unlink()
    assert calibrate([*frames, "--crop", "soybean", "--out", out, "--dist=-0.1,0,0,0,0"], capsys)[0] == 0
    status, text, err = calibrate([*frames, "--crop", "soybean", "--out", out, "--overwrite"], capsys)
    assert status == 0, err                                  # its own file: replaced
    assert load_camera_file(out).dist == (0.0,) * 5          # no --dist: an ideal lens, as the file says
    json_out = tmp_path / "camera.json"
    json_out.write_text('{"height_m": 1.0, "tilt_deg": 40.0, "fov_deg": [45, 60], "size": [240, 320], "note": 1}')
    status, text, err = calibrate([*frames, "--crop", "soybean", "--out", json_out, "--overwrite"], capsys)
    assert status == 2 and json_out.read_text().endswith('"note": 1}')


def test_calibrate_refuses_an_overlay_on_its_camera_file_or_its_inputs(tmp_path, unseen_mount, capsys):
    _, root, _ = unseen_mount
    field = tmp_path / "field"
    field.mkdir()
    for p in sorted((root / "field").glob("*.png"))[:3]:
        (field / p.name).write_bytes(p.read_bytes())
    listing = sorted(p.name for p in tmp_path.rglob("*"))
    out = tmp_path / "cam.json"
    cases = ((["--out", out, "--overlay", out], "is the --out file"),
             (["--out", tmp_path / "c.toml", "--overlay", field, "--overwrite"], "is a folder of the inputs"))
    for extra, message in cases:
        status, text, err = calibrate([field, "--crop", "soybean", *extra], capsys)
        assert status == 2 and message in err, err
        assert sorted(p.name for p in tmp_path.rglob("*")) == listing     # nothing written


def test_calibrate_overwrite_replaces_only_a_camera_file(tmp_path, unseen_mount, capsys):
    _, root, _ = unseen_mount
    out = tmp_path / "keep.toml"
    out.write_text("precious = 'toml'\n")
    frames = sorted((root / "field").glob("*.png"))[:3]
    status, text, err = calibrate([*frames, "--crop", "soybean", "--out", out, "--overwrite"], capsys)
    assert status == 2 and "not a camera file rowlib reads" in err and out.read_text() == "precious = 'toml'\n"


def test_calibrate_refuses_outputs_it_cannot_write_before_reading_a_frame(tmp_path, unseen_mount, monkeypatch,
                                                                          capsys):
    import rowlib.cli as cli

    _, root, _ = unseen_mount
    blocker = tmp_path / "file"
    blocker.write_text("x")
    read = []
    monkeypatch.setattr(cli, "open_inputs", lambda *a, **k: read.append(1) or ([], []))
    for args, option in ((["--out", blocker / "camera.toml"], "--out"),
                         (["--out", tmp_path / "camera.toml", "--overlay", blocker / "ov"], "--overlay"),
                         (["--out", tmp_path / "camera.toml", "--overlay", tmp_path / "ov.mp4"], "--overlay")):
        status, text, err = calibrate([root / "field", "--crop", "soybean", *args], capsys)
        assert status == 2 and f"error: {option} " in err, err
    assert not read and sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_calibrate_refuses_frames_without_rows_by_name_and_writes_nothing(tmp_path, unseen_mount, capsys):
    _, root, _ = unseen_mount
    bare = write_png(tmp_path / "bare.png", np.full((240, 320, 3), (120, 90, 70), np.uint8))
    out = tmp_path / "camera.toml"
    status, text, err = calibrate([bare, "--crop", "soybean", "--out", out], capsys)
    assert status == 2 and "no frame shows rows" in err and "bare.png: no rows" in err and not out.exists()
    small = write_png(tmp_path / "small.png", np.full((120, 160, 3), (120, 90, 70), np.uint8))
    frames = sorted((root / "field").glob("*.png"))[:2]
    status, text, err = calibrate([*frames, bare, small, "--crop", "soybean", "--out", out], capsys)
    assert status == 2 and "small.png: wrong size" in err and "rejected " in text and "bare.png: no rows" in text
    assert load_camera_file(out).size == (240, 320)          # written from the frames that show rows


@pytest.mark.parametrize("args, message", [
    (["--fov", "45"], "expected V,H degrees"),
    (["--dist", "1,2"], "expected k1,k2,p1,p2,k3"),
    (["--fov", "45,200"], "fov_deg[1] (horizontal) must be in [5, 170]"),
    (["--out", "camera.yaml"], "must end in .toml or .json"),
    (["--foliage-height=-0.1"], "--foliage-height: expected a length in metres >= 0, got '-0.1'"),
    (["--foliage-height", "nan"], "--foliage-height: expected a length in metres >= 0, got 'nan'"),
])
def test_calibrate_bad_arguments_exit_2(tmp_path, unseen_mount, args, message, capsys):
    _, root, _ = unseen_mount
    base = {"--out": str(tmp_path / "camera.toml")}
    if "--out" in args:
        base = {}
    status, text, err = calibrate([root / "field", "--crop", "soybean", *args,
                                   *[x for kv in base.items() for x in kv]], capsys)
    assert status == 2 and message in err
