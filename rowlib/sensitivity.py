"""Where each method measures: sensitivity of the estimates to the rows' yaw (beyond the paper).

The twin yaws every frame's rows by up to ``vp_noise_deg`` (the paper's "noise
of the vanishing point", section 2.4) about the ground point at the image
centre, where the offset is defined. A method that in effect reads the rows at
a ground distance ``Y_eff`` then adds ``tan(yaw) * (Y_eff - Y_pivot)`` to the
offset, a term that is a large part of the precision of Tables 1-4.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .experiments import VARIANTS, Sweep, _setup
from .segmentation import segment_lab

__all__ = ["yaw_sensitivity"]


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
    tan_yaw, estimates = [], {v: [] for v, _ in algorithms}
    for index in range(n_frames):
        frame = twin.render(0.0, index=index)
        tan_yaw.append(np.tan(np.radians(frame.params["yaw_deg"])))
        mask = segment_lab(frame.rgb, target_ab=tint, radius_ab=sweep.radius_ab)
        for variant, algorithm in algorithms:
            estimates[variant].append(algorithm.measure(mask).offset_m)
    t = np.asarray(tan_yaw)
    rows = []
    for variant, est in estimates.items():
        e = np.asarray(est)
        slope, icpt = np.polyfit(t, e, 1)
        rows.append(dict(algorithm=variant.algorithm, variant=variant.variant, slope_m=float(slope),
                         sd_mm=float(1e3 * e.std()), sd_without_yaw_mm=float(1e3 * (e - slope * t - icpt).std())))
    return pd.DataFrame(rows).set_index(["algorithm", "variant"])
