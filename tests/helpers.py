"""Small builders of test inputs shared by several test modules."""

import numpy as np


def ground_rows(cam, row_spacing_m, offset_m, *, distorted, half_width_m=0.05):
    """Pixels whose ground X is within half_width_m of a sowing line offset + (k + 1/2) s."""
    h, w = cam.size
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    X, _ = cam.image_to_ground(uu, vv, distorted=distorted)
    d = np.abs(((X - offset_m) / row_spacing_m) % 1.0 - 0.5) * row_spacing_m
    return np.isfinite(X) & (d <= half_width_m)
