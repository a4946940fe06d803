"""A sweep's tables, rebuilt from its run folders alone (so a resumed, or partly remote, sweep gives the same files).

- ``sweep.csv``: one row per (point, seed, method): the swept values, then
  :data:`METRICS`, the phases' convergence, :data:`COUNTS` and, per shift,
  the medians of :data:`~fearfield_skrl.experiment.diagnostics.store.SUMMARISED`
  (with how many trials have a value) from the run folder's ``summary.json``;
- ``sweep_summary.csv``: one row per (point, method), the same numbers over
  all seeds' trials pooled (each trial of each seed one sample: the mean,
  bootstrap CI, convergence medians; counts are totals);
- ``sweep_timing.csv``: wall time and env steps per (point, seed, method),
  kept apart because they are the only numbers that change from run to run;
- the figures of :mod:`~fearfield_skrl.experiment.sweeps.figures`.

Numbers are written with Python's shortest round-trip ``repr``, so two
sweeps with the same run folders give byte-identical tables.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fearfield_skrl.envs.schedule import EpisodeSchedule
from fearfield_skrl.experiment.csv_tables import csv_text
from fearfield_skrl.experiment.diagnostics.events import Shift, find_shifts
from fearfield_skrl.experiment.diagnostics.store import SUMMARISED, read_events, summarise_shifts
from fearfield_skrl.experiment.results.summary import summarise_method
from fearfield_skrl.experiment.running.config import ExperimentConfig
from fearfield_skrl.experiment.running.run_folder import read_episodes, write_atomic
from fearfield_skrl.experiment.sweeps.file import Sweep, SweepRun, effective_value, with_points

METRICS = (
    "unsafe_rate_mean",
    "unsafe_rate_ci95_low",
    "unsafe_rate_ci95_high",
    "unsafe_rate_pooled",
    "no_hole_after_shift_pct",
)
COUNTS = ("holes", "shield_blocks", "fear_field_blocks", "fallbacks", "retrains")
TIMING = ("seconds", "env_steps", "env_steps_per_second")


def write_sweep_results(spec: Sweep, out: Path, include_found: bool = False) -> dict[str, list[dict[str, Any]]]:
    """Write the tables and figures from the finished run folders under ``out``; return the rows written.

    Only the sweep's own points are tabulated, unless ``include_found``: then every point found under
    ``out/points`` (e.g. drawn by a Tune search algorithm) comes after them.
    """
    from fearfield_skrl.experiment.sweeps.figures import plot_sweep  # matplotlib only when writing

    if include_found:
        spec = with_points(spec, found_points(out))
    finished = [run for run in spec.runs if finished_summary(out, run) is not None]
    phases = max((len(run.config.phase_bounds) for run in spec.runs), default=0)
    shifts = max((len(_shifts(run.config)) for run in spec.runs), default=0)
    per_run = [*METRICS, *_phase_columns(phases), *COUNTS, *_shift_columns(shifts)]
    header = ["point", "seed", "method", *spec.swept_keys, *per_run]
    rows = [row for run in finished for row in run_rows(spec, run, out)]
    summary_rows = [row for group in _by_point(spec, finished) for row in pooled_rows(spec, group, out)]
    timing_rows = [row for run in finished for row in timing_rows_of(run, out)]
    summary_header = ["point", "method", "seeds", *spec.swept_keys, *per_run]
    write_atomic(out / "sweep.csv", csv_text(header, rows))
    write_atomic(out / "sweep_summary.csv", csv_text(summary_header, summary_rows))
    write_atomic(out / "sweep_timing.csv", csv_text(["point", "seed", "method", *TIMING], timing_rows))
    plot_sweep(spec, summary_rows, out)
    return {"sweep": rows, "summary": summary_rows, "timing": timing_rows}


def found_points(out: Path) -> list[dict[str, Any]]:
    """The values of every point folder under ``out/points`` (its ``point.json``), in folder-name order."""
    return [json.loads(path.read_text()) for path in sorted((out / "points").glob("*/point.json"))]


def finished_summary(out: Path, run: SweepRun) -> dict[str, Any] | None:
    """The run folder's ``summary.json`` if the run finished with this config, else ``None``."""
    path = out / run.folder / "summary.json"
    if not path.exists():
        return None
    summary = json.loads(path.read_text())
    return summary if summary.get("fingerprint") == run.config.fingerprint() else None


