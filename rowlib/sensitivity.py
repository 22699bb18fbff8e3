"""Where each method measures: sensitivity of the estimates to the rows' yaw (beyond the paper).

The twin yaws every frame's rows by up to ``vp_noise_deg`` (the paper's "noise
of the vanishing point", section 2.4) about the ground point at the image
centre, where the offset is defined. A method that in effect reads the rows at
a ground distance ``Y_eff`` then adds ``tan(yaw) * (Y_eff - Y_pivot)`` to the
offset, a term that is a large part of the precision of Tables 1-4.

:func:`yaw_pivot_whatif` asks the converse question: how would the reproduction
check (:mod:`rowlib.check`) come out if the paper's rows had yawed about
another point? ``python -m rowlib.sensitivity`` (``make whatif``) writes its
table to ``results/tables/beyond_yaw_pivot.csv``. It is a what-if, never the
reproduction: the pivot stays the twin's documented default everywhere else.

:func:`plant_noise_scatter` looks at the scatter that remains without any yaw:
every method follows the frame-to-frame wander of the crop's own lateral
position, which the plants' dither, rotation and asymmetric shapes
(:class:`~rowlib.twin.FieldTwin` ``plant_dither_m``, ``plant_rotation_deg``,
``mirrored_plants``) make; it measures each method with them switched off in
turn (``results/tables/beyond_plant_noise.csv``, also
written by ``make whatif``).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import pandas as pd

from .camera import Camera
from .experiments import VARIANTS, Sweep, _setup
from .results import TABLES_DIR, save_table
from .segmentation import segment_lab

__all__ = ["yaw_sensitivity", "yaw_pivot_whatif", "whatif_pivots", "plant_noise_scatter", "PLANT_NOISE_SETTINGS"]

#: The twins of :func:`plant_noise_scatter`: label -> FieldTwin parameters changed.
PLANT_NOISE_SETTINGS = {
    "as drawn": {},
    "no dither": dict(plant_dither_m=0.0),
    "no rotation": dict(plant_rotation_deg=0.0),
    "neither": dict(plant_dither_m=0.0, plant_rotation_deg=0.0),
    "mirrored sprites": dict(mirrored_plants=True),
    "none of the three": dict(plant_dither_m=0.0, plant_rotation_deg=0.0, mirrored_plants=True),
}


def _measure_frames(twin, tint, radius_ab, algorithms, offset_m, n_frames):
    """Each algorithm's estimates on frames ``0 .. n_frames - 1`` of ``twin`` at ``offset_m``,
    segmented as the sweeps segment them; returns (frame parameters, {variant: estimates array})."""
    params, estimates = [], {v: [] for v, _ in algorithms}
    for index in range(n_frames):
        frame = twin.render(offset_m, index=index)
        params.append(frame.params)
        mask = segment_lab(frame.rgb, target_ab=tint, radius_ab=radius_ab)
        for variant, algorithm in algorithms:
            estimates[variant].append(algorithm.measure(mask).offset_m)
    return params, {v: np.asarray(e) for v, e in estimates.items()}


def yaw_sensitivity(crop: str, condition: str = "weed_5", *, n_frames: int = 40, seed: int = 0,
                    variants=VARIANTS) -> pd.DataFrame:
    """How each method's estimate follows the rows' yaw (an analysis beyond the paper).

    The twin yaws every frame's rows by up to ``vp_noise_deg`` about the ground
    point at the image centre, where the offset is defined. A method that in
    effect measures the rows at a ground distance ``Y_eff`` then reads
    ``tan(yaw) * (Y_eff - Y_pivot)`` on top of the offset. On ``n_frames``
    frames at offset 0 (the frames of the sweeps) this fits ``estimate =
    slope * tan(yaw) + c`` per variant.

    Returns
    -------
    table : DataFrame
        Index (algorithm, variant): ``slope_m`` (``Y_eff - Y_pivot``),
        ``sd_mm`` (scatter of the estimates) and ``sd_without_yaw_mm`` (of
        the residuals of the fit: the scatter the yaw does not explain).
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 3:
        raise ValueError(f"n_frames must be an int >= 3 (a line fit needs a spread), got n_frames={n_frames!r}")
    sweep = Sweep(crop, condition, (0.0,), per_offset=int(n_frames), seed=seed, variants=tuple(variants))
    twin, tint, algorithms = _setup(sweep)
    params, estimates = _measure_frames(twin, tint, sweep.radius_ab, algorithms, 0.0, n_frames)
    t = np.tan(np.radians([p["yaw_deg"] for p in params]))
    rows = []
    for variant, e in estimates.items():
        slope, icpt = np.polyfit(t, e, 1)
        rows.append(dict(algorithm=variant.algorithm, variant=variant.variant, slope_m=float(slope),
                         sd_mm=float(1e3 * e.std()), sd_without_yaw_mm=float(1e3 * (e - slope * t - icpt).std())))
    return pd.DataFrame(rows).set_index(["algorithm", "variant"])


