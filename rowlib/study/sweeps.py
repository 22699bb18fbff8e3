"""The experiments of sections 2.5 and 3.1-3.3 on the digital twin, in parallel and cached.

A *sweep* renders, for one crop and one field condition, ``per_offset`` twin
frames at each displacement, segments them with the wide Lab threshold of
section 2.5 (target tint picked on the crop of a calibration frame), and
measures every frame with each algorithm variant of the tables. The result is a
tidy DataFrame, one row per frame and variant: ``crop, condition, algorithm,
variant, options, offset_m, index, estimate_m, confidence``.

The unit of work is one (sweep, displacement) task: its frames are rendered
once and measured by every variant. Tasks run on a process pool over all local
cores (one OpenCV thread per worker) or on any ``concurrent.futures.Executor``
passed in; each frame's randomness depends only on (seed, displacement,
index), never on scheduling. Each task's rows are cached under
``results/cache/`` with a key made of the task and a fingerprint of the code
and sprites, so a re-run recomputes only what changed.

The conditions follow the paper: weed cover 5, 20, 40, 60 % with 5 % missing
plants, and missing plants 5, 40, 60 % whose 5 % set is the 20 %-weed set.
The twin's crop plants are flat by default (``Sweep.plants``, see
:mod:`rowlib.twin`), and the pattern templates are then the ground band that
the rows cover at least half of the time (:meth:`FieldTwin.row_width_m`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import multiprocessing
import os
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from .._validate import check_below, check_choice, check_non_negative, check_positive
from ..camera import Camera
from ..crop import Crop
from ..multiband import MultiBandHistogram
from ..pattern import PatternMatcher
from .results import REPO_ROOT, RESULTS_DIR, atomic_write
from ..segmentation import WIDE_RADIUS_AB, segment_lab
from ..single_histogram import SingleHistogram
from ..twin.field import PLANT_MODELS, PLANTS_DIR, FieldTwin, check_weed_diameter

__all__ = [
    "Condition", "CONDITIONS", "SERIES", "Variant", "VARIANTS", "Sweep", "offsets_for",
    "make_algorithm", "run_sweeps", "CACHE_DIR",
]

CACHE_DIR = RESULTS_DIR / "cache"


@dataclasses.dataclass(frozen=True)
class Condition:
    """A field condition of the paper's data sets."""

    weed_cover: float
    missing: float


#: The paper's data sets (sections 2.4-2.5); missing_5 is the weed_20 set.
CONDITIONS = {
    "weed_5": Condition(0.05, 0.05),
    "weed_20": Condition(0.20, 0.05),
    "weed_40": Condition(0.40, 0.05),
    "weed_60": Condition(0.60, 0.05),
    "missing_5": Condition(0.20, 0.05),
    "missing_40": Condition(0.20, 0.40),
    "missing_60": Condition(0.20, 0.60),
}
SERIES = {"weed": ["weed_5", "weed_20", "weed_40", "weed_60"], "missing": ["missing_5", "missing_40", "missing_60"]}


@dataclasses.dataclass(frozen=True)
class Variant:
    """One row of the paper's tables: an algorithm, its variant, and options.

    ``options`` are extra keyword arguments of the algorithm, as a sorted
    tuple of (name, value) pairs, for the side studies (median filter on or
    off...); ``plant_height_factor`` and ``plant_width_factor`` scale the
    pattern templates' plant volume from the crop's (a wrong guess of the plants).
    """

    algorithm: str
    variant: str
    options: tuple = ()

    @property
    def options_label(self) -> str:
        return ",".join(f"{k}={v}" for k, v in self.options)

    def with_options(self, **options) -> "Variant":
        merged = dict(self.options) | options
        return dataclasses.replace(self, options=tuple(sorted(merged.items())))


