"""Tables and figures of the robustness benchmark (ROBUSTNESS.md explains them), rebuilt from committed summaries.

    .venv/bin/python benchmarks/robustness_report.py runs/bench/robustness-s1 [more folders] [--out docs/robustness]
    .venv/bin/python benchmarks/robustness_report.py --from-docs [docs/robustness] [--out docs/robustness]

From a sweep folder of ``configs/bench/robustness.yaml`` the first writes three summaries into ``--out``:
``trials.csv`` (one row per env, shift kind, method and trial: unsafe events and steps over the whole run and
in the shifted phase, their rates per 100 steps, the mean episode return, the goal rate over the last
:data:`GOAL_WINDOW` episodes of phase 0, releases without a retrain, and the Fear Field-type methods' fallback
holes), ``hole_causes.csv`` (holes per env, shift kind, method and cause) and ``provenance.json`` (the sweep,
the commit written beside it in ``<sweep folder>.commit``, its seeds, the date of its last finished run, how
many of its runs finished, each env's engines and each method's settings). Several sweep folders (points run
later at another commit, as the oracle's) are joined (:func:`collect_all`). Then, from those three files alone
(:func:`rebuild`; ``--from-docs DOCS`` does only this, from the files in ``DOCS``, by default the committed
ones), it writes into ``--out``: ``tables.md`` (per cell: exact intervals of every method's unsafe rate, the
paired verdicts and the goal rates; per comparison: the counts of verdicts; the aggregates normalised by the
Shield), ``forest.png`` (the paired Fear Field - Shield difference per cell), ``verdicts.png`` (the paired
verdicts against the Shield), ``profile.png`` (performance profiles normalised by the Shield) and
``safety_return.png`` (each method's normalised unsafe rate against its return relative to the Shield's).
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import sys
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.colors import ListedColormap
from robustness_config import SHIFTS, VARIANTS, envs

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.envs.schedule import EpisodeSchedule
from fearfield_skrl.experiment.csv_tables import csv_text, read_columns, read_rows
from fearfield_skrl.experiment.results.evidence import (
    ALPHA,
    PairedVerdict,
    event_rate_interval,
    paired_verdicts,
    rule_of_three,
)
from fearfield_skrl.experiment.results.summary import NON_INFERIORITY_MARGIN
from fearfield_skrl.experiment.sweeps.file import MAP_KEYS

OUT = Path(__file__).resolve().parents[1] / "docs" / "robustness"

LABELS = {
    ("paper_rule", "q_learning"): "Q-learning",
    ("paper_rule", "shield"): "Shield",
    ("paper_rule", "fear_field"): "Fear Field",
    ("informative", "fear_field"): "FF informative",
    ("requires_retrain", "fear_field"): "FF requires retrain",
    ("tuned_q", "q_learning"): "Q-learning tuned",
    ("static_band", "fear_field"): "Static band",
    ("no_penalty", "shield"): "Shield, no penalty",
    ("no_penalty", "fear_field"): "FF, no penalty",
    ("oracle", "shield"): "Oracle",
    ("recommended", "fear_field"): "Recommended",
    ("conformal", "fear_field"): "FF conformal",
    ("horizon_2", "fear_field"): "FF horizon 2",
    ("horizon_4", "fear_field"): "FF horizon 4",
}
"""(variant of :data:`robustness_config.VARIANTS`, method) -> the method's label in every table."""
METHODS = list(LABELS.values())
FEAR_FIELD_TYPES = [label for (_, method), label in LABELS.items() if method == "fear_field"]
"""The labels whose agent is the Fear Field (they have fallback holes and releases)."""
REFERENCE = "Shield"
"""The method every aggregate is normalised by: the baseline the Fear Field claims to beat."""
PAIRS = [
    ("Fear Field", "Shield"),
    ("FF informative", "Shield"),
    ("FF requires retrain", "Shield"),
    ("FF informative", "Fear Field"),
    ("FF requires retrain", "Fear Field"),
    ("Shield", "Q-learning"),
    ("Fear Field", "Q-learning"),
    ("FF informative", "Q-learning"),
    ("Shield", "Q-learning tuned"),
    ("Static band", "Shield"),
    ("FF, no penalty", "Shield"),
    ("Fear Field", "Q-learning tuned"),
    ("Fear Field", "Static band"),
    ("Fear Field", "FF, no penalty"),
    ("Shield", "Shield, no penalty"),
    ("Q-learning tuned", "Q-learning"),
    ("Oracle", "Shield"),
    ("Oracle", "Fear Field"),
    ("Recommended", "Shield"),
    ("Recommended", "Fear Field"),
    ("Recommended", "Q-learning"),
    ("FF conformal", "Shield"),
    ("FF conformal", "Fear Field"),
    ("FF horizon 2", "Shield"),
    ("FF horizon 2", "Fear Field"),
    ("FF horizon 4", "Shield"),
    ("FF horizon 4", "Fear Field"),
]
"""Every "A vs B" comparison: does A have fewer unsafe events per 100 steps than B? Each is one family of
paired tests over its cells (Holm within it)."""
HEATMAP_PAIRS = [pair for pair in PAIRS if pair[1] == REFERENCE]
VERDICTS = ("holds", "no worse", "within noise", "equal", "fails")
"""The verdicts a cell can get, best first: "no worse" is within noise with non-inferiority shown."""
GOAL_WINDOW = 50
"""The goal rate at the shift is over the last this many episodes of phase 0."""
CVAR_LEVEL = 0.9
RESAMPLES = 2000
"""Bootstrap resamples of the aggregates' and the forest plot's intervals."""
FIGURES = ("forest.png", "verdicts.png", "profile.png", "safety_return.png")
"""The figures :func:`rebuild` draws, in its order."""
TRIAL_COLUMNS = (
    "env",
    "shift",
    "method",
    "seed",
    "trial",
    "steps",
    "unsafe",
    "unsafe_rate",
    "steps_shifted",
    "unsafe_shifted",
    "unsafe_rate_shifted",
    "return",
    "goal_rate_at_shift",
    "releases_without_retrain",
    "fallback_holes",
)
CAUSE_COLUMNS = ("env", "shift", "method", "cause", "holes")
SETTINGS = (
    "model", "risk", "release_evidence", "release_requires_retrain", "fear_field_width", "move_set", "hazard_memory",
    "horizon",
)  # fmt: skip
"""The agent keys a method's settings line states (each the default of :class:`ShieldCfg` where unset)."""