def plant_noise_scatter(crop: str, condition: str = "weed_5", *, offset_m: float = 0.0, n_frames: int = 40,
                        seed: int = 0, variants=VARIANTS, settings: dict | None = None) -> pd.DataFrame:
    """Scatter of every method without the rows' yaw, with the plants' own noise switched off in turn.

    The frames are those of the sweeps (same seed and indices) with
    ``vp_noise_deg = 0``; the algorithms, their templates and the target tint
    stay those of the twin as drawn (what a user would have), and only the
    twin that renders the frames changes, as ``settings`` says
    (:data:`PLANT_NOISE_SETTINGS` by default).

    Returns
    -------
    table : DataFrame
        Index (setting, algorithm, variant): ``sd_mm`` (scatter of the
        estimates over the frames) and ``bias_mm`` (their mean minus the true
        offset).
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 2:
        raise ValueError(f"n_frames must be an int >= 2 (a scatter needs two frames), got n_frames={n_frames!r}")
    settings = PLANT_NOISE_SETTINGS if settings is None else dict(settings)
    if not settings:
        raise ValueError("settings must name at least one twin")
    sweep = Sweep(crop, condition, (float(offset_m),), per_offset=int(n_frames), seed=seed,
                  variants=tuple(variants), vp_noise_deg=0.0)
    twin, tint, algorithms = _setup(sweep)
    rows = []
    for label, changes in settings.items():
        render_twin = twin._with(**changes) if changes else twin
        _, estimates = _measure_frames(render_twin, tint, sweep.radius_ab, algorithms, offset_m, n_frames)
        for variant, e in estimates.items():
            rows.append(dict(setting=label, algorithm=variant.algorithm, variant=variant.variant,
                             sd_mm=float(1e3 * e.std()), bias_mm=float(1e3 * (e.mean() - offset_m))))
    return pd.DataFrame(rows).set_index(["setting", "algorithm", "variant"])


def whatif_pivots(camera: Camera | None = None) -> dict:
    """Candidate yaw pivots, label -> ground distance Y in metres (None: the twin's default).

    The camera's foot (a yaw of the camera about its own vertical axis), the
    nearest and farthest ground points on the image's centre column, the
    image centre (the twin's default) and 0.2 m beyond it (about where the
    pattern method reads the rows, :func:`yaw_sensitivity`).
    """
    cam = Camera.paper() if camera is None else camera
    return {"camera foot": 0.0, "image bottom": _centre_column_y(cam, cam.size[0] - 1),
            "image centre (default)": None, "0.2 m beyond the centre": _centre_column_y(cam, cam.cy) + 0.2,
            "image top": _centre_column_y(cam, 0)}


def _centre_column_y(camera: Camera, v: float) -> float:
    """Ground distance Y seen at image row ``v`` of the centre column (ideal lens)."""
    return float(camera.image_to_ground(camera.cx, v, distorted=False)[1])


def yaw_pivot_whatif(pivots: dict | None = None, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0,
                     workers=None, progress: bool = False) -> pd.DataFrame:
    """The reproduction check with the rows yawed about other points (beyond the paper).

    Runs the reduced experiment of ``make check`` once per pivot and compares
    it with the paper as :func:`rowlib.check.check_report` does.

    Parameters
    ----------
    pivots : dict, optional
        Label -> ``yaw_pivot_m`` (None: the twin's default); :func:`whatif_pivots`
        by default.

    Returns
    -------
    table : DataFrame
        One row per pivot: ``pivot``, ``yaw_pivot_m`` (the distance used),
        ``within_tolerance`` (fraction of the counted cells), ``table_N`` for
        each counted table, one boolean column per claim, and ``passed``.
    """
    from .check import check_report, reproduce_summary   # check builds on the experiments, as this module

    pivots = whatif_pivots() if pivots is None else dict(pivots)
    if not pivots:
        raise ValueError("pivots must name at least one pivot")
    camera = Camera.paper()
    centre_y = _centre_column_y(camera, camera.cy)        # the twin's default pivot
    rows = []
    for label, pivot in pivots.items():
        summary = reproduce_summary(per_offset=per_offset, step_m=step_m, seed=seed, workers=workers,
                                    progress=progress, yaw_pivot_m=pivot)
        report, verdict = check_report(summary)
        claims = report[report["table"] == "claim"]
        row = dict(pivot=label, yaw_pivot_m=centre_y if pivot is None else float(pivot),
                   within_tolerance=verdict["fraction_within_tolerance"])
        row |= {f"table_{int(t)}": frac for t, frac in sorted(verdict["per_table"].items(), key=lambda kv: int(kv[0]))}
        row |= {name: bool(ok) for name, ok in zip(claims["algorithm"], claims["ok"])}
        row["passed"] = verdict["passed"]
        rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rowlib.sensitivity",
                                     description="Analyses beyond the paper: the reduced check with the rows' yaw "
                                                 "about other points, and the scatter the plants' own noise makes.")
    parser.add_argument("--only", choices=("pivots", "plants"), default=None, help="run one analysis only")
    parser.add_argument("--per-offset", type=int, default=12, help="pivots: frames per displacement (as make check)")
    parser.add_argument("--step-m", type=float, default=0.02, help="pivots: displacement step, metres (as make check)")
    parser.add_argument("--frames", type=int, default=40, help="plants: frames per crop and offset")
    parser.add_argument("--workers", type=int, default=None, help="pivots: processes (default: all cores)")
    parser.add_argument("--out", default=str(TABLES_DIR), help="folder of the CSV tables")
    args = parser.parse_args(argv)
    show = dict(float_format=lambda v: f"{v:.2f}")
    if args.only in (None, "pivots"):
        t0 = time.perf_counter()
        table = yaw_pivot_whatif(per_offset=args.per_offset, step_m=args.step_m, workers=args.workers,
                                 progress=sys.stderr.isatty())
        out = save_table(table, "beyond_yaw_pivot", folder=args.out, index=False)
        with pd.option_context("display.width", 200, "display.max_columns", 30):
            print(table.to_string(index=False, **show))
        print(f"({time.perf_counter() - t0:.0f} s) -> {out}")
    if args.only in (None, "plants"):
        t0 = time.perf_counter()
        table = pd.concat({(crop, off): plant_noise_scatter(crop, offset_m=off, n_frames=args.frames)
                           for crop in ("maize", "soybean") for off in (0.0, 0.1)}, names=["crop", "offset_m"])
        out = save_table(table, "beyond_plant_noise", folder=args.out)
        wide = table["sd_mm"].unstack("setting")[list(PLANT_NOISE_SETTINGS)]
        with pd.option_context("display.width", 200, "display.max_columns", 30):
            print(wide.to_string(**show))
        print(f"({time.perf_counter() - t0:.0f} s) -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
