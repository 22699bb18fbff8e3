"""Tests of rowlib.study.crbd: CRBD files, the CRDA score and the command line.

The benchmark itself is never part of the repository: the tests that need it
read it where :func:`rowlib.study.crbd.resolve_crbd_dir` finds it (the
environment variable ``ROWLIB_CRBD``, else ``../shared/crbd-train`` next to the
repo) and skip when absent, saying how to point at it.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rowlib.study import crbd
from rowlib.study.crbd import GroundTruth, crda

CRBD = crbd.available()
needs_crbd = pytest.mark.skipif(CRBD is None, reason=f"needs the CRBD tuning split: {crbd.missing_reason()}")


# --- where the benchmark is -------------------------------------------------


def fake_crbd(folder):
    (folder / "Images").mkdir(parents=True)
    return folder


def test_crbd_dir_comes_from_the_argument_then_the_environment_then_the_default(tmp_path, monkeypatch):
    given, from_env = fake_crbd(tmp_path / "given"), fake_crbd(tmp_path / "env")
    monkeypatch.setenv(crbd.CRBD_ENV, str(from_env))
    assert crbd.resolve_crbd_dir(given) == given
    assert crbd.resolve_crbd_dir() == from_env and crbd.resolve_crbd_dir("") == from_env
    monkeypatch.setattr(crbd, "DEFAULT_CRBD_DIR", fake_crbd(tmp_path / "default"))
    monkeypatch.setenv(crbd.CRBD_ENV, "")   # empty: as if unset
    assert crbd.resolve_crbd_dir() == tmp_path / "default"
    monkeypatch.delenv(crbd.CRBD_ENV)
    assert crbd.available() == tmp_path / "default" and crbd.missing_reason() is None


def test_a_missing_benchmark_says_where_it_looked_and_how_to_point_at_it(tmp_path, monkeypatch):
    monkeypatch.setenv(crbd.CRBD_ENV, str(tmp_path / "nowhere"))
    assert crbd.available() is None
    reason = crbd.missing_reason()
    assert str(tmp_path / "nowhere") in reason and "environment variable ROWLIB_CRBD" in reason
    assert "crbd_dir parameter" in reason and "ROWLIB_CRBD=DIR" in reason
    with pytest.raises(crbd.CrbdError, match="crbd_dir must hold an Images/ folder"):
        crbd.resolve_crbd_dir()
    # the argument wins over a good environment variable, even when it is wrong
    monkeypatch.setenv(crbd.CRBD_ENV, str(fake_crbd(tmp_path / "good")))
    assert crbd.available(tmp_path / "empty") is None
    assert "(from crbd_dir)" in crbd.missing_reason(tmp_path / "empty")


def gt_const(c=0.0, d=50.0, v0=0, h=240):
    return GroundTruth(v0=v0, c_px=np.full(h - v0, c), d_px=np.full(h - v0, d))


def rows_of(gt, first):
    """Rows first, first + 1, first + 2 of a ground truth, on every image row."""
    h = gt.v0 + len(gt.c_px)
    out = np.zeros((h, 3))
    out[gt.v0:] = np.stack([gt.row_x(first + j) for j in range(3)], axis=1)
    return out


# --- CRDA on hand-built cases ---------------------------------------------


def test_crda_perfect_is_one():
    gt = gt_const(c=-7.0, d=42.0, v0=10)
    assert crda(rows_of(gt, -1), gt) == 1.0


def test_crda_off_by_tenth_of_spacing_is_zero():
    gt = gt_const(d=50.0)
    assert crda(rows_of(gt, -1) + 0.1 * 50.0, gt) == 0.0
    assert crda(rows_of(gt, -1) - 0.1 * 50.0, gt) == 0.0


def test_crda_exact_partial_value():
    gt = gt_const(d=50.0)
    # off by 0.05 d: s = 1 - 0.5**2 = 0.75 on every row
    assert crda(rows_of(gt, -1) + 2.5, gt) == pytest.approx(0.75)
    # one of the three rows off by > 0.1 d: 2/3
    u = rows_of(gt, -1)
    u[:, 2] += 20.0
    assert crda(u, gt) == pytest.approx(2 / 3)


@pytest.mark.parametrize("first", [-4, -3, -1, 0, 2])
def test_crda_shift_invariance_within_nine_rows(first):
    # Any three adjacent ground-truth rows among the nine (k = -3..3) score 1.
    gt = gt_const(c=3.0, d=40.0)
    assert crda(rows_of(gt, first), gt) == 1.0


def test_crda_shift_beyond_nine_rows_is_zero():
    gt = gt_const(d=40.0)
    assert crda(rows_of(gt, 3), gt) == 0.0  # rows 3, 4, 5: k = 4 is not allowed
    assert crda(rows_of(gt, 3), gt, max_shift=4) == 1.0


def test_crda_uses_lines_v0_only():
    gt = gt_const(d=50.0, v0=200)
    u = rows_of(gt, -1)
    u[:200] = 1e6  # rows above v0 are not scored
    assert crda(u, gt) == 1.0


def test_crda_spacing_varies_per_line():
    v0, h = 0, 240
    d = np.linspace(10, 100, h)
    gt = GroundTruth(v0=v0, c_px=np.zeros(h), d_px=d)
    u = rows_of(gt, -1) + 0.05 * d[:, None]
    assert crda(u, gt) == pytest.approx(0.75)


def test_crda_bad_shape():
    with pytest.raises(ValueError, match="rows_x"):
        crda(np.zeros((240, 2)), gt_const())


# --- files ------------------------------------------------------------------


def test_ground_truth_parser(tmp_path):
    p = tmp_path / "crop_row_007.crp"
    p.write_text("-7.5\t42.0\n-7.0\t43.0\n")
    gt = crbd.read_ground_truth(p)
    assert gt.v0 == 238
    assert gt.v.tolist() == [238, 239]
    assert gt.row_x(1).tolist() == [160 - 7.5 + 42.0, 160 - 7.0 + 43.0]


@pytest.mark.parametrize("text", ["", "1 2 3\n", "a b\n", "1\t-2\n"])
def test_ground_truth_parser_rejects(tmp_path, text):
    p = tmp_path / "crop_row_007.crp"
    p.write_text(text)
    with pytest.raises(crbd.CrbdError, match="crop_row_007"):
        crbd.read_ground_truth(p)


def test_rows_round_trip(tmp_path):
    u = np.random.default_rng(1).uniform(0, 320, (240, 3))
    p = tmp_path / "crop_row_001.txt"
    crbd.write_rows(p, u)
    assert np.allclose(crbd.read_rows(p), u, atol=1e-5)
    assert [q.name for q in tmp_path.iterdir()] == ["crop_row_001.txt"]  # no temp file left
    lines = p.read_text().splitlines()
    assert len(lines) == 240 and len(lines[0].split("\t")) >= 3


def test_row_phase_follows_the_ground_truth_rows():
    v = np.arange(40, 240)
    gt = GroundTruth(v0=40, c_px=np.round(0.1 * (v - 140)), d_px=np.round(30 + 0.25 * v))  # integer row positions
    phase = crbd.row_phase(gt)
    assert phase.shape == (240, 320) and np.isnan(phase[:40]).all() and np.isfinite(phase[40:]).all()
    for i in (-2, -1, 0, 1, 2):
        x = gt.row_x(i)
        inside = (x >= 0) & (x <= 319)
        assert np.abs(phase[v[inside], x[inside].astype(int)]).max() < 1e-9
    midway = np.round(gt.row_x(0) + gt.d_px / 2).astype(int)
    assert np.abs(np.abs(phase[v, midway]) - 0.5).max() <= 0.5 / 30 + 1e-9     # within half a pixel of -0.5
    with pytest.raises(ValueError, match="height_px=200"):
        crbd.row_phase(gt, height_px=200)


def test_list_images_mixed_case(tmp_path):
    for name in ("crop_row_001.JPG", "crop_row_010.jpg", "notes.txt"):
        (tmp_path / name).write_bytes(b"x")
    assert list(crbd.list_images(tmp_path)) == [1, 10]


def test_list_images_empty(tmp_path):
    with pytest.raises(crbd.CrbdError, match="no CRBD image"):
        crbd.list_images(tmp_path)


def test_read_image_garbage(tmp_path):
    p = tmp_path / "crop_row_001.JPG"
    p.write_bytes(b"not a jpeg")
    with pytest.raises(crbd.CrbdError, match="crop_row_001.JPG"):
        crbd.read_image(p)


def test_segment_crbd_bad_input():
    with pytest.raises(TypeError, match="rgb"):
        crbd.segment_crbd(np.zeros((4, 4, 3), float))
    with pytest.raises(ValueError, match="median_px"):
        crbd.segment_crbd(np.zeros((4, 4, 3), np.uint8), median_px=4)
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="canopy_cover"):
            crbd.segment_crbd(np.zeros((4, 4, 3), np.uint8), canopy_cover=bad)


def test_evaluate_refuses_no_repeats():
    with pytest.raises(ValueError, match="repeats"):
        crbd.evaluate(repeats=0)


def _leaves_and_gaps(leaf_cols):
    """A 40 x 120 image: soil, and in ``leaf_cols`` leaves, lit and shaded green in alternate columns."""
    img = np.full((40, 120, 3), (120, 95, 80), np.uint8)          # soil, ExG -0.03
    for x in leaf_cols:
        img[:, x] = (60, 170, 50) if x % 2 else (55, 120, 50)      # lit leaf (ExG 0.82), shaded (0.60)
    return img


def test_segment_crbd_closed_canopy_shows_the_gaps_between_rows():
    # a closed canopy: leaves over 90 % of the width, soil gaps of 3 columns every 30
    leaves = [x for x in range(120) if x % 30 >= 3]
    gaps = [x for x in range(120) if x % 30 < 3]
    img = _leaves_and_gaps(leaves)
    closed = crbd.segment_crbd(img, median_px=0, canopy_cover=0.5)
    assert closed[:, leaves].all() and not closed[:, gaps].any()
    # the local threshold alone splits the leaves, lit from shaded, and the gaps are lost among them
    local = crbd.segment_crbd(img, median_px=0, canopy_cover=1.0)
    assert 0.3 < local[:, leaves].mean() < 0.7
    # seedlings on soil (10 % cover): the canopy rule does not apply, the two masks agree
    sparse = _leaves_and_gaps([x for x in range(120) if x % 30 in (14, 15, 16)])
    assert np.array_equal(crbd.segment_crbd(sparse, canopy_cover=0.5), crbd.segment_crbd(sparse, canopy_cover=1.0))
    assert crbd.segment_crbd(sparse, median_px=0)[:, 15].all()


def test_cumulative_histogram():
    levels, frac = crbd.cumulative_histogram([0.0, 0.5, 1.0], n_bins=4)
    assert levels.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert frac.tolist() == pytest.approx([1.0, 2 / 3, 2 / 3, 1 / 3, 1 / 3])


def test_anomalies_keep_shape():
    img = np.random.default_rng(0).integers(0, 256, (24, 32, 3), dtype=np.uint8)
    assert crbd.rotate_image(img, 30).shape == img.shape
    out = crbd.crossed_sowing(img, 45)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.array_equal(crbd.rotate_image(img, 0), img)


# --- the real tuning split ----------------------------------------------------


@needs_crbd
def test_tmgem_mean_crda_is_0765():
    scores = crbd.score_folder(CRBD / "TMGEM", CRBD / "GT")
    assert len(scores) == 56
    assert round(float(np.mean(list(scores.values()))), 3) == 0.765


@needs_crbd
def test_method_beats_tmgem_on_tuning_split():
    # Regression guard for issue 5's target: mean CRDA >= 0.80 with one set of
    # parameters (TMGEM: 0.765 with the same metric).
    table = crbd.evaluate(CRBD, repeats=1)
    assert len(table) == 56
    assert table.crda.mean() >= 0.80
    assert table.crda.mean() > table.crda_tmgem.mean()


@needs_crbd
def test_classification_covers_images():
    cls = crbd.read_classification(CRBD / "classification.tsv")
    assert set(cls) == set(crbd.list_images(CRBD / "Images"))
    assert set(cls.values()) == {1, 2}


# --- command line ---------------------------------------------------------------


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "rowlib.study.crbd", *map(str, args)], capture_output=True, text=True, cwd=crbd.REPO_ROOT
    )


@needs_crbd
def test_cli_predict_score_round_trip(tmp_path):
    images = tmp_path / "Images"
    gt = tmp_path / "GT"
    images.mkdir()
    gt.mkdir()
    for n, path in list(crbd.list_images(CRBD / "Images").items())[:3]:
        shutil.copy(path, images / path.name)
        shutil.copy(CRBD / "GT" / f"crop_row_{n:03d}.crp", gt)
    out = tmp_path / "pred"
    r = run_cli("predict", images, out)
    assert r.returncode == 0, r.stderr
    files = sorted(p.name for p in out.iterdir())
    assert len(files) == 3 and all(f.endswith(".txt") for f in files)
    rows = crbd.read_rows(out / files[0])
    assert rows.shape == (240, 3) and np.all(np.diff(rows, axis=1) > 0)  # left to right
    r = run_cli("score", out, gt)
    assert r.returncode == 0, r.stderr
    assert "mean CRDA" in r.stdout and "median CRDA" in r.stdout


def test_cli_empty_folder(tmp_path):
    r = run_cli("predict", tmp_path, tmp_path / "out")
    assert r.returncode != 0
    assert "no CRBD image" in r.stderr


def test_cli_missing_folder(tmp_path):
    r = run_cli("score", tmp_path / "nope", tmp_path)
    assert r.returncode != 0
    assert "pred_dir" in r.stderr


def test_cli_unreadable_image(tmp_path):
    (tmp_path / "crop_row_001.JPG").write_bytes(b"\x00garbage\xff" * 10)
    r = run_cli("predict", tmp_path, tmp_path / "out")
    assert r.returncode != 0
    assert "crop_row_001.JPG" in r.stderr


def test_cli_unreadable_image_keeps_earlier_results(tmp_path):
    rng = np.random.default_rng(0)
    import cv2

    good = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "crop_row_001.JPG"), good)
    (tmp_path / "crop_row_002.JPG").write_bytes(b"garbage")
    r = run_cli("predict", tmp_path, tmp_path / "out")
    assert r.returncode != 0 and "crop_row_002.JPG" in r.stderr
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["crop_row_001.txt"]


def test_cli_missing_ground_truth(tmp_path):
    pred = tmp_path / "pred"
    pred.mkdir()
    crbd.write_rows(pred / "crop_row_005.txt", np.tile([100.0, 160.0, 220.0], (240, 1)))
    (tmp_path / "GT").mkdir()
    r = run_cli("score", pred, tmp_path / "GT")
    assert r.returncode != 0
    assert "missing ground truth" in r.stderr and "crop_row_005.crp" in r.stderr


# --- the command line never scores silently wrong -------------------------------
# Inputs are built in tmp_path from random colour frames and hand-made ground
# truth, so these tests need no CRBD files.


def write_colour_image(path, seed=0, shape=(240, 320)):
    import cv2

    rgb = np.random.default_rng(seed).integers(0, 256, (*shape, 3), dtype=np.uint8)
    assert cv2.imwrite(str(path), rgb)
    return path


def perspective_gt(n_lines=240, horizon_v=-100.0, slope=0.3, c=0.0):
    """Ground truth of rows converging on a horizon at image row ``horizon_v``."""
    v = np.arange(240 - n_lines, 240, dtype=float)
    return GroundTruth(v0=240 - n_lines, c_px=np.full(n_lines, c), d_px=slope * (v - horizon_v))


def write_gt(path, gt):
    path.write_text("".join(f"{c:.6f}\t{d:.6f}\n" for c, d in zip(gt.c_px, gt.d_px)))
    return path


def scoring_folders(tmp_path, numbers=(1, 2, 3), shift_frac=0.05):
    """pred/ and GT/ folders: rows -1, 0, 1 of the ground truth, shifted right by shift_frac * d_v."""
    pred, gtd = tmp_path / "pred", tmp_path / "GT"
    pred.mkdir()
    gtd.mkdir()
    for n in numbers:
        gt = perspective_gt(c=float(n))
        write_gt(gtd / f"crop_row_{n:03d}.crp", gt)
        crbd.write_rows(pred / f"crop_row_{n:03d}.txt", rows_of(gt, -1) + shift_frac * gt.d_px[:, None])
    return pred, gtd


def cli(capsys, *args):
    status = crbd.main([str(a) for a in args])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_score_prints_both_sigmas(tmp_path, capsys):
    pred, gtd = scoring_folders(tmp_path)
    status, out, err = cli(capsys, "score", pred, gtd)
    assert status == 0 and err == ""
    # off by 0.05 d on every row: 1 - (0.05 / 0.1)**2 = 0.75 and 1 - (0.05 / 0.3)**2 = 0.9722
    assert "images: 3\n" in out
    assert "sigma 0.1 (the benchmark's): mean CRDA: 0.7500  median CRDA: 0.7500" in out
    assert "sigma 0.3: mean CRDA: 0.9722  median CRDA: 0.9722" in out


def test_score_nan_line_is_named_and_the_others_scored(tmp_path, capsys):
    pred, gtd = scoring_folders(tmp_path)
    p = pred / "crop_row_002.txt"
    lines = p.read_text().splitlines()
    lines[100] = "nan\t160.0\t200.0"
    p.write_text("\n".join(lines) + "\n")
    status, out, err = cli(capsys, "score", pred, gtd)
    assert status == 2
    assert "crop_row_002.txt" in err and "line 101" in err and "not finite" in err
    assert "images: 2 of 3 (1 rejected" in out and "mean CRDA: 0.7500" in out and "nan" not in out


def test_ground_truth_cut_to_its_first_lines_is_refused(tmp_path, capsys):
    pred, gtd = scoring_folders(tmp_path)
    p = gtd / "crop_row_003.crp"
    p.write_text("".join(p.read_text().splitlines(keepends=True)[:50]))  # head -n 50
    status, out, err = cli(capsys, "score", pred, gtd)
    assert status == 2
    assert "crop_row_003.crp" in err and "looks cut" in err
    assert "images: 2 of 3" in out


def test_ground_truth_starting_below_the_top_is_accepted(tmp_path):
    # A legitimate short file: the crop fades out above v0 = 90, the horizon is far above the image.
    p = write_gt(tmp_path / "crop_row_001.crp", perspective_gt(n_lines=150, horizon_v=-100.0))
    gt = crbd.check_ground_truth(crbd.read_ground_truth(p), path=p)
    assert gt.v0 == 90
    assert crbd.ground_truth_horizon(gt) == pytest.approx(-100.0)


@pytest.mark.parametrize("horizon_v, cut_to, refused", [(-100.0, 50, True), (-100.0, 200, False), (0.0, 200, True),
                                                        (20.0, 240, False)])
def test_check_ground_truth_horizon_rule(horizon_v, cut_to, refused):
    # A cut keeps the first cut_to lines of a full file; read as the bottom rows, the horizon moves down.
    full = perspective_gt(n_lines=240, horizon_v=horizon_v)
    cut = GroundTruth(v0=240 - cut_to, c_px=full.c_px[:cut_to], d_px=full.d_px[:cut_to])
    assert crbd.ground_truth_horizon(cut) == pytest.approx(horizon_v + 240 - cut_to)
    if refused:
        with pytest.raises(crbd.CrbdError, match="looks cut"):
            crbd.check_ground_truth(cut)
    else:
        assert crbd.check_ground_truth(cut) is cut


def test_binary_ground_truth_is_named(tmp_path, capsys):
    pred, gtd = scoring_folders(tmp_path)
    (gtd / "crop_row_001.crp").write_bytes(bytes(range(256)) * 4)
    status, out, err = cli(capsys, "score", pred, gtd)
    assert status == 2
    assert "crop_row_001.crp" in err and "not a text file" in err
    assert "Traceback" not in err and "images: 2 of 3" in out


def test_missing_predictions_are_listed_and_nothing_scored(tmp_path, capsys):
    pred, gtd = scoring_folders(tmp_path, numbers=range(1, 57))
    for n in range(5, 57):
        (pred / f"crop_row_{n:03d}.txt").unlink()
    status, out, err = cli(capsys, "score", pred, gtd)
    assert status == 2
    assert "missing predictions for 52 ground-truth files" in err
    assert "crop_row_005.crp" in err and "crop_row_056.crp" in err and "crop_row_004.crp" not in err
    assert "CRDA" not in out


def test_allow_missing_scores_the_pairs_and_still_lists_the_missing(tmp_path, capsys):
    pred, gtd = scoring_folders(tmp_path, numbers=range(1, 7))
    (gtd / "crop_row_006.crp").unlink()
    (pred / "crop_row_005.txt").unlink()
    status, out, err = cli(capsys, "score", pred, gtd, "--allow-missing")
    assert status == 0
    assert "warning: missing predictions for 1 ground-truth files" in err and "crop_row_005.crp" in err
    assert "missing ground truth for 1 predictions" in err and "crop_row_006.crp" in err
    assert "images: 4 of 6 (2 files without a partner left out)" in out and "mean CRDA: 0.7500" in out
    status, out, err = cli(capsys, "score", pred, gtd)
    assert status == 2 and "crop_row_006.crp" in err and "CRDA" not in out


def test_two_predictions_for_one_image_are_named(tmp_path, capsys):
    pred, gtd = scoring_folders(tmp_path)
    shutil.copy(pred / "crop_row_001.txt", pred / "crop_row_001.tmg")
    status, out, err = cli(capsys, "score", pred, gtd)
    assert status == 2
    assert "crop_row_001.tmg" in err and "crop_row_001.txt" in err and "missing" not in err
    assert "images: 2 of 3" in out


def image_folder(tmp_path, numbers=(1, 2, 3)):
    images = tmp_path / "Images"
    images.mkdir()
    for n in numbers:
        write_colour_image(images / f"crop_row_{n:03d}.JPG", seed=n)
    return images


def test_predict_grayscale_image_is_named_and_the_others_go_on(tmp_path, capsys):
    import cv2

    images = image_folder(tmp_path)
    gray = np.random.default_rng(5).integers(0, 256, (240, 320), dtype=np.uint8)
    cv2.imwrite(str(images / "crop_row_002.JPG"), gray)
    status, out, err = cli(capsys, "predict", images, tmp_path / "out")
    assert status == 2
    assert "crop_row_002.JPG" in err and "no colour" in err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["crop_row_001.txt", "crop_row_003.txt"]
    assert "wrote 2 of 3 results" in out


def test_predict_one_pixel_image_is_named(tmp_path, capsys):
    images = image_folder(tmp_path)
    write_colour_image(images / "crop_row_004.png", shape=(1, 1))
    status, out, err = cli(capsys, "predict", images, tmp_path / "out")
    assert status == 2
    assert "crop_row_004.png" in err and "1x1 px" in err and "Traceback" not in err
    assert len(list((tmp_path / "out").iterdir())) == 3


def test_predict_unreadable_image_does_not_stop_the_run(tmp_path, capsys):
    # Tests run as root, where chmod 000 does not stop reading: a link to itself
    # fails to open with ELOOP, a real operating-system error.
    images = image_folder(tmp_path)
    (images / "crop_row_002.JPG").unlink()
    (images / "crop_row_002.JPG").symlink_to("crop_row_002.JPG")
    status, out, err = cli(capsys, "predict", images, tmp_path / "out")
    assert status == 2
    assert "crop_row_002.JPG" in err and "cannot read image" in err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["crop_row_001.txt", "crop_row_003.txt"]


def test_predict_permission_denied_does_not_stop_the_run(tmp_path, capsys, monkeypatch):
    # EACCES, which chmod 000 gives a non-root user, simulated at the read itself.
    images = image_folder(tmp_path)
    read_bytes = crbd.Path.read_bytes

    def denied(self):
        if self.name == "crop_row_001.JPG":
            raise PermissionError(13, "Permission denied", str(self))
        return read_bytes(self)

    monkeypatch.setattr(crbd.Path, "read_bytes", denied)
    status, out, err = cli(capsys, "predict", images, tmp_path / "out")
    assert status == 2
    assert "crop_row_001.JPG" in err and "Permission denied" in err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["crop_row_002.txt", "crop_row_003.txt"]


def test_predict_deletes_the_stale_result_of_a_failed_image(tmp_path, capsys):
    images = image_folder(tmp_path)
    out_dir = tmp_path / "out"
    assert cli(capsys, "predict", images, out_dir)[0] == 0
    (images / "crop_row_003.JPG").write_bytes(b"no longer an image")
    status, out, err = cli(capsys, "predict", images, out_dir)
    assert status == 2 and "crop_row_003.JPG" in err and "deleted its earlier result" in err
    assert sorted(p.name for p in out_dir.iterdir()) == ["crop_row_001.txt", "crop_row_002.txt"]


def test_predict_refuses_a_folder_with_other_results(tmp_path, capsys):
    images = image_folder(tmp_path)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    crbd.write_rows(out_dir / "crop_row_099.txt", np.tile([100.0, 160.0, 220.0], (240, 1)))
    status, out, err = cli(capsys, "predict", images, out_dir)
    assert status == 2
    assert "crop_row_099.txt" in err and "--overwrite" in err
    assert [p.name for p in out_dir.iterdir()] == ["crop_row_099.txt"]  # nothing written
    status, out, err = cli(capsys, "predict", images, out_dir, "--overwrite")
    assert status == 0 and "deleted" in err and "crop_row_099.txt" in err
    assert sorted(p.name for p in out_dir.iterdir()) == ["crop_row_001.txt", "crop_row_002.txt", "crop_row_003.txt"]
    before = {p.name: p.read_bytes() for p in out_dir.iterdir()}
    assert cli(capsys, "predict", images, out_dir)[0] == 0  # a re-run into its own folder is fine
    assert {p.name: p.read_bytes() for p in out_dir.iterdir()} == before


def test_predict_refuses_a_folder_with_other_files(tmp_path, capsys):
    images = image_folder(tmp_path, numbers=(1,))
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "notes.md").write_text("mine")
    status, out, err = cli(capsys, "predict", images, out_dir)
    assert status == 2 and "notes.md" in err
    status, out, err = cli(capsys, "predict", images, out_dir, "--overwrite")
    assert status == 0
    assert sorted(p.name for p in out_dir.iterdir()) == ["crop_row_001.txt", "notes.md"]  # not a result: kept


def test_predict_overwrite_deletes_only_result_files_it_writes(tmp_path, capsys):
    images = image_folder(tmp_path, numbers=(1,))
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    rows = np.tile([100.0, 160.0, 220.0], (240, 1))
    crbd.write_rows(out_dir / "crop_row_099.txt", rows)             # a result of another image: deleted
    crbd.write_rows(out_dir / "crop_row_099.tmg", rows)             # TMGEM's: kept
    (out_dir / "crop_row_098.TXT").write_text("not a name predict writes")
    (out_dir / "notes.md").write_text("mine")
    status, out, err = cli(capsys, "predict", images, out_dir, "--overwrite")
    assert status == 0 and "deleted" in err and "crop_row_099.txt" in err
    assert sorted(p.name for p in out_dir.iterdir()) == ["crop_row_001.txt", "crop_row_098.TXT", "crop_row_099.tmg",
                                                         "notes.md"]
    with pytest.raises(SystemExit):
        crbd.main(["predict", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "crop_row_NNN.txt files of images not in images_dir are deleted" in text
    assert "no other file is replaced or deleted (a .tmg, notes)" in text


def test_internal_error_exits_1(tmp_path, capsys, monkeypatch):
    images = image_folder(tmp_path, numbers=(1,))

    def broken(rgb, **kwargs):
        raise RuntimeError("a bug")

    monkeypatch.setattr(crbd, "predict_rows", broken)
    status, out, err = cli(capsys, "predict", images, tmp_path / "out")
    assert status == 1
    assert "RuntimeError: a bug" in err and "internal error" in err


@pytest.mark.parametrize("stop, status", [(KeyboardInterrupt, 130), ("sigterm", 143)])
def test_a_stopped_predict_leaves_the_earlier_results_whole(tmp_path, capsys, monkeypatch, stop, status):
    # an interrupted --overwrite run left some results of the new run beside the others of the earlier one
    import signal

    images = image_folder(tmp_path)
    out_dir = tmp_path / "out"
    assert cli(capsys, "predict", images, out_dir)[0] == 0
    before = {p.name: p.read_bytes() for p in out_dir.iterdir()}
    real, calls = crbd.predict_rows, []

    def stops_on_the_third(rgb, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            if stop == "sigterm":
                signal.raise_signal(signal.SIGTERM)
            raise stop
        rows, fit = real(rgb, **kwargs)
        return rows + 7.0, fit                    # other results than the earlier run's

    monkeypatch.setattr(crbd, "predict_rows", stops_on_the_third)
    got, out, err = cli(capsys, "predict", images, out_dir, "--overwrite")
    assert got == status and "Traceback" not in err and f"the results in {out_dir} are as they were" in err
    assert {p.name: p.read_bytes() for p in out_dir.iterdir()} == before


def test_a_stop_while_predict_moves_its_results_in_waits_for_them(tmp_path, capsys, monkeypatch):
    # a SIGTERM among the renames ended the run with 143 and a folder of two runs
    import signal

    from rowlib.study.crbd import predictors

    images = image_folder(tmp_path)
    assert cli(capsys, "predict", images, tmp_path / "ref")[0] == 0
    real = predictors._commit_results

    def commit(*args):
        signal.raise_signal(signal.SIGTERM)
        return real(*args)

    monkeypatch.setattr(predictors, "_commit_results", commit)
    status, out, err = cli(capsys, "predict", images, tmp_path / "out")
    assert status == 0 and "wrote 3 of 3 results" in out and "stopped as the run ended" in err
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == {
        p.name: p.read_bytes() for p in (tmp_path / "ref").iterdir()}


@needs_crbd
def test_crbd_ground_truth_passes_the_horizon_check_and_its_cuts_do_not():
    for n in crbd.list_images(CRBD / "Images"):
        path = crbd.ground_truth_path(CRBD / "GT", n)
        gt = crbd.check_ground_truth(crbd.read_ground_truth(path), path=path)
        cut = GroundTruth(v0=190, c_px=gt.c_px[:50], d_px=gt.d_px[:50])
        with pytest.raises(crbd.CrbdError, match="looks cut"):
            crbd.check_ground_truth(cut)


def test_notebook_08_runs_without_the_benchmark_and_says_how_to_point_at_it(tmp_path, monkeypatch):
    # make figures on a fresh clone without CRBD: notebook 08 skips every real-image section, writes nothing,
    # and still shows the tuning tables that make tune committed
    papermill = pytest.importorskip("papermill")
    monkeypatch.setenv("ROWLIB_CRBD", str(tmp_path / "no_benchmark_here"))
    repo = Path(__file__).resolve().parents[1]
    out = tmp_path / "08.ipynb"
    before = sorted((repo / "results" / "08_real_images").iterdir())
    stamps = [p.stat().st_mtime_ns for p in before]
    papermill.execute_notebook(str(repo / "notebooks" / "08_real_images.ipynb"), str(out), kernel_name="python3",
                               cwd=str(repo), progress_bar=False)
    text = out.read_text()
    assert "Skipping every section of this notebook" in text and "ROWLIB_CRBD" in text
    assert sorted((repo / "results" / "08_real_images").iterdir()) == before
    assert [p.stat().st_mtime_ns for p in before] == stamps


# --- the paper's methods on a camera calibrated from each photograph (rowlib.mount) -------------------------


@pytest.fixture(scope="module")
def yawed_photos():
    """Three twin photographs of an unseen mount (1.0 m, 40 deg, ideal lens) whose rows run 2-6 deg off the
    optical axis, as CRBD's do, with their ground truth in the benchmark's form."""
    from rowlib import Camera, Crop
    from rowlib.study.scenes import scene_ground_truth
    from rowlib.twin import FieldTwin, TwinConfig

    twin = FieldTwin(Camera(1.0, 40.0, (45.0, 60.0), (240, 320), (0.0,) * 5), Crop.soybean(),
                     TwinConfig(plants="top", vp_noise_deg=6.0, distorted=False, seed=5))
    out = []
    for index in range(40):
        frame = twin.render(0.08, index=index)
        if abs(frame.params["yaw_deg"]) >= 2.0:
            out.append((frame.rgb, scene_ground_truth(twin, 0.08, frame.params["yaw_deg"])))
        if len(out) == 3:
            return out
    raise AssertionError("no yawed frame")


@pytest.mark.parametrize("method", ["pattern", "single", "multiband"])
def test_the_papers_methods_on_a_calibrated_photograph_find_its_yawed_rows(yawed_photos, method):
    rgb, gt = yawed_photos[0]
    pred = crbd.predict_with_method(rgb, method)
    assert pred.mount.status == "used" and abs(pred.mount.yaw_deg) >= 1.5
    assert pred.rows_x.shape == (240, 3) and np.all(np.diff(pred.rows_x[-1]) > 0)
    assert crda(pred.rows_x, gt) >= 0.7
    with pytest.raises(ValueError, match="lines is for the pattern method"):
        crbd.predict_with_method(rgb, "single", lines=20)


def test_a_mount_the_method_cannot_build_on_is_refused_not_a_crash(yawed_photos, monkeypatch):
    # 11 of the 500 twin scenes of make scenes calibrate to a camera below the maize plants, or to an image
    # whose bottom sees no ground: the method's own check used to end crbd predict with an internal error
    from rowlib import Camera
    from rowlib.study.crbd import predictors

    real = predictors._ALGORITHMS["pattern"]
    paper = Camera.paper().height_m

    def picky(camera, crop, **options):
        if camera.height_m != paper:
            raise ValueError(f"plant_height_m must be in [0, camera height {camera.height_m} m), got 0.5")
        return real(camera, crop, **options)

    monkeypatch.setitem(predictors._ALGORITHMS, "pattern", picky)
    rgb, _ = yawed_photos[0]
    pred = crbd.predict_with_method(rgb, "pattern")
    assert pred.mount.status.startswith("impossible geometry: plant_height_m must be in")
    assert pred.confidence == 0.0 and pred.camera.height_m == paper
    assert pred.rows_x.shape == (240, 3) and np.isfinite(pred.rows_x).all()


def test_the_halves_agreement_is_eq2_lowered_by_the_halves_offsets(yawed_photos, monkeypatch):
    import dataclasses

    from rowlib.measurement import Measurement
    from rowlib.study.crbd import compare

    rgb, _ = yawed_photos[0]
    pred = crbd.predict_with_method(rgb, "pattern")
    value = compare.halves_agreement(pred)
    assert 0.0 < value <= pred.measurement.confidence         # of Eq. (2), the method's own
    assert compare.halves_agreement(dataclasses.replace(pred, measurement=Measurement(0.0, 0.0))) == 0.0
    # halves whose offsets are half a row spacing apart agree not at all
    offsets = iter([0.0, crbd.NOMINAL_CROP.row_spacing_m / 2])
    monkeypatch.setattr("rowlib.pattern.PatternMatcher.measure",
                        lambda self, mask: Measurement(next(offsets), 0.5))
    assert compare.halves_agreement(pred) == 0.0


def test_the_calibrated_pipelines_confidence_is_the_methods_times_the_calibrations_fit(yawed_photos):
    import dataclasses

    rgb, _ = yawed_photos[0]
    pred = crbd.predict_with_method(rgb, "pattern")
    residual = pred.mount.residual_px
    assert pred.mount.status == "used" and residual > 0
    assert pred.confidence == pytest.approx(pred.measurement.confidence * np.exp(-residual / crbd.FIT_TRUST_PX))
    # straight rows that fit exactly keep the method's confidence; a refused mount (no fit) gives 0
    exact = dataclasses.replace(pred, mount=dataclasses.replace(pred.mount, residual_px=0.0))
    assert exact.confidence == pred.measurement.confidence
    assert dataclasses.replace(pred, mount=dataclasses.replace(pred.mount, residual_px=float("nan"))).confidence == 0.0


def test_predict_method_writes_rows_and_confidences_and_selfcal_removes_them(tmp_path, yawed_photos, capsys):
    import cv2

    images = tmp_path / "Images"
    images.mkdir()
    for n, (rgb, _) in enumerate(yawed_photos[:2], start=1):
        cv2.imwrite(str(images / f"crop_row_{n:03d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    out_dir = tmp_path / "out"
    status, out, err = cli(capsys, "predict", images, out_dir, "--method", "pattern", "--lines", "20")
    assert status == 0, err
    lines = (out_dir / crbd.CONFIDENCE_NAME).read_text().splitlines()
    assert [line.split("\t")[0] for line in lines] == ["crop_row_001.txt", "crop_row_002.txt"]
    assert all(0.0 <= float(line.split("\t")[1]) <= 1.0 and line.split("\t")[2] == "used" for line in lines)
    assert crbd.read_rows(out_dir / "crop_row_001.txt").shape == (240, 3)
    status, out, err = cli(capsys, "predict", images, out_dir)             # the default method, same folder
    assert status == 0, err
    assert sorted(p.name for p in out_dir.iterdir()) == ["crop_row_001.txt", "crop_row_002.txt"]
    status, out, err = cli(capsys, "predict", images, out_dir, "--method", "single", "--lines", "20")
    assert status == 2 and "--lines is for --method pattern" in err


def test_method_summary_reads_notebook_06s_thresholds(tmp_path, yawed_photos):
    import pandas as pd

    root = tmp_path / "crbd"
    (root / "Images").mkdir(parents=True)
    (root / "GT").mkdir()
    import cv2

    for n, (rgb, gt) in enumerate(yawed_photos, start=1):
        cv2.imwrite(str(root / "Images" / f"crop_row_{n:03d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        crbd.write_ground_truth(root / "GT" / f"crop_row_{n:03d}.crp", gt)
    per_image = crbd.compare_methods(root, variants=["Pattern, All Lines", "Hist (single)"])
    assert list(per_image.method.unique()) == ["Pattern, All Lines", "Hist (single)"] and len(per_image) == 6
    summary = crbd.method_summary(per_image)
    table = pd.read_csv(crbd.REPO_ROOT / "results" / "tables" / "confidence_thresholds.csv")
    expected = table[(table.algorithm == "Pattern") & (table.variant == "All Lines")].threshold.iloc[0]
    assert summary.loc["Pattern, All Lines", "threshold"] == pytest.approx(expected)
    row = summary.loc["Hist (single)"]
    assert row.n_images == 3 and row.mean_crda == pytest.approx(per_image[per_image.method == "Hist (single)"].crda.mean())
    assert row.oof_mean_crda == pytest.approx(row.mean_crda)   # folds 1, 2, 3 of one image each: their mean
    with pytest.raises(ValueError, match="variants must be labels"):
        crbd.compare_methods(root, variants=["pattern"])


def test_predict_with_method_plant_size_auto_reads_its_own_volume(yawed_photos):
    # the photographs are soybean and the method assumes maize: the volume read from the frame is not
    # maize's, so the auto template scores the photograph otherwise than the nominal one
    rgb, gt = yawed_photos[0]
    nominal = crbd.predict_with_method(rgb, "pattern", lines=20)
    auto = crbd.predict_with_method(rgb, "pattern", lines=20, plant_size="auto")
    assert auto.mount.status == "used" and crda(auto.rows_x, gt) >= 0.7
    assert auto.confidence != nominal.confidence
    with pytest.raises(ValueError, match="plant_size is for the pattern method"):
        crbd.predict_with_method(rgb, "single", plant_size="auto")
    with pytest.raises(ValueError, match="plant_size"):
        crbd.predict_with_method(rgb, "pattern", plant_size="large")


def test_predict_plant_size_option(tmp_path, yawed_photos, capsys):
    import cv2

    images = tmp_path / "Images"
    images.mkdir()
    cv2.imwrite(str(images / "crop_row_001.png"), cv2.cvtColor(yawed_photos[0][0], cv2.COLOR_RGB2BGR))
    confidences = {}
    for size in ("nominal", "auto"):
        out_dir = tmp_path / size
        status, out, err = cli(capsys, "predict", images, out_dir, "--method", "pattern", "--plant-size", size)
        assert status == 0, err
        confidences[size] = (out_dir / crbd.CONFIDENCE_NAME).read_text().split("\t")[1]
    assert confidences["nominal"] != confidences["auto"]
    status, out, err = cli(capsys, "predict", images, tmp_path / "x", "--method", "single", "--plant-size", "auto")
    assert status == 2 and "--plant-size is for --method pattern" in err and not (tmp_path / "x").exists()


def test_the_registered_rule_replaces_eq2_only_by_a_margin_on_the_scenes():
    from rowlib.study.crbd import compare

    assert compare.fit_trust(0.0, 2.0) == 1.0 and compare.fit_trust(float("nan"), 2.0) == 0.0
    assert abs(compare.fit_trust(2.0, 2.0) - np.exp(-1.0)) < 1e-12
    rho = {"eq2": 0.33, "agreement": 0.9, "fit_1": 0.34, "fit_2": 0.345, "fit_4": 0.30, "fit_8": 0.33}
    assert compare.choose_confidence(rho) == "eq2"            # 0.015 above: not enough; agreement is no candidate
    rho["fit_4"] = 0.36
    assert compare.choose_confidence(rho) == "fit_4"


def test_method_summary_reports_the_share_accepted_at_the_scenes_threshold(tmp_path):
    import shutil

    import pandas as pd
    from rowlib.study.crbd import compare

    for name in ("confidence_thresholds.csv", "tuning_confidence.csv"):
        shutil.copy(crbd.REPO_ROOT / "results" / "tables" / name, tmp_path / name)
    per_image = pd.DataFrame(dict(method=["Pattern, All Lines"] * 4 + ["self-calibrating pattern"] * 4,
                                  image=[1, 2, 3, 4] * 2, fold=[1, 2, 3, 4] * 2,
                                  crda=[0.9, 0.8, 0.4, 0.3] * 2, confidence=[0.05, 0.04, 0.01, 0.0] * 2,
                                  mount=["used"] * 4 + [""] * 4))
    summary = compare.method_summary(per_image, tables_dir=tmp_path)      # no table of the scenes' thresholds
    assert np.isnan(summary.loc["Pattern, All Lines", "threshold_scenes"])
    row = summary.loc["self-calibrating pattern"]
    assert row.threshold_scenes == row.threshold and row.accepted_share_scenes == row.accepted_share
    pd.DataFrame(dict(method=["Pattern, All Lines"], threshold=[0.03])).to_csv(
        tmp_path / compare.CALIBRATED_THRESHOLDS, index=False)
    row = compare.method_summary(per_image, tables_dir=tmp_path).loc["Pattern, All Lines"]
    assert row.accepted_share == 0.0                                      # notebook 06's threshold: none
    assert row.threshold_scenes == 0.03 and row.accepted_share_scenes == 0.5
    assert row.crda_accepted_scenes == pytest.approx(0.85)
