"""Shared input checks: every public function validates before it works.

Messages name the parameter and show the offending value, so a user who passes
a BGR float image or a NaN tilt learns what to change without reading the code.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "check_rgb",
    "check_mask",
    "check_finite",
    "check_positive",
    "check_fraction",
    "check_int",
    "check_choice",
    "check_size",
]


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
        raise TypeError(f"{name} must be a real number, got {value!r}")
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
