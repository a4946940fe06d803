"""Run a sweep: every (point, seed) as an ordinary run folder, on a local process pool or as Ray Tune trials.

The sweep folder holds ``sweep.yaml`` (the resolved sweep, with its seeds), ``points/<point>/seed-<s>/``
(one run folder each, made by :func:`~fearfield_skrl.experiment.running.run.run_experiment`,
so each resumes on its own and reruns alone with ``fearfield-reproduce --config
<folder>/config.yaml --out <folder>``) and the tables and figures that
:func:`~fearfield_skrl.experiment.sweeps.results.write_sweep_results` rebuilds
from those folders. A sweep run again keeps every finished run folder; a sweep of other seeds than the
folder's is refused (:func:`~fearfield_skrl.experiment.sweeps.file.check_folder_seeds`).

Backends:

- ``"local"``: a process pool of ``workers`` (default: the CPU count), forked
  from this process, each worker on one thread;
- ``"ray"``: each (point, seed) is a trial of a ``ray.tune.Tuner`` (``pip
  install fearfield-skrl[ray]``), on the cluster at ``address`` or on a local
  Ray with ``workers`` CPUs. A Tune search algorithm (e.g. ``OptunaSearch``)
  may be passed from Python with its ``param_space`` of dotted keys: each
  trial is then one point, run for every seed of the sweep.
- ``"submitit"``: one Slurm job array (submitit's ``map_array``, ``pip install
  fearfield-skrl[slurm]``) of the (point, seed) runs not finished yet, each array task on one thread, with
  the cluster settings of :class:`SlurmSettings` (its ``cluster="local"`` runs the array as local processes,
  as the tests do). Submitting again submits only what is not finished, so a killed array resumes.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import multiprocessing
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
import tqdm
import yaml

from fearfield_skrl.experiment.running.config import ENGINES, ConfigError
from fearfield_skrl.experiment.running.run import run_experiment
from fearfield_skrl.experiment.running.run_folder import RunFolderError, run_finished, write_atomic
from fearfield_skrl.experiment.sweeps.file import (
    BACKENDS,
    SWEEP_RECORD,
    Sweep,
    SweepError,
    SweepRun,
    check_folder_seeds,
    point_runs,
)
from fearfield_skrl.experiment.sweeps.results import write_sweep_results
from fearfield_skrl.experiment.sweeps.slurm import SlurmSettings

REPORTED = ("unsafe_rate_mean", "unsafe_rate_pooled", "trials_without_hole_after_shift_pct", "holes")
"""Per-method numbers each Tune trial reports (as ``<method>/<name>``)."""


def sweep(
    spec: Sweep,
    out: str | Path,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    force: bool = False,
    progress: bool = True,
    search_alg: Any = None,
    param_space: Mapping[str, Any] | None = None,
    num_samples: int = 1,
    metric: str | None = None,
    mode: str | None = None,
    engine: str | None = None,
    slurm: SlurmSettings | None = None,
) -> Path:
    """Run every (point, seed) of ``spec`` not yet finished under ``out``, then write the results; return ``out``.

    ``force`` reruns run folders that hold another config's results. ``search_alg``, ``param_space``,
    ``num_samples``, ``metric`` and ``mode`` go to Ray Tune (``backend="ray"`` only). A run that fails
    does not stop the others; :class:`SweepError` lists the failures after the results are written. A folder
    that ran other seeds than ``spec``'s is refused (:class:`ConfigError`) before any work.
    ``engine`` is the step loop of every run (default: the sweep file's, ``spec.engine``). ``slurm`` holds the
    cluster settings of ``backend="submitit"`` (default: :class:`SlurmSettings`'s).
    """
    engine = spec.engine if engine is None else engine
    if engine not in ENGINES:
        raise ConfigError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    spec = dataclasses.replace(spec, engine=engine)
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend {backend!r}; known: {list(BACKENDS)}")
    if search_alg is not None and backend != "ray":
        raise ConfigError("a Tune search algorithm needs backend='ray'")
    if slurm is not None and backend != "submitit":
        raise ConfigError("Slurm settings need backend='submitit'")
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    out = Path(out)
    check_folder_seeds(spec, out)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / SWEEP_RECORD, yaml.safe_dump(spec.to_dict(), sort_keys=False))
    if backend == "local":
        failed = _run_local(spec.runs, out, workers, force, progress, engine)
    elif backend == "submitit":
        failed = _run_submitit(spec.runs, out, force, progress, engine, slurm or SlurmSettings())
    else:
        tuning = {"search_alg": search_alg, "param_space": param_space, "num_samples": num_samples}
        failed = _run_ray(spec, out, workers, address, force, progress, metric=metric, mode=mode, **tuning)
    write_sweep_results(spec, out, include_found=search_alg is not None)
    if failed:
        raise SweepError(f"{len(failed)} run(s) failed (the rest are kept): " + "; ".join(failed))
    return out


def run_point(run: SweepRun, out: str | Path, force: bool, engine: str) -> dict[str, float]:
    """One (point, seed) into its run folder under ``out`` (resuming it) with the step loop ``engine``; the
    numbers a Tune trial reports."""
    folder = Path(out) / run.folder
    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(folder.parent / "point.json", json.dumps(run.point.values, indent=2))
    summary = run_experiment(
        run.config, folder, force=force, progress=False, log=_quiet, shift_pictures=False, engine=engine
    )
    return {f"{method}/{name}": float(stats[name]) for method, stats in summary["methods"].items() for name in REPORTED}


def single_threaded() -> None:
    """Run a worker on one thread: runs in parallel processes share the cores (torch's default of one thread
    per core in every process makes them wait on each other's spinning threads)."""
    torch.set_num_threads(1)


def _quiet(_: str) -> None:
    """Run folders of a sweep log nothing (the sweep's progress bar counts them)."""


def _run_local(
    runs: tuple[SweepRun, ...], out: Path, workers: int, force: bool, progress: bool, engine: str
) -> list[str]:
    """The runs on a pool of worker processes (one thread each); the failed runs' folders and errors.

    The workers are forked (fast: nothing is imported again), which is safe while this process runs no
    other threads: every worker is forked at the first submit, before the pool's manager thread and the
    progress bar's exist, and sets torch to one thread before any work, so no thread pool inherited from the
    parent is ever used. A process that runs Ray (its client's native threads, as a session opened for the
    Ray backend) must not fork: a forked worker that frees the copy of Ray's client crashes (SIGSEGV), so
    there the workers start from a fresh server process instead (:func:`worker_start_method`).
    """
    failed = []
    context = multiprocessing.get_context(worker_start_method())
    with concurrent.futures.ProcessPoolExecutor(workers, context, initializer=single_threaded) as pool:
        futures = {pool.submit(run_point, run, str(out), force, engine): run for run in runs}
        with tqdm.tqdm(total=len(runs), unit="run", desc="sweep", disable=not progress) as bar:
            for future in concurrent.futures.as_completed(futures):
                error = future.exception()
                if error is not None:
                    failed.append(f"{futures[future].folder}: {type(error).__name__}: {error}")
                bar.update(1)
    return sorted(failed)


def worker_start_method() -> str:
    """How the local backend starts its workers: ``"fork"``, or ``"forkserver"`` while Ray is initialised in
    this process (see :func:`_run_local`)."""
    ray = sys.modules.get("ray")
    return "forkserver" if ray is not None and ray.is_initialized() else "fork"


def _run_submitit(
    runs: tuple[SweepRun, ...], out: Path, force: bool, progress: bool, engine: str, slurm: SlurmSettings
) -> list[str]:
    """The runs not finished yet as one job array (the module docstring); the failed runs' folders and errors.
    Its logs go to ``out/submitit``."""
    try:
        import submitit
    except ImportError as error:
        raise ConfigError("backend 'submitit' needs submitit: pip install 'fearfield-skrl[slurm]'") from error
    pending = [run for run in runs if not _finished(out, run)]
    if not pending:
        return []
    executor = submitit.AutoExecutor(folder=out / "submitit" / "%j", cluster=slurm.cluster)
    executor.update_parameters(name="fearfield-sweep", **slurm.parameters())
    count = len(pending)
    jobs = executor.map_array(_array_task, pending, [str(out)] * count, [force] * count, [engine] * count)
    failed = []
    with tqdm.tqdm(total=count, unit="run", desc="sweep", disable=not progress) as bar:
        for run, job in zip(pending, jobs, strict=True):
            try:
                job.result()
            except Exception as error:  # a task's failure (its traceback is in its log)
                failed.append(f"{run.folder}: {type(error).__name__}: {error}")
            bar.update(1)
    return sorted(failed)


def _finished(out: Path, run: SweepRun) -> bool:
    """Whether the run's folder holds its finished results (a folder that does not validate is not finished:
    its task reports why, or with ``force`` runs again)."""
    try:
        return run_finished(out / run.folder, run.config)
    except RunFolderError:
        return False


def _array_task(run: SweepRun, out: str, force: bool, engine: str) -> dict[str, float]:
    """One task of the job array: :func:`run_point` on one thread."""
    single_threaded()
    return run_point(run, out, force, engine)


def _run_ray(
    spec: Sweep,
    out: Path,
    workers: int,
    address: str | None,
    force: bool,
    progress: bool,
    *,
    search_alg: Any,
    param_space: Mapping[str, Any] | None,
    num_samples: int,
    metric: str | None,
    mode: str | None,
) -> list[str]:
    try:
        import ray
        from ray import tune
    except ImportError as error:
        raise ConfigError("backend 'ray' needs Ray Tune: pip install 'fearfield-skrl[ray]'") from error
    if not ray.is_initialized():
        options = {"address": address} if address else {"num_cpus": workers}
        ray.init(**options, include_dashboard=False, log_to_driver=False, configure_logging=False)
    if search_alg is None:
        param_space = {"run": tune.grid_search([run.folder for run in spec.runs])}
    elif param_space is None:
        raise ConfigError("a Tune search algorithm needs a param_space of dotted keys (e.g. {'agent.n_steps': ...})")
    trainable = tune.with_parameters(_tune_trial, spec=spec, out=str(out.resolve()), force=force)
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": 1}),
        param_space=dict(param_space),
        tune_config=tune.TuneConfig(
            search_alg=search_alg,
            num_samples=num_samples,
            metric=metric,
            mode=mode,
            max_concurrent_trials=None if address else workers,
        ),
        run_config=tune.RunConfig(
            name="tune",
            storage_path=str((out / "ray").resolve()),
            verbose=1 if progress else 0,
        ),
    )
    results = tuner.fit()
    return sorted(f"trial {result.path}: {result.error}" for result in results if result.error is not None)


def _tune_trial(params: dict[str, Any], *, spec: Sweep, out: str, force: bool) -> None:
    """A Tune trial: one (point, seed) of the grid, or one sampled point for every seed (reports the mean)."""
    from ray import tune

    single_threaded()
    if "run" in params:
        run = next(run for run in spec.runs if run.folder == params["run"])
        tune.report(run_point(run, out, force, spec.engine))
        return
    reports = [run_point(run, out, force, spec.engine) for run in point_runs(spec, dict(params))]
    tune.report({name: sum(r[name] for r in reports) / len(reports) for name in reports[0]})
