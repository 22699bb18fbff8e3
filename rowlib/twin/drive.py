"""The video twin: one consistent field filmed by the moving camera (paper section 3.6).

:meth:`FieldTwin.render` draws every frame from its own random field. A
controller works on a video stream instead (section 3.6: "the position control
system will be an electromechanical real-time system operating on the video
stream of a camera"), where the same plants and weeds pass under the camera
from frame to frame. :func:`drive` (``FieldTwin.drive``) draws the field once
in field coordinates and films it:

* field coordinates: ``x`` across the rows (sowing lines at ``x = (k + 1/2) s``),
  ``y`` along them; at ``t = 0`` the camera's foot is at ``y = 0``, and it
  moves forward at ``speed_m_s``;
* the plants (with the twin's dither, double and missing plants), the weeds
  (the twin's sizes, in the inter-rows, their density set once so that a view
  holds the twin's ``weed_cover``) and the soil texture are fixed to the field;
* per frame only the pose changes, as in :meth:`FieldTwin.render`: a field
  point ``(x, y)`` is seen at ground ``Y = y - y_cam(t)`` ahead of the camera
  and ``X = x + offset(t) + tan(yaw(t)) (Y - pivot)`` across, so ``offset(t)``
  is the rows' lateral offset at the twin's pivot (``lateral_m``, the offset of
  ``render``) and ``yaw(t)`` their angle in the view;
* the light is coherent in time (:class:`_Light`, drawn once per drive): the
  shade is the shadow of things beside the field (a tree line, a hedge), soft
  stripes fixed to the ground that pass under the camera with it; the light
  flare is the lens's, fixed to the camera, and drifts slowly (a period of 8
  to 20 s) with the sun's reflections; only the sensor noise is drawn per
  frame. :meth:`FieldTwin.render` keeps its single frames' light, drawn anew.

The yaw. The single frames' random yaw (``vp_noise_deg``, uniform and
independent per frame) becomes a slow wander along the field: the sum of three
sines of the travelled distance, wavelengths 7, 13 and 29 m with random
phases, scaled to stay within ``+-vp_noise_deg`` (rows that are not quite
straight, a camera that sways). With ``kinematic_yaw`` (the default) the yaw
the lateral motion implies is added: a camera that moves sideways at
``d offset / dt`` while going forward at ``speed_m_s`` looks at the rows with
``tan(yaw) = (d offset / dt) / speed_m_s``. The twin has no row curvature, and
neither has the drive.

Anomalies (:class:`Anomaly`) change a stretch of the field: ``"rotated"``
(rows sown at an angle, the paper's Fig. 31 (e)), ``"headland"`` (no rows:
grass, i.e. weeds, anywhere across the view) and ``"gap"`` (no plants over a
distance; the weeds stay).

Randomness: the field is drawn from a generator seeded by ``(twin seed, index)``
of the drive, its light from another, each frame's noise from ``(twin seed,
index, frame)``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np

from .._io import atomic_write
from .field import apply_light, flare_image
from .._validate import check_choice, check_fraction, check_int, check_non_negative, check_positive

__all__ = ["drive", "Anomaly", "ANOMALIES", "TwinDrive", "YAW_WAVELENGTHS_M", "ground_motion_map"]

#: Kinds of :class:`Anomaly`.
ANOMALIES = ("rotated", "headland", "gap")

#: Wavelengths (metres of travel) of the slow yaw wander of a drive.
YAW_WAVELENGTHS_M = (7.0, 13.0, 29.0)

#: Grid spacing of the soil texture fixed to the field, metres: coarse and fine.
_SOIL_COARSE_M, _SOIL_FINE_M = 0.10, 0.015

# generator tags, so that a drive's draws never coincide with a frame of render
_FIELD_TAG, _FRAME_TAG, _CALIB_TAG, _LIGHT_TAG = 2**41, 2**41 + 1, 2**41 + 2, 2**41 + 3


@dataclasses.dataclass(frozen=True)
class Anomaly:
    """A stretch of the field that breaks the sowing pattern.

    Parameters
    ----------
    kind : {"rotated", "headland", "gap"}
        Rows sown at ``angle_deg`` to the others; no rows at all, grass
        (weeds) across the whole view at ``cover``; or no plants (the weeds
        of the inter-rows stay).
    start_m : float
        Field distance ``y`` where it begins, metres (the camera's foot is at
        0 at the first frame; the view reaches about 3.2 m ahead with the
        paper's camera).
    length_m : float
        Its length along the field, metres, > 0.
    angle_deg : float
        Angle of the rotated rows to the field's rows, degrees (``"rotated"`` only).
    cover : float
        Fraction of the ground the grass covers (``"headland"`` only), in [0, 0.95].
    """

    kind: str
    start_m: float
    length_m: float
    angle_deg: float = 30.0
    cover: float = 0.5

    def __post_init__(self):
        check_choice(self.kind, "kind", ANOMALIES)
        check_non_negative(self.start_m, "start_m")
        check_positive(self.length_m, "length_m")
        check_fraction(self.cover, "cover")
        if self.cover > 0.95:
            raise ValueError(f"cover must be <= 0.95, got cover={self.cover!r}")

    @property
    def end_m(self) -> float:
        """Field distance where it ends, metres."""
        return self.start_m + self.length_m


@dataclasses.dataclass(frozen=True)
class TwinDrive:
    """The frames of a drive and their ground truth.

    Attributes
    ----------
    frames : (n, H, W, 3) uint8 ndarray
        The captured images (RGB).
    t_s : (n,) float ndarray
        Time of each frame, seconds (``i / fps``).
    offset_m : (n,) float ndarray
        True lateral offset of the rows at the pivot, metres (as ``render``'s).
    yaw_deg : (n,) float ndarray
        The rows' yaw in the view, degrees.
    distance_m : (n,) float ndarray
        Field distance of the camera's foot, metres (``speed_m_s * t_s``).
    mask_crop, mask_weed : (n, H, W) bool ndarray
        Visible crop (headland grass counts as weed) and weed pixels.
    anomaly : (n,) str ndarray
        The kind of the :class:`Anomaly` under the pivot (where the offset is
        defined) in each frame, "" where there is none.
    weed_cover : (n,) float ndarray
        Achieved weed cover of each frame's inter-row, on the captured image
        (``render``'s params measure it on the canvas before the lens).
    plants_m : (m, 2) float ndarray
        Field ``(x, y)`` of every crop plant, metres.
    params : dict
        ``speed_m_s``, ``fps``, ``seed``, ``index``, ``weed_density_per_m2``
        (of the inter-row ground), ``anomalies``, ``kinematic_yaw``.
    """

    frames: np.ndarray
    t_s: np.ndarray
    offset_m: np.ndarray
    yaw_deg: np.ndarray
    distance_m: np.ndarray
    mask_crop: np.ndarray
    mask_weed: np.ndarray
    anomaly: np.ndarray
    weed_cover: np.ndarray
    plants_m: np.ndarray
    params: dict

    def __len__(self):
        return len(self.frames)

    def write_mp4(self, path) -> Path:
        """Write the frames as an MP4 video (OpenCV, ``mp4v``) at the drive's fps, atomically."""
        path = Path(path)
        h, w = self.frames.shape[1:3]

        def write(tmp: Path):
            # OpenCV picks the container from the file name: write an .mp4, then move it
            staging = tmp.with_name(tmp.name + ".mp4")
            writer = cv2.VideoWriter(str(staging), cv2.VideoWriter_fourcc(*"mp4v"), float(self.params["fps"]),
                                     (w, h))
            try:
                if not writer.isOpened():
                    raise OSError(f"OpenCV cannot write an mp4v video to {path}")
                for frame in self.frames:
                    writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            finally:
                writer.release()
            try:
                staging.replace(tmp)
            finally:
                staging.unlink(missing_ok=True)

        return atomic_write(path, write)


def _frame_values(lateral_m, t_s) -> np.ndarray:
    """``lateral_m`` (a function of time or one value per frame) at the frame times, checked."""
    n = t_s.size
    if callable(lateral_m):
        values = np.array([float(lateral_m(float(t))) for t in t_s])
    else:
        values = np.asarray(lateral_m, dtype=float)
        if values.shape != (n,):
            raise ValueError(f"lateral_m must be a function of time or hold one value per frame ({n}), "
                             f"got shape {values.shape}")
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise ValueError(f"lateral_m must be finite, got lateral_m={values[bad[0]]!r} at frame {int(bad[0])}")
    return values


def _yaw_wander_deg(rng, distance_m, amplitude_deg) -> np.ndarray:
    """Slow yaw along the field: three sines of the distance with random phases, within +-amplitude."""
    phases = rng.uniform(0.0, 2 * math.pi, len(YAW_WAVELENGTHS_M))
    waves = [np.sin(2 * math.pi * distance_m / lam + ph) for lam, ph in zip(YAW_WAVELENGTHS_M, phases)]
    return amplitude_deg * np.sum(waves, axis=0) / len(YAW_WAVELENGTHS_M)


class _Field:
    """Everything on the ground of one drive, in field coordinates, and how to film it."""

    def __init__(self, twin, rng, y0, y1, kmax, anomalies, offset0_m):
        self.twin = twin
        crop = twin.crop
        s = crop.row_spacing_m
        self.half_width_m = kmax * s
        xs, ys, h_m, w_m, idx, counts = twin._plant_layout(rng, 0.0, 0.0, y0, y1, kmax)
        angle, flip, tint = twin._looks(rng, xs.size, 1)
        plants = dict(x=xs, y=ys, h=h_m, w=w_m, idx=idx, angle=angle, flip=flip, tint=tint)
        self.counts = counts
        self.weed_density = self._calibrated_density(twin.weed_cover, offset0_m, everywhere=False)
        weeds = self._weeds(rng, self.weed_density, y0 - 0.05, y1, everywhere=False)
        for a in anomalies:
            inside = (plants["y"] >= a.start_m) & (plants["y"] < a.end_m)
            plants = {k: v[~inside] for k, v in plants.items()}
            if a.kind == "rotated":
                plants = _concat(plants, self._rotated_plants(rng, a))
            elif a.kind == "headland":
                grass = self._weeds(rng, self._calibrated_density(a.cover, offset0_m, everywhere=True),
                                    a.start_m, a.end_m, everywhere=True)
                weeds = _concat(weeds, grass)
        self.plants, self.weeds = plants, weeds
        # the soil's texture, on a grid of the field
        ylo, yhi = y0 - 1.0, y1 + 1.0
        self.soil_origin = (-self.half_width_m - 1.0, ylo)
        nx = int(math.ceil((2 * self.half_width_m + 2.0) / _SOIL_FINE_M)) + 1
        ny = int(math.ceil((yhi - ylo) / _SOIL_FINE_M)) + 1
        self.soil_base = np.array([rng.uniform(105, 140), rng.uniform(80, 100), rng.uniform(60, 78)], np.float32)
        step = int(round(_SOIL_COARSE_M / _SOIL_FINE_M))
        coarse = rng.normal(0, 1, (ny // step + 2, nx // step + 2)).astype(np.float32)
        coarse = cv2.resize(coarse, (nx, ny), interpolation=cv2.INTER_CUBIC)
        fine = rng.normal(0, 1, (ny, nx)).astype(np.float32)
        self.soil_tex = 9.0 * coarse + 7.0 * fine

    # ---------------------------------------------------------------- weeds
    def _weeds(self, rng, density_per_m2, y0, y1, *, everywhere):
        """Weeds at ``density_per_m2`` between field ``y0`` and ``y1``: in the inter-rows, or anywhere."""
        twin, crop = self.twin, self.twin.crop
        s, wid = crop.row_spacing_m, crop.plant_width_m
        width = 2 * self.half_width_m
        band = width if everywhere else width * max(s - wid, 0.0) / s
        n = int(rng.poisson(density_per_m2 * band * max(y1 - y0, 0.0)))
        ys = rng.uniform(y0, y1, n)
        if everywhere:
            xs = rng.uniform(-self.half_width_m, self.half_width_m, n)
        else:
            # as render: anywhere in an inter-row band, measured from a row line
            rows = rng.integers(-int(round(self.half_width_m / s)), int(round(self.half_width_m / s)), n)
            xs = rows * s + 0.5 * s + rng.uniform(wid / 2, s - wid / 2, n)
        low, high = twin.weed_diameter_m
        w_m = low + (high - low) * rng.random(n) ** 2
        idx = rng.integers(len(twin._weeds), size=n)
        aspect = np.array([twin._weeds[i].aspect for i in idx]).reshape(n)
        angle, flip, tint = twin._looks(rng, n, 2)
        return dict(x=xs, y=ys, h=w_m / aspect * 0.85, w=w_m, idx=idx, angle=angle, flip=flip, tint=tint)

    def _calibrated_density(self, cover, offset0_m, *, everywhere):
        """Weeds per m² whose view at the first pose covers ``cover`` of the inter-row (or all ground) pixels.

        Overlapping weeds cover ``1 - exp(-k * density)`` of the ground; ``k``
        is measured on a trial view (from a generator of its own, new weeds
        each time) and the density corrected with the mean ``k`` so far, five times.
        """
        if cover <= 0:
            return 0.0
        twin = self.twin
        area = twin._inter_row(offset0_m, 0.0) if not everywhere else np.isfinite(twin._ground_Y)
        n_area = max(int(area.sum()), 1)
        rng = np.random.default_rng([twin.seed, _CALIB_TAG, int(everywhere)])
        density, ks = 20.0, []
        for _ in range(5):
            weeds = self._weeds(rng, density, twin._y_near - 0.3, twin._y_far + 0.05, everywhere=everywhere)
            label = np.zeros(twin._canvas_size, np.uint8)
            covered = sum(twin._paint(None, label, item, count_in=area)
                          for item in self._billboards(weeds, twin._weeds, 2, 0.0, offset0_m, 0.0))
            got = min(max(covered / n_area, 1e-3), 0.99)
            ks.append(-math.log(1.0 - got) / density)
            density = -math.log(1.0 - min(cover, 0.95)) / float(np.mean(ks))
        return float(density)

    def _rotated_plants(self, rng, a):
        """Plants of rows at ``a.angle_deg`` to the field's, over the stretch of ``a``."""
        twin = self.twin
        theta = math.radians(a.angle_deg)
        mid = 0.5 * (a.start_m + a.end_m)
        radius = math.hypot(self.half_width_m, 0.5 * a.length_m) + 0.5
        kmax = int(math.ceil(radius / twin.crop.row_spacing_m)) + 1
        across, along, h_m, w_m, idx, _ = twin._plant_layout(rng, 0.0, 0.0, 0.0, 2 * radius, kmax)
        along = along - radius
        xs = across * math.cos(theta) + along * math.sin(theta)
        ys = mid - across * math.sin(theta) + along * math.cos(theta)
        angle, flip, tint = twin._looks(rng, xs.size, 1)
        keep = (ys >= a.start_m) & (ys < a.end_m) & (np.abs(xs) <= self.half_width_m)
        new = dict(x=xs, y=ys, h=h_m, w=w_m, idx=idx, angle=angle, flip=flip, tint=tint)
        return {k: v[keep] for k, v in new.items()}

    # ---------------------------------------------------------------- filming
    def _billboards(self, group, sprites, label, y_cam, offset_m, tan_yaw):
        """The billboards of ``group`` (plants or weeds) in the view from a pose."""
        twin = self.twin
        Y = group["y"] - y_cam
        lo = max(0.05, twin._y_near - max(twin.crop.plant_height_m, 0.3))
        sel = np.flatnonzero((Y >= lo) & (Y <= twin._y_far + 0.05))
        Y = Y[sel]
        X = group["x"][sel] + offset_m + tan_yaw * (Y - twin._pivot_y)
        return twin._billboards(X, Y, group["h"][sel], group["w"][sel], sprites, group["idx"][sel], label,
                                group["angle"][sel], group["flip"][sel], group["tint"][sel])

    def field_xy(self, y_cam, offset_m, tan_yaw):
        """Field coordinates (x across, y along the rows), metres, of the canvas's ground pixels (NaN above
        the horizon)."""
        twin = self.twin
        Y = twin._ground_Y
        x_f = twin._ground_X - np.float32(offset_m) - np.float32(tan_yaw) * (Y - np.float32(twin._pivot_y))
        return x_f, Y + np.float32(y_cam)

    def soil(self, y_cam, offset_m, tan_yaw):
        """The soil of the canvas from a pose: the field's texture resampled, the twin's haze."""
        twin = self.twin
        x_f, y_f = self.field_xy(y_cam, offset_m, tan_yaw)
        map_x = np.nan_to_num((x_f - self.soil_origin[0]) / _SOIL_FINE_M, nan=-10.0).astype(np.float32)
        map_y = np.nan_to_num((y_f - self.soil_origin[1]) / _SOIL_FINE_M, nan=-10.0).astype(np.float32)
        tex = cv2.remap(self.soil_tex, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                        borderValue=0.0)
        rgb = self.soil_base[None, None, :] * (1.0 + tex[..., None] / 100.0)
        ch = twin._canvas_size[0]
        return rgb * np.linspace(1.04, 0.94, ch, dtype=np.float32)[:, None, None]

    def film(self, y_cam, offset_m, tan_yaw, rng, light=None, t_s=0.0):
        """One frame from a pose at time ``t_s``: (rgb, label, shade, flare); ``light`` a :class:`_Light`."""
        twin = self.twin
        items = (self._billboards(self.plants, twin._plants, 1, y_cam, offset_m, tan_yaw)
                 + self._billboards(self.weeds, twin._weeds, 2, y_cam, offset_m, tan_yaw))
        paint = None
        if light is not None:
            paint = lambda rgb: light.paint(rgb, *self.field_xy(y_cam, offset_m, tan_yaw), t_s)  # noqa: E731
        return twin._paint_view(self.soil(y_cam, offset_m, tan_yaw), items, rng, light=paint)


class _Light:
    """The light of one drive, coherent in time: shadow stripes fixed to the field, a slowly drifting flare.

    Drawn once from ``rng`` with the single frames' odds (shade one drive in two, flare one in three) and
    their depths, softness and flare sizes (:meth:`FieldTwin._light`); the softness is in metres here.
    """

    def __init__(self, twin, rng):
        self.canvas_size = twin._canvas_size
        ch, cw = self.canvas_size
        self.shade = rng.random() < 0.5
        self.angle = rng.uniform(0, 2 * math.pi)               # of the stripes' normal, in the field
        self.period_m = rng.uniform(3.0, 10.0)                 # shadows of a tree line, metres apart
        self.phase = rng.uniform(0, 2 * math.pi)
        self.soft_m = rng.uniform(0.03, 0.15)                  # the penumbra
        self.depth = rng.uniform(0.35, 0.6)
        self.flare = rng.random() < 0.3
        self.flare_xy = (rng.uniform(0, cw), rng.uniform(0, ch * 0.4))
        self.flare_radius_px = rng.uniform(0.2, 0.5) * cw
        self.flare_peak = rng.uniform(40, 90)
        self.drift_px = rng.uniform(0.02, 0.1) * cw            # how far the flare wanders
        self.drift_period_s = rng.uniform(8.0, 20.0)
        self.drift_phase = rng.uniform(0, 2 * math.pi)

    def paint(self, rgb, x_f, y_f, t_s):
        """Paint the light of time ``t_s`` on the canvas ``rgb`` whose ground pixels are at field ``(x_f, y_f)``."""
        edge = add = None
        if self.shade:
            d = x_f * math.cos(self.angle) + y_f * math.sin(self.angle)
            wave = np.sin(np.float32(2 * math.pi / self.period_m) * d + np.float32(self.phase))
            # soft stripes: wave / (its slope x penumbra) is the distance to the stripe's edge in penumbras
            sharp = np.float32(self.period_m / (2 * math.pi * 2.0 * self.soft_m))
            edge = np.nan_to_num(0.5 * (1.0 + np.tanh(wave * sharp)), nan=0.0).astype(np.float32)
        if self.flare:
            a = 2 * math.pi * t_s / self.drift_period_s + self.drift_phase
            fx = self.flare_xy[0] + self.drift_px * math.sin(a)
            fy = self.flare_xy[1] + 0.5 * self.drift_px * math.cos(a)
            add = flare_image(self.canvas_size, fx, fy, self.flare_radius_px, self.flare_peak)
        return apply_light(rgb, edge, self.depth, add)


def _concat(a: dict, b: dict) -> dict:
    return {k: np.concatenate([a[k], b[k]]) for k in a}


def drive(twin, lateral_m, speed_m_s: float, fps: float, seconds: float, *, index: int = 0, anomalies=(),
          kinematic_yaw: bool = True, video_path=None) -> TwinDrive:
    """Film one consistent field with the camera moving forward (``FieldTwin.drive``).

    Parameters
    ----------
    twin : FieldTwin
        The field (crop, weeds, missing and double plants, yaw, light, lens).
    lateral_m : callable or (n,) array_like
        The rows' lateral offset seen by the camera, metres (as the offset of
        :meth:`FieldTwin.render`, positive: rows to the right): a function of
        the time in seconds, or one value per frame.
    speed_m_s : float
        Forward speed of the camera, m/s, > 0.
    fps : float
        Frame rate, frames per second, > 0.
    seconds : float
        Length of the drive, seconds, > 0; ``n = round(fps * seconds)`` frames
        at ``t = i / fps``.
    index : int
        Which field (a different random field per index), >= 0.
    anomalies : sequence of Anomaly
        Stretches of the field that break the pattern.
    kinematic_yaw : bool
        Add the yaw that the lateral motion implies (see the module docstring)
        to the slow yaw wander of ``twin.vp_noise_deg``.
    video_path : path, optional
        Also write the frames there as an MP4 video (:meth:`TwinDrive.write_mp4`).

    Returns
    -------
    TwinDrive

    Examples
    --------
    >>> from rowlib import Camera, Crop
    >>> from rowlib.twin import FieldTwin
    >>> twin = FieldTwin(Camera.paper(), Crop.maize(), seed=1)
    >>> d = twin.drive(lambda t: 0.03 * t, 1.5, 10, 0.3)
    >>> d.frames.shape, [round(float(o), 3) for o in d.offset_m]
    ((3, 240, 320, 3), [0.0, 0.003, 0.006])
    """
    if twin.row_curvature_per_m:
        raise ValueError("drive films straight rows only: got a twin with "
                         f"row_curvature_per_m={twin.row_curvature_per_m!r} (use render for curved rows)")
    speed_m_s = check_positive(speed_m_s, "speed_m_s")
    fps = check_positive(fps, "fps")
    seconds = check_positive(seconds, "seconds")
    index = check_int(index, "index", 0)
    n = int(round(fps * seconds))
    if n < 1:
        raise ValueError(f"fps * seconds must give at least one frame, got fps={fps!r}, seconds={seconds!r}")
    anomalies = tuple(anomalies)
    for a in anomalies:
        if not isinstance(a, Anomaly):
            raise TypeError(f"anomalies must hold rowlib.twin.drive.Anomaly, got {type(a).__name__}")
    t_s = np.arange(n) / fps
    offset_m = _frame_values(lateral_m, t_s)
    distance_m = speed_m_s * t_s

    rng = np.random.default_rng([twin.seed, _FIELD_TAG, index])
    yaw_deg = _yaw_wander_deg(rng, distance_m, twin.vp_noise_deg) if twin.vp_noise_deg else np.zeros(n)
    if kinematic_yaw and n >= 2:
        yaw_deg = yaw_deg + np.degrees(np.arctan(np.gradient(offset_m, t_s) / speed_m_s))
    tan_yaw = np.tan(np.radians(yaw_deg))

    crop = twin.crop
    y0 = max(0.05, twin._y_near - crop.plant_height_m)
    y1 = distance_m[-1] + twin._y_far + 0.05
    reach = twin._x_max + float(np.abs(offset_m).max()) + float(np.abs(tan_yaw).max()) * 3.0
    kmax = int(math.ceil(reach / crop.row_spacing_m)) + 1
    field = _Field(twin, rng, y0, y1, kmax, anomalies, float(offset_m[0]))

    h, w = twin.camera.size
    frames = np.empty((n, h, w, 3), np.uint8)
    mask_crop = np.empty((n, h, w), bool)
    mask_weed = np.empty((n, h, w), bool)
    weed_cover = np.empty(n)
    light = _Light(twin, np.random.default_rng([twin.seed, _LIGHT_TAG, index]))
    for i in range(n):
        frame_rng = np.random.default_rng([twin.seed, _FRAME_TAG, index, i])
        rgb, label, _, _ = field.film(distance_m[i], offset_m[i], tan_yaw[i], frame_rng, light, float(t_s[i]))
        frames[i], mask_crop[i], mask_weed[i] = rgb, label == 1, label == 2
        # the achieved cover of the inter-row, on the captured image
        inter = np.abs(twin.row_phase(offset_m[i], yaw_deg[i])) * crop.row_spacing_m > crop.plant_width_m / 2
        weed_cover[i] = np.count_nonzero(mask_weed[i] & inter) / max(int(inter.sum()), 1)

    pivot_y = distance_m + twin._pivot_y
    anomaly = np.full(n, "", dtype=object)
    for a in anomalies:
        anomaly[(pivot_y >= a.start_m) & (pivot_y < a.end_m)] = a.kind
    out = TwinDrive(frames=frames, t_s=t_s, offset_m=offset_m, yaw_deg=yaw_deg, distance_m=distance_m,
                    mask_crop=mask_crop, mask_weed=mask_weed, anomaly=anomaly.astype(str), weed_cover=weed_cover,
                    plants_m=np.stack([field.plants["x"], field.plants["y"]], axis=1),
                    params=dict(speed_m_s=speed_m_s, fps=fps, seed=twin.seed, index=index,
                                weed_density_per_m2=field.weed_density, anomalies=anomalies,
                                kinematic_yaw=bool(kinematic_yaw)))
    if video_path is not None:
        out.write_mp4(video_path)
    return out


def ground_motion_map(twin, drive_: TwinDrive, source: int, target: int):
    """Where each pixel of frame ``target`` saw its ground point in frame ``source``.

    The ground point of every captured pixel of ``target`` (lens included) is
    taken to field coordinates with that frame's pose and back into the
    image with the pose of ``source``; ``cv2.remap(image_of_source, *maps, ...)``
    then shows ``source`` as the ground would look from ``target``: flat
    plants and soil coincide with ``target``'s.

    Returns
    -------
    map_u, map_v : (H, W) float32 ndarray
        Pixel coordinates in ``source``; NaN above the horizon.
    """
    X, Y = twin._captured_ground
    poses = []
    for i in (target, source):
        i = check_int(i, "frame", 0)
        if i >= len(drive_):
            raise ValueError(f"frame must be < {len(drive_)}, got frame={i!r}")
        poses.append((drive_.distance_m[i], drive_.offset_m[i], math.tan(math.radians(drive_.yaw_deg[i]))))
    (yt, ot, tt), (ys, os_, ts) = poses
    x_f = X - ot - tt * (Y - twin._pivot_y)
    y_f = Y + yt
    Ys = y_f - ys
    Xs = x_f + os_ + ts * (Ys - twin._pivot_y)
    with np.errstate(invalid="ignore"):
        u, v = twin.camera.ground_to_image(Xs, Ys, distorted=twin.distorted)
    return np.asarray(u, np.float32), np.asarray(v, np.float32)
