"""Atomic file writing: a result is whole or absent, never half-written.

Every writer of rowlib (tables, figures, sprites, predictions, the command
line) writes to a temporary file in the target's folder and renames it over
the target, so an interrupted run never leaves a half-written file and an
earlier good one is kept.
"""

from __future__ import annotations

import os
import signal
import stat
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_write", "signals_held", "Terminated", "sigterm_interrupts"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C: the run stops where it is and leaves the earlier outputs as they were."""


def _raise_terminated(signum, frame):
    raise Terminated


@contextmanager
def sigterm_interrupts():
    """While the block runs, SIGTERM raises :class:`Terminated` where the program is, as Ctrl-C raises
    KeyboardInterrupt (the main thread only; the previous handler is put back after)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def signals_held():
    """Hold Ctrl-C (SIGINT) and SIGTERM while the block runs: a commit of several renames ends whole.

    Yields the list of the signals that came meanwhile (empty when none did);
    the caller says so once the block is done. Outside the main thread, where
    Python delivers no signal, it holds nothing.
    """
    got = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    previous = {s: signal.signal(s, lambda signum, frame: got.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield got
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def atomic_write(path, write) -> Path:
    """Call ``write(tmp_path)`` then rename ``tmp_path`` to ``path``.

    The temporary file is removed if ``write`` raises. The result has the
    permissions a plain ``open(path, "w")`` would give it: those of the file
    it replaces, or for a new file the default less the umask (``mkstemp``
    alone would leave it readable by its owner only).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    # a ".tmp" suffix, so that no reader of *.png or *.csv ever takes it for a result
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
