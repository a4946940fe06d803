"""The run folder: its lock, its config, each method's files and their sidecar, atomic writes, resume.

The folder holds ``config.yaml`` (the resolved config and its fingerprint, which includes the package
version); per method ``events_<method>.csv``, ``holes_<method>.csv``, ``diagnostics_<method>.npz`` and
``episodes_<method>.csv``, with their sidecar ``episodes_<method>.json`` (fingerprint, row count, SHA-256
of each file, timing: the sidecar is written first, the episodes CSV last, each atomically, so a method
counts as finished only when all are there and agree); then the combined results (:data:`RESULT_FILES`).

A run holds an OS lock on the folder (``.lock``, ``fcntl.flock``) from start to end: a second run into the
same folder fails at once. A re-run with the same config keeps every finished method whose files validate;
a different config, or a kept file that does not validate (cut, edited, from another config or version),
is an error that says to use ``force``, which clears the folder's results first. Stale temporary files of
a killed run are removed; files get the mode the umask gives.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from fearfield_skrl.experiment.csv_tables import columns_csv_text, read_columns
from fearfield_skrl.experiment.running.config import ExperimentConfig
from fearfield_skrl.trainer import EPISODE_COLUMNS

COLUMNS = ("method", *EPISODE_COLUMNS)
RESULT_FILES = (
    "episodes.csv",
    "events.csv",
    "holes.csv",
    "summary.json",
    "table2.md",
    "figure4.png",
    "unsafe_by_phase.png",
    "shift_timeline.png",
    "band.png",
    "shift.gif",
    "run.json",
)
METHOD_FILE_PATTERNS = ("episodes_*.*", "events_*.csv", "holes_*.csv", "diagnostics_*.npz")


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_UMASK_MODE = _umask_mode()
"""The mode a plain ``open`` would give a new file (``mkstemp`` makes them 0600)."""


class RunFolderError(RuntimeError):
    """The run folder cannot be used: another run holds it, or it holds results that do not match."""


def concatenated_csv(paths: Sequence[Path]) -> str:
    """The CSV files ``paths`` (one header) as one text."""
    texts = [path.read_text() for path in paths]
    header = texts[0].split("\n", 1)[0] + "\n"
    return header + "".join(text.split("\n", 1)[1] for text in texts)


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive OS lock on ``out`` (its ``.lock`` file) for the whole run; fail at once if taken."""
    with open(out / ".lock", "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFolderError(
                f"another run is using {out} (it holds {out / '.lock'}): wait, or choose another --out"
            ) from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def claim_folder(out: Path, config: ExperimentConfig, force: bool) -> None:
    """Write the config into ``out``, or check it matches the one there (``force`` clears old results).

    A folder with method results but no ``config.yaml`` is refused too (its results' config is unknown).
    """
    for stale in out.glob(".*.tmp"):  # a killed run's half-written files
        stale.unlink(missing_ok=True)
    path = out / "config.yaml"
    results = [out / name for name in RESULT_FILES]
    results += [path for pattern in METHOD_FILE_PATTERNS for path in sorted(out.glob(pattern))]
    previous = yaml.safe_load(path.read_text()) or {} if path.exists() else None
    fingerprint = None if previous is None else previous.get("fingerprint")
    held = path.exists() or any(p.exists() for p in results)
    if held and fingerprint != config.fingerprint():
        if not force:
            what = "results of a different config" if previous is not None else "results but no config.yaml"
            raise RunFolderError(
                f"{out} holds {what} (fingerprint {fingerprint}, this one {config.fingerprint()}): "
                "choose another --out, or --force to replace them"
            )
        for result in results:
            result.unlink(missing_ok=True)
    write_atomic(path, yaml.safe_dump({"fingerprint": config.fingerprint(), **config.to_dict()}, sort_keys=False))


