"""The field digital twin: synthetic camera frames of a sown field (paper section 2.4).

A :class:`FieldTwin` paints, for a given lateral offset of the camera, the image
that the front camera would capture: plants from the crop's sprite set on the
ground grid of rows and in-row positions (with dither, slight rotation, random
flip and colour alteration, scaled by perspective), missing and double plants,
inter-row weeds coloured like the crop at a controlled cover, a random yaw of
the rows (the "noise of the vanishing point"), a textured soil, partial shading
and light flare, sensor noise and finally the lens distortion. It also returns
the exact masks of the visible crop and weeds, so that segmentation can be
scored too.

Plants are flat by default, as in the paper's "two-dimensional dataset": each
plant's image, as the camera sees it, lies on the ground around its sowing
point, foreshortened by the perspective like the soil. ``plants="top"`` lays
the plant seen from straight above instead, and ``plants="standing"`` keeps
the physical model (upright billboards along the image of the plant's vertical
axis; a 0.5 m plant seen from 1.1 m projects its top 1.1 / 0.6 = 1.8 times as
far out as its foot, so its rows smear across the inter-row of any
ground-plane view). The default is calibrated on real rows, not on the paper's
tables: of the three, flat plants come closest to the rows of CRBD's tuning
photographs folded onto one row period (:func:`rowlib.study.profiles.row_calibration`,
notebook 02).

Geometry follows :mod:`rowlib.camera`: ground X right, Y forward, Z up, origin
below the camera. For ``offset_m = 0`` the camera is centred between two rows
(rows at X = +-s/2, +-3s/2, ...); a positive offset moves the rows to the right.
The yaw of the rows pivots on the ground point at the image centre, so the
offset is the lateral position of the rows where the camera looks.

Randomness: every image has its own generator seeded from
``(seed, offset in micrometres, index)``, so an image does not depend on which
other images were made, or in which order or process.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cached_property, lru_cache
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from .._validate import check_bool as _check_bool
from .._validate import (check_below, check_choice, check_finite, check_fraction, check_int, check_non_negative,
                        check_positive)
from ..camera import Camera
from ..crop import Crop
from ..segmentation import target_tint
from ._composite import (Billboards, add_noise_u8, any_opaque, billboard_corners, billboard_geometry, paste,
                         paste_label, paste_patch_labels, paste_patches, pinhole_projection, shade_cool, soil_canvas)

__all__ = ["FieldTwin", "TwinConfig", "TwinImage", "PLANTS_DIR", "PLANT_MODELS", "WEED_COVER_BASES", "YAW_DISTRIBUTIONS", "GROUND_PLANT_MODELS", "PLANT_DITHER_M", "PLANT_ROTATION_DEG",
           "WEED_DIAMETER_M", "check_weed_diameter", "load_sprite_set", "PRESETS", "PAPER_PRESET_FILE",
           "read_preset_file", "parse_preset_value", "paper_preset_values", "pivot_for_fraction", "preset_twin_settings"]

#: How crop plants are laid into the scene (:class:`FieldTwin` ``plants``).
PLANT_MODELS = ("flat", "standing", "top")
#: The models whose plants lie on the ground (pasted on the ground plane, not standing up).
GROUND_PLANT_MODELS = ("flat", "top")

#: The crop plants' noise by default (:class:`FieldTwin` ``plant_dither_m`` and
#: ``plant_rotation_deg``): the paper gives no sizes for its "slight random
#: rotation" and "dither respect theoretical position".
PLANT_DITHER_M = 0.012
PLANT_ROTATION_DEG = 8.0

#: What the weed cover is a fraction of (:class:`TwinConfig` ``weed_cover_basis``): the
#: inter-row soil (the default), every ground pixel of the frame, or the crop's own pixels.
WEED_COVER_BASES = ("inter_row", "frame", "crop")
#: How the rows' yaw is drawn (:class:`TwinConfig` ``vp_noise_dist``): uniform in
#: +-``vp_noise_deg``, or normal with ``vp_noise_deg`` as two standard deviations, clipped there.
YAW_DISTRIBUTIONS = ("uniform", "normal")

#: Smallest and largest ground diameter of a weed, metres (:class:`FieldTwin`
#: ``weed_diameter_m``); the paper shows its weeds (Figs. 10 and 11) and gives no sizes.
WEED_DIAMETER_M = (0.05, 0.30)

#: Largest rotation of a weed's image about its base, degrees.
_WEED_ROTATION_DEG = 8.0

#: Weeds are drawn in the 12 inter-rows about the camera; a field of this many rows or more holds them all.
_ROWS_HOLDING_EVERY_WEED = 14

#: Largest lateral offset of a frame, in row spacings: the twin draws every row out to the offset ones
#: (a frame 100 row spacings aside is a frame of another part of the field).
_MAX_OFFSET_ROWS = 100


def _plants_dir() -> Path:
    """The sprite folders: ``rowlib/_plants/`` of an installed wheel, else ``data/plants/`` of the source tree."""
    packaged = resources.files("rowlib") / "_plants"     # pyproject.toml maps data/plants there in a wheel
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[2] / "data" / "plants"


#: Folder of the sprite sets (``<crop name>/``, ``weeds/``) that :class:`FieldTwin` loads by default.
PLANTS_DIR = _plants_dir()

#: The twin presets (:meth:`TwinConfig.preset`): ``"field"``, the defaults, calibrated on real
#: rows (CRBD); ``"paper"``, the paper's own twin, identified from part of its tables
#: (:mod:`rowlib.study.identify`) and read from :data:`PAPER_PRESET_FILE`.
PRESETS = ("field", "paper")
#: The paper preset's settings: each with its range, its field value, its identified value and the
#: paper's words that allow the range (section, figure).
PAPER_PRESET_FILE = Path(__file__).resolve().parents[2] / "data" / "paper" / "twin_preset.csv"

#: Margin in pixels of the ideal canvas around the image, so that the barrel
#: distortion, which sees beyond the pinhole frame, still finds content.
_MARGIN_FRACTION = 0.06
#: Image index of the calibration frame of :meth:`FieldTwin.crop_tint`.
_CALIBRATION_INDEX = 10**6


@dataclasses.dataclass(frozen=True)
class TwinImage:
    """One synthetic frame and its ground truth.

    Attributes
    ----------
    rgb : (H, W, 3) uint8 ndarray
        The captured image (RGB).
    mask_crop : (H, W) bool ndarray
        Visible crop pixels.
    mask_weed : (H, W) bool ndarray
        Visible weed pixels.
    offset_m : float
        True lateral offset of the rows, metres (positive: rows to the right).
    params : dict
        What was drawn: ``yaw_deg``, ``index``, ``seed``, ``n_plants`` (drawn
        in view), ``n_positions`` (sowing positions considered), ``n_missing``,
        ``n_double``, ``n_weeds``, ``weed_cover`` (achieved, fraction of the
        inter-row soil), ``shade``, ``flare``.
    """

    rgb: np.ndarray
    mask_crop: np.ndarray
    mask_weed: np.ndarray
    offset_m: float
    params: dict


class _Sprite:
    """An RGBA sprite with a small pyramid for cheap, alias-free down-scaling.

    A billboard is warped from the level whose height is nearest to its own
    in ratio (scale factor within 0.71-1.41, :func:`~rowlib.twin._composite.billboard_geometry`):
    warping by a factor near 1 keeps thin leaves, where a bilinear warp that
    halves a sprite would drop them and the plants' pixel cover would then
    depend on the image resolution.
    """

    __slots__ = ("levels", "aspect")

    def __init__(self, rgba: np.ndarray):
        levels = [rgba]
        while min(levels[-1].shape[:2]) > 12:
            img = levels[-1]
            levels.append(cv2.resize(img, (max(1, img.shape[1] // 2), max(1, img.shape[0] // 2)),
                                     interpolation=cv2.INTER_AREA))
        self.levels = levels
        self.aspect = rgba.shape[1] / rgba.shape[0]


def check_weed_diameter(value, name: str = "weed_diameter_m") -> tuple:
    """Return ``value`` as a (smallest, largest) pair of floats, raising unless 0 < smallest <= largest."""
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (smallest, largest) pair in metres, got {name}={value!r}") from None
    low, high = check_positive(low, f"{name}[0]"), check_positive(high, f"{name}[1]")
    if low > high:
        raise ValueError(f"{name} must have smallest <= largest, got {name}={value!r}")
    return (low, high)


def _check_abs_at_most(value, name: str, bound: float) -> float:
    value = check_finite(value, name)
    if abs(value) > bound:
        raise ValueError(f"{name} must be in [-{bound:g}, {bound:g}], got {name}={value!r}")
    return value


def _check_n_rows(value, name: str) -> int:
    value = check_int(value, name, 2)
    if value % 2:
        raise ValueError(f"{name} must be even (as many rows either side of the camera), got {name}={value!r}")
    return value


def _check_in(value, name: str, low: float, high: float) -> float:
    value = check_finite(value, name)
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {name}={value!r}")
    return value


def _optional(check):
    return lambda value, name: None if value is None else check(value, name)


def _setting(default, unit: str, bound: str, check):
    """A field of :class:`TwinConfig`: its default, unit, bound (as text) and the check that enforces it."""
    return dataclasses.field(default=default, metadata=dict(unit=unit, bound=bound, check=check))


@dataclasses.dataclass(frozen=True)
class TwinConfig:
    """Every setting of the field twin (section 2.4), with its default, unit and bound.

    The one description of the twin: :class:`FieldTwin` and the sweeps of
    :mod:`rowlib.study.sweeps` carry it, ``dataclasses.replace`` changes it,
    and each value is checked here, once (:meth:`describe` lists them all).

    Attributes
    ----------
    weed_cover : float
        Fraction of the inter-row soil covered by weeds, in [0, 1] (the
        paper's sets: 0.05, 0.20, 0.40, 0.60).
    missing, double : float
        Fractions of missing plants and of double plants (a second plant
        beside the first), in [0, 1].
    vp_noise_deg : float
        The rows' direction (and so the vanishing point) is yawed by an angle
        drawn uniformly in ``[-vp_noise_deg, vp_noise_deg]``, in [0, 45).
    row_curvature_per_m : float
        Curved rows: each sowing line bends sideways by
        ``row_curvature_per_m * (Y - Y_pivot)**2`` metres at ground distance
        ``Y`` (``Y_pivot`` as for the yaw), so that the rows stay parallel
        and the offset is still their lateral position at the pivot; 1/m,
        finite, |value| <= 1 (0: straight rows, the paper's twin). Not in
        the paper: CRBD's real rows are mostly curved.
    yaw_pivot_m : float or None
        Ground distance ``Y`` (metres ahead of the camera's foot, >= 0 and
        no farther than the farthest ground in view) of the point the rows
        yaw about, where the offset is defined; None: the ground point at the
        image centre (the paper does not say).
    plant_dither_m : float
        Standard deviation of each crop plant's lateral position about its
        sowing line, metres, >= 0 (the paper's "dither respect theoretical
        position"; :data:`PLANT_DITHER_M`).
    plant_rotation_deg : float
        Each crop plant's image is rotated about its sowing point (the middle
        of a flat plant, the base of a standing one) by an angle drawn
        uniformly in ``[-plant_rotation_deg, plant_rotation_deg]``, in [0, 90)
        (the paper's "slight random rotation"; :data:`PLANT_ROTATION_DEG`).
    mirrored_plants : bool
        Replace each crop sprite by the union of itself and its mirror image,
        left-right symmetric about the sowing line (an analysis switch: the
        plants' own asymmetry moves the rows' lateral centroid).
    weed_diameter_m : (float, float)
        Smallest and largest ground diameter of a weed, metres, 0 < smallest
        <= largest; each weed's is drawn between them, most near the smallest
        (:data:`WEED_DIAMETER_M`).
    shading : bool
        Add partial shadows and light flare.
    distorted : bool
        Apply the camera's lens distortion as the last step.
    plants : {"flat", "standing", "top"}
        How a crop plant's sprite is laid into the scene (see the module
        docstring): on the ground, ``plant_height_m`` long along the row
        (the camera's view of the plant, laid down); upright; or on the
        ground, the plant seen from straight above (the ``<crop>_top`` sprites)
        scaled evenly so that the plants' mean span is ``plant_width_m``.
        Weeds always stand.
    weed_cover_basis : {"inter_row", "frame", "crop"}
        What ``weed_cover`` is a fraction of: the inter-row soil farther than
        half a plant width from a row (the default), every ground pixel of
        the frame, or the pixels of the crop drawn in the frame (weed area
        relative to crop area). The paper says "cover of weeds (in terms of
        5%, 20%, 40%, 60%)" and does not say of what. Weeds always grow in
        the inter-row.
    vp_noise_dist : {"uniform", "normal"}
        How the yaw is drawn: uniform in ``[-vp_noise_deg, vp_noise_deg]``,
        or normal with ``vp_noise_deg`` as two standard deviations, clipped
        at +-``vp_noise_deg`` (the paper's "noise of +-5 deg").
    n_rows : int or None
        Number of rows the field holds, an even int >= 2 (half of them either
        side of the camera at offset 0: a finite field is not periodic), or
        None: rows everywhere (the default). Weeds grow between its rows only.
    shading_strength : float
        Factor on the depth and tint of the partial shadows and on the
        brightness of the flare, in [0, 2] (1: as drawn by default; the
        paper gives no strength).
    seed : int
        Seed of the whole data set, >= 0.
    """

    weed_cover: float = _setting(0.05, "fraction of the inter-row soil", "[0, 1]", check_fraction)
    missing: float = _setting(0.05, "fraction of the sowing positions", "[0, 1]", check_fraction)
    double: float = _setting(0.0, "fraction of the plants", "[0, 1]", check_fraction)
    vp_noise_deg: float = _setting(5.0, "deg", "[0, 45)", lambda v, n: check_below(v, n, 0.0, 45.0))
    row_curvature_per_m: float = _setting(0.0, "1/m", "[-1, 1]", lambda v, n: _check_abs_at_most(v, n, 1.0))
    yaw_pivot_m: float | None = _setting(None, "m", ">= 0 and in view, or None: the image centre's ground point",
                                         _optional(check_non_negative))
    plant_dither_m: float = _setting(PLANT_DITHER_M, "m", ">= 0", check_non_negative)
    plant_rotation_deg: float = _setting(PLANT_ROTATION_DEG, "deg", "[0, 90)",
                                         lambda v, n: check_below(v, n, 0.0, 90.0))
    mirrored_plants: bool = _setting(False, "", "True or False", _check_bool)
    weed_diameter_m: tuple = _setting(WEED_DIAMETER_M, "m", "0 < smallest <= largest", check_weed_diameter)
    shading: bool = _setting(True, "", "True or False", _check_bool)
    distorted: bool = _setting(True, "", "True or False", _check_bool)
    plants: str = _setting("flat", "", f"one of {PLANT_MODELS}", lambda v, n: check_choice(v, n, PLANT_MODELS))
    weed_cover_basis: str = _setting("inter_row", "", f"one of {WEED_COVER_BASES}",
                                     lambda v, n: check_choice(v, n, WEED_COVER_BASES))
    vp_noise_dist: str = _setting("uniform", "", f"one of {YAW_DISTRIBUTIONS}",
                                  lambda v, n: check_choice(v, n, YAW_DISTRIBUTIONS))
    n_rows: int | None = _setting(None, "rows", "an even int >= 2, or None: rows everywhere", _optional(_check_n_rows))
    shading_strength: float = _setting(1.0, "", "[0, 2]", lambda v, n: _check_in(v, n, 0.0, 2.0))
    seed: int = _setting(0, "", ">= 0", lambda v, n: check_int(v, n, 0))

    def __post_init__(self):
        # every value checked and normalised (floats, tuples) in one place, so that
        # 0 and 0.0 give one configuration and one cache key
        for field in dataclasses.fields(self):
            object.__setattr__(self, field.name, field.metadata["check"](getattr(self, field.name), field.name))

    @classmethod
    def describe(cls) -> list[dict]:
        """One dict per setting: ``name``, ``default``, ``unit``, ``bound``."""
        return [dict(name=f.name, default=f.default, unit=f.metadata["unit"], bound=f.metadata["bound"])
                for f in dataclasses.fields(cls)]

    @classmethod
    def preset(cls, name: str, *, camera: Camera | None = None, values: dict | None = None) -> "TwinConfig":
        """The twin settings of a named preset (:data:`PRESETS`).

        ``"field"`` is the defaults (calibrated on real rows). ``"paper"`` is
        the model of the paper's own twin: the twin settings of
        :data:`PAPER_PRESET_FILE`, as identified there, or ``values`` (name ->
        value, the file's names) in their place; ``camera`` (the paper's by
        default) places the yaw's pivot. The preset's methods options and
        sweep settings are read by :func:`rowlib.study.identify.preset_case`.
        """
        check_choice(name, "name", PRESETS)
        if name == "field":
            return cls()
        settings = preset_twin_settings(paper_preset_values() if values is None else values, camera)
        return cls.from_settings(**settings)

    @classmethod
    def from_settings(cls, base: "TwinConfig | None" = None, **settings) -> "TwinConfig":
        """``base`` (the defaults when None) with ``settings`` replaced; an unknown name is refused by name."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(settings) - names)
        if unknown:
            raise TypeError(f"unknown twin setting(s) {unknown}; the settings are {sorted(names)}")
        return dataclasses.replace(cls() if base is None else base, **settings)


def read_preset_file(path=None) -> list[dict]:
    """The rows of the paper preset's file (:data:`PAPER_PRESET_FILE`), as dicts of text."""
    import csv

    path = Path(PAPER_PRESET_FILE if path is None else path)
    if not path.is_file():
        raise FileNotFoundError(f"no twin preset file at path={str(path)!r}")
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def parse_preset_value(row: dict, text: str):
    """One value of a preset row (``kind``, ``low``, ``high``, ``choices``) from its text, checked against its range."""
    name, kind = row["name"], row["kind"]
    if kind == "float":
        return _check_in(float(text), name, float(row["low"]), float(row["high"]))
    choices = row["choices"].split(";")
    check_choice(text, name, choices)
    return text


def paper_preset_values(path=None, column: str = "value") -> dict:
    """The paper preset's values (``column="value"``, as identified) or the field twin's (``"field"``), by name."""
    rows = read_preset_file(path)
    empty = [row["name"] for row in rows if not row[column].strip()]
    if empty:
        raise ValueError(f"the paper preset is not identified yet (no {column} for {empty}); "
                         f"run `make identify` (rowlib.study.identify)")
    return {row["name"]: parse_preset_value(row, row[column].strip()) for row in rows}


def pivot_for_fraction(camera: Camera, fraction: float):
    """Ground distance (metres) of the point of the image's centre column at ``fraction`` of its height
    from the bottom (0: bottom row, 0.5: the principal point, 1: top row), ideal lens; None at 0.5
    (the twin's default pivot, the ground point at the image centre)."""
    fraction = _check_in(fraction, "yaw_pivot_fraction", 0.0, 1.0)
    if fraction == 0.5:
        return None
    h = camera.size[0]
    v = (camera.cy + (0.5 - fraction) / 0.5 * (h - 1 - camera.cy) if fraction < 0.5
         else camera.cy - (fraction - 0.5) / 0.5 * camera.cy)
    return float(camera.image_to_ground(camera.cx, v, distorted=False)[1])


def preset_twin_settings(values: dict, camera: Camera | None = None) -> dict:
    """The :class:`TwinConfig` settings of the paper preset's ``values`` (the file's names)."""
    camera = Camera.paper() if camera is None else camera
    rows = {row["name"]: row for row in read_preset_file()}
    unknown = sorted(set(values) - set(rows))
    if unknown:
        raise ValueError(f"unknown preset settings {unknown}; the preset's are {sorted(rows)}")
    settings = {}
    for name, value in values.items():
        if rows[name]["target"] != "twin":
            continue
        if name == "weed_diameter_m":
            low, high = (float(x) for x in str(value).split("-"))
            settings[name] = (low, high)
        elif name == "n_rows":
            settings[name] = None if value == "none" else int(value)
        elif name == "yaw_pivot_fraction":
            settings["yaw_pivot_m"] = pivot_for_fraction(camera, value)
        else:
            settings[name] = value
    return settings


@lru_cache(maxsize=8)
def load_sprite_set(folder: str) -> tuple:
    """Load (and cache) the RGBA sprites of one folder of ``data/plants``."""
    # imported here so that ``python -m rowlib.twin.sprites`` does not find the
    # module already imported by the package
    from .sprites import load_sprites

    return tuple(_Sprite(s) for s in load_sprites(folder))


@lru_cache(maxsize=16)
def _level_table(sprites: tuple) -> tuple:
    """Heights and widths (n_sprites, max_levels) and level counts of a sprite set's pyramids, for
    :func:`~rowlib.twin._composite.billboard_geometry`."""
    n_levels = np.array([len(sp.levels) for sp in sprites], np.int64)
    heights = np.ones((len(sprites), int(n_levels.max())), np.int64)
    widths = np.ones_like(heights)
    for k, sp in enumerate(sprites):
        for j, img in enumerate(sp.levels):
            heights[k, j], widths[k, j] = img.shape[:2]
    return heights, widths, n_levels


def _mirror_union(rgba: np.ndarray) -> np.ndarray:
    """An RGBA sprite together with its left-right mirror image (the sprite's own pixels on top)."""
    mirror = rgba[:, ::-1]
    out = rgba.copy()
    fill = (mirror[..., 3] > 127) & ~(rgba[..., 3] > 127)
    out[fill] = mirror[fill]
    return out


class FieldTwin:
    """Generator of synthetic frames of a sown field (section 2.4).

    Parameters
    ----------
    camera : Camera
        The camera; its distortion is applied when ``distorted`` is True.
    crop : Crop
        Sowing geometry and plant size; its sprites are read from
        ``plants_dir / crop.name``.
    config : TwinConfig, optional
        The twin's settings (the defaults of :class:`TwinConfig` when
        omitted).
    plants_dir : path, optional
        Folder holding ``<crop.name>/`` and ``weeds/`` sprite folders.
    **settings
        Settings of :class:`TwinConfig` to replace in ``config``
        (``weed_cover=0.2``, ``seed=1`` ...); each is readable as an
        attribute of the twin (``twin.weed_cover``), and ``twin.config``
        holds them all.

    Examples
    --------
    >>> twin = FieldTwin(Camera.paper(), Crop.maize(), seed=1)
    >>> img = twin.render(0.05)
    >>> img.rgb.shape, img.mask_crop.dtype
    ((240, 320, 3), dtype('bool'))
    """

    def __init__(self, camera: Camera, crop: Crop, config: TwinConfig | None = None, *, plants_dir=None,
                 **settings):
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a rowlib.Camera, got {type(camera).__name__}")
        if not isinstance(crop, Crop):
            raise TypeError(f"crop must be a rowlib.Crop, got {type(crop).__name__}")
        if config is not None and not isinstance(config, TwinConfig):
            raise TypeError(f"config must be a TwinConfig, got {type(config).__name__}")
        self.camera = camera
        self.crop = crop
        self.config = TwinConfig.from_settings(config, **settings)
        for field in dataclasses.fields(self.config):       # twin.weed_cover, twin.seed ...
            setattr(self, field.name, getattr(self.config, field.name))
        self.plants_dir = Path(plants_dir) if plants_dir is not None else PLANTS_DIR
        folder = crop.name + ("_top" if self.plants == "top" else "")
        self._plants = load_sprite_set(str(self.plants_dir / folder))
        if self.mirrored_plants:
            self._plants = tuple(_Sprite(_mirror_union(sp.levels[0])) for sp in self._plants)
        self._weeds = load_sprite_set(str(self.plants_dir / "weeds"))
        self._weed_aspect = np.array([sp.aspect for sp in self._weeds])
        self._plant_mean_aspect = float(np.mean([sp.aspect for sp in self._plants]))
        # top views keep their plants' sizes (one scale for the set): each sprite's span against the mean
        spans = np.array([max(sp.levels[0].shape[:2]) for sp in self._plants], float)
        self._plant_span = spans / spans.mean()
        self._setup_canvas()

    def __repr__(self):
        changed = ", ".join(f"{f.name}={getattr(self.config, f.name)!r}" for f in dataclasses.fields(self.config)
                            if getattr(self.config, f.name) != f.default)
        return f"FieldTwin({self.crop.name}" + (f", {changed}" if changed else "") + ")"

    def replace(self, **settings) -> "FieldTwin":
        """This twin (same camera, crop and sprites) with some settings of its :class:`TwinConfig` replaced."""
        return FieldTwin(self.camera, self.crop, TwinConfig.from_settings(self.config, **settings),
                         plants_dir=self.plants_dir)

    # ------------------------------------------------------------------ geometry set-up
    def _setup_canvas(self):
        cam = self.camera
        h, w = cam.size
        if self.distorted and cam.has_distortion:
            mu, mv = cam.distortion_map()
            mx = int(math.ceil(max(-mu.min(), mu.max() - (w - 1), 0))) + 2
            my = int(math.ceil(max(-mv.min(), mv.max() - (h - 1), 0))) + 2
            self._maps = (mu + mx, mv + my)
        else:
            mx = my = int(math.ceil(_MARGIN_FRACTION * max(h, w)))
            self._maps = None
        self._margin = (mx, my)
        self._canvas_size = (h + 2 * my, w + 2 * mx)
        # Ground coordinates of each canvas pixel (ideal pinhole rays), for the
        # inter-row area that the weed cover refers to.
        ch, cw = self._canvas_size
        uu, vv = np.meshgrid(np.arange(cw) - mx, np.arange(ch) - my)
        X, Y = cam.image_to_ground(uu, vv, distorted=False)
        self._ground_X = X.astype(np.float32)
        self._ground_Y = Y.astype(np.float32)
        _, centre_y = (float(a) for a in cam.image_to_ground(cam.cx, cam.cy, distorted=False))
        self._pivot_y = centre_y if self.yaw_pivot_m is None else self.yaw_pivot_m
        valid = np.isfinite(Y)
        self._y_far = float(np.nanmax(np.where(valid, Y, np.nan)))
        self._y_near = float(np.nanmin(np.where(valid, Y, np.nan)))
        if self._pivot_y > self._y_far:
            # the offset is the rows' lateral position at the pivot: a pivot out of view turns the rows out of it
            raise ValueError(f"yaw_pivot_m={self.yaw_pivot_m!r} lies beyond the farthest ground this camera sees "
                             f"({self._y_far:.3g} m): the rows turn about the pivot, which must be in view")
        self._x_max = float(np.nanmax(np.abs(np.where(valid, X, np.nan))))

    def _lateral_m(self, Y, tan_yaw):
        """Sideways position of the sowing lines at ground distance ``Y``
        relative to their position at the pivot: the yaw, and the bend of
        ``row_curvature_per_m`` (added only when it is not 0, so that
        straight-row frames keep their bytes)."""
        dy = Y - self._pivot_y
        lateral = tan_yaw * dy
        if self.row_curvature_per_m:
            lateral = lateral + self.row_curvature_per_m * dy * dy
        return lateral

    @cached_property
    def _pinhole(self):
        # the camera's ground_to_image(X, Y, Z, distorted=False), bit for bit, faster
        return pinhole_projection(self.camera)

    def _project(self, X, Y, Z):
        u, v = self.camera.ground_to_image(X, Y, Z, distorted=False)
        return u + self._margin[0], v + self._margin[1]

    # ------------------------------------------------------------------ public
    def rng_for(self, offset_m: float, index: int = 0) -> np.random.Generator:
        """The generator of image ``index`` at ``offset_m`` (see module docstring)."""
        offset_um = int(round(offset_m * 1e6))
        return np.random.default_rng([self.seed, offset_um + 2**40, int(index)])

    def render(self, offset_m: float, *, index: int = 0) -> TwinImage:
        """Render one frame with the rows at lateral offset ``offset_m`` (metres).

        Parameters
        ----------
        offset_m : float
            True lateral offset of the rows, metres, positive to the right.
        index : int
            Which of the images at this offset (a different random field).

        Returns
        -------
        TwinImage
        """
        offset_m = self._check_offset(offset_m)
        index = check_int(index, "index", 0)
        rng = self.rng_for(offset_m, index)

        yaw_deg = self._draw_yaw_deg(rng)
        tan_yaw = math.tan(math.radians(yaw_deg))

        rgb = self._soil(rng)

        inter_row = self._inter_row(offset_m, tan_yaw)

        plants, counts = self._plant_items(rng, offset_m, tan_yaw)
        weeds, weed_area, n_basis = self._weed_items(rng, offset_m, tan_yaw, inter_row, plants=plants)

        rgb, label, shade, flare = self._paint_view(rgb, plants + weeds, rng)

        params = dict(
            seed=self.seed, index=int(index), yaw_deg=yaw_deg, n_plants=len(plants), **counts,
            n_weeds=len(weeds),
            weed_cover=float(weed_area) / max(n_basis, 1), shade=shade, flare=flare,
        )
        return TwinImage(rgb=rgb, mask_crop=label == 1, mask_weed=label == 2, offset_m=offset_m, params=params)

    def _check_offset(self, offset_m) -> float:
        offset_m = check_finite(offset_m, "offset_m")
        bound_m = _MAX_OFFSET_ROWS * self.crop.row_spacing_m
        if abs(offset_m) > bound_m:
            raise ValueError(f"offset_m must be within +-{bound_m:g} m ({_MAX_OFFSET_ROWS} row spacings: the twin "
                             f"draws every row out to the offset ones), got offset_m={offset_m!r}")
        return offset_m

    def _draw_yaw_deg(self, rng) -> float:
        """The frame's yaw of the rows, degrees (``vp_noise_deg``, ``vp_noise_dist``)."""
        if not self.vp_noise_deg:
            return 0.0
        if self.vp_noise_dist == "normal":
            # "a noise of +-5 deg": the bound as two standard deviations, never beyond it
            return float(np.clip(rng.normal(0.0, self.vp_noise_deg / 2), -self.vp_noise_deg, self.vp_noise_deg))
        return float(rng.uniform(-self.vp_noise_deg, self.vp_noise_deg))

    def _field_rows(self, kmax: int) -> range:
        """The sowing lines k (line k at (k + 1/2) row spacings at offset 0) that the field holds, of -kmax..kmax-1."""
        if self.n_rows is None:
            return range(-kmax, kmax)
        return range(max(-kmax, -self.n_rows // 2), min(kmax, self.n_rows // 2))

    def _inter_row(self, offset_m: float, tan_yaw: float) -> np.ndarray:
        """Canvas pixels whose ground point lies in the inter-row (weeds go where the crop is not).

        The distance of every canvas pixel's ground point from the nearest
        sowing line, with X taken relative to the offset rows and the yaw about
        the pivot undone, compared with half the plant width.
        """
        row_x = self._ground_X - np.float32(offset_m) - np.float32(tan_yaw) * (self._ground_Y - np.float32(self._pivot_y))
        if self.row_curvature_per_m:
            dy = self._ground_Y - np.float32(self._pivot_y)
            row_x = row_x - np.float32(self.row_curvature_per_m) * dy * dy
        dist_row = self.crop.distance_to_rows_m(row_x)
        inter = np.isfinite(self._ground_Y) & (dist_row > self.crop.plant_width_m / 2)
        if self.n_rows is not None:
            # between the field's outermost sowing lines only (bare soil beyond them)
            edge_m = (self.n_rows / 2 - 0.5) * self.crop.row_spacing_m
            inter &= np.abs(row_x) < edge_m
        return inter

    def _paint_view(self, rgb, items, rng, light=None):
        """Paint one view: the billboards far to near on the canvas, light, sensor noise, lens.

        Parameters
        ----------
        rgb : (ch, cw, 3) float32 ndarray
            The canvas with its soil, painted in place.
        items : Billboards or list
            Billboards (see :meth:`_billboards`), in any order; a plain list
            of their items is joined first.
        rng : numpy.random.Generator
            Draws the shade, the flare and the sensor noise.
        light : callable, optional
            ``light(rgb) -> (shade, flare)`` paints the light instead of :meth:`_light`'s
            draws from ``rng`` (the video twin's light, coherent from frame to frame).

        Returns
        -------
        rgb : (H, W, 3) uint8 ndarray
        label : (H, W) uint8 ndarray
            1 crop, 2 weed, 0 soil.
        shade, flare : bool
        """
        ch, cw = self._canvas_size
        label = np.zeros((ch, cw), np.uint8)  # 1 crop, 2 weed
        if not isinstance(items, Billboards):
            items = Billboards.of(items)
        paste_patches(rgb, label, items)      # far to near

        shade = flare = False
        if self.shading:
            shade, flare = self._light(rgb, rng) if light is None else light(rgb)
        rgb = add_noise_u8(rgb, rng, 2.5)      # np.clip(rgb + rng.normal(0, 2.5, rgb.shape), 0, 255) as uint8

        if self._maps is not None:
            rgb = cv2.remap(rgb, *self._maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
            label = cv2.remap(label, *self._maps, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT)
        else:
            mx, my = self._margin
            h, w = self.camera.size
            rgb = np.ascontiguousarray(rgb[my:my + h, mx:mx + w])
            label = np.ascontiguousarray(label[my:my + h, mx:mx + w])
        return rgb, label, shade, flare

    def drive(self, lateral_m, speed_m_s: float, fps: float, seconds: float, **options):
        """A video of one consistent field seen from the moving camera (section 3.6).

        See :func:`rowlib.twin.drive.drive`, which this calls with ``self``:
        the arguments and the returned :class:`~rowlib.twin.drive.TwinDrive`
        are documented there.
        """
        from .drive import drive

        unsupported = {name: getattr(self.config, name) for name in ("weed_cover_basis", "n_rows")
                       if getattr(self.config, name) != TwinConfig.__dataclass_fields__[name].default}
        if unsupported:
            raise ValueError(f"the video twin draws its weeds in the inter-row of an unbounded field; "
                             f"it does not take {unsupported}")
        return drive(self, lateral_m, speed_m_s, fps, seconds, **options)

    def crop_tint(self):
        """Target tint (a*, b*) a user would pick on this field (section 2.1).

        The mean (a*, b*) over the crop pixels of one calibration frame (offset
        0, an index no data set uses, no shade or flare), as if the user had
        drawn the region of interest around sunlit crop.
        """
        # in full light, as a user would pick a sunlit patch of crop
        frame = self.replace(shading=False).render(0.0, index=_CALIBRATION_INDEX)
        if not frame.mask_crop.any():
            raise ValueError(f"crop_tint: the calibration frame shows no crop plant (missing={self.missing!r}, "
                             f"n_rows={self.n_rows!r}); give the tint yourself")
        return target_tint(frame.rgb, roi=frame.mask_crop)

    def row_width_m(self, n_frames: int = 8) -> float:
        """Width of the ground band that the rows cover at least half of the time, metres.

        What a user measures on the segmented image of their own field to set
        a template's plant width: the XNOR score (section 2.3.4) is best served
        by a template holding the pixels that are more often plant than soil.
        Measured on calibration frames of this field (indices no data set
        uses; no weeds, missing plants, yaw or shade), from the true crop mask:
        the cover of the image pixels by their ground distance to the nearest
        sowing line, in 1 cm bins, and where it falls below one half.
        """
        n_frames = check_int(n_frames, "n_frames", 1)
        calib = self.replace(weed_cover=0.0, missing=0.0, double=0.0, vp_noise_deg=0.0, shading=False)
        X, _ = self._captured_ground
        d = self.crop.distance_to_rows_m(X)
        ok = np.isfinite(d)
        edges = np.arange(0.0, self.crop.row_spacing_m / 2 + 0.01, 0.01)
        idx = np.digitize(d[ok], edges) - 1
        counts = np.bincount(idx, minlength=edges.size)[:edges.size - 1]
        plant = np.zeros(edges.size - 1)
        for i in range(n_frames):
            m = calib.render(0.0, index=_CALIBRATION_INDEX + 1 + i).mask_crop[ok]
            plant += np.bincount(idx, weights=m, minlength=edges.size)[:edges.size - 1]
        cover = plant / np.maximum(counts * n_frames, 1)
        below = np.flatnonzero(cover < 0.5)
        if below.size == 0:
            return float(self.crop.row_spacing_m)
        return float(2 * edges[below[0]])

    def dataset(self, offsets_m, per_offset: int = 50):
        """Yield ``per_offset`` frames for each offset of ``offsets_m``, in order."""
        offsets = np.atleast_1d(np.asarray(offsets_m, dtype=float))
        if offsets.ndim != 1 or not np.isfinite(offsets).all():
            raise ValueError(f"offsets_m must be a 1-D array of finite numbers, got {offsets_m!r}")
        per_offset = check_int(per_offset, "per_offset", 1)
        for off in offsets:
            for k in range(per_offset):
                yield self.render(float(off), index=k)

    def sowing_line_x_m(self, k: int, y_m, offset_m: float, yaw_deg: float = 0.0) -> np.ndarray:
        """Ground X (metres) of sowing line ``k`` at ground distances ``y_m``.

        Line k lies at ``X = offset_m + (k + 1/2) row_spacing_m`` at the
        pivot (k = -1 and 0 either side of the camera at offset 0), turned
        by the yaw and bent by ``row_curvature_per_m``: the lines the
        plants of :meth:`render` are sown on (a frame's yaw is
        ``frame.params["yaw_deg"]``).
        """
        y_m = np.asarray(y_m, float)
        return offset_m + (int(k) + 0.5) * self.crop.row_spacing_m + self._lateral_m(
            y_m, math.tan(math.radians(yaw_deg)))

    def row_lines(self, offset_m: float, yaw_deg: float = 0.0, *, n_points: int = 50):
        """Ground-truth sowing lines projected into the captured image.

        Returns
        -------
        lines : list of (n, 2) float ndarray
            (u, v) pixel polylines, one per row crossing the view.
        """
        offset_m = self._check_offset(offset_m)
        yaw_deg = check_finite(yaw_deg, "yaw_deg")
        n_points = check_int(n_points, "n_points", 2)
        ys = np.linspace(self._y_near, self._y_far, n_points)
        s = self.crop.row_spacing_m
        bend_m = abs(self.row_curvature_per_m) * max(self._y_far - self._pivot_y, self._pivot_y) ** 2
        kmax = int(math.ceil((self._x_max + abs(offset_m) + bend_m) / s)) + 1
        out = []
        h, w = self.camera.size
        for k in range(-kmax, kmax):
            X = self.sowing_line_x_m(k, ys, offset_m, yaw_deg)
            u, v = self.camera.ground_to_image(X, ys, distorted=self.distorted)
            keep = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
            if keep.sum() >= 2:
                out.append(np.stack([u[keep], v[keep]], axis=1))
        return out

    @cached_property
    def _captured_ground(self):
        """Ground (X, Y), metres, of every pixel of the captured image: two (H, W) arrays, NaN above the horizon."""
        h, w = self.camera.size
        uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        return self.camera.image_to_ground(uu, vv, distorted=self.distorted)

    def row_phase(self, offset_m: float, yaw_deg: float = 0.0) -> np.ndarray:
        """Where each captured pixel's ground point lies across the rows, in row spacings.

        0 on a sowing line, -0.5 (the same as +0.5) midway between two rows;
        NaN where the pixel sees no ground (above the horizon). The rows are
        those of :meth:`row_lines` for the same ``offset_m`` and ``yaw_deg``
        (a frame's yaw is ``frame.params["yaw_deg"]``), so the phase of a
        rendered frame follows its rows exactly, lens distortion included.

        Returns
        -------
        phase : (H, W) float ndarray, values in [-0.5, 0.5)
        """
        offset_m = check_finite(offset_m, "offset_m")
        yaw_deg = check_finite(yaw_deg, "yaw_deg")
        X, Y = self._captured_ground
        x = X - offset_m - self._lateral_m(Y, math.tan(math.radians(yaw_deg)))
        # sowing lines at x = (k + 1/2) s: x / s - 1/2 is an integer there
        return np.mod(x / self.crop.row_spacing_m, 1.0) - 0.5

    # ------------------------------------------------------------------ drawing
    def _soil(self, rng):
        ch, cw = self._canvas_size
        base = np.array([rng.uniform(105, 140), rng.uniform(80, 100), rng.uniform(60, 78)], np.float32)
        coarse = rng.normal(0, 1, (ch // 16 + 2, cw // 16 + 2)).astype(np.float32)
        coarse = cv2.resize(coarse, (cw, ch), interpolation=cv2.INTER_CUBIC)
        fine = rng.normal(0, 1, (ch // 2 + 1, cw // 2 + 1)).astype(np.float32)
        fine = cv2.resize(fine, (cw, ch), interpolation=cv2.INTER_LINEAR)
        # brightness fades slightly with distance (haze), as in field photos
        vv = np.linspace(1.04, 0.94, ch, dtype=np.float32)
        return soil_canvas(base, coarse, fine, vv)

    def _plant_items(self, rng, offset_m, tan_yaw):
        crop = self.crop
        y0 = max(0.05, self._y_near - crop.plant_height_m)
        y1 = self._y_far + 0.05
        bend_m = abs(self.row_curvature_per_m) * max(self._y_far - self._pivot_y, self._pivot_y) ** 2
        kmax = int(math.ceil((self._x_max + abs(offset_m) + abs(tan_yaw) * 3.0 + bend_m) / crop.row_spacing_m)) + 1
        xs, ys, h_m, w_m, idx, counts = self._plant_layout(rng, offset_m, tan_yaw, y0, y1, kmax)
        items = self._items(rng, xs, ys, h_m, w_m, self._plants, idx, label=1)
        return items, counts

    def _plant_layout(self, rng, offset_m, tan_yaw, y0, y1, kmax):
        """Crop plants of rows ``-kmax .. kmax - 1`` between ground ``y0`` and ``y1``: where, how big, which sprite.

        Returns
        -------
        xs, ys, h_m, w_m : float ndarrays
            Ground position of each plant's centre (metres) and its length along
            the row and width across (metres).
        idx : int ndarray
            Index of each plant's sprite.
        counts : dict
            ``n_positions``, ``n_missing``, ``n_double``.
        """
        crop = self.crop
        s, p = crop.row_spacing_m, crop.plant_spacing_m
        xs_all, ys_all = [], []
        n_missing = n_double = n_positions = 0
        field_rows = self._field_rows(kmax)
        for k in field_rows:
            phase = rng.uniform(0, p)
            ys = np.arange(y0 + phase, y1, p)
            n = ys.size
            if n == 0:
                continue
            ys = ys + rng.normal(0, 0.12 * p, n)  # in-row dither
            xs = offset_m + (k + 0.5) * s + self._lateral_m(ys, tan_yaw) + rng.normal(0, self.plant_dither_m, n)
            keep = rng.random(n) >= self.missing
            n_positions += n
            n_missing += int((~keep).sum())
            dbl = (rng.random(n) < self.double) & keep
            n_double += int(dbl.sum())
            ys_all += [ys[keep], ys[dbl] + rng.uniform(-0.3, 0.3, int(dbl.sum())) * p]
            xs_all += [xs[keep], xs[dbl] + rng.normal(0, 0.015, int(dbl.sum()))]
        xs, ys = np.concatenate(xs_all), np.concatenate(ys_all)
        idx = rng.integers(len(self._plants), size=xs.size)
        aspect = np.array([self._plants[i].aspect for i in idx])
        size = rng.uniform(0.85, 1.15, xs.size)
        if self.plants == "top":
            # seen from above: one scale for every plant, the set's mean span the crop's plant width
            span_m = crop.plant_width_m * size * self._plant_span[idx]
            h_m, w_m = span_m * np.minimum(1.0, 1.0 / aspect), span_m * np.minimum(1.0, aspect)
        else:
            # the plant's height is the crop's; its width is the crop's scaled by how
            # much wider than the average this sprite is (its own shape is kept)
            h_m = crop.plant_height_m * size
            w_m = crop.plant_width_m * size * aspect / self._plant_mean_aspect
        return xs, ys, h_m, w_m, idx, dict(n_positions=n_positions, n_missing=n_missing, n_double=n_double)

    def _items(self, rng, xs, ys, h_m, w_m, sprites, idx, label):
        """Billboards at ground (xs, ys), their rotation, flip and tint drawn from ``rng`` (see :meth:`_billboards`)."""
        n = xs.size
        if n == 0:
            return Billboards.join([])
        angle, flip, tint = self._looks(rng, n, label)
        return self._billboards(xs, ys, h_m, w_m, sprites, idx, label, angle, flip, tint)

    def _looks(self, rng, n, label):
        """Rotation (degrees), flip and colour tint of ``n`` billboards of ``label`` (1 crop, 2 weed)."""
        rotation = self.plant_rotation_deg if label == 1 else _WEED_ROTATION_DEG
        angle = rng.uniform(-rotation, rotation, n)
        flip = rng.random(n) < 0.5
        tint = rng.uniform(0.9, 1.1, (n, 3)) * rng.uniform(0.88, 1.12, (n, 1))
        return angle, flip, tint

    def _billboards(self, xs, ys, h_m, w_m, sprites, idx, label, angle, flip, tint):
        """Billboards at ground (xs, ys): (depth, label, sprite, u, v, w_px, h_px, lean_px, angle, flip, tint, pivot,
        geom).

        ``pivot`` is where along its height, from its base, a billboard turns
        by its small random rotation: at its sowing point (the middle of a
        flat plant, the base of a standing one or of a weed). ``tint`` is
        float32. ``geom`` is where it lands on the canvas: (x0, y0, its warped
        RGBA patch), None when nothing of it does. Only the billboards that
        reach the canvas are returned, as :class:`~rowlib.twin._composite.Billboards`.
        """
        n = xs.size
        if n == 0:
            return Billboards.join([])
        flat = label == 1 and self.plants in GROUND_PLANT_MODELS
        pivot = 0.5 if flat else 0.0
        # The paper's two-dimensional twin (flat): the plant image lies on the ground,
        # foreshortened by the perspective like the soil, its length h along the row
        # centred on the sowing point and its width w across. A standing plant: the
        # billboard's up axis is the image of the plant's vertical axis, which leans
        # outwards away from the image centre (verticals meet at the nadir); its across
        # axis stays the image of the ground X direction (horizontal).
        ub, vb, w_px, h_px, lean_px, ok = billboard_corners(xs, ys, h_m, w_m, flat, self._pinhole, self._margin,
                                                            self._canvas_size)
        sel = np.flatnonzero(ok)
        ub, vb, w_px, h_px, lean_px, idx = ub[sel], vb[sel], w_px[sel], h_px[sel], lean_px[sel], idx[sel]
        angle, flip, tint = angle[sel], flip[sel], np.asarray(tint, np.float32)[sel]
        # where each lands on the canvas, for _place and the batched pastes
        level, M, box = billboard_geometry(ub, vb, w_px, h_px, lean_px, angle, flip, pivot, idx,
                                           _level_table(sprites), self._canvas_size)
        drawn = (box[:, 2] > 0).tolist()
        sources = [sprites[k].levels[j] if d else None for k, j, d in zip(idx.tolist(), level.tolist(), drawn)]
        depth = ys[sel]

        def items(patches):
            return [(y, label, sprites[k], u, v, w, h, lean, a, f, tint[i], pivot, None if p is None else (x0, y0, p))
                    for i, (y, k, u, v, w, h, lean, a, f, p, (x0, y0, _, _)) in enumerate(zip(
                        depth.tolist(), idx.tolist(), ub.tolist(), vb.tolist(), w_px.tolist(), h_px.tolist(),
                        lean_px.tolist(), angle.tolist(), flip.tolist(), patches, box.tolist()))]

        return Billboards.warp(sources, M, box, depth, label, tint, items)

    def _weed_items(self, rng, offset_m, tan_yaw, inter_row, plants=()):
        """Weeds in the inter-row until they cover ``weed_cover`` of the pixels of ``weed_cover_basis``.

        Returns
        -------
        weeds : Billboards
        area : int
            Canvas pixels the weeds cover (in the inter-row for the
            ``"inter_row"`` basis, on the ground otherwise).
        n_basis : int
            Canvas pixels of the basis (for the crop, those of ``plants``):
            ``weed_cover`` of them is the target.
        """
        target = self.weed_cover
        ch, cw = self._canvas_size
        basis = self.weed_cover_basis
        if basis == "inter_row":
            count_in = inter_row
            n_inter = int(inter_row.sum())
        else:
            count_in = np.isfinite(self._ground_Y)
            if basis == "frame":
                n_inter = int(count_in.sum())
            else:       # the crop's pixels, as drawn (the crop is painted after and over the weeds)
                plants = plants if isinstance(plants, Billboards) else Billboards.of(plants)
                n_inter = paste_patch_labels(np.zeros((ch, cw), np.uint8), plants, 1, count_in)
        if target <= 0:
            return Billboards.join([]), 0, n_inter
        covered = np.zeros((ch, cw), np.uint8)
        s, wid = self.crop.row_spacing_m, self.crop.plant_width_m
        items, n_items = [], 0
        area = 0
        batch = 24
        for _ in range(200):
            ys = self._y_near + (self._y_far - self._y_near) * rng.random(batch) ** 1.6 - 0.05
            # across: anywhere in the inter-row band, measured from the row line
            across = rng.uniform(wid / 2, s - wid / 2, batch)
            rows = rng.integers(-6, 6, batch)
            if self.n_rows is not None and self.n_rows < _ROWS_HOLDING_EVERY_WEED:
                # the inter-rows of the field: between lines -n/2 .. n/2 - 1 (a wider field holds all drawn here)
                rows = -(self.n_rows // 2) + np.mod(rows, self.n_rows - 1)
            xs = offset_m + rows * s + 0.5 * s + across + self._lateral_m(ys, tan_yaw)
            low, high = self.weed_diameter_m
            w_m = low + (high - low) * rng.random(batch) ** 2  # ground diameter of the weed, most of them small
            idx = rng.integers(len(self._weeds), size=batch)
            aspect = self._weed_aspect[idx]
            h_m = w_m / aspect * 0.85  # keep the sprite's look at mid distance
            new = self._items(rng, xs, ys, h_m, w_m, self._weeds, idx, label=2)
            before = area
            area += paste_patch_labels(covered, new, 2, count_in)   # painted again, as warped here, in the view
            items.append(new)
            n_items += len(new)
            if area >= target * n_inter:
                break
            if basis != "inter_row" and len(new) >= 50 and (area - before) / len(new) < 0.05 * area / n_items:
                break       # new weeds land on weeds: the inter-row is full, the target is out of its reach
            # grow the batch as we learn how much one weed covers
            per_weed = max(area / max(n_items, 1), 1.0)
            batch = int(min(max((target * n_inter - area) / per_weed * 0.7, 4), 400))   # np.clip's, cheaper
        return Billboards.join(items), area, n_inter

    def _paint(self, rgb, label, item, placed=None, count_in=None) -> int:
        """Paste one billboard sprite into the canvas (``placed``: its :meth:`_place`, if already known).

        ``rgb`` None paints the label only and returns how many of its pixels
        the sprite newly covers in ``count_in`` (a bool mask of the canvas,
        required then); else 0.
        """
        placed = self._place(item, label.shape) if placed is None else placed
        if placed is False:
            return 0
        x0, y0, patch = placed
        if rgb is None:
            return paste_label(label, x0, y0, patch, item[1], count_in)
        paste(rgb, label, x0, y0, patch, item[1], item[10])
        return 0

    def _place(self, item, shape):
        """Where one billboard lands on a canvas of ``shape``: (x0, y0, patch), or False when none of
        it does (``patch``: the affine warp of its pyramid level, RGBA, cropped to the canvas).

        The patch itself is warped for the twin's canvas by :meth:`_billboards`
        (:func:`~rowlib.twin._composite.billboard_geometry`: a small random
        rotation about the sowing point, section 2.4); ``shape`` must be the canvas's.
        """
        if tuple(shape) != self._canvas_size:
            raise ValueError(f"shape must be the canvas size {self._canvas_size}, got {shape=}")
        placed = item[12]
        if placed is None or not any_opaque(placed[2]):
            return False
        return placed

    @cached_property
    def _canvas_grid(self):
        """Row and column of every canvas pixel, two (ch, cw) float32 arrays (read-only)."""
        ch, cw = self._canvas_size
        grid = np.mgrid[0:ch, 0:cw].astype(np.float32)
        grid.flags.writeable = False
        return grid[0], grid[1]

    def _light(self, rgb, rng):
        """Partial shadow (a soft-edged half-plane) and light flare, drawn anew, in place."""
        ch, cw = self._canvas_size
        edge = add = None
        depth = 0.0
        if rng.random() < 0.5:
            ang = rng.uniform(0, 2 * math.pi)
            yy, xx = self._canvas_grid
            d = (xx - rng.uniform(0, cw)) * math.cos(ang) + (yy - rng.uniform(0, ch)) * math.sin(ang)
            edge = 0.5 * (1.0 + np.tanh(d / (2.0 * rng.uniform(3, 15))))  # soft edge, no overflow
            depth = rng.uniform(0.35, 0.6)
        if rng.random() < 0.3:
            fx, fy = rng.uniform(0, cw), rng.uniform(0, ch * 0.4)
            add = flare_image(self._canvas_size, fx, fy, rng.uniform(0.2, 0.5) * cw, rng.uniform(40, 90),
                              grid=self._canvas_grid)
        tint_edge = None
        if self.shading_strength != 1.0:      # (an exact 1 keeps the default frames' bytes)
            depth = depth * self.shading_strength
            tint_edge = None if edge is None else edge * np.float32(self.shading_strength)   # the tint follows
            add = None if add is None else add * self.shading_strength
        return apply_light(rgb, edge, depth, add, tint_edge=tint_edge)


def flare_image(canvas_size, fx: float, fy: float, radius_px: float, peak: float, grid=None) -> np.ndarray:
    """A light flare on the canvas: ``peak`` levels at (fx, fy), falling off over ``radius_px`` (Gaussian);
    ``grid``: the canvas's (rows, columns) as float32, when already at hand."""
    ch, cw = canvas_size
    yy, xx = np.mgrid[0:ch, 0:cw].astype(np.float32) if grid is None else grid
    r2 = ((xx - fx) ** 2 + (yy - fy) ** 2) / radius_px ** 2
    return peak * np.exp(-r2)


def apply_light(rgb, edge, depth: float, add, tint_edge=None):
    """Shade ``edge`` (0 lit .. 1 shaded, of ``depth``; cooler, lit by the blue sky) and flare ``add``, in place.

    Either may be None (none); ``tint_edge`` (``edge`` when None) sets how much cooler the shade is.
    Returns (shade, flare): which of them there was.
    """
    gain = np.ones(rgb.shape[:2], np.float32)
    if edge is not None:
        gain *= 1.0 - depth * edge
        shade_cool(rgb, edge if tint_edge is None else tint_edge)     # lit by the blue sky: cooler
    if add is not None:
        rgb += add[..., None]
    rgb *= gain[..., None]
    return edge is not None, add is not None
