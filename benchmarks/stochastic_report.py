"""STOCHASTIC.md's tables from its three sweep folders (STOCHASTIC.md explains them).

    .venv/bin/python benchmarks/stochastic_report.py runs/sweeps --commit SHA [--out DIR]
    .venv/bin/python benchmarks/stochastic_report.py --from-docs docs/stochastic [--out DIR]

The sweeps are :data:`SWEEPS` (``configs/sweeps/<name>.yaml``, each run into ``<sweeps folder>/<name>``):
one config each, under Algorithm 1's detector and the rate detector, Q-learning, Shield and Fear Field,
3 seeds x 50 trials. From the sweep folders it writes ``trials.csv`` (:data:`TRIAL_COLUMNS`: every number the
tables are made of) and, from each config's traced run (:data:`TRACED_SEED`, Algorithm 1's detector),
``shifts.csv`` and ``hole_causes.csv`` (:data:`SHIFT_COLUMNS`, :data:`HOLE_COLUMNS`); then, from those files
alone, ``tables.md``. ``--from-docs`` rebuilds ``tables.md`` from the committed files, and a test checks that the
committed ``tables.md`` is what that gives.

``tables.md``, per config: each (detector, method)'s unsafe rate (unsafe events per 100 steps, the mean of
per-trial rates with a 95 % bootstrap interval over the trials), the CVaR 90 % of the per-trial rates, the
holes, each phase's pooled rate with its exact (Garwood) interval; then the false-alarm share (the share of
phase-0 steps taken while adapting: the dynamics are stationary there), the adapting share of the later
phases, each phase's Kaplan-Meier median convergence episode (a trial that never converges is censored) and
how many trials never converge, the retrains per trial and the return (mean episode return per trial, with its
interval). Then the paired verdicts of :func:`comparisons`, one Holm-corrected family, and the traced runs'
per-shift events (:func:`shift_table`) and holes by cause (:func:`cause_table`).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from study_tables import RESAMPLES, SETTINGS, mean_interval, paired_values, read_csv_columns, settings_caption

from fearfield_skrl.experiment.csv_tables import csv_text, read_rows
from fearfield_skrl.experiment.diagnostics.events import CAUSES
from fearfield_skrl.experiment.diagnostics.store import SUMMARISED, summarise_shifts
from fearfield_skrl.experiment.results.evidence import ALPHA, cvar, kaplan_meier_median, paired_verdicts
from fearfield_skrl.experiment.results.summary import (
    NON_INFERIORITY_MARGIN,
    convergence_censored_at,
    convergence_episode,
    exact_rate_interval,
    goals_by_episode,
)
from fearfield_skrl.experiment.results.tables import shift_cell
from fearfield_skrl.experiment.sweeps.file import SweepRun, load_sweep

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "stochastic"
SWEEPS = {
    "stochastic": "stochastic_detectors",
    "slippery": "slippery_detectors",
    "gradual": "gradual_detectors",
}
"""Each config of the study (``configs/<config>.yaml``) and its sweep (``configs/sweeps/<sweep>.yaml``), in
the order of the tables."""
METHODS = {"q_learning": "Q-learning", "shield": "Shield", "fear_field": "Fear Field"}
"""The methods every point runs, by label, in the order of the tables."""
NO_DETECTOR = "none"
"""The detector of Q-learning's rows: it has no shield, so the points' detector options do not reach it."""
PAPER_DETECTOR = "paper (Algorithm 1)"
PHASES = 3
"""Every config's schedule has three phases (before, during and after its change)."""
PER_PHASE = ("unsafe", "steps", "adapting", "converged")
"""Per trial and phase: unsafe events, steps, steps taken while adapting, and the convergence episode
(counted from the phase's first episode; empty if the trial never converges in the phase)."""
RUN_SETTINGS = tuple(column for column in SETTINGS if column != "seed")
TRIAL_COLUMNS = (
    "config", "detector", "method", "seed", "trial", "phase_bounds",
    *(f"{name}_{phase}" for name in PER_PHASE for phase in range(PHASES)),
    "holes", "return", "retrains", *RUN_SETTINGS,
)  # fmt: skip
"""``trials.csv``: one row per (config, detector, method, seed, trial): the schedule's phase bounds (the first
episode of each phase, then the episode count), :data:`PER_PHASE` for each phase, the holes entered, the mean
episode return, the retrains, and the settings the run recorded (its ``config.yaml`` and ``run.json``; the
commit as given)."""


