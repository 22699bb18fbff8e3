"""Time and operations per frame of the seven variants of the tables (paper section 3.4, Table 9).

Three things, each usable alone:

- :func:`time_per_frame` and :func:`compare_per_frame` time a per-frame
  function with ``time.perf_counter`` over many frames after a warm-up and
  report the median and the spread (never the mean alone: a shared machine
  has a long right tail). :func:`compare_per_frame` interleaves two
  implementations pass by pass, so that their ratio is measured in the same
  run under the same load.
- :func:`flop_per_frame` counts the operations per frame of a variant from
  its actual configuration (pixels segmented, analysed pixels, templates,
  bands, bird's-eye size), by the convention of :data:`OPS`; see its Notes.
- :func:`machine_description` names the machine, and :func:`timing_table` /
  :func:`bench_table` build the tables of ``notebooks/07_timing.ipynb`` and
  ``bench/bench.py``: :class:`~rowlib.guidance.Guidance` on its default, fast
  path against ``Guidance(..., engine="reference")``, the straightforward
  implementation, with the twin's crop tint or the automatic tint.
"""

from __future__ import annotations

import os
import platform
import time
from typing import NamedTuple

import cv2
import numpy as np
import pandas as pd

from .._validate import check_choice, check_int
from ..camera import Camera
from ..crop import Crop
from ..guidance import Guidance
from ..measurement import NO_PATTERN
from .variants import GUIDANCE, ORDER as ALGORITHM_ORDER
from ..segmentation import WIDE_RADIUS_AB
from ..twin.field import FieldTwin

__all__ = [
    "FrameTiming", "time_per_frame", "compare_per_frame", "machine_description",
    "VARIANT_GUIDANCE", "BENCH_VARIANTS", "OPS", "flop_per_frame",
    "timing_frames", "TINTS", "exact_on", "timed_pair", "timing_table", "bench_table", "exactness_table",
    "table9_comparison",
]

#: Guidance keyword arguments of each row of the tables, in the paper's order (:data:`rowlib.study.variants.GUIDANCE`).
VARIANT_GUIDANCE = GUIDANCE

#: How the tables set the tint: the twin's crop tint (``target_ab`` given) or the automatic tint.
TINTS = ("fixed", "auto")

#: The rows of ``make bench``: the pattern method at 20 and all lines, both histogram methods.
BENCH_VARIANTS = (("Pattern", "20 Lines"), ("Pattern", "All Lines"), ("Hist", "With Dist."),
                  ("Hists", "With Dist."))


# ---------------------------------------------------------------------- timing
class FrameTiming(NamedTuple):
    """Wall-clock time per frame, seconds: median and spread over ``n`` timed calls, and their mean.

    ``pass_median_s`` is the median over the passes of the mean time per frame
    within a pass (NaN when the samples came without passes): a pass holds
    every frame once, so work done every few frames (the automatic tint's
    estimate, every :data:`rowlib._tint.ESTIMATE_EVERY` frames) counts at its
    share, where the median of single calls would leave it out.
    ``cold_s`` is the median of the calls that open each pass of
    :func:`compare_per_frame`, timed apart from the pass: their caches still
    hold the other implementation's data (NaN for :func:`time_per_frame`).
    ``pass_cpu_s`` is the median over the passes of the processor time the
    process spent per frame in a pass (``time.process_time``, every thread of
    the process): unlike the wall-clock times it leaves out the time the
    process waited for a core while another program ran (NaN when not measured).
    """

    median_s: float
    q25_s: float
    q75_s: float
    q05_s: float
    q95_s: float
    n: int
    mean_s: float = float("nan")
    pass_median_s: float = float("nan")
    cold_s: float = float("nan")
    pass_cpu_s: float = float("nan")

    @classmethod
    def from_samples(cls, samples, per_pass: int | None = None, cold=None, cpu=None) -> "FrameTiming":
        """Statistics of single-call times; ``per_pass`` consecutive samples make one pass;
        ``cold`` the times of the calls that opened the passes (:attr:`cold_s`); ``cpu`` the
        processor time per frame of each pass (:attr:`pass_cpu_s`)."""
        s = np.asarray(samples, dtype=float)
        q05, q25, q50, q75, q95 = np.quantile(s, [0.05, 0.25, 0.5, 0.75, 0.95])
        passes = float("nan")
        if per_pass is not None:
            per_pass = check_int(per_pass, "per_pass", 1)
            if s.size % per_pass:
                raise ValueError(f"{s.size} samples do not make whole passes of per_pass={per_pass}")
            passes = float(np.median(s.reshape(-1, per_pass).mean(axis=1)))
        cold_s = float(np.median(cold)) if cold is not None and len(cold) else float("nan")
        cpu_s = float(np.median(cpu)) if cpu is not None and len(cpu) else float("nan")
        return cls(float(q50), float(q25), float(q75), float(q05), float(q95), int(s.size), float(s.mean()), passes,
                   cold_s, cpu_s)


