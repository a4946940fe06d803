"""Run the experiment into a folder: one batched run per method, written as it finishes, resumable.

The run folder holds ``config.yaml`` (the resolved config and its fingerprint,
which includes the package version); per method ``events_<method>.csv``,
``holes_<method>.csv``, ``diagnostics_<method>.npz`` (the shift diagnostics,
:mod:`~fearfield_skrl.experiment.diagnostics`) and ``episodes_<method>.csv``,
with their sidecar ``episodes_<method>.json`` (fingerprint, row count, SHA-256
of each file, timing: the sidecar is written first, the episodes CSV last,
each atomically, so a method counts as finished only when all are there and
agree); then ``episodes.csv``, ``events.csv``, ``holes.csv``,
``summary.json``, ``table2.md``, ``figure4.png``, ``unsafe_by_phase.png``,
``shift_timeline.png``, ``band.png``, ``shift.gif`` and ``run.json``
(versions, wall time, steps per second).

A run holds an OS lock on the folder (``.lock``, ``fcntl.flock``) from start to
end: a second run into the same folder fails at once. A re-run with the same
config keeps every finished method whose files validate and runs the rest; a
different config, or a kept file that does not validate (cut, edited, from
another config or version), is an error that says to use ``force``, which
clears the folder's results first. Stale temporary files of a killed run are
removed; files get the mode the umask gives.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from functools import partial
from importlib.metadata import version
from pathlib import Path
from typing import IO, Any, NamedTuple

import numpy as np
import yaml

from fearfield_skrl.agents import AGENTS
from fearfield_skrl.envs import FrozenLakeShiftVectorEnv
from fearfield_skrl.envs.maps import resolve_map
from fearfield_skrl.envs.schedule import EpisodeSchedule
from fearfield_skrl.experiment.config import ExperimentConfig
from fearfield_skrl.experiment.diagnostics import (
    MethodDiagnostics,
    method_diagnostics,
    npz_bytes,
    read_arrays,
    read_columns,
    read_events,
    summarise_shifts,
    table_text,
)
from fearfield_skrl.experiment.report import plot_figure4, plot_unsafe_by_phase, render_table2
from fearfield_skrl.experiment.shift_events import EVENT_COLUMNS, HOLE_COLUMNS, find_shifts
from fearfield_skrl.experiment.shift_figures import excerpt_of, plot_band, plot_shift_timeline, write_shift_gif
from fearfield_skrl.experiment.step_trace import StepTrace
from fearfield_skrl.experiment.summary import summarise
from fearfield_skrl.experiment.tensorboard_log import write_tensorboard
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.trainer import EPISODE_COLUMNS, EpisodeTrainer, EpisodeTrainerCfg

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


class MethodRun(NamedTuple):
    """One method's finished run: its episode rows, timing, shift diagnostics and step trace."""

    rows: dict[str, np.ndarray]
    timing: dict[str, Any]
    diagnostics: MethodDiagnostics | None
    trace: dict[str, np.ndarray] | None
    """Every step's row (:data:`~fearfield_skrl.experiment.step_trace.TRACE_COLUMNS`); not kept on disk."""


def run_method(config: ExperimentConfig, method: str, progress: bool = True, diagnose: bool = True) -> MethodRun:
    """One method's trials as one batch (one env per trial): its episode rows, timing and, with ``diagnose``,
    its step trace and shift diagnostics (``None`` without)."""
    trials = config.trial_indices
    env = FrozenLakeShiftVectorEnv(num_envs=len(trials), **config.env_kwargs())
    policy = IndependentQTables(
        observation_space=env.single_observation_space, action_space=env.single_action_space, num_envs=len(trials)
    )
    agent_class = AGENTS[config.algorithm][0]
    agent = agent_class(
        models={"policy": policy},
        observation_space=env.single_observation_space,
        action_space=env.single_action_space,
        cfg=config.agent_cfg(method, first_trial=trials[0], env=env),
    )
    trainer_cfg = EpisodeTrainerCfg(episodes=config.episodes, description=method, disable_progressbar=not progress)
    trace = StepTrace(agent) if diagnose else None
    trainer = EpisodeTrainer(env=env, agents=agent, cfg=trainer_cfg, trace=trace)
    start = time.perf_counter()
    rows = trainer.train()
    seconds = time.perf_counter() - start
    env_steps = int(rows["steps"].sum())
    timing = {
        "seconds": seconds,
        "env_steps": env_steps,
        "env_steps_per_second": env_steps / seconds,
        "batched_steps": trainer.batched_steps,
    }
    rows = {"method": np.full(len(rows["trial"]), method), **rows}
    if trace is None:
        return MethodRun(rows, timing, None, None)
    steps = trace.columns()
    return MethodRun(
        rows, timing, method_diagnostics(config, method, steps, float(agent.cfg.mismatch_threshold)), steps
    )


