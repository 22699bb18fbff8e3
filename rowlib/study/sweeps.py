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
The twin's crop plants are flat by default (``Sweep.twin.plants``, see
:mod:`rowlib.twin`); the methods see the camera, the crop and their options,
nothing of the twin (:func:`build_algorithms`): the pattern templates take the
crop's nominal plant volume whatever the twin's plant model.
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

from .._validate import check_choice, check_int, check_positive
from ..camera import Camera
from ..crop import Crop
from .results import REPO_ROOT, RESULTS_DIR, atomic_write
from .variants import VARIANTS, Variant, make_algorithm
from ..segmentation import WIDE_RADIUS_AB, segment_lab
from ..twin.field import PLANTS_DIR, FieldTwin, TwinConfig

__all__ = [
    "Condition", "CONDITIONS", "SERIES", "Variant", "VARIANTS", "Sweep", "offsets_for",
    "make_algorithm", "build_algorithms", "run_sweeps", "run_sweep_groups", "local_pool", "ROW_COLUMNS", "CACHE_DIR", "TwinConfig",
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


def offsets_for(crop: Crop, *, range_fraction=0.30, step_m=0.01) -> tuple:
    """Displacements at ``step_m`` within +-``range_fraction`` of the row spacing, metres."""
    step_m = check_positive(step_m, "step_m")
    n = int(np.floor(range_fraction * crop.row_spacing_m / step_m + 1e-9))
    if n < 1:   # one displacement: no linearity (r2) to measure
        raise ValueError(f"step_m={step_m:g} gives a single displacement within +-{range_fraction * crop.row_spacing_m:g} "
                         f"m ({crop.name}): at most {range_fraction * crop.row_spacing_m:g} m")
    return tuple(round(k * step_m, 6) for k in range(-n, n + 1))


@dataclasses.dataclass(frozen=True)
class Sweep:
    """One crop and condition, its displacements, the variants to measure and the twin's settings.

    ``twin`` holds the twin's settings (:class:`~rowlib.twin.TwinConfig`, or a
    dict of its fields to change from the defaults); the sweep's
    ``condition`` sets its weed cover and missing plants and ``seed`` its
    seed, so those three are not set through ``twin``. ``lens_dist`` changes
    the camera's lens and ``plant_scale`` the crop's plants, in the twin and
    for the methods alike (None keeps :meth:`Camera.paper`'s lens and the
    crop's own size). ``twin_plant_scale`` scales the twin's plants only: the
    methods keep the crop's nominal numbers (a wrong guess of the plants).
    """

    crop: str
    condition: str
    offsets_m: tuple
    per_offset: int = 50
    seed: int = 0
    size: tuple = (240, 320)
    variants: tuple = VARIANTS
    radius_ab: tuple = WIDE_RADIUS_AB
    twin: TwinConfig = TwinConfig()
    lens_dist: tuple | None = None      # (k1, k2, p1, p2, k3); None: Camera.paper()'s lens (PAPER_DIST)
    plant_scale: float | None = None    # factor on the crop's plant height and width; None: the crop's own
    twin_plant_scale: float | None = None   # factor on the twin's plants only; None: as the methods' crop

    def __post_init__(self):
        check_choice(self.condition, "condition", sorted(CONDITIONS))
        Crop.by_name(self.crop)
        if isinstance(self.per_offset, bool) or not isinstance(self.per_offset, int) or self.per_offset < 2:
            raise ValueError(f"per_offset must be an int >= 2 (precision needs a spread), got {self.per_offset!r}")
        object.__setattr__(self, "offsets_m", tuple(float(o) for o in self.offsets_m))
        if not self.offsets_m:
            raise ValueError("offsets_m must not be empty")
        check_int(self.seed, "seed", 0)     # here, not in a worker process
        twin = self.twin
        if isinstance(twin, dict):
            twin = TwinConfig.from_settings(**twin)
        if not isinstance(twin, TwinConfig):
            raise TypeError(f"twin must be a TwinConfig or a dict of its settings, got {type(twin).__name__}")
        owned = {name: getattr(twin, name) for name in ("weed_cover", "missing", "seed")
                 if getattr(twin, name) != TwinConfig.__dataclass_fields__[name].default}
        if owned:
            raise ValueError(f"twin settings {owned} belong to the sweep: set them with condition= and seed=")
        object.__setattr__(self, "twin", twin)
        if self.lens_dist is not None:       # the camera checks the values; a tuple keeps the key stable
            object.__setattr__(self, "lens_dist", Camera.paper().with_distortion(self.lens_dist).dist)
        if self.plant_scale is not None:
            object.__setattr__(self, "plant_scale", check_positive(self.plant_scale, "plant_scale"))
            try:
                self.crop_model()
            except ValueError as exc:
                raise ValueError(f"plant_scale={self.plant_scale!r} makes the {self.crop} plants too wide: "
                                 f"{exc}") from None
        if self.twin_plant_scale is not None:
            object.__setattr__(self, "twin_plant_scale", check_positive(self.twin_plant_scale, "twin_plant_scale"))
            try:
                self.twin_crop_model()
            except ValueError as exc:
                raise ValueError(f"twin_plant_scale={self.twin_plant_scale!r} makes the {self.crop} plants too "
                                 f"wide: {exc}") from None

    def twin_config(self) -> TwinConfig:
        """The twin's settings with the sweep's condition and seed."""
        cond = CONDITIONS[self.condition]
        return dataclasses.replace(self.twin, weed_cover=cond.weed_cover, missing=cond.missing, seed=self.seed)

    def tasks(self):
        return [(self, off) for off in self.offsets_m]

    def crop_model(self) -> Crop:
        """The sweep's :class:`~rowlib.crop.Crop`, its plants scaled by ``plant_scale`` (twin and methods alike)."""
        crop = Crop.by_name(self.crop)
        if self.plant_scale is None:
            return crop
        return dataclasses.replace(crop, plant_height_m=crop.plant_height_m * self.plant_scale,
                                   plant_width_m=crop.plant_width_m * self.plant_scale)

    def twin_crop_model(self) -> Crop:
        """The twin's :class:`~rowlib.crop.Crop`: :meth:`crop_model` with its plants scaled by ``twin_plant_scale``."""
        crop = self.crop_model()
        if self.twin_plant_scale is None:
            return crop
        return dataclasses.replace(crop, plant_height_m=crop.plant_height_m * self.twin_plant_scale,
                                   plant_width_m=crop.plant_width_m * self.twin_plant_scale)

    def key(self, offset_m: float) -> str:
        spec = dataclasses.asdict(self) | {"offsets_m": None, "offset_m": offset_m, "code": code_fingerprint()}
        if spec["twin_plant_scale"] is None:      # the keys of the sweeps that do not set it, as before it existed
            del spec["twin_plant_scale"]
        spec["variants"] = [dataclasses.astuple(v) for v in self.variants]
        blob = json.dumps(spec, sort_keys=True, default=str).encode()
        return hashlib.sha1(blob).hexdigest()[:20]


#: The files whose code makes a sweep's numbers, relative to ``rowlib/``.
_FINGERPRINTED = ("camera.py", "crop.py", "segmentation.py", "measurement.py", "multiband.py",
                  "single_histogram.py", "pattern.py", "_validate.py", "twin/field.py", "twin/_composite.py",
                  "twin/sprites.py",
                  "study/variants.py", "study/sweeps.py")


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


def build_algorithms(sweep: Sweep, camera: Camera, crop: Crop) -> list:
    """The (variant, algorithm) pairs of a sweep, from the camera, the crop and the variants' options only.

    Nothing of the twin reaches a method: no rendered frame, mask or
    measured width, and none of the twin's settings (its plant model either).
    """
    return [(v, make_algorithm(v, camera, crop)) for v in sweep.variants]


@lru_cache(maxsize=16)
def _setup(sweep: Sweep):
    """Twin, target tint and algorithms of a sweep (built once per process)."""
    camera = Camera.paper().resized(sweep.size)
    if sweep.lens_dist is not None:
        camera = camera.with_distortion(sweep.lens_dist)
    crop = sweep.crop_model()
    algorithms = build_algorithms(sweep, camera, crop)
    twin = FieldTwin(camera, sweep.twin_crop_model(), sweep.twin_config())
    return twin, twin.crop_tint(), algorithms


def run_task(sweep: Sweep, offset_m: float) -> pd.DataFrame:
    """Render and measure the frames of one displacement (no cache)."""
    twin, tint, algorithms = _setup(sweep)
    for _, algorithm in algorithms:
        if hasattr(algorithm, "reset"):       # a VolumeFollower: each task is its own sequence of frames
            algorithm.reset()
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


def local_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """The default pool of the sweeps: ``workers`` processes (all cores when None), one OpenCV thread each.

    forkserver, not fork: OpenCV's thread pool does not survive a fork once it
    has run in the parent, and the forked workers would hang.
    """
    return ProcessPoolExecutor(max_workers=(os.cpu_count() or 1) if workers is None else int(workers),
                               initializer=_init_worker, mp_context=multiprocessing.get_context("forkserver"))


#: The columns of the rows of :func:`run_sweeps`.
ROW_COLUMNS = ["crop", "condition", "offset_m", "algorithm", "variant", "options", "index", "estimate_m",
               "confidence"]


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
    (rows,) = run_sweep_groups([sweeps], executor=executor, workers=workers, cache_dir=cache_dir,
                               progress=progress)
    return rows


def run_sweep_groups(groups, *, executor: Executor | None = None, workers: int | None = None,
                     cache_dir=CACHE_DIR, progress: bool = True) -> list:
    """:func:`run_sweeps` of several groups of sweeps at once: one list of tasks on one pool.

    The tasks of all groups share the workers (no pool is started per group,
    and none waits idle for one group's last task). Returns one DataFrame per
    group, equal to ``run_sweeps(group)``. The options are those of
    :func:`run_sweeps`.
    """
    groups = [[t for s in group for t in s.tasks()] for group in groups]
    results = _run_tasks([t for tasks in groups for t in tasks], executor=executor, workers=workers,
                         cache_dir=cache_dir, progress=progress)
    out, start = [], 0
    for tasks in groups:
        part = results[start:start + len(tasks)]
        start += len(tasks)
        out.append(pd.concat(part, ignore_index=True) if part else pd.DataFrame(columns=ROW_COLUMNS))
    return out


def _run_tasks(tasks, *, executor, workers, cache_dir, progress) -> list:
    """The rows of each (sweep, displacement) task, in the order of ``tasks``."""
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
        pool = local_pool(workers) if own else executor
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
    return results
