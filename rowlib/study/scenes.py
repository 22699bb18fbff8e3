"""CRBD-like scenes from the twin: benchmark-style photographs with exact ground truth.

The self-calibrating method of :mod:`rowlib.selfcal` must be tuned without
fitting the 56 real photographs of CRBD's tuning split. This module renders
a seeded set of scenes in the benchmark's form instead: 320x240 images
``Images/crop_row_NNN.JPG``, their ground truth ``GT/crop_row_NNN.crp`` in the
benchmark's format (for every image row v from v0 to 239, ``c_v`` = x of the
central crop row relative to x = 160 and ``d_v`` = the row spacing in
pixels), a ``classification.tsv`` (1 straight, 2 curved rows) and a
``kinds.csv`` (image number -> kind of scene and every drawn parameter), so
that :func:`rowlib.study.crbd.evaluate` and ``python -m rowlib.study.crbd
score`` run on them unchanged.

Each scene draws an unknown camera (height, tilt, field of view, lens
distortion), a field (row spacing, plant spacing, plant size as the growth
stage, missing plants, weeds, yaw and curvature of the rows, lateral offset)
from ranges, and one kind of hard case (:data:`KINDS`), taken in turn:

- ``straight``, ``curved`` (rows bending sideways as ``k (Y - Y_pivot)**2``
  on the ground, :attr:`rowlib.twin.TwinConfig.row_curvature_per_m`),
  ``curved_narrow`` (strong bend at narrow spacing);
- ``seedlings`` (plants a tenth of the spacing wide), ``dense`` (a canopy:
  plants wider than the gap between them);
- ``weeds`` (15-40 % of the inter-row), ``shadow`` (a deep soft-edged shadow
  across the view);
- ``tracks`` (a pair of tyre tracks on the ground, soil-coloured or darker,
  along or across the rows; no plants on them);
- ``grass_top`` (a headland of grass at the top of the view: the ground
  truth starts below it, as CRBD's v0), ``grass_side`` (a grass margin along
  the left or right edge).

Ground truth. With a pinhole camera without roll an image row is a line of
constant ground distance Y, on which ground X maps linearly to u: parallel
rows are then exactly equally spaced on every image row, straight or curved,
and CRBD's model ``x = 160 + c_v + i d_v`` is exact. The ground truth takes
the central row (the sowing line nearest the image centre on the bottom row,
the same line on every image row) and its two neighbours, projected through
the camera with its lens distortion, ``c_v = x_0 - 160`` and
``d_v = (x_1 - x_-1) / 2``; with a distorted lens the outer rows deviate
slightly from equal spacing (the central row stays exact). A drawn bend that
takes the central row out of the view (the camera looks along the rows) is
halved until the row stays in (``row_curvature_per_m`` in ``kinds.csv`` is
the one rendered). Pixel-centre
coordinates, as the predictions of :func:`rowlib.study.crbd.rows_from_fit`.

Not in the scenes: camera roll, uneven ground, standing plants (the twin's
flat plants), crops other than the twin's maize and soybean sprites.

Command line (``make scenes``)::

    python -m rowlib.study.scenes OUT_DIR [--n 500] [--seed 0] [--overwrite]

Determinism: scene ``n`` of seed ``s`` depends only on ``(s, n)``; the same
arguments give the same bytes.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import math
import sys
from pathlib import Path

import cv2
import numpy as np

from .._io import atomic_write
from .._validate import check_int
from ..camera import Camera
from ..crop import Crop
from ..twin import FieldTwin, TwinConfig
from .._args import int_at_least, output_folder
from .crbd import IMAGE_SIZE, GroundTruth, write_ground_truth

__all__ = ["KINDS", "Scene", "draw_scene", "render_scene", "scene_ground_truth", "write_scenes", "main"]

#: The kinds of scene, taken in turn by image number (scene n is ``KINDS[n % len(KINDS)]``).
KINDS = ("straight", "curved", "curved_narrow", "seedlings", "dense", "weeds", "shadow", "tracks",
         "grass_top", "grass_side")

#: JPEG quality of the written images (CRBD's are JPEG photographs).
JPEG_QUALITY = 90

#: The top ray of the view stays at least this far below the horizon (degrees):
#: CRBD's views hold no sky, and the ground truth must be visible to the top.
_MIN_TOP_RAY_DEG = 7.0


@dataclasses.dataclass(frozen=True)
class Scene:
    """One rendered scene.

    Attributes
    ----------
    number : int
        Image number NNN.
    rgb : (240, 320, 3) uint8 ndarray
    gt : GroundTruth
        Its ground truth (the benchmark's form).
    params : dict
        The kind and every drawn parameter (a row of ``kinds.csv``).
    """

    number: int
    rgb: np.ndarray
    gt: GroundTruth
    params: dict


def _rng(seed, number, stream):
    return np.random.default_rng([int(seed), int(number), int(stream), 0x5CE7E5])


def draw_scene(number: int, *, seed: int = 0) -> dict:
    """The parameters of scene ``number`` (kind, camera, field, hard case).

    Returns
    -------
    params : dict
        ``kind`` and the drawn values, units in the names (see ``kinds.csv``).
    """
    number = check_int(number, "number", 0)
    seed = check_int(seed, "seed", 0)
    kind = KINDS[number % len(KINDS)]
    rng = _rng(seed, number, 0)
    u = rng.uniform
    crop = "soybean" if rng.random() < 0.5 else "maize"
    fov_h = u(45.0, 68.0)
    fov_v = math.degrees(2 * math.atan(0.75 * math.tan(math.radians(fov_h / 2))))  # square pixels, 4:3
    tilt = u(max(30.0, fov_v / 2 + _MIN_TOP_RAY_DEG), min(62.0, 85.0 - fov_v / 2))  # no sky, no nadir
    p = dict(
        image=number, kind=kind, crop_sprites=crop,
        camera_height_m=u(0.9, 1.9), tilt_deg=tilt, fov_h_deg=fov_h, fov_v_deg=fov_v, lens_k1=u(-0.15, 0.0),
        row_spacing_m=u(0.35, 0.8),
        plant_width_ratio=u(0.2, 0.5),   # plant width / row spacing
        missing=u(0.0, 0.12), weed_cover=u(0.0, 0.06), vp_noise_deg=8.0, row_curvature_per_m=0.0,
        shading=bool(rng.random() < 0.5),
    )
    p["plant_spacing_m"] = u(0.03, 0.08) if crop == "soybean" else u(0.12, 0.25)
    if rng.random() < 0.6:               # most CRBD rows bend a little
        p["row_curvature_per_m"] = u(-0.025, 0.025)
    extra = dict(shadow_depth=0.0, track_angle_deg=np.nan, track_width_m=np.nan, track_dark=np.nan,
                 grass_top_px=0, grass_side="", grass_side_px=0)
    if kind == "straight":
        p["row_curvature_per_m"] = 0.0
    elif kind == "curved":
        p["row_curvature_per_m"] = float(rng.choice([-1, 1]) * u(0.03, 0.08))
    elif kind == "curved_narrow":
        p["row_spacing_m"] = u(0.25, 0.42)
        p["row_curvature_per_m"] = float(rng.choice([-1, 1]) * u(0.05, 0.12))
    elif kind == "seedlings":
        p["plant_width_ratio"] = u(0.06, 0.15)
        p["missing"] = u(0.05, 0.25)
    elif kind == "dense":
        p["plant_width_ratio"] = u(0.55, 0.9)
    elif kind == "weeds":
        p["weed_cover"] = u(0.15, 0.4)
    elif kind == "shadow":
        extra["shadow_depth"] = u(0.35, 0.65)
    elif kind == "tracks":
        extra["track_angle_deg"] = float(u(0.0, 8.0) if rng.random() < 0.4 else u(25.0, 90.0))
        extra["track_width_m"] = u(0.25, 0.5)
        extra["track_dark"] = u(0.5, 1.05)  # gain on the soil colour: darker, or soil-coloured
    elif kind == "grass_top":
        extra["grass_top_px"] = int(rng.integers(20, 80))
    elif kind == "grass_side":
        extra["grass_side"] = "left" if rng.random() < 0.5 else "right"
        extra["grass_side_px"] = int(rng.integers(30, 90))
    p.update(extra)
    p["plant_height_m"] = p["plant_width_ratio"] * p["row_spacing_m"] * u(1.0, 1.6)
    p["offset_m"] = u(-0.5, 0.5) * p["row_spacing_m"]
    p["twin_seed"] = int(seed)
    return p


def _twin(p) -> FieldTwin:
    h, w = IMAGE_SIZE
    camera = Camera(p["camera_height_m"], p["tilt_deg"], (p["fov_v_deg"], p["fov_h_deg"]), (h, w),
                    (p["lens_k1"], 0.0, 0.0, 0.0, 0.0))
    s = p["row_spacing_m"]
    crop = Crop(p["crop_sprites"], s, p["plant_spacing_m"], p["plant_height_m"], p["plant_width_ratio"] * s)
    config = TwinConfig(weed_cover=p["weed_cover"], missing=p["missing"], vp_noise_deg=p["vp_noise_deg"],
                        row_curvature_per_m=p["row_curvature_per_m"], shading=p["shading"], seed=p["twin_seed"])
    return FieldTwin(camera, crop, config)


def scene_ground_truth(twin: FieldTwin, offset_m: float, yaw_deg: float, *, v0: int = 0) -> GroundTruth:
    """CRBD ground truth of a twin frame: central row and spacing on image rows v0 .. H-1.

    The central row is the sowing line nearest the image centre on the
    bottom row; it and its two neighbours are projected through the
    twin's camera (with its lens distortion when the twin applies it), and
    on each image row ``c_v = x_0 - W/2``, ``d_v = (x_1 - x_-1) / 2``.

    Parameters
    ----------
    twin : FieldTwin
    offset_m, yaw_deg : float
        The frame's offset and yaw (``frame.params["yaw_deg"]``).
    v0 : int
        First image row with ground truth, in [0, H).

    Returns
    -------
    gt : GroundTruth

    Raises
    ------
    ValueError
        If ``v0`` is out of range, or a row does not cross every image row
        from v0 down (the view holds the horizon, or the rows run out of it).
    """
    h, w = twin.camera.size
    v0 = check_int(v0, "v0", 0)
    if v0 >= h:
        raise ValueError(f"v0 must be in [0, {h}), got v0={v0}")
    cam = twin.camera
    _, y_top = cam.image_to_ground(np.array([0.0, w - 1.0]), np.array([0.0, 0.0]), distorted=twin.distorted)
    if not np.isfinite(y_top).all():
        raise ValueError("the view holds the horizon: the rows' ground truth needs ground up to the top row")
    # ground distances of the pinhole image rows from well above the top to well below the bottom
    # (a barrel lens sees beyond the pinhole frame), evenly in the image
    v_pin = np.linspace(-0.25 * h, 1.25 * h, 6000)
    _, ys = cam.image_to_ground(np.full_like(v_pin, cam.cx), v_pin, distorted=False)
    ys = ys[np.isfinite(ys) & (ys < 2.0 * float(np.max(y_top)))]
    v_img = np.arange(v0, h, dtype=float)
    # where the lens model folds back (d(r (1 + k1 r^2 + k2 r^4)) / dr = 0), points are not imaged
    k1, k2 = cam.dist[0], cam.dist[1]
    r2 = np.linspace(0.0, 16.0, 16001)
    slope = 1 + 3 * k1 * r2 + 5 * k2 * r2 * r2
    r2_max = 0.9 * float(r2[np.argmax(slope <= 0)]) if twin.distorted and (slope <= 0).any() else 4.0
    r2_max = min(r2_max, 4.0)  # within about 63 degrees of the optical axis

    def x_on_rows(k):
        X = twin.sowing_line_x_m(k, ys, offset_m, yaw_deg)
        u_pin, v_pin_k = cam.ground_to_image(X, ys, distorted=False)
        r2_k = ((u_pin - cam.cx) / cam.fx) ** 2 + ((v_pin_k - cam.cy) / cam.fy) ** 2
        u, v = cam.ground_to_image(X, ys, distorted=twin.distorted)
        ok = np.isfinite(u) & np.isfinite(v) & (r2_k < r2_max)
        u, v = u[ok], v[ok]
        order = np.argsort(v)
        u, v = u[order], v[order]
        if v.size < 2 or v[0] > v_img[0] or v[-1] < v_img[-1] or (np.diff(v) <= 0).any():
            raise ValueError(f"sowing line {k} does not cross image rows {v0}..{h - 1} once each")
        return np.interp(v_img, v, u)

    # the sowing line nearest the image centre on the bottom row
    s = twin.crop.row_spacing_m
    _, _, xb = _bottom_ground_x(twin, offset_m, yaw_deg)
    k0 = int(np.rint((xb - offset_m) / s - 0.5))
    xs = [x_on_rows(k) for k in (k0 - 1, k0, k0 + 1)]
    k_best = min(range(k0 - 1, k0 + 2), key=lambda k: abs(xs[k - k0 + 1][-1] - (w - 1) / 2))
    if k_best != k0:
        k0 = k_best
        xs = [x_on_rows(k) for k in (k0 - 1, k0, k0 + 1)]
    d = (xs[2] - xs[0]) / 2
    if (d <= 0).any():
        raise ValueError("the rows' spacing is not positive on every image row")
    return GroundTruth(v0=v0, c_px=xs[1] - w / 2, d_px=d, width_px=w)


def _bottom_ground_x(twin, offset_m, yaw_deg):
    """Ground (X, Y) of the bottom row's centre, and the X there of row lines relative to the image centre."""
    h, w = twin.camera.size
    X, Y = twin.camera.image_to_ground(np.array([(w - 1) / 2]), np.array([h - 1.0]), distorted=twin.distorted)
    X, Y = float(X[0]), float(Y[0])
    lateral = twin.sowing_line_x_m(0, np.array([Y]), 0.0, yaw_deg)[0] - 0.5 * twin.crop.row_spacing_m
    return X, Y, X - lateral


def _soil_colour(rgb, mask):
    soil = rgb[~mask]
    return np.median(soil.reshape(-1, 3), axis=0).astype(np.float32) if soil.size else np.float32([120, 95, 75])


def _grass(rng, shape):
    """A grass texture: green, fine vertical blades, some brighter tips."""
    h, w = shape
    base = np.float32([rng.uniform(55, 95), rng.uniform(95, 140), rng.uniform(30, 60)])
    blades = cv2.resize(rng.normal(0, 1, (max(h // 3, 1), w)).astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    patches = cv2.resize(rng.normal(0, 1, (h // 16 + 2, w // 16 + 2)).astype(np.float32), (w, h),
                         interpolation=cv2.INTER_CUBIC)
    tex = 1.0 + 0.16 * blades[..., None] + 0.10 * patches[..., None]
    return base[None, None, :] * tex


def _soft(d, width):
    return 0.5 * (1.0 + np.tanh(d / max(width, 1e-6)))


def _apply_kind(rgb, plant, twin, p, rng):
    """The hard case of the kind, painted on the twin's frame (float RGB, in place); returns v0."""
    h, w = rgb.shape[:2]
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float32)
    v0 = 0
    if p["kind"] == "shadow":
        ang = rng.uniform(0, 2 * math.pi)
        d = (uu - rng.uniform(0.2, 0.8) * w) * math.cos(ang) + (vv - rng.uniform(0.2, 0.8) * h) * math.sin(ang)
        edge = _soft(d, rng.uniform(2.0, 8.0))[..., None]
        gain = 1.0 - p["shadow_depth"] * edge
        cool = np.concatenate([1 - 0.12 * edge, 1 - 0.04 * edge, 1 + 0.10 * edge], axis=-1)
        rgb *= gain * cool
    elif p["kind"] == "tracks":
        X, Y = twin.camera.image_to_ground(uu.astype(float), vv.astype(float), distorted=twin.distorted)
        ang = math.radians(p["track_angle_deg"])
        # tracks at angle ang to the rows (0: along), a pair one gauge apart, through a point near the view's centre
        _, yc = twin.camera.image_to_ground(np.array([(w - 1) / 2]), np.array([h * rng.uniform(0.35, 0.8)]),
                                            distorted=twin.distorted)
        xc = rng.uniform(-0.4, 0.4)
        across = (X - xc) * math.cos(ang) - (Y - float(yc[0])) * math.sin(ang)
        along = (X - xc) * math.sin(ang) + (Y - float(yc[0])) * math.cos(ang)
        gauge = rng.uniform(1.4, 1.9)
        half = p["track_width_m"] / 2
        inside = np.zeros((h, w), np.float32)
        for centre in (-gauge / 2, gauge / 2):
            dist = np.abs(across - centre)
            inside = np.maximum(inside, np.nan_to_num(_soft(half - dist, 0.015), nan=0.0).astype(np.float32))
        tread = 1.0 + 0.12 * np.sign(np.sin(2 * math.pi * np.nan_to_num(along) / 0.12))
        colour = _soil_colour(rgb, plant) * np.float32(p["track_dark"])
        noise = 1.0 + 0.05 * rng.normal(0, 1, (h, w))
        track = colour[None, None, :] * (tread * noise).astype(np.float32)[..., None]
        a = inside[..., None]
        rgb *= 1.0 - a
        rgb += a * track
    elif p["kind"] == "grass_top":
        edge_v = p["grass_top_px"] + 6.0 * np.sin(2 * math.pi * (uu[0] / w * rng.uniform(0.5, 2.0) + rng.uniform()))
        edge_v += rng.normal(0, 1.5, w).astype(np.float32)
        a = _soft(edge_v[None, :] - vv, 1.0)[..., None]
        rgb *= 1.0 - a
        rgb += a * _grass(rng, (h, w))
        v0 = int(min(math.ceil(float(edge_v.max())) + 3, h - 40))
    elif p["kind"] == "grass_side":
        # a field margin: wider at the bottom, narrowing towards the top with the perspective
        width = p["grass_side_px"] * (0.45 + 0.55 * vv / (h - 1)) + 4.0 * np.sin(vv / rng.uniform(6, 14))
        d = width - (uu if p["grass_side"] == "left" else (w - 1 - uu))
        a = _soft(d, 1.5)[..., None]
        rgb *= 1.0 - a
        rgb += a * _grass(rng, (h, w))
    return v0


def render_scene(number: int, *, seed: int = 0) -> Scene:
    """Render scene ``number`` of the set of ``seed`` (see the module docstring).

    Returns
    -------
    scene : Scene
    """
    p = draw_scene(number, seed=seed)
    # A bend that takes the central row out of the view (the camera looks along the rows) is halved
    # until it stays in; the yaw is the render's first draw, the same for every curvature.
    for _ in range(6):
        twin = _twin(p)
        frame = twin.render(p["offset_m"], index=number)
        p["yaw_deg"] = float(frame.params["yaw_deg"])
        try:
            x0 = scene_ground_truth(twin, p["offset_m"], p["yaw_deg"]).row_x(0)
            if 0 <= x0.min() and x0.max() <= IMAGE_SIZE[1] - 1:
                break
        except ValueError:
            pass
        p["row_curvature_per_m"] /= 2
    rng = _rng(seed, number, 1)
    rgb = frame.rgb.astype(np.float32)
    v0 = _apply_kind(rgb, frame.mask_crop | frame.mask_weed, twin, p, rng)
    rgb *= np.float32(rng.uniform(0.85, 1.15))   # exposure
    rgb = np.clip(rgb + rng.normal(0.0, 1.5, rgb.shape).astype(np.float32), 0, 255).astype(np.uint8)
    gt = scene_ground_truth(twin, p["offset_m"], p["yaw_deg"], v0=v0)
    p["v0"] = v0
    p["spacing_bottom_px"] = float(gt.d_px[-1])
    p["spacing_top_px"] = float(gt.d_px[0])
    p["curved"] = bool(p["row_curvature_per_m"] != 0.0)
    return Scene(number=int(number), rgb=rgb, gt=gt, params=p)


def _encode_jpeg(rgb):
    ok, buf = cv2.imencode(".JPG", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:  # pragma: no cover - OpenCV always encodes a uint8 image
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


def write_scenes(out_dir, n_scenes: int, *, seed: int = 0, first: int = 1, overwrite: bool = False,
                 progress=None) -> list[dict]:
    """Render ``n_scenes`` scenes into a CRBD-like folder.

    Writes ``Images/crop_row_NNN.JPG``, ``GT/crop_row_NNN.crp``,
    ``classification.tsv`` and ``kinds.csv`` (one row per image: the kind and
    every drawn parameter), each file atomically.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created if missing).
    n_scenes : int
        Number of scenes, >= 1; numbered ``first .. first + n_scenes - 1``.
    seed : int
        Seed of the set, >= 0.
    first : int
        First image number, >= 0.
    overwrite : bool
        Allow an ``out_dir`` that already holds ``Images/`` or ``GT/``
        (its other scenes' files are deleted, so the folder holds this set only).
    progress : callable, optional
        Called as ``progress(number)`` after each scene.

    Returns
    -------
    rows : list of dict
        The rows of ``kinds.csv``.

    Raises
    ------
    ValueError
        On a bad argument, or an ``out_dir`` holding a set without ``overwrite``.
    """
    n_scenes = check_int(n_scenes, "n_scenes", 1)
    seed = check_int(seed, "seed", 0)
    first = check_int(first, "first", 0)
    if first + n_scenes - 1 > 999:
        raise ValueError(f"image numbers must stay <= 999 (crop_row_NNN), got first={first}, n_scenes={n_scenes}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir must be a folder, got out_dir={str(out)!r} (a file)")
    images, gts = out / "Images", out / "GT"
    if (images.exists() or gts.exists()) and not overwrite:
        raise ValueError(f"out_dir={str(out)!r} already holds a set of scenes (Images/ or GT/): "
                         "pass overwrite=True (--overwrite) to replace it")
    images.mkdir(parents=True, exist_ok=True)
    gts.mkdir(parents=True, exist_ok=True)
    rows = []
    for number in range(first, first + n_scenes):
        scene = render_scene(number, seed=seed)
        data = _encode_jpeg(scene.rgb)
        atomic_write(images / f"crop_row_{number:03d}.JPG", lambda tmp: tmp.write_bytes(data))
        write_ground_truth(gts / f"crop_row_{number:03d}.crp", scene.gt)
        rows.append(scene.params)
        if progress is not None:
            progress(number)
    keep = {f"crop_row_{n:03d}" for n in range(first, first + n_scenes)}
    for folder in (images, gts):
        for path in folder.iterdir():
            if path.stem not in keep and path.name.startswith("crop_row_"):
                path.unlink()
    cls = "".join(f"crop_row_{r['image']:03d}.JPG\t{2 if r['curved'] else 1}\n" for r in rows)
    atomic_write(out / "classification.tsv", lambda tmp: tmp.write_text(cls))
    buf = io.StringIO()
    fields = list(rows[0])
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    text = buf.getvalue()
    atomic_write(out / "kinds.csv", lambda tmp: tmp.write_text(text))
    return rows


def read_kinds(folder):
    """``kinds.csv`` of a scene folder as a pandas DataFrame indexed by image number."""
    import pandas as pd

    path = Path(folder) / "kinds.csv"
    if not path.is_file():
        raise ValueError(f"no kinds.csv in folder={str(folder)!r} (write it with write_scenes)")
    return pd.read_csv(path, keep_default_na=False, na_values=["nan"]).set_index("image")


def main(argv=None) -> int:
    """Command line: ``python -m rowlib.study.scenes OUT_DIR [--n 500] [--seed 0] [--overwrite]``."""
    parser = argparse.ArgumentParser(prog="python -m rowlib.study.scenes", description=__doc__.split("\n\n")[0])
    parser.add_argument("out_dir", help="folder for Images/, GT/, classification.tsv and kinds.csv")
    parser.add_argument("--n", type=int_at_least(1), default=500, help="number of scenes (default 500)")
    parser.add_argument("--seed", type=int_at_least(0), default=0, help="seed of the set (default 0)")
    parser.add_argument("--overwrite", action="store_true", help="replace a set already in out_dir")
    args = parser.parse_args(argv)
    try:
        output_folder(args.out_dir, "out_dir")
        rows = write_scenes(args.out_dir, args.n, seed=args.seed, overwrite=args.overwrite,
                            progress=(lambda n: print(f"\r{n}", end="", file=sys.stderr)) if sys.stderr.isatty() else None)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {len(rows)} scenes to {args.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
