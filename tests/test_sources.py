"""Frame sources of rowlib measure (rowlib/sources.py): globs, duplicates, short videos, animated images."""

import os

import cv2
import numpy as np

from rowlib.sources import ImageFile, Video, open_inputs


def colour_frame(h=32, w=48, seed=0):
    return np.random.default_rng(seed).integers(0, 255, (h, w, 3), np.uint8)


def test_a_recursive_glob_never_follows_a_folder_link_into_a_loop(tmp_path):
    (tmp_path / "d" / "sub").mkdir(parents=True)
    cv2.imwrite(str(tmp_path / "d" / "a.png"), colour_frame())
    cv2.imwrite(str(tmp_path / "d" / "sub" / "b.png"), colour_frame(seed=1))
    os.symlink("..", tmp_path / "d" / "sub" / "loop")          # d/sub/loop -> d (glob.glob: 40 times round it)
    sources, notes = open_inputs([str(tmp_path / "d" / "**" / "*.png")])
    assert [os.path.relpath(s.name, tmp_path) for s in sources] == ["d/a.png", "d/sub/b.png"]


def test_an_image_reached_by_two_paths_is_measured_once(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), colour_frame())
    os.symlink(tmp_path / "a.png", tmp_path / "same.png")
    os.link(tmp_path / "a.png", tmp_path / "hard.png")
    sources, notes = open_inputs([str(tmp_path / "a.png"), str(tmp_path / "same.png"), str(tmp_path / "hard.png"),
                                  f"{tmp_path}/./a.png"])
    assert [s.name for s in sources] == [str(tmp_path / "a.png")]
    a = tmp_path / "a.png"
    assert notes == [f"{tmp_path / 'same.png'} is the file {a}, reached by another path: measured once, as {a}",
                     f"{tmp_path / 'hard.png'} is the file {a}, reached by another path: measured once, as {a}",
                     f"{a} is given more than once: measured once"]


def test_a_video_that_ends_before_its_declared_frame_count_is_named_in_a_note(tmp_path):
    path = tmp_path / "cut.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (48, 32))
    for i in range(10):
        writer.write(colour_frame(seed=i))
    writer.release()
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])   # a copy cut in the middle
    (src,), _ = open_inputs([str(path)])
    assert isinstance(src, Video) and len(src) == 10
    n = sum(1 for f in src.frames() if f.error is None)
    assert 0 < n < 10
    assert src.notes == [f"{path}: the video ends after {n} frames, before the 10 frames it declares (a cut or "
                         f"damaged file?): {n} frames read"]
    full = tmp_path / "full.avi"
    writer = cv2.VideoWriter(str(full), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (48, 32))
    for i in range(3):
        writer.write(colour_frame(seed=i))
    writer.release()
    (src,), _ = open_inputs([str(full)])
    assert sum(1 for _ in src.frames()) == 3 and src.notes == []
    list(src.frames(max_frames=2))
    assert src.notes == []                                          # stopped by --max-frames: not short


def test_an_animated_image_is_named_in_a_note_with_the_frames_read(tmp_path):
    anim = cv2.Animation()
    anim.frames = [cv2.cvtColor(colour_frame(seed=i), cv2.COLOR_RGB2BGR) for i in range(3)]
    anim.durations = [100] * 3
    for ext in (".png", ".webp"):
        path = tmp_path / f"anim{ext}"
        assert cv2.imwriteanimation(str(path), anim)
        (src,), _ = open_inputs([str(path)])
        assert isinstance(src, ImageFile)
        (frame,) = list(src.frames())
        assert frame.error is None and frame.rgb.shape == (32, 48, 3)
        assert src.notes == [f"{path}: an animated or multi-page image of 3 frames: only its first frame is read "
                             f"(1 of 3 frames)"]
    cv2.imwrite(str(tmp_path / "still.png"), colour_frame())
    (src,), _ = open_inputs([str(tmp_path / "still.png")])
    list(src.frames())
    assert src.notes == []
