"""What every study report's tables share: the settings caption read from the runs' own records.

A study's committed summary (a CSV of per-trial or per-run numbers) carries, per row, the settings its run
recorded (release rule, model, engine, seed, the commit it ran at); :func:`settings_caption` states them in
the one line every generated table opens with, so a caption is read from the data, never typed beside it.
:func:`write_tables` writes a study's ``tables.md``, :func:`mean_interval` is how a table shows a mean over
trials, :func:`paired_values` lines up two methods' per-trial values for a paired test, and
:func:`read_csv_columns` reads a run folder's large episode table.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from pathlib import Path

import numpy as np

from fearfield_skrl.experiment.results.summary import bootstrap_interval

SETTINGS = {
    "release_evidence": "release_evidence",
    "release_requires_retrain": "release_requires_retrain",
    "model": "model",
    "engine": "engine",
    "seed": "seeds",
    "commit": "commit",
}
"""The settings a caption states, by summary column, and the label it gives each (in this order)."""

RESAMPLES = 2000
"""The bootstrap resamples of every interval :func:`mean_interval` shows."""


def distinct(rows: Sequence[Mapping[str, object]], column: str) -> list[str]:
    """The distinct texts of ``column`` in ``rows``, in their first order; an empty cell reads "not recorded"."""
    return list(dict.fromkeys(str(row[column]) if str(row[column]) != "" else "not recorded" for row in rows))


def settings_caption(rows: Sequence[Mapping[str, object]], trials: str) -> str:
    """``Settings: ...`` naming each of :data:`SETTINGS`' distinct values in ``rows`` and the ``trials`` the
    caller counted (e.g. "20 per seed, method and env")."""
    parts = [f"{label} {', '.join(distinct(rows, column))}" for column, label in SETTINGS.items()]
    return f"Settings: {'; '.join(parts)}; trials {trials}."


def write_tables(folder: Path, text: str) -> str:
    """``text`` as ``folder/tables.md`` (the folder made if need be); the text."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tables.md").write_text(text)
    return text


def mean_interval(values: Sequence[float], seed: int, digits: int = 4) -> str:
    """``mean [low, high]``: the mean of ``values`` (one per trial) and its 95 % percentile-bootstrap interval
    (:data:`RESAMPLES` resamples of the trials, drawn from ``seed``), each with ``digits`` decimals."""
    array = np.asarray(values, dtype=np.float64)
    low, high = bootstrap_interval(array, RESAMPLES, seed)
    return f"{array.mean():.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def paired_values(a: Mapping[Hashable, float], b: Mapping[Hashable, float]) -> tuple[np.ndarray, np.ndarray]:
    """The values of ``a`` and ``b`` (each keyed by its trial, e.g. (seed, trial)) on the keys both have, in
    sorted key order: two arrays paired by position, as
    :func:`~fearfield_skrl.experiment.results.evidence.paired_verdicts` takes them."""
    shared = sorted(set(a) & set(b))
    return np.array([a[k] for k in shared], dtype=np.float64), np.array([b[k] for k in shared], dtype=np.float64)


def read_csv_columns(path: Path, names: tuple[str, ...], numeric: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Some columns of a large CSV (NumPy's C reader: the episode tables run to 10^5 rows): ``names`` as text,
    ``numeric`` as floats (the reports read their run folders' episode tables with it)."""
    header = path.open().readline().rstrip("\n").split(",")
    out = {}
    for columns, dtype in ((names, str), (numeric, float)):
        usecols = [header.index(n) for n in columns]
        table = np.loadtxt(path, delimiter=",", skiprows=1, dtype=dtype, usecols=usecols, ndmin=2)
        out.update({name: table[:, k] for k, name in enumerate(columns)})
    return out