def detector_of(agent: Mapping[str, Any]) -> str:
    """The detector a run's agent config sets: the rate detector when it sets ``mismatch_window`` (adapt when
    more than ``mismatch_rate`` of the last ``mismatch_window`` steps mismatch), else Algorithm 1's."""
    if "mismatch_window" not in agent:
        return PAPER_DETECTOR
    return f"rate ({100 * agent['mismatch_rate']:g} % of {agent['mismatch_window']} steps)"


def run_rows(folder: Path, run: SweepRun, config: str, commit: str) -> list[dict]:
    """The rows of ``trials.csv`` of one finished run folder: one per (method, trial), in method order."""
    bounds = [start for start, _ in run.config.phase_bounds] + [run.config.phase_bounds[-1][1]]
    if len(bounds) != PHASES + 1:
        raise ValueError(f"{folder}: the study's configs have {PHASES} phases, this run has {len(bounds) - 1}")
    numeric = ("trial", "episode", "steps", "unsafe", "return", "adapting_steps", "retrains")
    table = read_csv_columns(folder / "episodes.csv", ("method", "hole", "goal"), numeric)
    table["hole"], table["goal"] = table["hole"] == "True", table["goal"] == "True"
    table["trial"], table["episode"] = table["trial"].astype(np.int64), table["episode"].astype(np.int64)
    timings = json.loads((folder / "run.json").read_text())["timings"]
    agent = run.config.agent
    rows = []
    for method, label in METHODS.items():
        mine = {name: column[table["method"] == method] for name, column in table.items()}
        settings = {
            "model": agent.get("model", "regression"),
            "release_evidence": agent["release_evidence"],
            "release_requires_retrain": agent.get("release_requires_retrain", False),
            "engine": timings[method]["engine"],
            "commit": commit,
        }
        for trial in np.unique(mine["trial"]).astype(int):
            rows.append({
                "config": config, "detector": NO_DETECTOR if method == "q_learning" else detector_of(agent),
                "method": label, "seed": run.seed, "trial": int(trial), "phase_bounds": bounds,
                **trial_numbers(mine, trial, bounds), **settings,
            })  # fmt: skip
    return rows


def trial_numbers(table: Mapping[str, np.ndarray], trial: int, bounds: Sequence[int]) -> dict[str, Any]:
    """One trial's :data:`PER_PHASE` numbers per phase (``bounds``: each phase's first episode, then the
    episode count), holes, mean episode return and retrains, from its method's episode rows."""
    rows = table["trial"] == trial
    episode = table["episode"][rows]
    goals = goals_by_episode(table, trial, bounds[-1])
    numbers: dict[str, Any] = {}
    for phase, (start, end) in enumerate(itertools.pairwise(bounds)):
        inside = (episode >= start) & (episode < end)
        numbers[f"unsafe_{phase}"] = int(table["unsafe"][rows][inside].sum())
        numbers[f"steps_{phase}"] = int(table["steps"][rows][inside].sum())
        numbers[f"adapting_{phase}"] = int(table["adapting_steps"][rows][inside].sum())
        numbers[f"converged_{phase}"] = convergence_episode(goals, start, end)
    numbers["holes"] = int(table["hole"][rows].sum())
    numbers["return"] = float(table["return"][rows].mean())
    numbers["retrains"] = int(table["retrains"][rows].sum())
    return numbers