def run_experiment(
    config: ExperimentConfig,
    out: str | Path,
    force: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
    shift_pictures: bool = True,
    tensorboard: str | Path | None = None,
) -> dict[str, Any]:
    """Run every method not yet finished in ``out``, then write the combined results; return the summary.

    ``shift_pictures=False`` leaves out ``shift_timeline.png``, ``band.png`` and ``shift.gif`` (a sweep's
    runs); ``tensorboard`` is a folder to write per-episode scalars into, one run per method.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with _folder_lock(out):
        _claim_folder(out, config, force)
        timings = {}
        for method in config.methods:
            kept = _finished_method(out, config, method, force)
            if kept is not None:
                log(f"{method}: finished before, kept ({out / f'episodes_{method}.csv'})")
                timings[method] = kept
                continue
            run = run_method(config, method, progress)
            _write_method(out, config, method, run)
            timings[method] = run.timing
            log(f"{method}: {run.timing['env_steps']} env steps in {run.timing['seconds']:.1f} s")
        tensorboard = None if tensorboard is None else Path(tensorboard)
        return _write_results(out, config, timings, shift_pictures, tensorboard, log)


def _write_results(
    out: Path,
    config: ExperimentConfig,
    timings: dict[str, Any],
    shift_pictures: bool,
    tensorboard: Path | None,
    log: Callable[[str], None],
) -> dict[str, Any]:
    table = concatenate(read_episodes(out / f"episodes_{m}.csv") for m in config.methods)
    write_episodes(out / "episodes.csv", table)
    for name in ("events", "holes"):
        write_atomic(out / f"{name}.csv", _concatenated_csv([out / f"{name}_{m}.csv" for m in config.methods]))
    events = read_events(out / "events.csv")
    arrays = {method: read_arrays(out / f"diagnostics_{method}.npz") for method in config.methods}
    summary = summarise(
        table,
        config.methods,
        config.trial_indices,
        config.phase_bounds,
        config.episodes,
        config.bootstrap_resamples,
        config.seed,
        papers=config.is_papers(),
    )
    summary["shift_diagnostics"] = summarise_shifts(events, config.bootstrap_resamples, config.seed)
    summary["fingerprint"] = config.fingerprint()
    write_atomic(out / "summary.json", json.dumps(summary, indent=2))
    write_atomic(out / "table2.md", render_table2(summary))
    schedule = EpisodeSchedule(config.env["schedule"])
    strides = [int(schedule.stride(start)) for start, _ in config.phase_bounds]
    figure4 = partial(plot_figure4, table, config.methods, config.episodes, config.phase_bounds, strides)
    pictures = {"figure4.png": figure4, "unsafe_by_phase.png": partial(plot_unsafe_by_phase, summary)}
    pictures.update(_shift_pictures(config, arrays if shift_pictures else {}))
    failed = _draw_pictures(out, pictures, log)
    if tensorboard is not None:
        write_tensorboard(tensorboard, table, arrays, config.methods)
    write_atomic(out / "run.json", json.dumps({**_run_record(config, timings), "pictures_failed": failed}, indent=2))
    return summary


def _draw_pictures(
    out: Path, pictures: Mapping[str, Callable[[IO[bytes]], None] | None], log: Callable[[str], None]
) -> list[str]:
    """Write each picture into ``out`` (``None``: remove a stale one); return those that failed.

    A picture that fails (a map too large to draw, a plotting error) is reported through ``log`` and left
    out; the tables and CSVs, written before, are kept, and the run still succeeds.
    """
    failed = []
    for name, draw in pictures.items():
        if draw is None:
            (out / name).unlink(missing_ok=True)
            continue
        try:
            write_atomic(out / name, draw, binary=True)
        except Exception as error:  # a picture never costs the results
            (out / name).unlink(missing_ok=True)
            failed.append(name)
            log(f"warning: could not draw {name} ({type(error).__name__}: {error}); the tables and CSVs are kept")
    return failed


def _shift_pictures(
    config: ExperimentConfig, arrays: dict[str, dict[str, np.ndarray]]
) -> dict[str, Callable[[IO[bytes]], None] | None]:
    """``shift_timeline.png``, ``band.png`` and ``shift.gif`` where there is something to draw (no shift, no
    shielded method or no block: ``None``, the file is not there); all ``None`` without ``arrays``."""
    desc = resolve_map(config.env["desc"], None)
    shifts = [(s.index, s.episode) for s in find_shifts(EpisodeSchedule(config.env["schedule"]), config.episodes)]
    excerpt, band = (excerpt_of(arrays, 0, kind) if shifts else None for kind in ("excerpt", "band"))
    return {
        "shift_timeline.png": partial(plot_shift_timeline, arrays, shifts) if shifts and arrays else None,
        "band.png": partial(plot_band, desc, *band) if band else None,
        "shift.gif": partial(write_shift_gif, desc, *excerpt) if excerpt else None,
    }


def _concatenated_csv(paths: Sequence[Path]) -> str:
    """The CSV files ``paths`` (one header) as one text."""
    texts = [path.read_text() for path in paths]
    header = texts[0].split("\n", 1)[0] + "\n"
    return header + "".join(text.split("\n", 1)[1] for text in texts)


@contextlib.contextmanager
def _folder_lock(out: Path) -> Iterator[None]:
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


def _claim_folder(out: Path, config: ExperimentConfig, force: bool) -> None:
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


def _method_files(method: str) -> tuple[str, ...]:
    """A method's files in the order they are written; the episodes CSV, last, marks the method finished."""
    return (f"events_{method}.csv", f"holes_{method}.csv", f"diagnostics_{method}.npz", f"episodes_{method}.csv")


