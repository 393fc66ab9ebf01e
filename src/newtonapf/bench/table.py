"""``runs.parquet``: one row per run, one column per key, written with pyarrow.

Columns are the union of the rows' keys (identity first, then the flattened summary in
the order first seen). A column whose values pyarrow cannot give one type (a number in
one row, a string in another) is written as JSON text rather than lost.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

FIRST = ("id", "scene", "variant", "grid", "family", "seed", "redraws", "label", "overrides",
         "mode", "status", "success", "reason", "error")
"""Columns that lead the table, in this order."""


def columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The union of the rows' keys: :data:`FIRST`, then the rest in first-seen order."""
    seen: dict[str, None] = {k: None for k in FIRST if any(k in r for r in rows)}
    for r in rows:
        for k in r:
            seen.setdefault(k, None)
    return list(seen)


def write_parquet(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Write ``rows`` to ``path`` (missing keys are nulls) and return it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays, names = [], []
    for k in columns(rows):
        values = [r.get(k) for r in rows]
        try:
            arrays.append(pa.array(values))
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays.append(pa.array([None if v is None else json.dumps(v) for v in values]))
        names.append(k)
    pq.write_table(pa.Table.from_arrays(arrays, names=names), path)
    return path


def read_parquet(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``runs.parquet``, as dicts (nulls as None)."""
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()