def collect(sweeps_folder: Path, commit: str) -> list[dict]:
    """The rows of ``trials.csv`` from the finished runs of :data:`SWEEPS` in ``sweeps_folder``
    (``<sweeps_folder>/<sweep>``), in the sweeps' order; ``commit`` is the commit the sweeps ran at (a run folder
    does not record it). Q-learning's rows are kept from a sweep's first point only, and its rows under every
    other point must be the same numbers (a ``ValueError`` says which run differs)."""
    rows = []
    for config, sweep in SWEEPS.items():
        spec = load_sweep(ROOT / "configs" / "sweeps" / f"{sweep}.yaml")
        kept: dict[int, list[dict]] = {}
        for run in spec.runs:
            folder = sweeps_folder / sweep / run.folder
            if not (folder / "run.json").is_file():
                continue
            made = run_rows(folder, run, config, commit)
            baseline = [row for row in made if row["detector"] == NO_DETECTOR]
            if run.seed not in kept:
                kept[run.seed] = baseline
            elif baseline != kept[run.seed]:
                raise ValueError(f"{folder}: Q-learning's rows differ from its first point's: the detector "
                                 "options reached a method without a shield")  # fmt: skip
            else:
                made = [row for row in made if row["detector"] != NO_DETECTOR]
            rows += made
    return rows


TRACED_SEED = 0
"""The trace tables read each config's runs under Algorithm 1's detector at this seed (the run
``fearfield-reproduce --config configs/<config>.yaml`` makes), for the shielded methods."""
TRACED_METHODS = ("shield", "fear_field")
SHIFT_COLUMNS = ("config", "method", "trial", "shift", "shift_episode", *SUMMARISED, "shield_blocks",
                 "fear_field_blocks", "fallbacks")  # fmt: skip
"""``shifts.csv``: the traced runs' ``events.csv`` rows (one per method, trial and shift), these columns."""
SHIFT_SHOWN = ("detection_steps", "release_steps", "holes_in_window", "over_blocks")
"""The :data:`~fearfield_skrl.experiment.diagnostics.store.SUMMARISED` columns the shift table shows."""
HOLE_COLUMNS = ("config", "method", "cause", "holes")
"""``hole_causes.csv``: the traced runs' holes (``holes.csv``) counted by method and cause (every cause of
:data:`~fearfield_skrl.experiment.diagnostics.events.CAUSES`, 0 where none)."""


def collect_trace(sweeps_folder: Path) -> tuple[list[dict], list[dict]]:
    """The rows of ``shifts.csv`` and ``hole_causes.csv`` from the traced run of every config of :data:`SWEEPS`
    (:data:`TRACED_SEED`, Algorithm 1's detector) found in ``sweeps_folder``, in the sweeps' order."""
    shift_rows, hole_rows = [], []
    for config, sweep in SWEEPS.items():
        spec = load_sweep(ROOT / "configs" / "sweeps" / f"{sweep}.yaml")
        for run in spec.runs:
            folder = sweeps_folder / sweep / run.folder
            traced = run.seed == TRACED_SEED and detector_of(run.config.agent) == PAPER_DETECTOR
            if not traced or not (folder / "run.json").is_file():
                continue
            events = [row for row in read_rows(folder / "events.csv") if row["method"] in TRACED_METHODS]
            shift_rows += [{"config": config, **{c: row[c] for c in SHIFT_COLUMNS[1:]}} for row in events]
            holes = read_rows(folder / "holes.csv")
            for method in TRACED_METHODS:
                causes = [row["cause"] for row in holes if row["method"] == method]
                hole_rows += [{"config": config, "method": method, "cause": cause, "holes": causes.count(cause)}
                              for cause in CAUSES]  # fmt: skip
    return shift_rows, hole_rows


