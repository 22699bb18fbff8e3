"""Checks of command-line options, made before any work: ``rowlib``'s, the study's and the benches'.

The argparse types (:func:`int_at_least`, :func:`number`,
:func:`positive_float`, :func:`fraction`, :func:`existing_folder`) turn a bad
value into argparse's own message and exit status 2, naming the option;
:func:`writable_folder`, :func:`output_file` and :func:`output_folder` refuse
an output that could not be written (ValueError, naming the option), so that
a run of minutes does not end in a traceback.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

__all__ = ["int_at_least", "number", "positive_float", "fraction", "existing_folder", "existing_ancestor",
           "writable_folder", "output_file", "output_folder"]


def int_at_least(low: int):
    """An argparse type: an integer >= ``low``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {text!r}")
        return value
    parse.__name__ = f"integer >= {low}"
    return parse


def number(text: str, ok, wanted: str) -> float:
    """``text`` as a finite number for which ``ok`` holds, else argparse's error "expected WANTED, got 'TEXT'"."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and ok(value)):
        raise argparse.ArgumentTypeError(f"expected {wanted}, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    return number(text, lambda v: v > 0, "a finite number > 0")


def fraction(text: str) -> float:
    """An argparse type: a number in [0, 1]."""
    return number(text, lambda v: 0.0 <= v <= 1.0, "a number in [0, 1]")


def existing_folder(text: str) -> Path:
    """An argparse type: a folder that exists."""
    path = Path(text)
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is not a folder" if path.exists() else f"no folder {text!r}")
    return path


def existing_ancestor(path) -> Path:
    """``path`` (absolute) if it exists, else its nearest ancestor that does."""
    path = Path(os.path.abspath(path))
    while not os.path.lexists(path) and path != path.parent:
        path = path.parent
    return path


def writable_folder(folder, option: str, shown):
    """Raise ValueError (naming ``option`` and ``shown``) unless ``folder``, or its first existing ancestor, is a
    folder this process can write in."""
    anc = existing_ancestor(folder)
    if not anc.is_dir():
        raise ValueError(f"{option} {shown}: {anc} is a file, not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {shown}: cannot write in the folder {anc} (permission denied)")


def output_file(path, option: str) -> Path:
    """``path`` as a file that can be written (and renamed into place): not a folder, its folder writable.

    Raises
    ------
    ValueError
        Naming ``option`` and the path.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option} {path} is a folder; give a file name")
    if os.path.lexists(path) and not path.is_file():
        raise ValueError(f"{option} {path} is not a regular file")
    writable_folder(path.parent, option, path)
    return path


def output_folder(path, option: str) -> Path:
    """``path`` as a folder that can be written in (created where missing): not a file, writable.

    Raises
    ------
    ValueError
        Naming ``option`` and the path.
    """
    path = Path(path)
    if os.path.lexists(path) and not path.is_dir():
        raise ValueError(f"{option} {path} is a file, not a folder")
    writable_folder(path, option, path)
    return path