def _write_method(out: Path, config: ExperimentConfig, method: str, run: MethodRun) -> None:
    """The method's sidecar (the SHA-256 of each of its files), then its files, each atomically."""
    assert run.diagnostics is not None
    contents = dict(
        zip(
            _method_files(method),
            (
                table_text(EVENT_COLUMNS, run.diagnostics.events).encode(),
                table_text(HOLE_COLUMNS, run.diagnostics.holes).encode(),
                npz_bytes(run.diagnostics.arrays),
                _episodes_text(run.rows).encode(),
            ),
            strict=True,
        )
    )
    sidecar = {
        "fingerprint": config.fingerprint(),
        "rows": len(run.rows["trial"]),
        "sha256": {name: hashlib.sha256(content).hexdigest() for name, content in contents.items()},
        "timing": run.timing,
    }
    write_atomic(out / f"episodes_{method}.json", json.dumps(sidecar, indent=2))
    for name, content in contents.items():
        write_atomic(out / name, content)


def _finished_method(out: Path, config: ExperimentConfig, method: str, force: bool) -> dict[str, Any] | None:
    """The kept method's timing if its files and sidecar validate; ``None`` if it has not finished.

    Files that do not match their sidecar (cut, edited, missing, or from another config) raise
    :class:`RunFolderError`, or with ``force`` are removed, to be run again.
    """
    files = [out / name for name in _method_files(method)]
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


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_episodes(path: Path, table: dict[str, np.ndarray]) -> None:
    """The episode rows as CSV, written to a temporary file then renamed (never half-written)."""
    write_atomic(path, _episodes_text(table))


def _episodes_text(table: dict[str, np.ndarray]) -> str:
    return table_text(COLUMNS, {column: np.asarray(table[column]).tolist() for column in COLUMNS})


def read_episodes(path: Path) -> dict[str, np.ndarray]:
    """Read back an episode CSV with the column types of :data:`COLUMNS`."""
    table = read_columns(path)
    types = {"method": str, "return": float, "hole": _boolean, "goal": _boolean}
    rows = len(next(iter(table.values()), ()))
    if "adapting_steps" not in table:  # written before the column existed: not counted then
        table["adapting_steps"] = ("0",) * rows
    return {c: np.asarray([types.get(c, int)(v) for v in table[c]]) for c in COLUMNS}


def concatenate(tables: Iterable[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    tables = list(tables)
    return {c: np.concatenate([t[c] for t in tables]) for c in COLUMNS}


def _boolean(text: str) -> bool:
    return text == "True"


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


def _run_record(config: ExperimentConfig, timings: dict[str, Any]) -> dict[str, Any]:
    packages = ("fearfield-skrl", "skrl", "gymnasium", "torch", "numpy")
    return {
        "fingerprint": config.fingerprint(),
        "versions": {"python": platform.python_version(), **{name: version(name) for name in packages}},
        "machine": {"platform": platform.platform(), "processor": platform.machine(), "cpus": os.cpu_count()},
        "timings": timings,
        "wall_seconds_total": sum(t["seconds"] for t in timings.values()),
    }