def _check_timing_args(frames, warmup, repeats):
    frames = list(frames)
    if not frames:
        raise ValueError("frames must not be empty")
    check_int(warmup, "warmup", 0)
    check_int(repeats, "repeats", 1)
    return frames


def time_per_frame(fn, frames, *, warmup: int = 10, repeats: int = 5) -> FrameTiming:
    """Time ``fn(frame)`` on every frame, ``repeats`` times, after ``warmup`` untimed calls.

    Parameters
    ----------
    fn : callable
        The per-frame function (e.g. ``Guidance(...).measure``).
    frames : sequence
        Inputs; they are cycled so that caches see a realistic mix.
    warmup : int
        Untimed calls first (table building, caches, lazy imports), >= 0.
    repeats : int
        Passes over ``frames``; ``repeats * len(frames)`` calls are timed, >= 1.

    Returns
    -------
    FrameTiming
        Median and quantiles of the single-call times (``time.perf_counter``).

    Examples
    --------
    >>> t = time_per_frame(len, ["ab", "c"], warmup=1, repeats=3)
    >>> t.n, t.median_s >= 0
    (6, True)
    """
    frames = _check_timing_args(frames, warmup, repeats)
    for i in range(warmup):
        fn(frames[i % len(frames)])
    clock = time.perf_counter
    samples = []
    for _ in range(repeats):
        for frame in frames:
            t0 = clock()
            fn(frame)
            samples.append(clock() - t0)
    return FrameTiming.from_samples(samples, per_pass=len(frames))


def compare_per_frame(fast, reference, frames, *, warmup: int = 10, repeats: int = 5):
    """Time two implementations in the same run, alternating pass by pass.

    Each pass times one implementation on every frame; the passes alternate
    (fast, reference, reference, fast, fast, ...) so that both see the same
    load and a change of load during the run does not bias their ratio. A
    pass is short (the frames once), and within it the implementation runs as
    it would in a controller, with its own tables in the caches (interleaving
    frame by frame would make each call pay for the other's cache evictions).
    So each pass opens with one call on the last frame that is timed apart
    (``cold_s``): after the other implementation's pass the caches hold its
    data, not this one's, and on a small frame that first call can take
    twice as long as the rest, a cost a controller running one
    implementation does not pay every few frames. The processor time of
    each pass is read too (:attr:`FrameTiming.pass_cpu_s`).

    Returns
    -------
    fast_timing, reference_timing : FrameTiming
    """
    frames = _check_timing_args(frames, warmup, repeats)
    for i in range(warmup):
        fast(frames[i % len(frames)])
        reference(frames[i % len(frames)])
    clock, cpu_clock = time.perf_counter, time.process_time
    fns = (fast, reference)
    # per implementation: the pass's calls, the calls opening a pass, the processor time per frame of a pass
    calls, opening, cpu = ([], []), ([], []), ([], [])
    for r in range(repeats):
        for k in ((0, 1) if r % 2 == 0 else (1, 0)):
            fn = fns[k]
            t0 = clock()
            fn(frames[-1])
            opening[k].append(clock() - t0)
            c0 = cpu_clock()
            for frame in frames:
                t0 = clock()
                fn(frame)
                calls[k].append(clock() - t0)
            cpu[k].append((cpu_clock() - c0) / len(frames))
    return tuple(FrameTiming.from_samples(calls[k], per_pass=len(frames), cold=opening[k], cpu=cpu[k])
                 for k in (0, 1))