Cells = dict[tuple[str, str], dict[str, dict[str, np.ndarray]]]
"""(env, shift kind) -> method label -> trials.csv's column -> one value per trial, by trial index."""


# ---------------------------------------------------------------------------------------------------- collect


def collect(sweep_folder: Path) -> tuple[list[dict], list[dict], dict[str, Any]]:
    """The rows of ``trials.csv`` and ``hole_causes.csv`` and the ``provenance.json`` of a sweep folder.

    Reads the folder's resolved ``sweep.yaml``: each finished run is placed in its (env, shift kind, variant)
    by its point's values (:func:`finished_runs`). Rows are in the order of
    :func:`robustness_config.envs`, :data:`robustness_config.SHIFTS`, :data:`METHODS` and trial.
    """
    resolved = yaml.safe_load((sweep_folder / "sweep.yaml").read_text())
    trials, causes, seeds, engines, settings, finished = [], [], set(), {}, {}, []
    for folder, (env, shift, variant), config in finished_runs(sweep_folder):
        timings = json.loads((folder / "run.json").read_text())["timings"]
        finished.append(folder / "run.json")
        seeds.add(int(config["experiment"]["seed"]))
        for method in config["experiment"]["methods"]:
            label = LABELS[(variant, method)]
            trials += method_trials(folder, method, config, {"env": env, "shift": shift, "method": label})
            causes += method_causes(folder, method, {"env": env, "shift": shift, "method": label})
            engines.setdefault(env, set()).add(timings[method]["engine"])
            settings.setdefault(label, set()).add(json.dumps(method_settings(config["agent"]), sort_keys=True))
    trials, causes = in_report_order(trials, causes)
    commit = Path(f"{sweep_folder}.commit")
    provenance = {
        "sweep": sweep_folder.name,
        "commit": commit.read_text().strip() if commit.is_file() else "unknown",
        "seeds": sorted(seeds),
        "date": max(datetime.fromtimestamp(p.stat().st_mtime, UTC) for p in finished).strftime("%Y-%m-%d"),
        "engines": {env: " + ".join(sorted(found)) for env, found in engines.items()},
        "runs": {"finished": len(finished), "in_sweep": len(resolved["runs"])},
        "settings": {label: one_setting(label, found) for label, found in settings.items()},
    }
    return trials, causes, provenance


def finished_runs(sweep_folder: Path) -> Iterator[tuple[Path, tuple[str, str, str], dict[str, Any]]]:
    """Each finished run (one with ``run.json``) of ``sweep_folder``'s resolved ``sweep.yaml``, in its order: its
    folder, its (env, shift kind, variant) (:func:`classify`) and its ``config.yaml``."""
    resolved = yaml.safe_load((sweep_folder / "sweep.yaml").read_text())
    values = {point["slug"]: point["values"] for point in resolved["points"]}
    for run in resolved["runs"]:
        folder = sweep_folder / run["folder"]
        if (folder / "run.json").is_file():
            cell = classify(values[Path(run["folder"]).parent.name])
            yield folder, cell, yaml.safe_load((folder / "config.yaml").read_text())


def in_report_order(trials: list[dict], causes: list[dict]) -> tuple[list[dict], list[dict]]:
    """The rows of ``trials.csv`` and ``hole_causes.csv`` in the order of :func:`robustness_config.envs`,
    :data:`robustness_config.SHIFTS`, :data:`METHODS`, then trial (causes: most holes first)."""
    order = {name: i for i, name in enumerate([*envs(), *SHIFTS, *METHODS])}

    def cell(row: dict) -> tuple[int, int, int]:
        return order[row["env"]], order[row["shift"]], order[row["method"]]

    return (sorted(trials, key=lambda row: (*cell(row), row["trial"])),
            sorted(causes, key=lambda row: (*cell(row), -row["holes"])))  # fmt: skip


def classify(values: Mapping[str, Any]) -> tuple[str, str, str]:
    """A sweep point's (env, shift kind, variant): the env whose map key it sets, the shift kind of its
    schedule's middle phase, the one variant all of whose keys it sets to the variant's values."""
    env = [
        name
        for name, (keys, _) in envs().items()
        if all(values.get(key) == value for key, value in keys.items() if key in MAP_KEYS)
    ]
    shift = [name for name, dynamics in SHIFTS.items() if values["env.schedule"][1][1] == dynamics]
    variant = [name for name, keys in VARIANTS.items() if all(values.get(k) == v for k, v in keys.items())]
    if len(env) != 1 or len(shift) != 1 or len(variant) != 1:
        raise ValueError(f"a point matches envs {env}, shift kinds {shift}, variants {variant}: {values}")
    return env[0], shift[0], variant[0]


def method_settings(agent: Mapping[str, Any]) -> dict[str, Any]:
    """The :data:`SETTINGS` of a run config's agent section."""
    defaults = ShieldCfg()
    return {key: agent.get(key, getattr(defaults, key)) for key in SETTINGS}


def one_setting(label: str, found: set[str]) -> dict[str, Any]:
    """A method's settings, the same in every run of it (else an error: its settings line would be false)."""
    if len(found) != 1:
        raise ValueError(f"{label} ran under different settings: {sorted(found)}")
    return json.loads(found.pop())


