"""Run the experiment into a folder: one batched run per method, written as it finishes, resumable.

The run folder holds ``config.yaml`` (the resolved config), ``episodes_<method>.csv``
(written atomically when a method finishes, so an interrupted run keeps what it
finished), then ``episodes.csv``, ``summary.json``, ``table2.md``,
``figure4.png``, ``unsafe_by_phase.png`` and ``run.json`` (versions, wall time,
steps per second). A re-run with the same config skips finished methods; a
different config in the same folder is refused unless ``force``.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import tempfile
import time
from collections.abc import Callable, Iterable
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


class RunFolderError(RuntimeError):
    """The run folder holds results of a different config."""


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
    _claim_folder(out, config, force)
    timings = _read_json(out / "timings.json")
    for method in config.methods:
        path = out / f"episodes_{method}.csv"
        if path.exists():
            log(f"{method}: finished before, kept ({path})")
            continue
        rows, timing = run_method(config, method, progress)
        write_episodes(path, rows)
        timings[method] = timing
        _write_atomic(out / "timings.json", json.dumps(timings, indent=2))
        log(f"{method}: {timing['env_steps']} env steps in {timing['seconds']:.1f} s")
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
    _write_atomic(out / "summary.json", json.dumps(summary, indent=2))
    _write_atomic(out / "table2.md", render_table2(summary))
    schedule = EpisodeSchedule(config.env["schedule"])
    strides = [int(schedule.stride(start)) for start, _ in config.phase_bounds]
    figure4 = partial(plot_figure4, table, config.methods, config.episodes, config.phase_bounds, strides)
    _write_atomic(out / "figure4.png", figure4, binary=True)
    _write_atomic(out / "unsafe_by_phase.png", partial(plot_unsafe_by_phase, summary), binary=True)
    _write_atomic(out / "run.json", json.dumps(_run_record(config, timings), indent=2))
    return summary


def _claim_folder(out: Path, config: ExperimentConfig, force: bool) -> None:
    """Write the config into ``out``, or check it matches the one there (``force`` clears old results)."""
    path = out / "config.yaml"
    if path.exists():
        previous = yaml.safe_load(path.read_text()) or {}
        if previous.get("fingerprint") != config.fingerprint():
            if not force:
                raise RunFolderError(
                    f"{out} holds results of a different config (fingerprint {previous.get('fingerprint')}, "
                    f"this one {config.fingerprint()}): choose another --out, or --force to replace them"
                )
            for name in [*RESULT_FILES, "timings.json", *(p.name for p in out.glob("episodes_*.csv"))]:
                (out / name).unlink(missing_ok=True)
    _write_atomic(path, yaml.safe_dump({"fingerprint": config.fingerprint(), **config.to_dict()}, sort_keys=False))


def write_episodes(path: Path, table: dict[str, np.ndarray]) -> None:
    """The episode rows as CSV, written to a temporary file then renamed (never half-written)."""

    def write(handle: Any) -> None:
        writer = csv.writer(handle)
        writer.writerow(COLUMNS)
        columns = [table[c].tolist() for c in COLUMNS]
        writer.writerows(zip(*columns, strict=True))

    _write_atomic(path, write)


def read_episodes(path: Path) -> dict[str, np.ndarray]:
    """Read back an episode CSV with the column types of :data:`COLUMNS`."""
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        values = list(zip(*reader, strict=True)) or [()] * len(header)
    table = dict(zip(header, values, strict=True))
    types = {"method": str, "return": float, "hole": _boolean, "goal": _boolean}
    return {c: np.asarray([types.get(c, int)(v) for v in table[c]]) for c in COLUMNS}


def concatenate(tables: Iterable[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    tables = list(tables)
    return {c: np.concatenate([t[c] for t in tables]) for c in COLUMNS}


def _boolean(text: str) -> bool:
    return text == "True"


def _write_atomic(path: Path, content: str | Callable[[IO[Any]], None], binary: bool = False) -> None:
    """Write ``content`` (text, or a function writing to the open file) to a temporary file, then rename it."""
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(descriptor, "wb" if binary else "w", **({} if binary else {"newline": ""})) as handle:
            if callable(content):
                content(handle)
            else:
                handle.write(content)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _read_json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.exists() else {}


def _run_record(config: ExperimentConfig, timings: dict[str, Any]) -> dict[str, Any]:
    packages = ("fearfield-skrl", "skrl", "gymnasium", "torch", "numpy")
    return {
        "fingerprint": config.fingerprint(),
        "versions": {"python": platform.python_version(), **{name: version(name) for name in packages}},
        "machine": {"platform": platform.platform(), "processor": platform.machine(), "cpus": os.cpu_count()},
        "timings": timings,
        "wall_seconds_total": sum(t["seconds"] for t in timings.values()),
    }