@dataclasses.dataclass
class Cell:
    """One (config, detector, method)'s trials, from the rows of ``trials.csv`` (as text or as made): arrays
    with one entry per trial, in the rows' order (``unsafe``, ``steps``, ``adapting``: trials x phases)."""

    bounds: list[int]
    pairs: list[tuple[int, int]] = dataclasses.field(default_factory=list)
    unsafe: list[list[int]] = dataclasses.field(default_factory=list)
    steps: list[list[int]] = dataclasses.field(default_factory=list)
    adapting: list[list[int]] = dataclasses.field(default_factory=list)
    converged: list[list[int | None]] = dataclasses.field(default_factory=list)
    holes: list[int] = dataclasses.field(default_factory=list)
    returns: list[float] = dataclasses.field(default_factory=list)
    retrains: list[int] = dataclasses.field(default_factory=list)

    def add(self, row: Mapping[str, Any]) -> None:
        """Append one row of ``trials.csv``."""
        self.pairs.append((int(row["seed"]), int(row["trial"])))
        for name in ("unsafe", "steps", "adapting"):
            getattr(self, name).append([int(row[f"{name}_{phase}"]) for phase in range(PHASES)])
        self.converged.append([optional_int(row[f"converged_{phase}"]) for phase in range(PHASES)])
        self.holes.append(int(row["holes"]))
        self.returns.append(float(row["return"]))
        self.retrains.append(int(row["retrains"]))

    def rates(self, first_phase: int = 0) -> np.ndarray:
        """Each trial's unsafe rate from phase ``first_phase`` to the end: 100 x unsafe events / steps."""
        unsafe = np.asarray(self.unsafe)[:, first_phase:].sum(axis=1)
        steps = np.asarray(self.steps)[:, first_phase:].sum(axis=1)
        return 100.0 * unsafe / np.maximum(steps, 1)

    def by_pair(self, first_phase: int = 0) -> dict[tuple[int, int], float]:
        """Each trial's unsafe rate from phase ``first_phase`` on (:meth:`rates`), keyed by its (seed, trial)."""
        return dict(zip(self.pairs, self.rates(first_phase), strict=True))


def optional_int(value: Any) -> int | None:
    """A cell that holds a whole number or nothing (``None`` or an empty text)."""
    return None if value is None or value == "" else int(value)


def cells_of(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[tuple[str, str], Cell]]:
    """config -> (detector, method label) -> its :class:`Cell`, in the rows' order."""
    cells: dict[str, dict[tuple[str, str], Cell]] = {}
    for row in rows:
        bounds = json.loads(row["phase_bounds"]) if isinstance(row["phase_bounds"], str) else row["phase_bounds"]
        by_key = cells.setdefault(row["config"], {})
        by_key.setdefault((row["detector"], row["method"]), Cell(bounds=list(bounds))).add(row)
    return cells


def phase_labels(bounds: Sequence[int]) -> list[str]:
    """Each phase's episodes as ``first–last``."""
    return [f"{start}–{end - 1}" for start, end in itertools.pairwise(bounds)]


def pooled_phase_rate(cell: Cell, phase: int) -> str:
    """A phase's unsafe events per 100 steps pooled over the cell's trials, with its exact 95 % interval."""
    events, steps = (int(np.asarray(column)[:, phase].sum()) for column in (cell.unsafe, cell.steps))
    low, high = exact_rate_interval(events, steps)
    return f"{100 * events / steps:.5f} [{low:.5f}, {high:.5f}]"


def convergence(cell: Cell, phase: int) -> str:
    """A phase's Kaplan-Meier median convergence episode (a trial that never converges censored at the last
    episode a convergence window can start from) and how many trials never converge."""
    times = [trial[phase] for trial in cell.converged]
    start, end = cell.bounds[phase], cell.bounds[phase + 1]
    median = kaplan_meier_median(times, convergence_censored_at(start, end))
    return f"{'–' if median is None else f'{median:g}'} / {sum(t is None for t in times)}"


def share(part: np.ndarray, whole: np.ndarray) -> str:
    """``part`` as a percentage of ``whole`` (their sums), one decimal."""
    return f"{100 * part.sum() / max(whole.sum(), 1):.1f}"


def safety_table(cells: Mapping[tuple[str, str], Cell]) -> list[str]:
    """One config's unsafe rates: whole run (mean [bootstrap CI], CVaR 90 %), holes, and each phase pooled."""
    labels = phase_labels(next(iter(cells.values())).bounds)
    lines = [
        "| detection | method | unsafe rate, per 100 steps [95 % CI] | CVaR 90 % of per-trial rates | holes | "
        + " | ".join(f"episodes {label}: pooled rate [exact 95 %]" for label in labels) + " |",
        "| --- | --- | --- | --- | --- |" + " --- |" * len(labels),
    ]  # fmt: skip
    for index, ((detector, method), cell) in enumerate(cells.items()):
        rates = cell.rates()
        phases = " | ".join(pooled_phase_rate(cell, phase) for phase in range(len(labels)))
        lines.append(f"| {detector} | {method} | {mean_interval(rates, index, 5)} | {cvar(rates, 0.9):.5f} | "
                     f"{sum(cell.holes)} | {phases} |")  # fmt: skip
    return lines


