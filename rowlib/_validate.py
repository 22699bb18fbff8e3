"""Shared input checks: every public function validates before it works.

Messages name the parameter and show the offending value, so a user who passes
a BGR float image or a NaN tilt learns what to change without reading the code.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "ArgumentTypeError",
    "check_view",
    "plants_leave_soil",
    "check_rgb",
    "check_mask",
    "check_finite",
    "check_positive",
    "check_fraction",
    "check_int",
    "check_bool",
    "check_choice",
    "check_size",
]


class ArgumentTypeError(TypeError, ValueError):
    """A parameter of the wrong type: a TypeError, and a ValueError too, so that a caller who catches
    ValueError for bad input (as the command line does) catches every bad value (numpy's ``AxisError``
    is an IndexError and a ValueError for the same reason)."""


def check_rgb(rgb, name: str = "rgb") -> np.ndarray:
    """Return ``rgb`` as an ``(H, W, 3)`` uint8 array or raise.

    Raises
    ------
    TypeError
        If ``rgb`` is not a numpy array or is not uint8.
    ValueError
        If it is not ``(H, W, 3)`` or is empty.
    """
    if not isinstance(rgb, np.ndarray):
        raise TypeError(f"{name} must be a numpy ndarray, got {type(rgb).__name__}")
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(
            f"{name} must have shape (H, W, 3) (RGB channels last), got shape {rgb.shape}"
        )
    if rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError(f"{name} must not be empty, got shape {rgb.shape}")
    if rgb.dtype != np.uint8:
        raise TypeError(f"{name} must be uint8 (0-255 RGB), got dtype {rgb.dtype}")
    return rgb


def check_mask(mask, shape: tuple[int, int] | None = None, name: str = "mask") -> np.ndarray:
    """Return ``mask`` as an ``(H, W)`` bool array or raise.

    ``shape`` is the ``(H, W)`` the caller expects (for instance the camera's).
    """
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"{name} must be a numpy ndarray, got {type(mask).__name__}")
    if mask.dtype != np.bool_:
        raise ValueError(f"{name} must be a bool array, got dtype {mask.dtype}")
    if mask.ndim != 2:
        raise ValueError(f"{name} must have shape (H, W), got shape {mask.shape}")
    if shape is not None and tuple(mask.shape) != tuple(shape):
        raise ValueError(
            f"{name} must have the camera's shape {tuple(shape)}, got shape {mask.shape}"
        )
    return mask


def check_finite(value, name: str) -> float:
    """Return ``value`` as a float, raising if it is not a finite real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentTypeError(f"{name} must be a real number, got {name}={value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {name}={value!r}")
    return value


def check_positive(value, name: str) -> float:
    """Return ``value`` as a float, raising unless it is finite and > 0."""
    value = check_finite(value, name)
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {name}={value!r}")
    return value


def check_non_negative(value, name: str) -> float:
    """Return ``value`` as a float, raising unless it is finite and >= 0."""
    value = check_finite(value, name)
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {name}={value!r}")
    return value


def check_below(value, name: str, low: float, high: float) -> float:
    """Return ``value`` as a float, raising unless it lies in [``low``, ``high``)."""
    value = check_finite(value, name)
    if not low <= value < high:
        raise ValueError(f"{name} must be in [{low:g}, {high:g}), got {name}={value!r}")
    return value


def check_fraction(value, name: str) -> float:
    """Return ``value`` as a float, raising unless it lies in [0, 1]."""
    value = check_finite(value, name)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {name}={value!r}")
    return value


def check_int(value, name: str, low: int, why: str = "") -> int:
    """Return ``value`` as an int, raising unless it is an integer (not a bool) >= ``low``;
    ``why`` says in the message why the bound is what it is."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        because = f" ({why})" if why else ""
        raise ValueError(f"{name} must be an int >= {low}{because}, got {name}={value!r}")
    return int(value)


def check_bool(value, name: str) -> bool:
    """Return ``value`` as a bool, raising unless it is True or False (a string "False" is not)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentTypeError(f"{name} must be True or False, got {name}={value!r}")
    return bool(value)


def check_choice(value, name: str, choices):
    """Return ``value``, raising unless it is one of ``choices`` (shown as given in the message)."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {name}={value!r}")
    return value


def check_size(size, name: str = "size") -> tuple[int, int]:
    """Return ``size`` as an ``(H, W)`` tuple of positive ints or raise."""
    try:
        h, w = size
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (H, W), got {name}={size!r}") from None
    out = []
    for part, label in ((h, "H"), (w, "W")):
        if isinstance(part, bool) or not isinstance(part, numbers.Integral):
            if isinstance(part, numbers.Real) and float(part).is_integer():
                part = int(part)
            else:
                raise ValueError(f"{name} {label} must be an integer, got {name}={size!r}")
        if part <= 0:
            raise ValueError(f"{name} {label} must be > 0, got {name}={size!r}")
        out.append(int(part))
    return out[0], out[1]


#: Fewest sowing lines the frame must show across its widest ground line (:func:`check_view`).
MIN_ROWS_IN_VIEW = 2
#: Smallest image period of the rows, pixels, at the nearest ground the frame sees (:func:`check_view`):
#: the sampling limit (Nyquist), one pixel of plant and one of soil; below it no binary template and no
#: histogram bin can tell one row from the next.
MIN_ROW_PERIOD_PX = 2.0


def plants_leave_soil(camera, row_spacing_m: float, z_m, half_width_m) -> bool:
    """Whether the camera sees soil between a plant row under its centre and the next row.

    The plant volume around a sowing line is given by its half-width ``half_width_m`` at the heights
    ``z_m`` (metres; the pattern method's profile). A ray that reaches the ground at ``X`` crosses height
    ``z`` at ``X (1 - z / H)`` (camera height ``H``), so a row at ``X = 0`` covers the ground out to
    ``max half(z) / (1 - z / H)`` and the next row, at ``X = s``, from ``min (s - half(z)) / (1 - z / H)``.
    Rows farther out merge before these, so with no soil between these two there is an offset at
    which the frame holds no soil between any two rows.
    """
    z = np.asarray(z_m, dtype=float)
    half = np.asarray(half_width_m, dtype=float)
    scale = 1.0 - z / camera.height_m
    if not (scale > 0).all():
        return False
    return bool(np.max(half / scale) < np.min((row_spacing_m - half) / scale))


def check_view(camera, crop, *, plant_height_m=None, plant_width_m=None, half_width=None) -> None:
    """Raise unless the camera can see the crop's rows: where camera and crop meet (the methods' constructors).

    Parameters
    ----------
    camera : Camera
    crop : Crop
    plant_height_m, plant_width_m : float, optional
        The plant volume of a pattern method's templates (:func:`plants_leave_soil`); the histogram
        methods pass none.
    half_width : callable, optional
        ``half_width(z_m, plant_height_m, plant_width_m)``: the volume's half-width at heights ``z_m``
        (the pattern method's profile); a box when omitted. Flat plants (height 0) are a ground band.

    Raises
    ------
    ValueError
        Naming the parameter and its value: the frame shows fewer than :data:`MIN_ROWS_IN_VIEW`
        rows (``row_spacing_m`` too large for the field of view), a row period below
        :data:`MIN_ROW_PERIOD_PX` pixels even at the nearest ground (``row_spacing_m`` too small
        for the image size), or plants whose volume leaves no soil between rows.
    """
    s = crop.row_spacing_m
    h, w = camera.size
    # the centre column, bottom row first: the nearest ground line, then farther ones up to the horizon
    _, Y = camera.image_to_ground(np.full(h, (w - 1) / 2), np.arange(h - 1, -1, -1, dtype=float))
    seen = np.isfinite(Y) & (Y > 0)
    if not seen[0]:
        raise ValueError(f"the camera does not see the ground at the bottom of its image: {camera!r}")
    widest_m = math.inf                                     # the horizon is in the frame
    if seen.all():
        X, _ = camera.image_to_ground(np.array([0.0, w - 1.0]), np.zeros(2))
        if np.isfinite(X).all():                            # else the top corners look above the horizon
            widest_m = float(X[1] - X[0])
    if not widest_m >= MIN_ROWS_IN_VIEW * s:
        raise ValueError(
            f"row_spacing_m={s!r} is too large for this camera: its widest ground line is {widest_m:.3g} m "
            f"across, {widest_m / s:.2g} row spacings; the frame must show at least {MIN_ROWS_IN_VIEW} rows")
    period_px = float(np.asarray(camera.period_px(h - 1.0, s, distorted=True)))
    if not period_px >= MIN_ROW_PERIOD_PX:
        raise ValueError(
            f"row_spacing_m={s!r} is too small for this camera: one row spacing spans {period_px:.3g} pixels "
            f"even at the bottom of the image (about {w / max(period_px, 1e-9):.0f} rows across it), fewer "
            f"than the {MIN_ROW_PERIOD_PX:g} a row and its inter-row need to be told apart")
    if plant_width_m is None:
        return
    if plant_height_m == 0:
        z, half = np.zeros(1), np.full(1, plant_width_m / 2)
    else:
        z = np.linspace(0.0, plant_height_m, 65)
        half = (np.full_like(z, plant_width_m / 2) if half_width is None
                else np.asarray(half_width(z, plant_height_m, plant_width_m), dtype=float))
    if not plants_leave_soil(camera, s, z, half):
        raise ValueError(
            f"plant_width_m={plant_width_m!r} and plant_height_m={plant_height_m!r} are too large for "
            f"row_spacing_m={s!r} seen from height_m={camera.height_m:g}: the camera sees no soil between "
            f"a row below it and the next")
