"""The experiment's CSV files, written and read by one set of rules.

A cell is written as :func:`cell_text` says: ``None`` empty, a float as ``repr`` (it reads back as the same
float), a list or mapping as compact JSON, anything else as ``str``. A file is read back as text columns;
a header renamed since an older version reads under its current name (:data:`RENAMED_COLUMNS`).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

RENAMED_COLUMNS = {
    "state": "tile",
    "true_tile": "landed_tile",
    "landed": "landed_tile",
    "predicted": "predicted_tile",
    "proposal_predicted": "proposal_predicted_tile",
}
"""Old column names (version 0.1.0's holes CSVs and step traces) and the names they read as now."""


def cell_text(value: Any) -> str:
    """One CSV cell (see the module docstring)."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, dict)):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def csv_text(header: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> str:
    """Rows (mappings; a missing column is empty) as CSV text with ``header``."""
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow(header)
    for row in rows:
        writer.writerow([cell_text(row.get(column)) for column in header])
    return handle.getvalue()


def column_texts(values: Sequence[Any]) -> list[str]:
    """:func:`cell_text` of every value of a column, in one pass for a column of ints, strings, bools or
    floats alone (what the run's tables hold)."""
    kinds = set(map(type, values))
    if kinds <= {int, str, bool}:
        return list(map(str, values))
    if kinds == {float}:
        return list(map(repr, values))
    return [cell_text(value) for value in values]


def columns_csv_text(header: Sequence[str], columns: Mapping[str, Sequence[Any]]) -> str:
    """Columns of equal length as CSV text with ``header`` (the same text as :func:`csv_text` of their rows)."""
    texts = [column_texts(list(columns[name])) for name in header]
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow(header)
    writer.writerows(zip(*texts, strict=True))
    return handle.getvalue()


def read_columns(path: Path) -> dict[str, tuple[str, ...]]:
    """A CSV file with a header as its columns of text, old column names read as their current ones."""
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        header = [RENAMED_COLUMNS.get(name, name) for name in next(reader)]
        columns = list(zip(*reader, strict=True)) or [()] * len(header)
    return dict(zip(header, columns, strict=True))


def read_rows(path: Path) -> list[dict[str, str]]:
    """A CSV file with a header as rows of text."""
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))