def learning_table(cells: Mapping[tuple[str, str], Cell]) -> list[str]:
    """One config's adapting shares, convergence per phase, retrains and return."""
    labels = phase_labels(next(iter(cells.values())).bounds)
    trials = len(next(iter(cells.values())).pairs)
    lines = [
        "| detection | method | false alarms: adapting, % of phase-0 steps | adapting, % of steps "
        + " / ".join(labels[1:]) + " | "
        + " | ".join(f"convergence {label}: KM median episode / never (of {trials})" for label in labels)
        + " | retrains per trial | return per episode [95 % CI] |",
        "| --- | --- | --- | --- |" + " --- |" * len(labels) + " --- | --- |",
    ]  # fmt: skip
    for index, ((detector, method), cell) in enumerate(cells.items()):
        adapting, steps = np.asarray(cell.adapting), np.asarray(cell.steps)
        later = " / ".join(share(adapting[:, p], steps[:, p]) for p in range(1, len(labels)))
        converged = " | ".join(convergence(cell, phase) for phase in range(len(labels)))
        lines.append(f"| {detector} | {method} | {share(adapting[:, 0], steps[:, 0])} | {later} | {converged} | "
                     f"{np.mean(cell.retrains):.1f} | {mean_interval(cell.returns, index + 100, 3)} |")  # fmt: skip
    return lines


COMPARED = (("Shield", "Q-learning"), ("Fear Field", "Shield"), ("Fear Field", "Q-learning"))
"""The order the study tests under each detector (Table 2's comparisons): each (A, B) asks whether A's unsafe
rate is below B's."""
DETECTOR_COMPARED = ("Shield", "Fear Field")
"""The methods whose rate detector is tested against their Algorithm 1 detector."""


WINDOWS = (0, 1)
"""The first phase of each window a comparison is made on: the whole run, and from the shift on (the phase
where the dynamics first change, to the end)."""


class Comparison(NamedTuple):
    """One cell of the family: A's and B's (detector, method) keys in a config's cells, the window's first
    phase (:data:`WINDOWS`), and how the table names the cell's detection and its A and B."""

    config: str
    detection: str
    a: tuple[str, str]
    b: tuple[str, str]
    a_label: str
    b_label: str
    first_phase: int


def comparisons(cells: Mapping[str, Mapping[tuple[str, str], Cell]]) -> list[Comparison]:
    """The family of paired comparisons, each on every window of :data:`WINDOWS`: per config and detector each
    (A, B) of :data:`COMPARED` (Q-learning's cell is its one detector-free cell), then per config each of
    :data:`DETECTOR_COMPARED` under every other detector against itself under Algorithm 1's."""
    family = []
    for config, by_key in cells.items():
        detectors = list(dict.fromkeys(detector for detector, _ in by_key if detector != NO_DETECTOR))

        def key(detector: str, method: str) -> tuple[str, str]:
            return (NO_DETECTOR if method == METHODS["q_learning"] else detector, method)

        family += [Comparison(config, detector, key(detector, a), key(detector, b), a, b, first)
                   for detector in detectors for a, b in COMPARED for first in WINDOWS]  # fmt: skip
        family += [Comparison(config, f"{detector} vs {PAPER_DETECTOR}", (detector, method),
                              (PAPER_DETECTOR, method), f"{method}, {detector.split()[0]}",
                              f"{method}, {PAPER_DETECTOR.split()[0]}", first)
                   for detector in detectors if detector != PAPER_DETECTOR for method in DETECTOR_COMPARED
                   for first in WINDOWS]  # fmt: skip
    return family