#: The seven rows of Tables 1-9, in the paper's order.
VARIANTS = (
    Variant("Hists", "With Dist."),
    Variant("Hists", "No Dist."),
    Variant("Hist", "With Dist."),
    Variant("Hist", "No Dist."),
    Variant("Pattern", "All Lines"),
    Variant("Pattern", "20 Lines"),
    Variant("Pattern", "10 Lines"),
)


def make_algorithm(variant: Variant, camera: Camera, crop: Crop, plants: str = "standing",
                   row_width_m: float | None = None):
    """The algorithm object of a table row (section 2.3).

    ``plants`` is the twin's plant model (:data:`~rowlib.twin.PLANT_MODELS`):
    the pattern templates take the plants as they are drawn, the crop's plant
    volume for standing ones, and for flat ones a ground band of width
    ``row_width_m`` (:meth:`~rowlib.twin.FieldTwin.row_width_m`, measured on the
    twin as a user measures the rows; the crop's plant width when omitted).
    """
    opts = dict(variant.options)
    check_choice(plants, "plants", PLANT_MODELS)
    if variant.algorithm in ("Hists", "Hist"):
        if variant.variant not in ("With Dist.", "No Dist."):
            raise ValueError(f"unknown histogram variant {variant.variant!r}")
        cls = MultiBandHistogram if variant.algorithm == "Hists" else SingleHistogram
        return cls(camera, crop, undistort=variant.variant == "No Dist.", **opts)
    if variant.algorithm == "Pattern":
        # a wrong guess of the plants: template volume scaled from the crop's
        sizes = dict(height=crop.plant_height_m, width=crop.plant_width_m)
        if plants == "flat":
            sizes = dict(height=0.0, width=crop.plant_width_m if row_width_m is None else float(row_width_m))
        for name in ("height", "width"):
            factor = opts.pop(f"plant_{name}_factor", None)
            if factor is not None or plants == "flat":
                opts[f"plant_{name}_m"] = sizes[name] * (1.0 if factor is None else float(factor))
        lines = {"All Lines": None, "20 Lines": 20, "10 Lines": 10}.get(variant.variant, "bad")
        if lines == "bad":
            raise ValueError(f"unknown pattern variant {variant.variant!r}")
        return PatternMatcher(camera, crop, lines=lines, **opts)
    raise ValueError(f"unknown algorithm {variant.algorithm!r}")


def offsets_for(crop: Crop, *, range_fraction=0.30, step_m=0.01) -> tuple:
    """Displacements at ``step_m`` within +-``range_fraction`` of the row spacing, metres."""
    step_m = check_positive(step_m, "step_m")
    n = int(np.floor(range_fraction * crop.row_spacing_m / step_m + 1e-9))
    return tuple(round(k * step_m, 6) for k in range(-n, n + 1))