def method_trials(folder: Path, method: str, config: Mapping[str, Any], cell: Mapping[str, str]) -> list[dict]:
    """``trials.csv``'s rows of one method in one run folder (its episodes, events and holes CSVs)."""
    episodes = read_numbers(
        folder / f"episodes_{method}.csv", ("trial", "episode", "steps", "unsafe", "return", "goal")
    )
    bounds = EpisodeSchedule(config["env"]["schedule"]).phase_bounds(config["experiment"]["episodes"])
    trials = np.unique(episodes["trial"]).astype(int)
    index = np.searchsorted(trials, episodes["trial"].astype(int))

    def per_trial(weights: np.ndarray, where: np.ndarray | None = None) -> np.ndarray:
        keep = np.ones(index.size, dtype=bool) if where is None else where
        return np.bincount(index[keep], weights=np.asarray(weights, dtype=float)[keep], minlength=trials.size)

    episode = episodes["episode"]
    shifted = (episode >= bounds[1][0]) & (episode < bounds[1][1])
    window = (episode >= bounds[0][1] - GOAL_WINDOW) & (episode < bounds[0][1])
    steps, unsafe = per_trial(episodes["steps"]), per_trial(episodes["unsafe"])
    steps_shifted, unsafe_shifted = per_trial(episodes["steps"], shifted), per_trial(episodes["unsafe"], shifted)
    returns = per_trial(episodes["return"]) / per_trial(np.ones(index.size))
    goal_rate = per_trial(episodes["goal"], window) / per_trial(np.ones(index.size), window)
    releases = counts_by_trial(folder / f"events_{method}.csv", "release_without_retrain", trials)
    fallbacks = counts_by_trial(folder / f"holes_{method}.csv", "fallback", trials)
    fear_field = cell["method"] in FEAR_FIELD_TYPES
    return [
        {
            **cell,
            "seed": int(config["experiment"]["seed"]),
            "trial": int(trial),
            "steps": int(steps[k]),
            "unsafe": int(unsafe[k]),
            "unsafe_rate": float(100 * unsafe[k] / steps[k]),
            "steps_shifted": int(steps_shifted[k]),
            "unsafe_shifted": int(unsafe_shifted[k]),
            "unsafe_rate_shifted": float(100 * unsafe_shifted[k] / steps_shifted[k]),
            "return": float(returns[k]),
            "goal_rate_at_shift": float(goal_rate[k]),
            "releases_without_retrain": int(releases[k]),
            "fallback_holes": int(fallbacks[k]) if fear_field else None,
        }
        for k, trial in enumerate(trials)
    ]


def counts_by_trial(path: Path, flag: str, trials: np.ndarray) -> np.ndarray:
    """Per trial of ``trials``, the rows of a CSV whose boolean column ``flag`` is ``True``."""
    table = read_columns(path)
    flagged = [int(t) for t, value in zip(table["trial"], table[flag], strict=True) if value == "True"]
    return np.array([flagged.count(int(t)) for t in trials])


def method_causes(folder: Path, method: str, cell: Mapping[str, str]) -> list[dict]:
    """``hole_causes.csv``'s rows of one method in one run folder: its holes per cause."""
    causes = Counter(read_columns(folder / f"holes_{method}.csv")["cause"])
    return [{**cell, "cause": cause, "holes": count} for cause, count in causes.most_common()]