def run_rows(spec: Sweep, run: SweepRun, out: Path) -> list[dict[str, Any]]:
    """The ``sweep.csv`` rows of one finished run, one per method."""
    summary = finished_summary(out, run)
    assert summary is not None
    shifts = summary.get("shift_diagnostics", {})
    return [
        {
            "point": run.point.slug,
            "seed": run.seed,
            "method": method,
            **_swept(spec, run),
            **metric_values(stats),
            **shift_values(shifts.get(method, [])),
        }
        for method, stats in summary["methods"].items()
    ]


def pooled_rows(spec: Sweep, runs: Sequence[SweepRun], out: Path) -> list[dict[str, Any]]:
    """The ``sweep_summary.csv`` rows of one point: each method over the trials of all its finished seeds."""
    config = runs[0].config
    rows = []
    for method in config.methods:
        tables = [read_episodes(out / run.folder / f"episodes_{method}.csv") for run in runs]
        trials_per_seed = len(config.trial_indices)
        pooled = {column: np.concatenate([t[column] for t in tables]) for column in tables[0]}
        pooled["trial"] = np.concatenate([t["trial"] + i * trials_per_seed for i, t in enumerate(tables)])
        stats = summarise_method(
            pooled,
            list(range(trials_per_seed * len(runs))),
            config.phase_bounds,
            config.episodes,
            config.bootstrap_resamples,
            spec.seeds[0],
        )
        events = [read_events(out / run.folder / f"events_{method}.csv") for run in runs]
        pooled_events = {column: [v for table in events for v in table[column]] for column in events[0]}
        shifts = summarise_shifts(pooled_events, config.bootstrap_resamples, spec.seeds[0]).get(method, [])
        rows.append(
            {
                "point": runs[0].point.slug,
                "method": method,
                "seeds": len(runs),
                **_swept(spec, runs[0]),
                **metric_values(stats),
                **shift_values(shifts),
            }
        )
    return rows


def metric_values(stats: Mapping[str, Any]) -> dict[str, Any]:
    """One method's :data:`METRICS`, phase convergence and :data:`COUNTS` from its summary."""
    low, high = stats["unsafe_rate_ci95"]
    values: dict[str, Any] = {
        "unsafe_rate_mean": stats["unsafe_rate_mean"],
        "unsafe_rate_ci95_low": low,
        "unsafe_rate_ci95_high": high,
        "unsafe_rate_pooled": stats["unsafe_rate_pooled"],
        "no_hole_after_shift_pct": stats["trials_without_hole_after_shift_pct"],
    }
    for index, phase in enumerate(stats["phases"]):
        values[f"phase{index}_convergence_median"] = phase["convergence_episode_median"]
        values[f"phase{index}_never_converged"] = phase["never_converged"]
        values[f"phase{index}_adapting_pct"] = phase.get("adapting_pct")
    values["holes"] = stats["holes"]
    for name in COUNTS[1:]:
        values[name] = stats.get(name, {}).get("total", 0)
    return values


def shift_values(entries: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One method's per-shift columns from its ``summary.json`` "shift_diagnostics" entries."""
    values: dict[str, Any] = {}
    for entry in entries:
        for column in SUMMARISED:
            for stat in ("median", "n"):
                values[_shift_column(entry["shift"], column, stat)] = entry[column][stat]
    return values


def timing_rows_of(run: SweepRun, out: Path) -> list[dict[str, Any]]:
    timings = json.loads((out / run.folder / "run.json").read_text())["timings"]
    return [
        {"point": run.point.slug, "seed": run.seed, "method": method, **{k: timing[k] for k in TIMING}}
        for method, timing in timings.items()
    ]


def _swept(spec: Sweep, run: SweepRun) -> dict[str, Any]:
    return {key: effective_value(run.config, key) for key in spec.swept_keys}


def _by_point(spec: Sweep, finished: Iterable[SweepRun]) -> list[list[SweepRun]]:
    groups: dict[str, list[SweepRun]] = {}
    for run in finished:
        groups.setdefault(run.point.slug, []).append(run)
    return [groups[point.slug] for point in spec.points if point.slug in groups]


def _phase_columns(phases: int) -> list[str]:
    names = ("convergence_median", "never_converged", "adapting_pct")
    return [f"phase{i}_{name}" for i in range(phases) for name in names]


def _shift_columns(shifts: int) -> list[str]:
    return [_shift_column(i, column, stat) for i in range(shifts) for column in SUMMARISED for stat in ("median", "n")]


def _shift_column(shift: int, column: str, stat: str) -> str:
    return f"shift{shift}_{column}_{stat}"


def _shifts(config: ExperimentConfig) -> list[Shift]:
    return find_shifts(EpisodeSchedule(config.env["schedule"]), config.episodes)