@dataclasses.dataclass(frozen=True)
class Sweep:
    """One crop and condition, its displacements and the variants to measure."""

    crop: str
    condition: str
    offsets_m: tuple
    per_offset: int = 50
    seed: int = 0
    size: tuple = (240, 320)
    variants: tuple = VARIANTS
    vp_noise_deg: float = 5.0
    radius_ab: tuple = WIDE_RADIUS_AB
    plants: str = "flat"
    yaw_pivot_m: float | None = None    # None: the twin's default (the image centre's ground point)
    lens_dist: tuple | None = None      # (k1, k2, p1, p2, k3); None: Camera.paper()'s lens (PAPER_DIST)
    plant_dither_m: float | None = None      # None: the twin's default (twin.PLANT_DITHER_M)
    plant_rotation_deg: float | None = None  # None: the twin's default (twin.PLANT_ROTATION_DEG)
    mirrored_plants: bool = False
    weed_diameter_m: tuple | None = None     # (smallest, largest); None: the twin's (twin.WEED_DIAMETER_M)
    plant_scale: float | None = None         # factor on the crop's plant height and width; None: the crop's own

    def __post_init__(self):
        check_choice(self.condition, "condition", sorted(CONDITIONS))
        Crop.by_name(self.crop)
        check_choice(self.plants, "plants", PLANT_MODELS)
        if isinstance(self.per_offset, bool) or not isinstance(self.per_offset, int) or self.per_offset < 2:
            raise ValueError(f"per_offset must be an int >= 2 (precision needs a spread), got {self.per_offset!r}")
        object.__setattr__(self, "offsets_m", tuple(float(o) for o in self.offsets_m))
        if self.lens_dist is not None:       # the camera checks the values; a tuple keeps the key stable
            object.__setattr__(self, "lens_dist", Camera.paper().with_distortion(self.lens_dist).dist)
        if not self.offsets_m:
            raise ValueError("offsets_m must not be empty")
        # the twin's own checks, here so that a bad sweep fails before any worker starts
        # (and as floats, so that 0 and 0.0 give the same cache key)
        object.__setattr__(self, "vp_noise_deg", check_below(self.vp_noise_deg, "vp_noise_deg", 0.0, 45.0))
        if self.plant_dither_m is not None:
            object.__setattr__(self, "plant_dither_m", check_non_negative(self.plant_dither_m, "plant_dither_m"))
        if self.plant_rotation_deg is not None:
            object.__setattr__(self, "plant_rotation_deg",
                               check_below(self.plant_rotation_deg, "plant_rotation_deg", 0.0, 90.0))
        object.__setattr__(self, "mirrored_plants", bool(self.mirrored_plants))
        if self.weed_diameter_m is not None:
            object.__setattr__(self, "weed_diameter_m", check_weed_diameter(self.weed_diameter_m))
        if self.plant_scale is not None:
            object.__setattr__(self, "plant_scale", check_positive(self.plant_scale, "plant_scale"))
            try:
                self.crop_model()
            except ValueError as exc:
                raise ValueError(f"plant_scale={self.plant_scale!r} makes the {self.crop} plants too wide: "
                                 f"{exc}") from None

    def tasks(self):
        return [(self, off) for off in self.offsets_m]

    def crop_model(self) -> Crop:
        """The sweep's :class:`~rowlib.crop.Crop`, its plants scaled by ``plant_scale`` (twin and methods alike)."""
        crop = Crop.by_name(self.crop)
        if self.plant_scale is None:
            return crop
        return dataclasses.replace(crop, plant_height_m=crop.plant_height_m * self.plant_scale,
                                   plant_width_m=crop.plant_width_m * self.plant_scale)

    def key(self, offset_m: float) -> str:
        spec = dataclasses.asdict(self) | {"offsets_m": None, "offset_m": offset_m, "code": code_fingerprint()}
        spec["variants"] = [dataclasses.astuple(v) for v in self.variants]
        blob = json.dumps(spec, sort_keys=True, default=str).encode()
        return hashlib.sha1(blob).hexdigest()[:20]


