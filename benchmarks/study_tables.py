"""What every study report's tables share: the settings caption read from the runs' own records.

A study's committed summary (a CSV of per-trial or per-run numbers) carries, per row, the settings its run
recorded (release rule, model, engine, seed, the commit it ran at); :func:`settings_caption` states them in
the one line every generated table opens with, so a caption is read from the data, never typed beside it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

SETTINGS = {
    "release_evidence": "release_evidence",
    "release_requires_retrain": "release_requires_retrain",
    "model": "model",
    "engine": "engine",
    "seed": "seeds",
    "commit": "commit",
}
"""The settings a caption states, by summary column, and the label it gives each (in this order)."""


def distinct(rows: Sequence[Mapping[str, object]], column: str) -> list[str]:
    """The distinct texts of ``column`` in ``rows``, in their first order; an empty cell reads "not recorded"."""
    return list(dict.fromkeys(str(row[column]) if str(row[column]) != "" else "not recorded" for row in rows))


def settings_caption(rows: Sequence[Mapping[str, object]], trials: str) -> str:
    """``Settings: ...`` naming each of :data:`SETTINGS`' distinct values in ``rows`` and the ``trials`` the
    caller counted (e.g. "20 per seed, method and env")."""
    parts = [f"{label} {', '.join(distinct(rows, column))}" for column, label in SETTINGS.items()]
    return f"Settings: {'; '.join(parts)}; trials {trials}."