def machine_description() -> dict:
    """The machine the times were measured on.

    Returns
    -------
    info : dict
        ``platform``, ``python``, ``cpu`` (model name from ``/proc/cpuinfo``
        where there is one), ``logical_cores``, ``usable_cores`` (this
        process's affinity), ``load_1min`` (other work running meanwhile),
        ``opencv_threads`` and the numpy and OpenCV versions.
    """
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    try:
        load = round(os.getloadavg()[0], 2)
    except OSError:
        load = float("nan")
    return dict(platform=platform.platform(), python=platform.python_version(), cpu=cpu,
                logical_cores=os.cpu_count(), usable_cores=usable, load_1min=load,
                opencv_threads=cv2.getNumThreads(), numpy=np.__version__, opencv=cv2.__version__)


# ---------------------------------------------------------------------- operation counts
#: Operations per element of each stage (see :func:`flop_per_frame`, Notes).
OPS = dict(
    # segment_lab, per pixel: scale to [0, 1] (3), sRGB linearisation by cubic spline (3 x 7),
    # RGB -> XYZ matrix (9 mul + 6 add), f(t) cube root by spline (3 x 7), L, a, b (6),
    # ellipse test (2 sub, 2 scale, 2 square, 1 add, 1 compare)
    segment_px=3 + 21 + 15 + 21 + 6 + 8,
    undistort_px=2,        # nearest-neighbour remap with precomputed maps: round x and y
    colsum_px=1,           # vertical histogram: one add per pixel
    fold_col=7,            # phase of a column (sub, div, mod, mul, floor) + bin sum and count
    fold_bin=3,            # mean of a bin (div), its max and min (2 compares)
    band=12,               # per band: circular mean terms (sin, cos, 2 adds) and Eq. (1) (4) + 4
    warp_px=28,            # bird's-eye pixel: homography (8 mul, 6 add, 2 div), bilinear (4 w, 4 mul, 3 add), 1
    scale_px=1,            # 0/1 -> 0/255 before the warp, per input pixel
    birdseye_px=2,         # per bird's-eye pixel: to [0, 1] and the column sum
    column=1,              # division by the column's valid count
    xnor_px_template=2,    # XNOR of one pixel with one template and its accumulation
    template=2,            # max and min over the scores
    parabola=13,           # argmax refinement (8) and Eq. (2) (5)
)