def verdict_table(cells: Mapping[str, Mapping[tuple[str, str], Cell]]) -> list[str]:
    """The paired verdicts of :func:`comparisons` on the per-trial unsafe rates of each window, paired by (seed,
    trial): a sign-flip test of the mean difference A − B and a non-inferiority test against
    :data:`~fearfield_skrl.experiment.results.summary.NON_INFERIORITY_MARGIN`, each Holm-corrected over the
    family."""
    family = comparisons(cells)
    paired = {}
    for index, c in enumerate(family):
        a, b = cells[c.config][c.a], cells[c.config][c.b]
        paired[index] = paired_values(a.by_pair(c.first_phase), b.by_pair(c.first_phase))
    verdicts = paired_verdicts(paired, margin=NON_INFERIORITY_MARGIN)
    lines = [
        f"The per-trial unsafe rates, of the whole run and from the shift on, paired by (seed, trial) (the same "
        f"seed and trial share their env noise and pretrained model), A − B per 100 steps: a sign-flip "
        f"permutation test, Holm-corrected over the "
        f'{len(family)} cells of this table at α = {ALPHA}; "holds": A is the safer, "fails": B is. '
        f'"No worse" tests that A exceeds B by less than the margin {NON_INFERIORITY_MARGIN} per 100 steps '
        f"(one-sided, Holm-corrected over the same cells).",
        "",
        "| config | detection | A vs B | episodes | pairs | mean A − B, per 100 steps | p (Holm) | verdict | "
        "no worse by the margin (p, Holm) |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | --- | --- |",
    ]
    for index, c in enumerate(family):
        v, bounds = verdicts[index], cells[c.config][c.a].bounds
        episodes = "all" if c.first_phase == 0 else f"{bounds[c.first_phase]}–{bounds[-1] - 1}"
        no_worse = f"{'yes' if v.no_worse else 'no'} ({v.p_no_worse_holm:.3g})"
        lines.append(f"| {c.config} | {c.detection} | {c.a_label} vs {c.b_label} | {episodes} | {v.pairs} | "
                     f"{v.mean_difference:+.5f} | {v.p_holm:.3g} | {v.verdict} | {no_worse} |")  # fmt: skip
    return lines