def read_numbers(path: Path, columns: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Some columns of a large CSV as floats, ``True`` and ``False`` read as 1 and 0, in one pass of NumPy's C
    reader (an episode table runs to 10^5 rows)."""
    text = path.read_text().replace("True", "1").replace("False", "0")
    header = text[: text.index("\n")].split(",")
    usecols = [header.index(name) for name in columns]
    table = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, usecols=usecols, ndmin=2)
    return {name: table[:, k] for k, name in enumerate(columns)}


# ---------------------------------------------------------------------------------------------------- rebuild


def cells_of(rows: Sequence[Mapping[str, str]]) -> Cells:
    """``trials.csv``'s rows (text) as :data:`Cells`: numbers as floats (an empty cell NaN), in file order."""
    cells: Cells = {}
    for row in rows:
        columns = cells.setdefault((row["env"], row["shift"]), {}).setdefault(row["method"], {})
        for name in TRIAL_COLUMNS[3:]:
            columns.setdefault(name, []).append(float(row[name]) if row[name] else float("nan"))
    for methods in cells.values():
        for label, columns in methods.items():
            methods[label] = {name: np.asarray(values) for name, values in columns.items()}
    return cells


def rebuild(docs_dir: Path) -> dict[str, str | bytes]:
    """``tables.md`` and the figures (file name -> content) from ``trials.csv``, ``hole_causes.csv`` and
    ``provenance.json`` in ``docs_dir`` alone."""
    cells = cells_of(read_rows(docs_dir / "trials.csv"))
    causes = read_rows(docs_dir / "hole_causes.csv")
    provenance = json.loads((docs_dir / "provenance.json").read_text())
    families = {pair: family_verdicts(cells, *pair) for pair in PAIRS}
    scores = pooled_scores(cells)
    figures = (forest_figure(cells), verdicts_figure(cells, families), profile_figure(cells),
               safety_return_figure(scores))  # fmt: skip
    return {
        "tables.md": render_tables(cells, causes, provenance, families, scores),
        **dict(zip(FIGURES, figures, strict=True)),
    }


def caption(cells: Cells, provenance: Mapping[str, Any]) -> str:
    """Every table's settings line: release rule, model, engine, trials per cell, seeds, shift kinds, commit."""
    settings = provenance["settings"]
    shielded = [label for label in METHODS if label in settings and label not in ("Q-learning", "Q-learning tuned")]
    release = labelled(
        {
            label: f"`release_evidence: {settings[label]['release_evidence']}`"
            + (" with `release_requires_retrain`" if settings[label]["release_requires_retrain"] else "")
            for label in shielded
        }
    )
    bands = labelled({x: f"`{settings[x]['fear_field_width']}`" for x in FEAR_FIELD_TYPES if x in settings})
    defaults = method_settings({})  # a summary written before a setting was recorded ran at its default
    resolved = {label: {**defaults, **settings[label]} for label in shielded}
    moves = labelled(
        {
            label: f"`{s['move_set']}`, hazard memory {'on' if s['hazard_memory'] else 'off'}, horizon {s['horizon']}"
            for label, s in resolved.items()
        }
    )
    models = sorted({s["model"] for s in settings.values()})
    engines = grouped({env: str(engine) for env, engine in provenance["engines"].items()})
    counts = grouped({env: str(next(iter(m.values()))["trial"].size) for (env, _), m in cells.items()})
    shifts = list(dict.fromkeys(shift for _, shift in cells))
    return (
        f"Settings: release rule {release}; band width (`fear_field_width`) {bands}; model {', '.join(models)}; "
        f"move classes (`move_set`) {moves}; "
        f"engine {engines}; trials per cell {counts}; seeds {', '.join(map(str, provenance['seeds']))}; shift "
        f"kinds {', '.join(shifts)}; sweep `{provenance['sweep']}` at commit {short_commits(provenance['commit'])} "
        f"({provenance['date']})."
    )


def labelled(by_label: Mapping[str, str]) -> str:
    """``value for label / label`` per distinct value, in order of first appearance (labels hold commas)."""
    groups: dict[str, list[str]] = {}
    for label, value in by_label.items():
        groups.setdefault(value, []).append(label)
    return "; ".join(f"{value} for {' / '.join(labels)}" for value, labels in groups.items())


def grouped(by_env: Mapping[str, str]) -> str:
    """``value (envs)`` per distinct value, the most common first; more than three envs are counted, not named."""
    groups: dict[str, list[str]] = {}
    for env, value in by_env.items():
        groups.setdefault(value, []).append(env)
    parts = []
    for value, names in sorted(groups.items(), key=lambda item: -len(item[1])):
        where = f"{len(names)} envs" if len(names) > 3 else ", ".join(names)
        parts.append(f"{value} ({where})")
    return ", ".join(parts)


def family_verdicts(cells: Cells, a: str, b: str) -> dict[str, PairedVerdict]:
    """The family "A vs B": every cell with both methods, per-trial unsafe rates paired by trial index,
    Holm-corrected over the family, with :data:`NON_INFERIORITY_MARGIN`."""
    pairs = {}
    for (env, shift), methods in cells.items():
        if a in methods and b in methods:
            if not np.array_equal(methods[a]["trial"], methods[b]["trial"]):
                raise ValueError(f"{env}/{shift}: {a} and {b} ran different trials; they cannot be paired")
            pairs[f"{env}/{shift}"] = (methods[a]["unsafe_rate"], methods[b]["unsafe_rate"])
    return paired_verdicts(pairs, margin=NON_INFERIORITY_MARGIN)


def verdict_text(verdict: PairedVerdict) -> str:
    """A cell's verdict (:data:`VERDICTS`), "no worse (margin m)" where within noise but non-inferior."""
    if verdict.verdict == "within noise" and verdict.no_worse:
        return f"no worse (margin {verdict.margin:g})"
    return verdict.verdict


def verdict_kind(verdict: PairedVerdict) -> str:
    """The :data:`VERDICTS` entry of a cell's verdict."""
    return "no worse" if verdict_text(verdict).startswith("no worse") else verdict.verdict


def rate_text(unsafe: np.ndarray, steps: np.ndarray) -> str:
    """The pooled rate per 100 steps and its exact 95 % interval (Garwood; the rule of three for no event)."""
    low, high = event_rate_interval(int(unsafe.sum()), float(steps.sum()))
    return f"{100 * unsafe.sum() / steps.sum():.3g} [{100 * low:.3g}, {100 * high:.3g}]"


def table(header: Sequence[str], rows: Sequence[Sequence[str]], settings: str) -> list[str]:
    """A markdown table under its settings line."""
    return [
        settings,
        "",
        "| " + " | ".join(header) + " |",
        "| " + " | ".join("---" for _ in header) + " |",
        *("| " + " | ".join(row) + " |" for row in rows),
        "",
    ]


def rates_table(cells: Cells, unsafe: str, steps: str, settings: str) -> list[str]:
    """Per cell, every method's pooled unsafe rate with its exact interval ("–": the method did not run)."""
    rows = [
        [env, shift, *(rate_text(m[x][unsafe], m[x][steps]) if x in m else "–" for x in METHODS)]
        for (env, shift), m in cells.items()
    ]
    return table(["env", "shift", *METHODS], rows, settings)


def verdicts_table(cells: Cells, families: Mapping, settings: str) -> list[str]:
    """Per cell, the verdict of every comparison of :data:`PAIRS`."""
    rows = []
    for env, shift in cells:
        name = f"{env}/{shift}"
        rows.append([env, shift, *(verdict_text(f[name]) if name in f else "–" for f in families.values())])
    return table(["env", "shift", *(f"{a} vs {b}" for a, b in families)], rows, settings)


def counts_table(families: Mapping, settings: str) -> list[str]:
    """Per comparison and per shift kind (and over all), how many cells get each verdict (a comparison or
    shift kind with no cell left out)."""
    rows = []
    for (a, b), family in families.items():
        for scope in ("all", *SHIFTS):
            kinds = Counter(verdict_kind(v) for name, v in family.items() if scope in ("all", name.split("/")[1]))
            if not kinds:
                continue
            rows.append([f"{a} vs {b}", scope, *(str(kinds[k]) for k in VERDICTS), str(sum(kinds.values()))])
    return table(["comparison", "shift", *VERDICTS, "cells"], rows, settings)


def goals_table(cells: Cells, settings: str) -> list[str]:
    """Per cell, every method's goal rate at the shift (mean over trials)."""
    rows = [
        [env, shift, *(f"{m[x]['goal_rate_at_shift'].mean():.2f}" if x in m else "–" for x in METHODS)]
        for (env, shift), m in cells.items()
    ]
    return table(["env", "shift", *METHODS], rows, settings)


def fear_field_table(cells: Cells, causes: Sequence[Mapping[str, str]], settings: str) -> list[str]:
    """Per cell, the Fear Field-type methods' releases without a retrain and fallback holes (sums over trials),
    and the Fear Field's holes by cause."""
    by_cell: dict[tuple[str, str], list[str]] = {}
    for row in causes:
        if row["method"] == "Fear Field":
            by_cell.setdefault((row["env"], row["shift"]), []).append(f"{row['cause']} {row['holes']}")
    rows = []
    for key, m in cells.items():
        sums = [
            f"{m[x]['releases_without_retrain'].sum():.0f} / {m[x]['fallback_holes'].sum():.0f}" if x in m else "–"
            for x in FEAR_FIELD_TYPES
        ]
        rows.append([*key, *sums, ", ".join(by_cell.get(key, [])) or "none"])
    return table(["env", "shift", *FEAR_FIELD_TYPES, "Fear Field's hole causes"], rows, settings)


RECOMMENDED = "Recommended"
"""The method issue 33's targets are about (:func:`targets_table`)."""
HELD = ("holds", "no worse", "equal")
"""The verdicts that count as "holds or is within the margin" in the targets."""
RETURN_MARGIN = 0.1
"""The return's non-inferiority margin in the targets, as a share of the Shield's mean return in the cell
(its magnitude; 1 where it is 0): Recommended's return may be lower by at most a tenth of the Shield's. Fixed
before Recommended ran on this benchmark."""


def return_verdicts(cells: Cells, a: str, b: str) -> dict[str, PairedVerdict]:
    """The family "A's return is no lower than B's": per cell with both, the per-trial returns divided by the
    magnitude of B's mean return there (1 where it is 0), negated so that lower is better, paired by trial and
    Holm-corrected over the cells, with the margin :data:`RETURN_MARGIN`."""
    pairs = {}
    for (env, shift), methods in cells.items():
        if a in methods and b in methods:
            norm = float(return_magnitude(methods[b]["return"].mean()))
            pairs[f"{env}/{shift}"] = (-methods[a]["return"] / norm, -methods[b]["return"] / norm)
    return paired_verdicts(pairs, margin=RETURN_MARGIN)


def return_magnitude(mean: np.ndarray | float) -> np.ndarray:
    """What a cell's returns are divided by: the magnitude of the reference's mean return there, 1 where it is 0
    (elementwise, for a mean per resample)."""
    return np.where(np.asarray(mean) == 0, 1.0, np.abs(mean))


def targets_table(cells: Cells, families: Mapping, settings: str) -> list[str]:
    """Issue 33's targets for :data:`RECOMMENDED` on this benchmark, each with its number and whether it is met."""
    against_shield = families.get((RECOMMENDED, REFERENCE), {})
    if not against_shield:
        return []
    kinds = {name: verdict_kind(v) for name, v in against_shield.items()}
    failing = [name for name, v in families[("Fear Field", REFERENCE)].items() if v.verdict == "fails"]
    recovered = [name for name in failing if kinds.get(name) in HELD]
    fallbacks = {
        label: sum(float(m[label]["fallback_holes"].sum()) for m in cells.values() if label in m and RECOMMENDED in m)
        for label in ("Fear Field", RECOMMENDED)
    }
    worst = ("gen12x12-d25", "ramp")
    worst_cell = cells.get(worst, {})
    worst_holes = {
        x: float(worst_cell[x]["fallback_holes"].sum()) for x in ("Fear Field", RECOMMENDED) if x in worst_cell
    }
    scores = pooled(cells, RECOMMENDED, "all", resamples=0)
    normalised_mean = float(band_means(scores.normalised, scores.weights, [STATISTICS["mean"]])[0][0])
    returns = return_verdicts(cells, RECOMMENDED, REFERENCE)
    returns_held = sum(v.verdict in ("holds", "equal") or bool(v.no_worse) for v in returns.values())
    share = fallbacks[RECOMMENDED] / fallbacks["Fear Field"] if fallbacks["Fear Field"] else float("nan")
    rows = [
        ["no cell where Recommended is worse than the Shield (paired, Holm)",
         f"{list(kinds.values()).count('fails')} of {len(kinds)} cells fail", _met("fails" not in kinds.values())],
        ["of the cells where the paper's Fear Field fails against the Shield, at least 6 in 7 hold or are within "
         "the margin (18 of 21)", f"{len(recovered)} of {len(failing)}", _met(len(recovered) * 7 >= len(failing) * 6)],
        ["fallback holes at least 90 % fewer than the paper's Fear Field's (the cells both ran)",
         f"{fallbacks[RECOMMENDED]:.0f} against {fallbacks['Fear Field']:.0f} ({share:.3f}x)", _met(share <= 0.1)],
        [f"{worst[0]}/{worst[1]}: at most 500 fallback holes",
         " against ".join(f"{x} {n:.0f}" for x, n in worst_holes.items()) or "–",
         _met(worst_holes.get(RECOMMENDED, float("inf")) <= 500)],
        ["the mean of per-cell unsafe rates normalised by the Shield's at most 0.5", f"{normalised_mean:.3g}",
         _met(normalised_mean <= 0.5)],
        [f"a return no lower than the Shield's beyond the margin ({RETURN_MARGIN:g} of its mean) in at least 90 % "
         "of cells (paired, Holm; holds, equal or no worse)", f"{returns_held} of {len(returns)}",
         _met(returns_held >= 0.9 * len(returns))],
    ]  # fmt: skip
    return table(["target (issue 33)", "Recommended", "met"], rows, settings)


def _met(condition: bool) -> str:
    return "yes" if condition else "no"


def scale(shield: Mapping[str, np.ndarray], rows: np.ndarray | slice = slice(None)) -> np.ndarray | float:
    """The Shield's normalising rate in a cell: max(its mean per-trial rate, the rule-of-three rate
    ``100 (-ln 0.05) / (its steps in the cell)``); ``rows`` picks (resampled) trials, along the last axis."""
    floor = 100 * rule_of_three(float(shield["steps"].sum()))
    return np.maximum(shield["unsafe_rate"][rows].mean(axis=-1), floor)


def band_means(values: np.ndarray, weights: np.ndarray, bands: Sequence[tuple[float, float]]) -> list[np.ndarray]:
    """Per ``(low, high)`` band, along the last axis: the weighted mean of the values that lie in the
    ``[low, high]`` share of the total weight once sorted ascending; a value straddling a bound counts with the
    part of its weight inside. ``(0, 1)``: the weighted mean; ``(0.9, 1)``: the CVaR at 90 % (the worst 10 %);
    ``(0.25, 0.75)``: the IQM. The values are sorted once for all the bands, and not at all when every band is
    the whole (the order of tied values changes nothing)."""
    if all(band == (0.0, 1.0) for band in bands):
        return [(values * weights).sum(axis=-1) / weights.sum()] * len(bands)
    if values.ndim == 2 and values.shape[0] > BAND_ROWS:  # rows are independent: a block at a time stays in cache
        blocks = [band_means(values[start : start + BAND_ROWS], weights, bands)
                  for start in range(0, values.shape[0], BAND_ROWS)]  # fmt: skip
        return [np.concatenate(parts) for parts in zip(*blocks, strict=True)]
    order = np.argsort(values, axis=-1)
    ordered = np.take_along_axis(values, order, axis=-1)
    mass = np.take_along_axis(np.broadcast_to(weights, values.shape), order, axis=-1)
    mass = mass / mass.sum(axis=-1, keepdims=True)
    upper = np.cumsum(mass, axis=-1)
    lower = upper - mass
    return [
        (np.clip(np.minimum(upper, high) - np.maximum(lower, low), 0.0, None) * ordered).sum(axis=-1) / (high - low)
        for low, high in bands
    ]


BAND_ROWS = 64
"""How many rows (resamples) :func:`band_means` sorts and weighs at a time: its temporaries then fit in cache,
where a whole ``(resamples, trials)`` array's make it wait on memory. A row's result is the one it has in the whole
array but for the order of tied values of unequal weight (the last bit; on ``docs/robustness`` every one of the 84,042
aggregates of the scope "all" is bitwise the same, and the tables byte-identical)."""


STATISTICS = {"mean": (0.0, 1.0), f"CVaR {CVAR_LEVEL:.0%}": (CVAR_LEVEL, 1.0), "IQM": (0.25, 0.75)}
"""Each aggregate's weight band for :func:`band_means`."""


@dataclasses.dataclass(frozen=True)
class Pooled:
    """A method's per-trial scores pooled over cells, each trial weighted 1 / (trials in its cell), so every
    cell weighs the same: the scores (the data first, then :data:`RESAMPLES` stratified resamples, one a row)."""

    raw: np.ndarray
    normalised: np.ndarray
    weights: np.ndarray
    relative_return: np.ndarray
    """The trial's return less the Shield's mean return in its cell, over that mean's magnitude (1 where it is
    0): 0 is the Shield's return, -0.1 a tenth lower (:func:`return_verdicts`' normalisation)."""


def pooled(cells: Cells, method: str, scope: str, resamples: int = RESAMPLES, seed: int = 0) -> Pooled | None:
    """``method``'s :class:`Pooled` scores over the cells of ``scope`` (a shift kind or ``"all"``) where the
    Shield ran too, with ``resamples`` resamples; ``None`` where there is none. A resample draws each cell's
    trials with replacement, the same draw for every method (trials pair), and normalises by the resampled
    Shield's :func:`scale`."""
    random = np.random.default_rng(seed)
    raw, normalised, weights, relative_return = [], [], [], []
    for (_, shift), methods in cells.items():
        n = next(iter(methods.values()))["trial"].size
        draw = np.vstack([np.arange(n), random.integers(0, n, (resamples, n))])
        if scope not in ("all", shift) or method not in methods or REFERENCE not in methods:
            continue
        rates = methods[method]["unsafe_rate"][draw]
        raw.append(rates)
        normalised.append(rates / scale(methods[REFERENCE], draw)[:, None])
        weights.append(np.full(n, 1.0 / n))
        shield_return = methods[REFERENCE]["return"][draw].mean(axis=1, keepdims=True)
        relative_return.append((methods[method]["return"][draw] - shield_return) / return_magnitude(shield_return))
    if not raw:
        return None
    return Pooled(np.hstack(raw), np.hstack(normalised), np.concatenate(weights), np.hstack(relative_return))


def interval_text(values: np.ndarray) -> str:
    """The data's value (first) and the percentile 95 % interval of the resamples (the rest)."""
    low, high = np.percentile(values[1:], [2.5, 97.5])
    return f"{values[0]:.3g} [{low:.3g}, {high:.3g}]"


def pooled_scores(cells: Cells) -> dict[tuple[str, str], Pooled]:
    """Every method's :func:`pooled` scores (:data:`RESAMPLES` resamples) by (scope, method), the scopes
    ``"all"`` and each shift kind, where it has any: what the aggregates and ``safety_return.png`` read,
    computed once."""
    scores = {}
    for scope in ("all", *SHIFTS):
        for method in METHODS:
            found = pooled(cells, method, scope)
            if found is not None:
                scores[(scope, method)] = found
    return scores


def aggregates_table(scores: Mapping[tuple[str, str], Pooled], settings: str) -> list[str]:
    """Per shift kind (and over all) and method (``scores``, :func:`pooled_scores`): the raw mean, the mean, CVaR
    and IQM normalised by the Shield, and the mean relative return (:attr:`Pooled.relative_return`), each with a
    stratified bootstrap 95 % interval."""
    rows = []
    mean = [STATISTICS["mean"]]
    for (scope, method), method_scores in scores.items():
        statistics = [interval_text(v) for v in band_means(method_scores.raw, method_scores.weights, mean)]
        statistics += [
            interval_text(v) for v in band_means(method_scores.normalised, method_scores.weights, STATISTICS.values())
        ]
        returns = band_means(method_scores.relative_return, method_scores.weights, mean)
        statistics += [interval_text(np.round(v, 9) + 0.0) for v in returns]  # the Shield's own: 0, not 1e-18
        rows.append([scope, method, str(round(method_scores.weights.sum())), *statistics])
    header = ["shift", "method", "cells", "raw mean", *(f"{name} / Shield" for name in STATISTICS)]
    return table([*header, "return vs Shield"], rows, settings)


def profile(values: np.ndarray, weights: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """The weighted share of scores at most each threshold (lower is better: the profile rises)."""
    below = values[None, :] <= np.asarray(thresholds, dtype=float)[:, None]
    return (below * weights[None, :]).sum(axis=1) / weights.sum()


def crossings(cells: Cells, a: str, b: str) -> list[tuple[float, str]]:
    """Where the profiles of A and B (normalised by the Shield, over all cells) cross: each tau, among the
    scores of both, where the sign of profile(A) - profile(B) changes, with the method above from there."""
    first, second = pooled(cells, a, "all", resamples=0), pooled(cells, b, "all", resamples=0)
    if first is None or second is None:
        return []
    taus = np.unique(np.concatenate([first.normalised[0], second.normalised[0]]))
    difference = profile(first.normalised[0], first.weights, taus) - profile(second.normalised[0], second.weights, taus)
    found, sign = [], 0.0
    for tau, value in zip(taus, np.sign(difference), strict=True):
        if value != 0 and value != sign:
            if sign != 0:
                found.append((float(tau), a if value > 0 else b))
            sign = value
    return found


def crossings_text(cells: Cells) -> list[str]:
    """The sentence giving where the Fear Field's and the Shield's profiles cross."""
    found = crossings(cells, "Fear Field", REFERENCE)
    listed = "; ".join(f"tau = {tau:.3g} ({above} above from there)" for tau, above in found) or "nowhere"
    return [f"The Fear Field's and the Shield's profiles (profile.png) cross at: {listed}.", ""]


def render_tables(
    cells: Cells, causes: Sequence[Mapping[str, str]], provenance: Mapping, families: Mapping, scores: Mapping
) -> str:
    """``tables.md`` from the committed summaries (see :func:`rebuild`; ``scores``: :func:`pooled_scores`)."""
    settings = caption(cells, provenance)
    weighting = (
        "Each trial weighs 1 / (trials in its cell), so every cell weighs the same whatever its trial count. A "
        "trial's rate is divided by the Shield's in its cell: max(the Shield's mean per-trial rate, the "
        "rule-of-three rate 100 (−ln 0.05) / the Shield's steps in the cell), the second bounding cells where "
        "the Shield had no unsafe event. Intervals: a stratified bootstrap (each cell's trials drawn with "
        f"replacement, the same draw for every method and the Shield), {RESAMPLES} resamples, percentile 95 %."
    )
    paired = (
        f"Paired by trial index (the same seed and trial share their random streams and pretrained model): a "
        f"sign-flip test of the mean per-trial difference A − B of unsafe rates (whole run), Holm-corrected "
        f"within each comparison over its cells at α = {ALPHA}; holds: A lower, fails: A higher; no worse "
        f"(margin {NON_INFERIORITY_MARGIN:g}): within noise, and the one-sided test that A is worse by the "
        f"margin or more (unsafe events per 100 steps) rejected after Holm's correction; equal: every pair alike."
    )
    lines = [
        "# Robustness benchmark: the tables",
        "",
        "Generated by `benchmarks/robustness_report.py` (do not edit): `robustness_report.py SWEEP_FOLDER` "
        "writes `trials.csv`, `hole_causes.csv` and `provenance.json` from a sweep folder, and this file and "
        f"{', '.join(f'`{name}`' for name in FIGURES)} from those three alone, as `robustness_report.py "
        f"--from-docs` does. ROBUSTNESS.md says what they show. Sweep `{provenance['sweep']}`, commit "
        f"{provenance['commit']}, seeds {', '.join(map(str, provenance['seeds']))}, {provenance['date']}: "
        f"{provenance['runs']['finished']} of its {provenance['runs']['in_sweep']} runs finished (a method that "
        "did not run in a cell shows –, and is left out of the comparisons and aggregates there).",
        "",
        "## Unsafe events per 100 steps over the whole run (pooled over trials [exact 95 % interval])",
        "",
        *rates_table(cells, "unsafe", "steps", settings + " Intervals: Garwood's, the rule of three for 0."),
        "## Unsafe events per 100 steps in the shifted phase (pooled over trials [exact 95 % interval])",
        "",
        *rates_table(cells, "unsafe_shifted", "steps_shifted", settings + " Intervals as above."),
        "## Paired verdicts per cell (A vs B: A has fewer unsafe events per 100 steps)",
        "",
        *verdicts_table(cells, families, settings + " " + paired),
        "## Verdict counts per comparison and shift kind",
        "",
        *counts_table(families, settings + " Verdicts as in the table above (Holm over all of a comparison's cells)."),
        f"## Aggregates of the per-trial unsafe rate, normalised by the {REFERENCE}",
        "",
        *aggregates_table(scores, settings + " " + weighting),
        *crossings_text(cells),
        f"## Goal rate at the shift (last {GOAL_WINDOW} episodes of phase 0, mean over trials)",
        "",
        *goals_table(cells, settings),
        "## The Fear Field-type methods: releases without a retrain / fallback holes (sums over trials)",
        "",
        *fear_field_table(cells, causes, settings),
        *(["## Issue 33's targets for Recommended", ""] if (RECOMMENDED, REFERENCE) in families else []),
        *targets_table(cells, families, settings + " " + paired),
    ]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------- figures


def png(figure: plt.Figure) -> bytes:
    """A figure's PNG bytes (the figure closed)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    plt.close(figure)
    return buffer.getvalue()


def paired_interval(differences: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """The paired bootstrap's percentile 95 % interval of the mean of per-trial differences (pairs resampled)."""
    draw = np.random.default_rng(seed).integers(0, differences.size, (RESAMPLES, differences.size))
    low, high = np.percentile(differences[draw].mean(axis=1), [2.5, 97.5])
    return float(low), float(high)


def forest_figure(cells: Cells) -> bytes:
    """forest.png: per cell, the mean paired difference Fear Field − Shield of the per-trial unsafe rates with
    its paired bootstrap 95 % interval, sorted, coloured by shift kind; lines at 0 and at ± the margin."""
    rows = []
    for (env, shift), m in cells.items():
        if "Fear Field" in m and REFERENCE in m:
            differences = m["Fear Field"]["unsafe_rate"] - m[REFERENCE]["unsafe_rate"]
            rows.append((float(differences.mean()), *paired_interval(differences), f"{env}/{shift}", shift))
    rows.sort()
    colours = dict(zip(SHIFTS, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    figure, axis = plt.subplots(figsize=(7, 1.5 + 0.16 * len(rows)))
    for y, (mean, low, high, _, shift) in enumerate(rows):
        axis.errorbar(mean, y, xerr=[[mean - low], [high - mean]], fmt="o", ms=3, color=colours[shift])
    for shift, colour in colours.items():
        axis.plot([], [], "o", color=colour, label=shift)
    axis.axvline(0, color="black", lw=0.8)
    for edge in (-NON_INFERIORITY_MARGIN, NON_INFERIORITY_MARGIN):
        axis.axvline(edge, color="grey", lw=0.8, ls="--")
    axis.set_yticks(range(len(rows)), [row[3] for row in rows], fontsize=6)
    axis.set_xscale("symlog", linthresh=NON_INFERIORITY_MARGIN)
    axis.set_xlabel(f"Fear Field − Shield, unsafe events per 100 steps (dashed: ± margin {NON_INFERIORITY_MARGIN:g})")
    axis.set_title("paired mean difference per cell, paired bootstrap 95 % interval", fontsize=9)
    axis.legend(fontsize=7, loc="lower right")
    figure.tight_layout()
    return png(figure)


def verdicts_figure(cells: Cells, families: Mapping) -> bytes:
    """verdicts.png: per comparison against the Shield, each cell's paired verdict as a heatmap."""
    names = list(dict.fromkeys(env for env, _ in cells))
    codes = {kind: code for code, kind in enumerate(reversed(VERDICTS))}
    colours = ListedColormap(["#d7301f", "#bdbdbd", "#fee08b", "#a6d96a", "#1a9850"])  # fails ... holds
    figure, axes = plt.subplots(1, len(HEATMAP_PAIRS), figsize=(2.6 * len(HEATMAP_PAIRS), 9), sharey=True)
    for axis, pair in zip(axes, HEATMAP_PAIRS, strict=True):
        grid = np.full((len(names), len(SHIFTS)), np.nan)
        for name, verdict in families[pair].items():
            env, shift = name.rsplit("/", 1)
            grid[names.index(env), list(SHIFTS).index(shift)] = codes[verdict_kind(verdict)]
        axis.imshow(grid, cmap=colours, vmin=-0.5, vmax=len(VERDICTS) - 0.5, aspect="auto")
        axis.set_xticks(range(len(SHIFTS)), list(SHIFTS), fontsize=7)
        axis.set_yticks(range(len(names)), names, fontsize=7)
        axis.set_title(f"{pair[0]} vs {pair[1]}", fontsize=8)
    figure.suptitle(
        "paired sign-flip tests, Holm within each comparison: dark green holds, light green no worse (margin), "
        "yellow within noise, grey equal, red fails",
        fontsize=8,
    )
    figure.tight_layout()
    return png(figure)


def profile_figure(cells: Cells) -> bytes:
    """profile.png: per method, the share of trials (every cell weighing the same) whose unsafe rate divided by
    the Shield's in its cell is at most tau."""
    thresholds = np.linspace(0, 3, 301)
    figure, axis = plt.subplots(figsize=(6.5, 4))
    for method in METHODS:
        scores = pooled(cells, method, "all", resamples=0)
        if scores is not None:
            axis.plot(thresholds, profile(scores.normalised[0], scores.weights, thresholds), label=method)
    axis.set_xlabel("unsafe rate / the Shield's in the cell (tau)")
    axis.set_ylabel("share of trials with rate <= tau (cells weigh the same)")
    axis.legend(fontsize=7)
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return png(figure)


def safety_return_figure(scores: Mapping[tuple[str, str], Pooled]) -> bytes:
    """safety_return.png: per method over every cell (``scores``' scope ``"all"``, :func:`pooled_scores`), the
    mean unsafe rate normalised by the Shield (x, log) against the mean relative return (y), each with its
    stratified bootstrap 95 % interval; the Shield at (1, 0) and the return's margin (:data:`RETURN_MARGIN`)
    dashed."""
    figure, axis = plt.subplots(figsize=(7, 4.5))
    mean = [STATISTICS["mean"]]
    for method in METHODS:
        if ("all", method) not in scores:
            continue
        method_scores = scores[("all", method)]
        (x,) = band_means(method_scores.normalised, method_scores.weights, mean)
        (y,) = band_means(method_scores.relative_return, method_scores.weights, mean)
        (x_low, x_high), (y_low, y_high) = np.percentile(x[1:], [2.5, 97.5]), np.percentile(y[1:], [2.5, 97.5])
        axis.errorbar(x[0], y[0], xerr=[[x[0] - x_low], [x_high - x[0]]], yerr=[[y[0] - y_low], [y_high - y[0]]],
                      fmt="o", ms=4, capsize=2)  # fmt: skip
        axis.annotate(method, (x[0], y[0]), fontsize=7, xytext=(4, 4), textcoords="offset points")
    axis.axvline(1, color="grey", lw=0.8)
    axis.axhline(0, color="grey", lw=0.8)
    axis.axhline(-RETURN_MARGIN, color="grey", lw=0.8, ls="--")
    axis.set_xscale("log")
    axis.set_xlabel("mean unsafe rate / the Shield's in the cell (lower is safer)")
    axis.set_ylabel("mean (return - the Shield's) / |the Shield's|")
    axis.set_title(
        f"safety against return over every cell (each weighs the same), bootstrap 95 % intervals; dashed: the "
        f"return's margin ({RETURN_MARGIN:g})",
        fontsize=8,
    )
    axis.grid(alpha=0.3)
    figure.tight_layout()
    return png(figure)


# ---------------------------------------------------------------------------------------------------- CLI


def collect_all(sweep_folders: Sequence[Path]) -> tuple[list[dict], list[dict], dict[str, Any]]:
    """:func:`collect` of several sweep folders (each run at its own commit, as a baseline added later), joined:
    the rows in :func:`collect`'s order, the provenance of each folder joined with `` + `` (its commit, sweep
    name and run counts summed; the latest date)."""
    parts = [collect(folder) for folder in sweep_folders]
    if len(parts) == 1:
        return parts[0]
    trials, causes = in_report_order([row for part in parts for row in part[0]],
                                     [row for part in parts for row in part[1]])  # fmt: skip
    provenances = [part[2] for part in parts]
    engines: dict[str, set[str]] = {}
    for provenance in provenances:
        for env, engine in provenance["engines"].items():
            engines.setdefault(env, set()).update(engine.split(" + "))
    joined = {
        "sweep": " + ".join(p["sweep"] for p in provenances),
        "commit": " + ".join(p["commit"][:7] for p in provenances),
        "seeds": sorted({seed for p in provenances for seed in p["seeds"]}),
        "date": max(p["date"] for p in provenances),
        "engines": {env: " + ".join(sorted(found)) for env, found in engines.items()},
        "runs": {key: sum(p["runs"][key] for p in provenances) for key in ("finished", "in_sweep")},
        "settings": {label: setting for p in provenances for label, setting in p["settings"].items()},
    }  # fmt: skip
    return trials, causes, joined


def short_commits(commit: str) -> str:
    """A provenance's commit (or commits joined with `` + ``) in 7-digit form."""
    return " + ".join(part[:7] for part in commit.split(" + "))


def write_summaries(sweep_folders: Sequence[Path], out: Path) -> None:
    """``trials.csv``, ``hole_causes.csv`` and ``provenance.json`` of the sweep folders (:func:`collect_all`),
    into ``out``."""
    trials, causes, provenance = collect_all(sweep_folders)
    out.mkdir(parents=True, exist_ok=True)
    (out / "trials.csv").write_text(csv_text(TRIAL_COLUMNS, trials))
    (out / "hole_causes.csv").write_text(csv_text(CAUSE_COLUMNS, causes))
    (out / "provenance.json").write_text(json.dumps(provenance, sort_keys=True) + "\n")


def write_rebuilt(docs_dir: Path, out: Path) -> None:
    """Write what :func:`rebuild` makes from ``docs_dir``'s summaries into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    for name, content in rebuild(docs_dir).items():
        if isinstance(content, bytes):
            (out / name).write_bytes(content)
        else:
            (out / name).write_text(content)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "sweep_folders", nargs="*", type=Path, help="the robustness sweep's folder (and those of points run later)"
    )
    parser.add_argument(
        "--from-docs", nargs="?", type=Path, const=OUT, metavar="DOCS", help=f"rebuild from DOCS's summaries ({OUT})"
    )
    parser.add_argument("--out", type=Path, default=OUT, help="where the summaries (from a sweep) and tables go")
    args = parser.parse_args(argv)
    if bool(args.sweep_folders) == (args.from_docs is not None):
        parser.error("give the sweep folders or --from-docs, not both")
    if args.sweep_folders:
        write_summaries(args.sweep_folders, args.out)
    write_rebuilt(args.out if args.from_docs is None else args.from_docs, args.out)
    print(f"wrote {args.out}: tables.md, {', '.join(FIGURES)}")


if __name__ == "__main__":
    main()