#: The files whose code makes a sweep's numbers, relative to ``rowlib/``.
_FINGERPRINTED = ("camera.py", "crop.py", "segmentation.py", "measurement.py", "multiband.py",
                  "single_histogram.py", "pattern.py", "_validate.py", "twin/field.py", "twin/sprites.py",
                  "study/sweeps.py")


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Hash of the code and sprites that make a sweep's numbers."""
    h = hashlib.sha1()
    for name in _FINGERPRINTED:
        h.update((REPO_ROOT / "rowlib" / name).read_bytes())
    for path in sorted(PLANTS_DIR.rglob("*.png")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@lru_cache(maxsize=16)
def _setup(sweep: Sweep):
    """Twin, target tint and algorithms of a sweep (built once per process)."""
    camera = Camera.paper().resized(sweep.size)
    if sweep.lens_dist is not None:
        camera = camera.with_distortion(sweep.lens_dist)
    crop = sweep.crop_model()
    cond = CONDITIONS[sweep.condition]
    noise = {name: getattr(sweep, name) for name in ("plant_dither_m", "plant_rotation_deg", "weed_diameter_m")
             if getattr(sweep, name) is not None}
    twin = FieldTwin(camera, crop, weed_cover=cond.weed_cover, missing=cond.missing,
                     vp_noise_deg=sweep.vp_noise_deg, plants=sweep.plants, seed=sweep.seed,
                     yaw_pivot_m=sweep.yaw_pivot_m, mirrored_plants=sweep.mirrored_plants, **noise)
    row_width_m = twin.row_width_m() if sweep.plants == "flat" else None
    algorithms = [(v, make_algorithm(v, camera, crop, sweep.plants, row_width_m)) for v in sweep.variants]
    return twin, twin.crop_tint(), algorithms


def run_task(sweep: Sweep, offset_m: float) -> pd.DataFrame:
    """Render and measure the frames of one displacement (no cache)."""
    twin, tint, algorithms = _setup(sweep)
    rows = []
    for index in range(sweep.per_offset):
        frame = twin.render(offset_m, index=index)
        mask = segment_lab(frame.rgb, target_ab=tint, radius_ab=sweep.radius_ab)
        for variant, algorithm in algorithms:
            m = algorithm.measure(mask)
            rows.append((variant.algorithm, variant.variant, variant.options_label, index, m.offset_m, m.confidence))
    df = pd.DataFrame(rows, columns=["algorithm", "variant", "options", "index", "estimate_m", "confidence"])
    df.insert(0, "offset_m", offset_m)
    df.insert(0, "condition", sweep.condition)
    df.insert(0, "crop", sweep.crop)
    return df


def _cached_task(sweep: Sweep, offset_m: float, cache_dir: str | None) -> pd.DataFrame:
    if cache_dir is None:
        return run_task(sweep, offset_m)
    path = Path(cache_dir) / f"{sweep.key(offset_m)}.csv"
    if path.exists():
        return pd.read_csv(path, keep_default_na=False, dtype={"options": str})
    df = run_task(sweep, offset_m)
    atomic_write(path, lambda p: df.to_csv(p, index=False, lineterminator="\n", float_format="%.9g"))
    return pd.read_csv(path, keep_default_na=False, dtype={"options": str})  # same dtypes as a cache hit


def _init_worker():
    import cv2

    cv2.setNumThreads(1)


def run_sweeps(sweeps, *, executor: Executor | None = None, workers: int | None = None,
               cache_dir=CACHE_DIR, progress: bool = True) -> pd.DataFrame:
    """Run every (sweep, displacement) task and return the tidy rows, in order.

    Parameters
    ----------
    sweeps : iterable of Sweep
    executor : concurrent.futures.Executor, optional
        Where to run the tasks, for instance a Dask client's
        ``get_executor()``; by default a local process pool.
    workers : int, optional
        Processes of the default pool; all cores by default; 1 runs in this
        process (no pool).
    cache_dir : path or None
        Per-task cache; None disables it.
    progress : bool
        Show a tqdm progress bar.
    """
    tasks = [t for s in sweeps for t in s.tasks()]
    cache = None if cache_dir is None else str(cache_dir)
    results = [None] * len(tasks)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(tasks), desc="sweep tasks", unit="task")
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if executor is None and workers <= 1:
        for i, (sweep, off) in enumerate(tasks):
            results[i] = _cached_task(sweep, off, cache)
            if bar is not None:
                bar.update()
    else:
        own = executor is None
        # forkserver, not fork: OpenCV's thread pool does not survive a fork once
        # it has run in the parent, and the forked workers would hang
        pool = (ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                    mp_context=multiprocessing.get_context("forkserver")) if own else executor)
        try:
            futures = {pool.submit(_cached_task, sweep, off, cache): i for i, (sweep, off) in enumerate(tasks)}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                if bar is not None:
                    bar.update()
        finally:
            if own:
                pool.shutdown()
    if bar is not None:
        bar.close()
    if not results:
        return pd.DataFrame(columns=["crop", "condition", "offset_m", "algorithm", "variant", "options",
                                     "index", "estimate_m", "confidence"])
    return pd.concat(results, ignore_index=True)