def flop_per_frame(variant, camera: Camera, crop: Crop, *, guidance=None) -> dict:
    """Operations per frame of a variant of the tables, by the convention of :data:`OPS`.

    Parameters
    ----------
    variant : (str, str)
        A row of the tables, e.g. ``("Pattern", "20 Lines")``.
    camera, crop : Camera, Crop
    guidance : Guidance, optional
        An already-built object for this variant (saves building the templates again).

    Returns
    -------
    counts : dict
        ``segmentation``, ``measurement`` and ``total`` operations per frame,
        and ``segmented_px`` (pixels the method must segment).

    Notes
    -----
    Every arithmetic or logical operation on one value counts one (add,
    multiply, divide, compare, min/max, AND/OR/XOR/XNOR), floating-point or
    not, as the paper's "FLOP per frame" counts the work of each method; moves
    (copies, gathers, table look-ups) count zero. The count is of the
    straightforward algorithm, not of the fast path's tricks (a table look-up
    instead of the colour conversion, 64 pixels per XOR word), so that it is
    hardware independent and comparable with Table 9. Per stage:

    - segmentation: :data:`OPS` ``segment_px`` per pixel the method needs: the
      whole frame for the histograms and All Lines; for the N-lines variants
      the rows that the median and dilation around the N lines read;
    - multiple bands: column sums, folding each band's histogram over its
      period, and per-band phase and confidence; ``No Dist.`` adds the
      undistortion of the mask;
    - single histogram: the perspective warp per bird's-eye pixel (the view
      has a fixed ground size, so it does not grow with the image), column sums
      and the fold;
    - pattern: binary median as a separable window count (``2k - 1`` per
      output pixel) at the rows the dilation reads, the ``d x d`` dilation
      (``d*d - 1`` ORs), then 2 operations per analysed pixel per template,
      and the best-template search and Eq. (2).

    The paper does not say how it counted; its values per pixel suggest that
    its FLOP leave the segmentation out, so compare its numbers with
    ``measurement`` as well as with ``total``.
    """
    check_choice(variant, "variant", list(VARIANT_GUIDANCE))
    kwargs = VARIANT_GUIDANCE[variant]
    if guidance is None:
        guidance = Guidance(camera, crop, target_ab=(0.0, 0.0), engine="reference", **kwargs)
    algo = guidance.algorithm
    h, w = camera.size
    frame_px = h * w
    if kwargs["method"] == "pattern":
        n_t = algo.offsets_m.size
        n_rows = algo.rows.size
        med, dil = algo.median, algo.dilate
        dk = dil if dil > 1 else 1
        if algo.lines is None:
            seg_px = med_px = frame_px                     # filters, if any, on the whole mask
        else:
            p = (med // 2 + dil // 2) if (med or dil > 1) else 0
            window = np.clip(algo.rows[:, None] + np.arange(-p, p + 1)[None, :], 0, h - 1)
            seg_px = np.unique(window).size * w
            med_px = n_rows * dk * w                       # the medians the dilation reads
        median_ops = (2 * med - 1) * med_px if med else 0
        dilate_ops = (dk * dk - 1) * n_rows * w
        match = OPS["xnor_px_template"] * n_rows * w * n_t + OPS["template"] * n_t + OPS["parabola"]
        measurement = median_ops + dilate_ops + match
    elif kwargs["method"] == "multiband":
        seg_px = frame_px
        n_bins = np.maximum(np.round(algo.period_px), 2).sum()
        measurement = (OPS["colsum_px"] * frame_px + OPS["fold_col"] * w * algo.bands
                       + OPS["fold_bin"] * int(n_bins) + OPS["band"] * algo.bands)
        if algo.undistort:
            measurement += OPS["undistort_px"] * frame_px
    else:
        seg_px = frame_px
        out_w, out_h = algo.out_size
        bird_px = out_w * out_h
        n_bins = max(int(round(algo.period_px)), 2)
        measurement = (OPS["scale_px"] * frame_px + (OPS["warp_px"] + OPS["birdseye_px"]) * bird_px
                       + (OPS["column"] + OPS["fold_col"]) * out_w + OPS["fold_bin"] * n_bins + OPS["band"])
        if algo.undistort:
            measurement += OPS["undistort_px"] * frame_px
    segmentation = OPS["segment_px"] * seg_px
    return dict(segmentation=int(segmentation), measurement=int(measurement),
                total=int(segmentation + measurement), segmented_px=int(seg_px))


# ---------------------------------------------------------------------- tables
def timing_frames(camera: Camera, crop: Crop, *, n_frames: int = 8, weed_cover: float = 0.2,
                  missing: float = 0.05, seed: int = 0):
    """Twin frames to time on, and the crop tint of their field (wide threshold of section 2.5).

    Returns
    -------
    frames : list of (H, W, 3) uint8 ndarray
    target_ab : (float, float)
    """
    twin = FieldTwin(camera, crop, weed_cover=weed_cover, missing=missing, seed=seed)
    offsets = np.linspace(-0.3, 0.3, n_frames) * crop.row_spacing_m
    frames = [twin.render(float(off), index=i).rgb for i, off in enumerate(offsets)]
    return frames, twin.crop_tint()


class TimedPair(NamedTuple):
    """One variant timed on the fast path and the reference in the same run (:func:`timed_pair`)."""

    fast: Guidance
    exact: bool
    t_fast: FrameTiming
    t_ref: FrameTiming
    n_tints: int


def exact_on(fast: Guidance, frames) -> tuple:
    """Whether ``fast`` gives, frame by frame, the reference's measurement with the tint it used.

    ``fast`` is :meth:`~rowlib.guidance.Guidance.reset` first and after. With a
    fixed tint the reference is ``fast.reference``; with the automatic tint it
    is ``Guidance(..., target_ab=fast.tint_ab, engine="reference")`` for the
    tint of each frame (one object per tint).

    Returns
    -------
    exact : bool
    tints : list of (float, float) or None
        The tint of each frame.
    """
    ref = fast.reference
    references, tints, exact = {}, [], True
    fast.reset()
    for rgb in frames:
        m = fast.measure(rgb)
        tint = fast.tint_ab
        tints.append(tint)
        if fast.target_ab is not None:
            want = ref.measure(rgb)
        elif tint is None:
            want = NO_PATTERN
        else:
            if tint not in references:
                references[tint] = Guidance(fast.camera, fast.crop, method=fast.method, target_ab=tint,
                                            radius_ab=fast.radius_ab, engine="reference", **fast.options)
            want = references[tint].measure(rgb)
        exact = exact and m == want
    fast.reset()
    return exact, tints


def timed_pair(variant, camera: Camera, crop: Crop, frames, *, target_ab, warmup: int, repeats: int,
               radius_ab=WIDE_RADIUS_AB, engine: str = "auto") -> TimedPair:
    """Time one variant's default path against the reference, and check it is exact.

    Parameters
    ----------
    variant : (str, str)
        A row of the tables (:data:`VARIANT_GUIDANCE`).
    camera, crop, frames
        The frames are cycled (:func:`compare_per_frame`).
    target_ab : (float, float) or None
        The tint; None is the automatic tint (the reference then takes
        :func:`~rowlib.segmentation.target_tint` of every frame, the fast path
        follows it, see :class:`~rowlib.guidance.Guidance`).
    warmup, repeats : int
    radius_ab : (float, float)
    engine : str
        The fast path's engine (not ``"reference"``).

    Returns
    -------
    TimedPair
        ``exact`` is :func:`exact_on` over the frames; ``n_tints`` the
        distinct tints the fast path used in the timed run (with the automatic
        tint, the mean time ``t_fast.mean_s`` includes the table builds when
        the tint moves).
    """
    if engine == "reference":
        raise ValueError("engine must be a fast engine ('auto', 'numba' or 'numpy'), got engine='reference'")
    fast = Guidance(camera, crop, target_ab=target_ab, radius_ab=radius_ab, engine=engine,
                    **VARIANT_GUIDANCE[variant])
    exact, _ = exact_on(fast, frames)
    tints = set()

    def measure(rgb):
        m = fast.measure(rgb)
        tints.add(fast.tint_ab)
        return m

    t_fast, t_ref = compare_per_frame(measure, fast.reference.measure, frames, warmup=warmup, repeats=repeats)
    return TimedPair(fast, exact, t_fast, t_ref, len(tints))


def _tint_arg(tint, crop_tint):
    check_choice(tint, "tint", TINTS)
    return crop_tint if tint == "fixed" else None


def timing_table(sizes=((240, 320), (480, 640), (600, 800)), *, crop: Crop | None = None,
                 variants=None, n_frames: int = 8, warmup: int = 5, repeats: int = 5, seed: int = 0,
                 radius_ab=WIDE_RADIUS_AB, tint: str = "fixed", progress: bool = False) -> pd.DataFrame:
    """Time and operations per frame of every variant at every size (Table 9).

    Both implementations are timed in the same run, alternating pass by pass
    (:func:`timed_pair`): ``Guidance(..., engine="reference")``, the
    straightforward implementation (``reference``), and
    :class:`~rowlib.guidance.Guidance` on its default, fast path (``fast``).
    Times include the segmentation (RGB frame in, Measurement out).

    Parameters
    ----------
    sizes : sequence of (int, int)
        Image sizes (H, W); the camera is ``Camera.paper().resized(size)``.
    crop : Crop, optional
        Maize by default.
    variants : sequence of (str, str), optional
        Rows of the tables; all seven by default.
    n_frames, warmup, repeats : int
        Distinct twin frames per size, untimed calls, passes over the frames.
    radius_ab : (float, float)
        Radii of the Lab ellipse.
    tint : {"fixed", "auto"}
        The twin's crop tint for both, or the automatic tint (the reference
        takes every frame's tint anew, the fast path follows it).

    Returns
    -------
    table : DataFrame
        One row per (size, variant, implementation): ``size``, ``algorithm``,
        ``variant``, ``implementation``, ``tint``, ``median_ms``, ``q25_ms``,
        ``q75_ms``, ``q05_ms``, ``q95_ms``, ``mean_ms``, ``n``, ``exact``
        (:func:`exact_on`: the fast path's measurement is the reference's on
        every frame, with the tint it used), ``flop``, ``flop_segmentation``,
        ``flop_measurement``.
    """
    crop = Crop.maize() if crop is None else crop
    variants = list(VARIANT_GUIDANCE) if variants is None else [tuple(v) for v in variants]
    check_choice(tint, "tint", TINTS)
    rows = []
    for size in sizes:
        camera = Camera.paper().resized(size)
        frames, crop_tint = timing_frames(camera, crop, n_frames=n_frames, seed=seed)
        label = f"{camera.height}x{camera.width}"
        for variant in variants:
            pair = timed_pair(variant, camera, crop, frames, target_ab=_tint_arg(tint, crop_tint), warmup=warmup,
                              repeats=repeats, radius_ab=radius_ab)
            flop = flop_per_frame(variant, camera, crop, guidance=pair.fast)
            for impl, t in (("reference", pair.t_ref), ("fast", pair.t_fast)):
                rows.append(dict(size=label, algorithm=variant[0], variant=variant[1], implementation=impl,
                                 tint=tint, median_ms=t.median_s * 1e3, q25_ms=t.q25_s * 1e3,
                                 q75_ms=t.q75_s * 1e3, q05_ms=t.q05_s * 1e3, q95_ms=t.q95_s * 1e3,
                                 mean_ms=t.mean_s * 1e3, n=t.n, exact=pair.exact, flop=flop["total"],
                                 flop_segmentation=flop["segmentation"], flop_measurement=flop["measurement"]))
            if progress:
                print(f"{label} {variant[0]:8s} {variant[1]:10s} reference {pair.t_ref.median_s * 1e3:8.3f} ms"
                      f"  fast {pair.t_fast.median_s * 1e3:8.3f} ms  exact={pair.exact}", flush=True)
    return pd.DataFrame(rows)


def bench_table(*, size=(240, 320), crop: Crop | None = None, variants=BENCH_VARIANTS, tints=TINTS,
                n_frames: int = 16, warmup: int = 10, repeats: int = 10, seed: int = 0, radius_ab=WIDE_RADIUS_AB,
                engine: str = "auto") -> pd.DataFrame:
    """The ``make bench`` table: microseconds per frame of the whole pipeline, fast path and reference.

    Parameters
    ----------
    size : (int, int)
        Image size (H, W) of ``Camera.paper().resized(size)``.
    crop : Crop, optional
        Maize by default.
    variants : sequence of (str, str)
        Rows of the tables (:data:`VARIANT_GUIDANCE`).
    tints : sequence of {"fixed", "auto"}
        The twin's crop tint, and/or the automatic tint (``target_ab=None``,
        the default of :class:`~rowlib.guidance.Guidance`).
    n_frames, warmup, repeats, seed : int
        Twin frames, untimed calls, passes over the frames, seed of the frames.
    radius_ab : (float, float)
    engine : {"auto", "numba", "numpy"}
        The fast path's engine.

    Returns
    -------
    table : DataFrame
        One row per (tint, variant): ``tint``, ``algorithm``, ``variant``,
        ``engine``, ``fast_us`` and ``reference_us`` (the median over passes
        of the mean time per frame in a pass, :class:`FrameTiming`
        ``pass_median_s``: every frame's work at its share, the automatic
        tint's estimate every few frames too), ``fast_q25_us`` and
        ``fast_q75_us`` (quartiles of single calls), ``fast_mean_us`` (with the
        automatic tint it includes the table builds when the tint moves),
        ``fast_cold_us`` (the median of the calls that open a pass, right
        after the reference's pass, timed apart: :func:`compare_per_frame`),
        ``fast_cpu_us`` (the processor time per frame, :class:`FrameTiming`
        ``pass_cpu_s``: it leaves out the waits for a core on a busy machine),
        ``speedup`` (reference / fast, measured in the same run, alternating passes),
        ``tints`` (distinct tints the fast path used while timed), ``exact``
        (:func:`exact_on`) and ``n``.
    """
    crop = Crop.maize() if crop is None else crop
    camera = Camera.paper().resized(size)
    frames, crop_tint = timing_frames(camera, crop, n_frames=n_frames, seed=seed)
    rows = []
    for tint in tints:
        target_ab = _tint_arg(tint, crop_tint)
        for variant in variants:
            pair = timed_pair(tuple(variant), camera, crop, frames, target_ab=target_ab, warmup=warmup,
                              repeats=repeats, radius_ab=radius_ab, engine=engine)
            t_fast, t_ref = pair.t_fast, pair.t_ref
            rows.append(dict(tint=tint, algorithm=variant[0], variant=variant[1], engine=pair.fast.engine,
                             fast_us=t_fast.pass_median_s * 1e6,
                             fast_q25_us=t_fast.q25_s * 1e6, fast_q75_us=t_fast.q75_s * 1e6,
                             fast_mean_us=t_fast.mean_s * 1e6, fast_cold_us=t_fast.cold_s * 1e6,
                             fast_cpu_us=t_fast.pass_cpu_s * 1e6, reference_us=t_ref.pass_median_s * 1e6,
                             speedup=t_ref.pass_median_s / t_fast.pass_median_s,
                             tints=pair.n_tints, exact=pair.exact, n=t_fast.n))
    return pd.DataFrame(rows)


def exactness_table(*, size=(240, 320), crop: Crop | None = None, variants=BENCH_VARIANTS, tints=TINTS,
                    engines=None, n_frames: int = 16, seed: int = 0, radius_ab=WIDE_RADIUS_AB) -> pd.DataFrame:
    """Whether every fast engine gives the reference's measurement on every twin frame (:func:`exact_on`).

    Parameters
    ----------
    engines : sequence of str, optional
        The fast engines to check; by default every one installed here
        (numba where it is, numpy always).
    size, crop, variants, tints, n_frames, seed, radius_ab
        As :func:`bench_table` (the same frames).

    Returns
    -------
    table : DataFrame
        One row per (tint, variant, engine): ``tint``, ``algorithm``,
        ``variant``, ``engine``, ``exact``, ``frames`` and ``tints`` (distinct
        tints the engine used).
    """
    from .._kernels import HAVE_NUMBA

    crop = Crop.maize() if crop is None else crop
    if engines is None:
        engines = (("numba",) if HAVE_NUMBA else ()) + ("numpy",)
    camera = Camera.paper().resized(size)
    frames, crop_tint = timing_frames(camera, crop, n_frames=n_frames, seed=seed)
    rows = []
    for tint in tints:
        for variant in variants:
            for engine in engines:
                fast = Guidance(camera, crop, target_ab=_tint_arg(tint, crop_tint), radius_ab=radius_ab,
                                engine=engine, **VARIANT_GUIDANCE[tuple(variant)])
                exact, used = exact_on(fast, frames)
                rows.append(dict(tint=tint, algorithm=variant[0], variant=variant[1], engine=fast.engine,
                                 exact=exact, frames=len(frames), tints=len(set(used))))
    return pd.DataFrame(rows)


def table9_comparison(table: pd.DataFrame) -> pd.DataFrame:
    """Our times and operation counts beside the paper's Table 9, in its layout.

    Parameters
    ----------
    table : DataFrame
        A :func:`timing_table` result.

    Returns
    -------
    wide : DataFrame
        Index (algorithm, variant) in the paper's order; columns a MultiIndex
        (size, quantity), quantities ``reference_ms`` (median), ``reference_q25_ms``,
        ``reference_q75_ms``, ``fast_ms``, ``paper_ms``, ``flop``,
        ``flop_measurement`` and ``paper_flop``. Sizes the paper does not
        have get NaN in its columns.
    """
    from .paper import paper_table

    paper = paper_table(9)
    index = pd.MultiIndex.from_tuples(ALGORITHM_ORDER, names=["algorithm", "variant"])
    parts = {}
    for size, sub in table.groupby("size", sort=False):
        ref = sub[sub.implementation == "reference"].set_index(["algorithm", "variant"]).reindex(index)
        fast = sub[sub.implementation == "fast"].set_index(["algorithm", "variant"]).reindex(index)
        has_paper = size in paper.columns.get_level_values(0)
        parts[size] = pd.DataFrame({
            "reference_ms": ref.median_ms, "reference_q25_ms": ref.q25_ms, "reference_q75_ms": ref.q75_ms,
            "fast_ms": fast.median_ms,
            "paper_ms": paper[(size, "time_ms")] if has_paper else np.nan,
            "flop": ref.flop, "flop_measurement": ref.flop_measurement,
            "paper_flop": paper[(size, "flop")] if has_paper else np.nan,
        }, index=index)
    wide = pd.concat(parts, axis=1, names=["size", "quantity"])
    return wide
