"""Where the notebooks write: tables as CSV and figures as PNG, atomically.

Paths come from one place, the repository root, never from the current
directory of a notebook. Every file is written to a temporary file in the same
folder and then renamed over the target, so an interrupted run never leaves a
half-written table or figure (and an earlier good one is kept).
"""

from __future__ import annotations

from pathlib import Path

from .._io import atomic_write

__all__ = ["REPO_ROOT", "RESULTS_DIR", "TABLES_DIR", "FIGURES_DIR", "save_table", "save_figure", "atomic_write",
           "read_text_table"]

REPO_ROOT = Path(__file__).resolve().parents[2]
RESULTS_DIR = REPO_ROOT / "results"
TABLES_DIR = RESULTS_DIR / "tables"
FIGURES_DIR = RESULTS_DIR / "figures"


def save_table(df, name: str, *, folder=None, index=True) -> Path:
    """Write a pandas DataFrame to ``results/tables/<name>.csv`` (or ``folder``)."""
    folder = TABLES_DIR if folder is None else Path(folder)
    return atomic_write(folder / f"{name}.csv",
                        lambda p: df.to_csv(p, index=index, float_format="%.6g", lineterminator="\n"))


def save_figure(fig, name: str, *, folder=None, dpi=110) -> Path:
    """Write a matplotlib figure to ``results/figures/<name>.png`` (or ``folder``).

    PNG metadata that would change between runs is left out, so that the same
    data give the same bytes.
    """
    folder = FIGURES_DIR if folder is None else Path(folder)
    return atomic_write(folder / f"{name}.png",
                        lambda p: fig.savefig(p, format="png", dpi=dpi, bbox_inches="tight",
                                              metadata={"Software": None}))


def read_text_table(path, columns, what: str):
    """A committed CSV of ``data/`` read as text (no cell coerced), refused unless it exists and has ``columns``.

    ``what`` names it in the messages (``"deviations list"``, ``"split"``).
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no {what} at path={str(path)!r}")
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    missing = sorted(set(columns) - set(table.columns))
    if missing:
        raise ValueError(f"{path}: missing columns {missing}")
    return table
