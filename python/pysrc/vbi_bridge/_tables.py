"""Columns → a pandas DataFrame when pandas is installed, else a NumPy
structured array; CSV files read by header name."""

from __future__ import annotations

import csv
from typing import Dict, List, Sequence

import numpy as np


def have_pandas() -> bool:
    try:
        import pandas  # noqa: F401
    except ImportError:
        return False
    return True


def frame(names: Sequence[str], columns: Sequence[np.ndarray], as_pandas=None):
    """A DataFrame (pandas installed and ``as_pandas`` not False) or a
    structured array with one field per column, in order."""
    use_pandas = have_pandas() if as_pandas is None else as_pandas
    if use_pandas:
        import pandas as pd

        return pd.DataFrame({n: c for n, c in zip(names, columns)}, columns=list(names))
    n = len(columns[0]) if columns else 0
    dtype = [(name, c.dtype) for name, c in zip(names, columns)]
    out = np.empty(n, dtype=dtype)
    for name, c in zip(names, columns):
        out[name] = c
    return out


def read_csv(path, as_pandas=None):
    """A CSV by header name: numeric columns as float64 (empty → NaN),
    others as strings."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return frame([], [], as_pandas)
    header, body = rows[0], [r for r in rows[1:] if len(r) == len(rows[0])]
    cols: List[np.ndarray] = []
    for k in range(len(header)):
        raw = [r[k] for r in body]
        try:
            cols.append(np.array([float(v) if v != "" else np.nan for v in raw], dtype=np.float64))
        except ValueError:
            cols.append(np.array(raw, dtype=object if (as_pandas or (as_pandas is None and have_pandas())) else str))
    return frame(header, cols, as_pandas)


def columns_of(table) -> Dict[str, np.ndarray]:
    """name → array, for a DataFrame or a structured array."""
    names = list(table.columns) if hasattr(table, "columns") else list(table.dtype.names)
    return {n: np.asarray(table[n]) for n in names}