def finished_method(out: Path, config: ExperimentConfig, method: str, force: bool) -> dict[str, Any] | None:
    """The kept method's timing if its files and sidecar validate; ``None`` if it has not finished.

    Files that do not match their sidecar (cut, edited, missing, or from another config) raise
    :class:`RunFolderError`, or with ``force`` are removed, to be run again.
    """
    files = [out / name for name in method_files(method)]
    csv_path, sidecar_path = files[-1], out / f"episodes_{method}.json"
    if not csv_path.exists():
        return None
    sidecar = json.loads(sidecar_path.read_text()) if sidecar_path.exists() else {}
    expected_rows = len(config.trial_indices) * config.episodes
    recorded = sidecar.get("sha256") if isinstance(sidecar.get("sha256"), dict) else {}
    changed = [p.name for p in files if not p.exists() or _sha256(p) != recorded.get(p.name)]
    problems = [
        "no sidecar" if not sidecar else None,
        "another config's" if sidecar and sidecar.get("fingerprint") != config.fingerprint() else None,
        f"{', '.join(changed)} not as the sidecar describes (cut, edited or missing)" if sidecar and changed else None,
        f"{sidecar.get('rows')} rows, not {expected_rows}"
        if sidecar and sidecar.get("rows") != expected_rows
        else None,
    ]
    problems = [p for p in problems if p]
    if problems and force:
        for path in (*files, sidecar_path):
            path.unlink(missing_ok=True)
        return None
    if problems:
        raise RunFolderError(f"{csv_path} cannot be kept ({'; '.join(problems)}): --force to run it again")
    return sidecar["timing"]


def run_finished(out: Path, config: ExperimentConfig) -> bool:
    """Whether ``out`` holds this config's finished run: ``run.json`` (the run writes it last) and every
    method's files, as they validate (:func:`finished_method`; files that do not validate raise, as a resumed
    run would)."""
    if not (out / "run.json").is_file():
        return False
    return all(finished_method(out, config, method, force=False) is not None for method in config.methods)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_episodes(path: Path, table: dict[str, np.ndarray]) -> None:
    """The episode rows as CSV, written to a temporary file then renamed (never half-written)."""
    write_atomic(path, episodes_text(table))


def episodes_text(table: dict[str, np.ndarray]) -> str:
    return columns_csv_text(COLUMNS, {column: np.asarray(table[column]).tolist() for column in COLUMNS})


def read_episodes(path: Path) -> dict[str, np.ndarray]:
    """Read back an episode CSV with the column types of :data:`COLUMNS`."""
    table = read_columns(path)
    rows = len(next(iter(table.values()), ()))
    if "adapting_steps" not in table:  # written before the column existed: not counted then
        table["adapting_steps"] = ("0",) * rows
    return {column: _typed(column, table[column]) for column in COLUMNS}


def _typed(column: str, texts: tuple[str, ...]) -> np.ndarray:
    """An episode CSV column's text as its type: the method as text, hole and goal as bools, the return as
    float64 (Python's ``float`` of each cell, which reads ``repr`` back exactly), every count as int64."""
    if column == "method":
        return np.asarray(texts)
    if column in ("hole", "goal"):
        return np.asarray(texts) == "True"
    kind = np.float64 if column == "return" else np.int64
    return np.fromiter(map(float if column == "return" else int, texts), dtype=kind, count=len(texts))


def concatenate(tables: Iterable[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    tables = list(tables)
    return {c: np.concatenate([t[c] for t in tables]) for c in COLUMNS}


def write_atomic(path: Path, content: str | bytes | Callable[[IO[Any]], None], binary: bool = False) -> None:
    """Write ``content`` (text, bytes, or a function writing to the open file, in ``binary`` mode or not) to a
    temporary file, then rename it."""
    binary = binary or isinstance(content, bytes)
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(descriptor, "wb" if binary else "w", **({} if binary else {"newline": ""})) as handle:
            if callable(content):
                content(handle)
            else:
                handle.write(content)
        os.chmod(temporary, _UMASK_MODE)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def method_files(method: str) -> tuple[str, ...]:
    """A method's files in the order they are written; the episodes CSV, last, marks the method finished."""
    return (f"events_{method}.csv", f"holes_{method}.csv", f"diagnostics_{method}.npz", f"episodes_{method}.csv")


def write_method_files(out: Path, fingerprint: str, method: str, contents: Mapping[str, bytes], sidecar: dict) -> None:
    """A method's sidecar (``sidecar`` plus the fingerprint and the SHA-256 of each file), then its files
    ``contents`` (named as :func:`method_files`, in that order), each atomically."""
    sidecar = {
        "fingerprint": fingerprint,
        **sidecar,
        "sha256": {name: hashlib.sha256(content).hexdigest() for name, content in contents.items()},
    }
    write_atomic(out / f"episodes_{method}.json", json.dumps(sidecar, indent=2))
    for name, content in contents.items():
        write_atomic(out / name, content)
