"""Run the experiment into a folder: one batched run per method, written as it finishes, resumable.

The run folder holds ``config.yaml`` (the resolved config and its fingerprint,
which includes the package version), ``episodes_<method>.csv`` with its sidecar
``episodes_<method>.json`` (fingerprint, row count, SHA-256 of the CSV, timing:
the sidecar is written first, the CSV last, each atomically, so a method
counts as finished only when both are there and agree), then ``episodes.csv``,
``summary.json``, ``table2.md``, ``figure4.png``, ``unsafe_by_phase.png`` and
``run.json`` (versions, wall time, steps per second).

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
import csv
import fcntl
import hashlib
import io
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from functools import partial
from importlib.metadata import version
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from fearfield_skrl.agents import AGENTS
from fearfield_skrl.envs import FrozenLakeShiftVectorEnv
from fearfield_skrl.envs.dynamics import EpisodeSchedule
from fearfield_skrl.experiment.config import ExperimentConfig
from fearfield_skrl.experiment.report import plot_figure4, plot_unsafe_by_phase, render_table2
from fearfield_skrl.experiment.summary import summarise
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.trainer import EPISODE_COLUMNS, EpisodeTrainer, EpisodeTrainerCfg

COLUMNS = ("method", *EPISODE_COLUMNS)
RESULT_FILES = ("episodes.csv", "summary.json", "table2.md", "figure4.png", "unsafe_by_phase.png", "run.json")


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_UMASK_MODE = _umask_mode()
"""The mode a plain ``open`` would give a new file (``mkstemp`` makes them 0600)."""


class RunFolderError(RuntimeError):
    """The run folder cannot be used: another run holds it, or it holds results that do not match."""


def run_method(config: ExperimentConfig, method: str, progress: bool = True) -> tuple[dict[str, np.ndarray], dict]:
    """One method's trials as one batch (one env per trial); its episode rows and timing."""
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
    trainer = EpisodeTrainer(env=env, agents=agent, cfg=trainer_cfg, seed=config.seed)
    start = time.perf_counter()
    rows = trainer.train()
    seconds = time.perf_counter() - start
    steps = int(rows["steps"].sum())
    return {"method": np.full(len(rows["trial"]), method), **rows}, {
        "seconds": seconds,
        "env_steps": steps,
        "env_steps_per_second": steps / seconds,
        "batched_steps": trainer.batched_steps,
    }


def run_experiment(
    config: ExperimentConfig,
    out: str | Path,
    force: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run every method not yet finished in ``out``, then write the combined results; return the summary."""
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
            rows, timing = run_method(config, method, progress)
            _write_method(out, config, method, rows, timing)
            timings[method] = timing
            log(f"{method}: {timing['env_steps']} env steps in {timing['seconds']:.1f} s")
        return _write_results(out, config, timings)


def _write_results(out: Path, config: ExperimentConfig, timings: dict[str, Any]) -> dict[str, Any]:
    table = concatenate(read_episodes(out / f"episodes_{m}.csv") for m in config.methods)
    write_episodes(out / "episodes.csv", table)
    summary = summarise(
        table,
        config.methods,
        config.trial_indices,
        config.phase_bounds,
        config.episodes,
        config.bootstrap_resamples,
        config.seed,
    )
    summary["fingerprint"] = config.fingerprint()
    write_atomic(out / "summary.json", json.dumps(summary, indent=2))
    write_atomic(out / "table2.md", render_table2(summary))
    schedule = EpisodeSchedule(config.env["schedule"])
    strides = [int(schedule.stride(start)) for start, _ in config.phase_bounds]
    figure4 = partial(plot_figure4, table, config.methods, config.episodes, config.phase_bounds, strides)
    write_atomic(out / "figure4.png", figure4, binary=True)
    write_atomic(out / "unsafe_by_phase.png", partial(plot_unsafe_by_phase, summary), binary=True)
    write_atomic(out / "run.json", json.dumps(_run_record(config, timings), indent=2))
    return summary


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
    results = [out / name for name in RESULT_FILES] + sorted(out.glob("episodes_*.*"))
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


def _write_method(out: Path, config: ExperimentConfig, method: str, rows: dict[str, np.ndarray], timing: dict) -> None:
    """The method's sidecar, then its CSV, each atomically (the CSV's presence marks the method finished)."""
    csv_path = out / f"episodes_{method}.csv"
    text = _episodes_text(rows)
    sidecar = {
        "fingerprint": config.fingerprint(),
        "rows": len(rows["trial"]),
        "sha256": hashlib.sha256(text.encode()).hexdigest(),
        "timing": timing,
    }
    write_atomic(out / f"episodes_{method}.json", json.dumps(sidecar, indent=2))
    write_atomic(csv_path, text)


def _finished_method(out: Path, config: ExperimentConfig, method: str, force: bool) -> dict[str, Any] | None:
    """The kept method's timing if its CSV and sidecar validate; ``None`` if it has not finished.

    A CSV that does not match its sidecar (cut, edited, or from another config) raises :class:`RunFolderError`,
    or with ``force`` is removed, to be run again.
    """
    csv_path, sidecar_path = out / f"episodes_{method}.csv", out / f"episodes_{method}.json"
    if not csv_path.exists():
        return None
    sidecar = json.loads(sidecar_path.read_text()) if sidecar_path.exists() else {}
    expected_rows = len(config.trial_indices) * config.episodes
    digest = hashlib.sha256(csv_path.read_bytes()).hexdigest()
    problems = [
        "no sidecar" if not sidecar else None,
        "another config's" if sidecar and sidecar.get("fingerprint") != config.fingerprint() else None,
        "not the CSV its sidecar describes (cut or edited)" if sidecar and sidecar.get("sha256") != digest else None,
        f"{sidecar.get('rows')} rows, not {expected_rows}"
        if sidecar and sidecar.get("rows") != expected_rows
        else None,
    ]
    problems = [p for p in problems if p]
    if problems and force:
        csv_path.unlink()
        sidecar_path.unlink(missing_ok=True)
        return None
    if problems:
        raise RunFolderError(f"{csv_path} cannot be kept ({'; '.join(problems)}): --force to run it again")
    return sidecar["timing"]


def write_episodes(path: Path, table: dict[str, np.ndarray]) -> None:
    """The episode rows as CSV, written to a temporary file then renamed (never half-written)."""
    write_atomic(path, _episodes_text(table))


def _episodes_text(table: dict[str, np.ndarray]) -> str:
    handle = io.StringIO(newline="")
    writer = csv.writer(handle)
    writer.writerow(COLUMNS)
    columns = [table[c].tolist() for c in COLUMNS]
    writer.writerows(zip(*columns, strict=True))
    return handle.getvalue()


def read_episodes(path: Path) -> dict[str, np.ndarray]:
    """Read back an episode CSV with the column types of :data:`COLUMNS`."""
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        values = list(zip(*reader, strict=True)) or [()] * len(header)
    table = dict(zip(header, values, strict=True))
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


def write_atomic(path: Path, content: str | Callable[[IO[Any]], None], binary: bool = False) -> None:
    """Write ``content`` (text, or a function writing to the open file) to a temporary file, then rename it."""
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
