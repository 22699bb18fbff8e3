"""Where the notebooks write: tables as CSV and figures as PNG, atomically.

Paths come from one place, the repository root, never from the current
directory of a notebook. Every file is written to a temporary file in the same
folder and then renamed over the target, so an interrupted run never leaves a
half-written table or figure (and an earlier good one is kept).
"""

from __future__ import annotations

from pathlib import Path

from .._io import atomic_write

__all__ = ["REPO_ROOT", "RESULTS_DIR", "TABLES_DIR", "FIGURES_DIR", "save_table", "save_figure", "atomic_write"]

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
