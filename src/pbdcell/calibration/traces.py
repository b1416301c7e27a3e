"""Tip traces as CSV text: a header line naming t, x, y, z (any order, extra columns ignored)."""
from __future__ import annotations

import csv
import io

import numpy as np

from pbdcell.errors import PbdError

COLUMNS = ("t", "x", "y", "z")


class TraceFormatError(PbdError):
    """CSV text that is not a tip trace."""


def parse_trace_csv(text: str, source: str = "trace") -> tuple[np.ndarray, np.ndarray]:
    """(t (N,), xyz_mm (N, 3)) in time order; `source` names the input in error messages."""
    rows = [row for row in csv.reader(io.StringIO(text)) if row and any(cell.strip() for cell in row)]
    if not rows:
        raise TraceFormatError(f"{source}: empty; expected a header t,x,y,z and one row per sample")
    header = [cell.strip().lower() for cell in rows[0]]
    missing = [name for name in COLUMNS if name not in header]
    if missing:
        raise TraceFormatError(f"{source}: header {rows[0]} lacks column(s) {missing}; expected t,x,y,z")
    index = [header.index(name) for name in COLUMNS]
    try:
        values = np.array([[float(row[i]) for i in index] for row in rows[1:]], dtype=float).reshape(-1, 4)
    except (ValueError, IndexError) as error:
        raise TraceFormatError(f"{source}: a data row is not numbers in every column ({error})") from None
    if len(values) and np.any(np.diff(values[:, 0]) < 0):
        values = values[np.argsort(values[:, 0], kind="stable")]
    return values[:, 0], values[:, 1:]