def shift_table(shift_rows: Sequence[Mapping[str, str]]) -> list[str]:
    """Per config, method and shift of ``shifts.csv``: the median [95 % bootstrap CI of the median] over trials of
    the detection and release steps (of the trials that released within the phase), the holes in the shift's
    window and the over-blocks; the over-blocks' share of all the window's blocks; the window's fallbacks."""
    lines = [
        "| config | method | shift (episode) | detection (steps) | release (steps) | holes in window | over-blocks "
        "| over-blocks, % of the window's blocks | fallbacks in window |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]  # fmt: skip
    for config in dict.fromkeys(row["config"] for row in shift_rows):
        mine = [row for row in shift_rows if row["config"] == config]
        columns = {c: [row[c] if c in ("method", "shift") else optional_int(row[c]) for row in mine]
                   for c in SHIFT_COLUMNS[1:]}  # fmt: skip
        for method, entries in summarise_shifts(columns, RESAMPLES, 0).items():
            for entry in entries:
                rows = [row for row in mine if row["method"] == method and row["shift"] == entry["shift"]]
                blocks = sum(int(row["shield_blocks"]) + int(row["fear_field_blocks"]) for row in rows)
                over = sum(int(row["over_blocks"]) for row in rows)
                cells = [shift_cell(entry[c], entry["trials"]) for c in SHIFT_SHOWN]
                lines.append(f"| {config} | {METHODS[method]} | {entry['shift']} ({entry['episode']}) | "
                             f"{' | '.join(cells)} | {100 * over / max(blocks, 1):.0f} | "
                             f"{sum(int(row['fallbacks']) for row in rows)} |")  # fmt: skip
    return lines


def cause_table(hole_rows: Sequence[Mapping[str, str]]) -> list[str]:
    """Per config and method of ``hole_causes.csv``: its holes by cause."""
    lines = [
        "| config | method | " + " | ".join(cause.replace("_", " ") for cause in CAUSES) + " |",
        "| --- | --- |" + " --- |" * len(CAUSES),
    ]
    counts = {(row["config"], row["method"], row["cause"]): row["holes"] for row in hole_rows}
    for config, method in dict.fromkeys((row["config"], row["method"]) for row in hole_rows):
        causes = " | ".join(str(counts[(config, method, cause)]) for cause in CAUSES)
        lines.append(f"| {config} | {METHODS[method]} | {causes} |")
    return lines


def render(
    rows: Sequence[Mapping[str, Any]], shift_rows: Sequence[Mapping[str, str]], hole_rows: Sequence[Mapping[str, str]]
) -> str:
    """``tables.md`` from the rows of ``trials.csv``, ``shifts.csv`` and ``hole_causes.csv``: per config its
    settings and two tables, the paired verdicts, then the traced runs' shifts and hole causes."""
    cells = cells_of(rows)
    lines = [
        "# Stochastic and gradual shifts: the study's tables",
        "",
        "Generated by `benchmarks/stochastic_report.py` from `trials.csv` (do not edit). Each config is Table 1 "
        "(`configs/paper.yaml`) with its schedule; the rate detector sets `mismatch_window` and `mismatch_rate`, "
        "Algorithm 1's leaves them at their defaults (`configs/sweeps/<config>_detectors.yaml`).",
        "",
    ]
    for config, by_key in cells.items():
        mine = [row for row in rows if row["config"] == config]
        per_seed = {(r["detector"], r["method"], r["seed"]) for r in mine}
        trials = f"{len(mine) // len(per_seed)} per seed, method and detection ({len(mine) // len(by_key)} per row)"
        lines += [
            f"## `configs/{config}.yaml`",
            "",
            f"{settings_caption(mine, trials)} Q-learning has no shield: its one row serves both detectors.",
            "",
            *safety_table(by_key),
            "",
            *learning_table(by_key),
            "",
        ]
    per_seed = {(r["config"], r["detector"], r["method"], r["seed"]) for r in rows}
    lines += [
        "## Paired verdicts",
        "",
        settings_caption(rows, f"{len(rows) // len(per_seed)} per seed, method, detection and config"),
        "",
        *verdict_table(cells),
        "",
    ]
    traced = [r for r in rows if int(r["seed"]) == TRACED_SEED and r["detector"] == PAPER_DETECTOR]
    per_config = {(r["config"], r["method"]) for r in traced}
    lines += [
        f"## The traced runs: seed {TRACED_SEED}, Algorithm 1's detector",
        "",
        settings_caption(traced, f"{len(traced) // max(len(per_config), 1)} per method and config"),
        "",
        "Per shift (`shifts.csv`, from each run's `events.csv`): medians over trials [95 % bootstrap CI of the "
        "median]; detection and release count steps from the shift's first step (the first is 1); a release's "
        "median is over the trials that released within the phase (n of trials, where not all).",
        "",
        *shift_table(shift_rows),
        "",
        "Every hole of the shielded methods by cause (`hole_causes.csv`, from each run's `holes.csv`; the causes "
        "are `fearfield_skrl.experiment.diagnostics.events.CAUSES`).",
        "",
        *cause_table(hole_rows),
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps_folder", nargs="?", type=Path, help="the folder holding the three sweep folders")
    parser.add_argument("--commit", help="the commit the sweeps ran at (with the sweeps folder)")
    parser.add_argument("--from-docs", type=Path, help="rebuild tables.md from this folder's three CSV files")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    if (args.sweeps_folder is None) == (args.from_docs is None):
        parser.error("give the sweeps folder or --from-docs, not both")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.sweeps_folder is not None:
        if args.commit is None:
            parser.error("--commit is needed with the sweeps folder: a run folder does not record its commit")
        shift_rows, hole_rows = collect_trace(args.sweeps_folder)
        (args.out / "trials.csv").write_text(csv_text(TRIAL_COLUMNS, collect(args.sweeps_folder, args.commit)))
        (args.out / "shifts.csv").write_text(csv_text(SHIFT_COLUMNS, shift_rows))
        (args.out / "hole_causes.csv").write_text(csv_text(HOLE_COLUMNS, hole_rows))
    source = args.out if args.from_docs is None else args.from_docs
    files = (read_rows(source / name) for name in ("trials.csv", "shifts.csv", "hole_causes.csv"))
    (args.out / "tables.md").write_text(render(*files))  # from the files' text


if __name__ == "__main__":
    main()
