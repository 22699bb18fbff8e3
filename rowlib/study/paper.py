"""The paper's published numbers, transcribed; only ever compared against, never used as a result.

``data/paper/tables.csv`` holds Tables 1-9 of De Bortoli et al. cell by cell, in long
form (one row per printed number), with the values exactly as printed:

- Tables 1-4 (section 3.2): precision (mm) and r^2 against the weed level (1, 3) or the
  share of missing plants (2, 4), for maize (1, 2) and soybean (3, 4);
- Tables 5-8 (section 3.3): the mean confidence index, same layout;
- Table 9 (section 3.4): time per frame (ms) and FLOP per frame at three resolutions,
  FLOP stored as a plain count (``802 k`` is ``802000``).

Cells that look like copy errors in the paper are kept with ``suspect=True`` and a
``reason``; their values are never corrected. They are: all of Table 8 (it repeats
Table 6), the Table 4 cells that equal Table 3's cell one column to the right, and
Table 2's Hists/With Dist. ``missing_5`` r^2, which should equal the baseline Table 1
``weed_20`` (0.94440) but reads 0.94444. The ``missing_5`` columns equal the
``weed_20`` columns by design (the missing-plant series starts from the 20%-weed set)
and are not marked.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .variants import ORDER

__all__ = [
    "PAPER_TABLES",
    "ALGORITHM_ORDER",
    "CONDITIONS",
    "TABLES",
    "load_paper_tables",
    "paper_table",
]

#: The transcription of Tables 1-9 (long form, one printed number per row).
PAPER_TABLES = Path(__file__).resolve().parents[2] / "data" / "paper" / "tables.csv"

#: The rows of every table, in the paper's order: (algorithm, variant) (:data:`rowlib.study.variants.ORDER`).
ALGORITHM_ORDER = ORDER

#: The columns of each series, in the paper's order (``timing`` is Table 9's resolutions, H x W).
CONDITIONS = {
    "weed": ["weed_5", "weed_20", "weed_40", "weed_60"],
    "missing": ["missing_5", "missing_40", "missing_60"],
    "timing": ["240x320", "480x640", "600x800"],
}

#: What each table reports: crop, series (a key of ``CONDITIONS``) and metrics in column order.
TABLES = {
    1: dict(crop="maize", series="weed", metrics=["precision_mm", "r2"]),
    2: dict(crop="maize", series="missing", metrics=["precision_mm", "r2"]),
    3: dict(crop="soybean", series="weed", metrics=["precision_mm", "r2"]),
    4: dict(crop="soybean", series="missing", metrics=["precision_mm", "r2"]),
    5: dict(crop="maize", series="weed", metrics=["confidence"]),
    6: dict(crop="maize", series="missing", metrics=["confidence"]),
    7: dict(crop="soybean", series="weed", metrics=["confidence"]),
    8: dict(crop="soybean", series="missing", metrics=["confidence"]),
    9: dict(crop="any", series="timing", metrics=["time_ms", "flop"]),
}

_COLUMNS = [
    "table", "crop", "algorithm", "variant", "condition",
    "metric", "value", "unit", "suspect", "reason",
]
_KEY = ["table", "algorithm", "variant", "condition", "metric"]
_BOOL = {"true": True, "false": False}


def load_paper_tables(path=PAPER_TABLES) -> pd.DataFrame:
    """Load the transcribed tables in long form.

    Parameters
    ----------
    path : str or Path, optional
        The CSV file; defaults to ``PAPER_TABLES``.

    Returns
    -------
    DataFrame
        Columns ``table`` (int), ``crop``, ``algorithm``, ``variant``, ``condition``,
        ``metric``, ``value`` (float, in ``unit``), ``unit``, ``suspect`` (bool) and
        ``reason`` (empty string when not suspect), in the file's order.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If columns are missing, a ``suspect`` cell is not ``true``/``false``, a
        ``table`` or ``value`` cell is not a number, or a cell key
        (table, algorithm, variant, condition, metric) appears twice.

    Examples
    --------
    >>> df = load_paper_tables()
    >>> cell = df.query("table == 1 and variant == 'All Lines' and condition == 'weed_5'")
    >>> cell.set_index("metric")["value"].to_dict()
    {'precision_mm': 18.0, 'r2': 0.9937}
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"paper tables not found: {path}")
    # Read everything as text so that no cell is silently coerced; convert below.
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    missing = [c for c in _COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: missing columns {missing}; expected {_COLUMNS}")
    df = df[_COLUMNS].copy()
    for col in ("table", "value"):
        converted = pd.to_numeric(df[col], errors="coerce")
        bad = df.loc[converted.isna(), col]
        if len(bad):
            raise ValueError(
                f"{path}: column {col!r} must be numeric, got {bad.iloc[0]!r} "
                f"at data row {bad.index[0] + 1}"
            )
        df[col] = converted
    df["table"] = df["table"].astype(int)
    df["value"] = df["value"].astype(float)
    flags = df["suspect"].str.strip().str.lower()
    bad = df.loc[~flags.isin(_BOOL), "suspect"]
    if len(bad):
        raise ValueError(
            f"{path}: column 'suspect' must be true or false, got {bad.iloc[0]!r} "
            f"at data row {bad.index[0] + 1}"
        )
    df["suspect"] = flags.map(_BOOL).astype(bool)
    dup = df.duplicated(_KEY, keep=False)
    if dup.any():
        first = df.loc[dup, _KEY].iloc[0].tolist()
        raise ValueError(f"{path}: {int(dup.sum())} rows share a key, e.g. {first}")
    return df


def paper_table(n, *, path=PAPER_TABLES) -> pd.DataFrame:
    """One table in the paper's wide layout.

    Parameters
    ----------
    n : int
        The table number, 1 to 9.
    path : str or Path, optional
        The CSV file; defaults to ``PAPER_TABLES``.

    Returns
    -------
    DataFrame
        Index (algorithm, variant) in ``ALGORITHM_ORDER``; columns a MultiIndex
        (condition, metric) in the paper's order, e.g. ``("weed_5", "precision_mm")``,
        ``("weed_5", "r2")``, ... for Table 1. Values are floats in the metric's unit;
        suspect cells are included as printed (see ``load_paper_tables`` for the flags).

    Raises
    ------
    ValueError
        If ``n`` is not a table number, or the file lacks or adds cells for table ``n``.

    Examples
    --------
    >>> paper_table(9).loc[("Pattern", "All Lines"), ("240x320", "time_ms")]
    np.float64(26.4)
    """
    if isinstance(n, bool) or n not in TABLES:
        raise ValueError(f"n must be a table number in 1..9, got {n=}")
    spec = TABLES[n]
    df = load_paper_tables(path)
    df = df[df["table"] == n]
    columns = pd.MultiIndex.from_product(
        [CONDITIONS[spec["series"]], spec["metrics"]], names=["condition", "metric"]
    )
    index = pd.MultiIndex.from_tuples(ALGORITHM_ORDER, names=["algorithm", "variant"])
    extra = df[
        ~pd.MultiIndex.from_frame(df[["algorithm", "variant"]]).isin(index)
        | ~pd.MultiIndex.from_frame(df[["condition", "metric"]]).isin(columns)
    ]
    if len(extra):
        cell = extra[_KEY].iloc[0].tolist()
        raise ValueError(f"{path}: table {n} has a cell outside its layout, e.g. {cell}")
    wide = df.pivot(index=["algorithm", "variant"], columns=["condition", "metric"], values="value")
    wide = wide.reindex(index=index, columns=columns)
    if wide.isna().any().any():
        holes = wide.isna().stack([0, 1], future_stack=True)
        first = holes[holes].index[0]
        raise ValueError(
            f"{path}: table {n} lacks {int(holes.sum())} cells, e.g. {list(first)}"
        )
    return wide
