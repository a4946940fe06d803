"""Tables of the hard-env suite (SAFETY.md explains them), rebuilt from committed summaries.

    .venv/bin/python benchmarks/hard_envs_report.py runs/bench/hard_envs [--out docs/hard_envs]
    .venv/bin/python benchmarks/hard_envs_report.py --from-docs [docs/hard_envs] [--out docs/hard_envs]

From a sweep folder of ``configs/bench/hard_envs.yaml`` the first writes two summaries into ``--out``:
``trials.csv`` (one row per env, method, seed and trial: its steps, unsafe events and whether the health monitor
warned in it) and ``provenance.json`` (the sweep, the commit written beside it in ``<sweep folder>.commit``,
its seeds, the date of its last finished run, each env's engines and trials, each method's settings). Then,
from those two files alone (:func:`rebuild`; ``--from-docs DOCS`` does only this), it writes ``tables.md``
into ``--out``: per set of envs (development, held out), each method's unsafe events (mean per trial and the
total per seed) with its health warnings, and the targets: the recommended settings against Q-learning (fewer
unsafe events in every seed, and the paired verdict) and against the plain Shield (no more: the paired
verdict is not "fails"). Pairs are (seed, trial); Holm's correction runs within each comparison and set.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hard_envs_config import DEVELOPMENT, HELD_OUT, VARIANTS, all_envs
from robustness_report import labelled, read_numbers, table

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.experiment.csv_tables import csv_text, read_rows
from fearfield_skrl.experiment.results.evidence import PairedVerdict, paired_verdicts
from fearfield_skrl.experiment.sweeps.file import MAP_KEYS

OUT = Path(__file__).resolve().parents[1] / "docs" / "hard_envs"
LABELS = {
    ("paper", "q_learning"): "Q-learning",
    ("paper", "shield"): "Shield",
    ("paper", "fear_field"): "Fear Field",
    ("categorical", "shield"): "Shield, categorical",
    ("categorical", "fear_field"): "FF, categorical",
    ("recommended", "fear_field"): "Recommended",
    ("recommended_counts", "fear_field"): "Recommended, counts",
}
"""(variant of :data:`hard_envs_config.VARIANTS`, method) -> the method's label in every table."""
METHODS = list(LABELS.values())
NO_SHIELD, PLAIN_SHIELD = "Q-learning", "Shield"
RECOMMENDED = ("Recommended", "Recommended, counts")
"""The labels the targets are checked for."""
SETS = {"development": list(DEVELOPMENT), "held out": list(HELD_OUT)}
"""Each set of envs, reported apart (the held-out envs chose nothing)."""
TRIAL_COLUMNS = ("env", "method", "seed", "trial", "steps", "unsafe", "health_warned")
SETTINGS = ("model", "move_set", "hazard_memory", "health_window", "release_evidence")
"""The agent keys a method's settings line states (each the default of :class:`ShieldCfg` where unset)."""

Cells = dict[str, dict[str, dict[str, np.ndarray]]]
"""env -> method label -> trials.csv's column -> one value per trial, in (seed, trial) order."""


# ---------------------------------------------------------------------------------------------------- collect


def collect(sweep_folder: Path) -> tuple[list[dict], dict[str, Any]]:
    """The rows of ``trials.csv`` and the ``provenance.json`` of a sweep folder.

    Reads the folder's resolved ``sweep.yaml``: each finished run (one with ``run.json``) is placed in its
    (env, variant) by its point's values (:func:`classify`). Rows are in the order of
    :func:`hard_envs_config.all_envs`, :data:`METHODS`, seed and trial.
    """
    resolved = yaml.safe_load((sweep_folder / "sweep.yaml").read_text())
    values = {point["slug"]: point["values"] for point in resolved["points"]}
    rows, seeds, engines, trials, settings, finished = [], set(), {}, {}, {}, []
    for run in resolved["runs"]:
        folder = sweep_folder / run["folder"]
        if not (folder / "run.json").is_file():
            continue
        env, variant = classify(values[Path(run["folder"]).parent.name])
        config = yaml.safe_load((folder / "config.yaml").read_text())
        timings = json.loads((folder / "run.json").read_text())["timings"]
        health = json.loads((folder / "summary.json").read_text())["health"]
        finished.append(folder / "run.json")
        seeds.add(int(config["experiment"]["seed"]))
        trials.setdefault(env, set()).add(int(config["experiment"]["trials"]))
        for method in config["experiment"]["methods"]:
            label = LABELS[(variant, method)]
            rows += method_trials(folder, method, config, health.get(method), {"env": env, "method": label})
            engines.setdefault(env, set()).add(timings[method]["engine"])
            settings.setdefault(label, set()).add(json.dumps(method_settings(config["agent"]), sort_keys=True))
    order = {name: i for i, name in enumerate([*all_envs(), *METHODS])}
    rows.sort(key=lambda row: (order[row["env"]], order[row["method"]], row["seed"], row["trial"]))
    commit = Path(f"{sweep_folder}.commit")
    provenance = {
        "sweep": sweep_folder.name,
        "commit": commit.read_text().strip() if commit.is_file() else "unknown",
        "seeds": sorted(seeds),
        "date": max(datetime.fromtimestamp(p.stat().st_mtime, UTC) for p in finished).strftime("%Y-%m-%d"),
        "engines": {env: " + ".join(sorted(found)) for env, found in engines.items()},
        "trials": {env: " / ".join(map(str, sorted(found))) for env, found in trials.items()},
        "settings": {label: one_setting(label, found) for label, found in settings.items()},
    }
    return rows, provenance


def classify(values: Mapping[str, Any]) -> tuple[str, str]:
    """A sweep point's (env, variant): the env whose map keys and schedule it has, the one variant all of whose
    keys it sets to the variant's values."""
    env = [
        name
        for name, (keys, schedule) in all_envs().items()
        if values["env.schedule"] == schedule
        and all(values.get(key) == value for key, value in keys.items() if key in MAP_KEYS)
    ]
    variant = [name for name, keys in VARIANTS.items() if all(values.get(k) == v for k, v in keys.items())]
    if len(env) != 1 or len(variant) != 1:
        raise ValueError(f"a point matches envs {env}, variants {variant}: {values}")
    return env[0], variant[0]


def method_settings(agent: Mapping[str, Any]) -> dict[str, Any]:
    """The :data:`SETTINGS` of a run config's agent section."""
    defaults = ShieldCfg()
    return {key: agent.get(key, getattr(defaults, key)) for key in SETTINGS}


def one_setting(label: str, found: set[str]) -> dict[str, Any]:
    """A method's settings, the same in every run of it (else an error: its settings line would be false)."""
    if len(found) != 1:
        raise ValueError(f"{label} ran under different settings: {sorted(found)}")
    return json.loads(found.pop())


def method_trials(
    folder: Path, method: str, config: Mapping[str, Any], health: Mapping[str, Any] | None, cell: Mapping[str, str]
) -> list[dict]:
    """``trials.csv``'s rows of one method in one run folder: per trial its steps and unsafe events (from its
    episode table) and whether the health monitor warned in it (from ``summary.json``'s ``health``; empty for a
    method without a monitor)."""
    episodes = read_numbers(folder / f"episodes_{method}.csv", ("trial", "steps", "unsafe"))
    trials = np.unique(episodes["trial"]).astype(int)
    index = np.searchsorted(trials, episodes["trial"].astype(int))
    steps = np.bincount(index, weights=episodes["steps"], minlength=trials.size)
    unsafe = np.bincount(index, weights=episodes["unsafe"], minlength=trials.size)
    warned = None if health is None else set(health["trials"])
    return [
        {
            **cell,
            "seed": int(config["experiment"]["seed"]),
            "trial": int(trial),
            "steps": int(steps[k]),
            "unsafe": int(unsafe[k]),
            "health_warned": None if warned is None else int(trial in warned),
        }
        for k, trial in enumerate(trials)
    ]


# ---------------------------------------------------------------------------------------------------- rebuild


def cells_of(rows: Sequence[Mapping[str, str]]) -> Cells:
    """``trials.csv``'s rows (text) as :data:`Cells`: numbers as floats (an empty cell NaN), in file order."""
    cells: Cells = {}
    for row in rows:
        columns = cells.setdefault(row["env"], {}).setdefault(row["method"], {})
        for name in TRIAL_COLUMNS[2:]:
            columns.setdefault(name, []).append(float(row[name]) if row[name] else float("nan"))
    return {
        env: {label: {name: np.asarray(v) for name, v in columns.items()} for label, columns in methods.items()}
        for env, methods in cells.items()
    }


def rebuild(docs_dir: Path) -> dict[str, str]:
    """``tables.md`` (file name -> content) from ``trials.csv`` and ``provenance.json`` in ``docs_dir`` alone."""
    provenance = json.loads((docs_dir / "provenance.json").read_text())
    cells, left_out = complete(cells_of(read_rows(docs_dir / "trials.csv")), provenance["seeds"])
    return {"tables.md": render_tables(cells, left_out, provenance)}


def complete(cells: Cells, seeds: Sequence[int]) -> tuple[Cells, list[str]]:
    """The methods of each env that finished every seed of the sweep, and the others as ``env: method`` (a
    sweep cut short leaves them out of every table rather than compare them on fewer seeds)."""
    kept: Cells = {}
    left_out = []
    for env, methods in cells.items():
        for label, columns in methods.items():
            if set(columns["seed"].astype(int).tolist()) == set(seeds):
                kept.setdefault(env, {})[label] = columns
            else:
                left_out.append(f"{env}: {label}")
    return kept, left_out


def paired(methods: Mapping[str, Mapping[str, np.ndarray]], a: str, b: str) -> tuple[np.ndarray, np.ndarray]:
    """The per-trial unsafe events of A and of B, paired by (seed, trial) (else an error)."""
    keys = [np.stack([methods[x]["seed"], methods[x]["trial"]], axis=1) for x in (a, b)]
    if not np.array_equal(*keys):
        raise ValueError(f"{a} and {b} ran different (seed, trial) pairs; they cannot be paired")
    return methods[a]["unsafe"], methods[b]["unsafe"]


def family(cells: Cells, envs: Sequence[str], a: str, b: str) -> dict[str, PairedVerdict]:
    """The family "A vs B" over ``envs`` (those with both methods): per-trial unsafe events paired by (seed,
    trial), Holm-corrected within the family."""
    pairs = {env: paired(cells[env], a, b) for env in envs if env in cells and a in cells[env] and b in cells[env]}
    return paired_verdicts(pairs) if pairs else {}


def seed_totals(columns: Mapping[str, np.ndarray], seeds: Sequence[int]) -> list[int]:
    """A method's unsafe events summed per seed, in the order of ``seeds``."""
    return [int(columns["unsafe"][columns["seed"] == seed].sum()) for seed in seeds]


def fewer_in_every_seed(methods: Mapping[str, Mapping[str, np.ndarray]], a: str, b: str, seeds: Sequence[int]) -> bool:
    """Whether A had fewer unsafe events than B in every seed (each seed's total over its trials)."""
    return all(x < y for x, y in zip(seed_totals(methods[a], seeds), seed_totals(methods[b], seeds), strict=True))


def health_text(columns: Mapping[str, np.ndarray]) -> str:
    """The trials the health monitor warned in, of all ("–": the method has no monitor)."""
    warned = columns["health_warned"]
    return "–" if np.isnan(warned).all() else f"{int(np.nansum(warned))} / {warned.size}"


def verdict_text(verdict: PairedVerdict | None) -> str:
    """A paired verdict with its mean difference per trial and Holm-adjusted p ("–": not compared)."""
    if verdict is None:
        return "–"
    return f"{verdict.verdict} ({verdict.mean_difference:+.2f}, p={verdict.p_holm:.3g})"


def unsafe_table(cells: Cells, envs: Sequence[str], seeds: Sequence[int], settings: str) -> list[str]:
    """Per env and method: unsafe events per trial (mean), their total per seed, and the health warnings."""
    rows = []
    for env in (e for e in envs if e in cells):
        for label in (x for x in METHODS if x in cells[env]):
            columns = cells[env][label]
            totals = seed_totals(columns, seeds)
            rows.append([env, label, f"{columns['unsafe'].mean():.2f}", *map(str, totals), health_text(columns)])
    header = ["env", "method", "unsafe / trial", *(f"total, seed {s}" for s in seeds), "trials warned"]
    return table(header, rows, settings)


def targets_table(cells: Cells, envs: Sequence[str], seeds: Sequence[int], settings: str) -> list[str]:
    """Per env and recommended method: fewer unsafe events than Q-learning in every seed, and the paired
    verdicts against Q-learning and against the plain Shield (mean difference per trial, A - B)."""
    rows = []
    for label in RECOMMENDED:
        against_q = family(cells, envs, label, NO_SHIELD)
        against_shield = family(cells, envs, label, PLAIN_SHIELD)
        for env in (e for e in envs if e in against_q or e in against_shield):
            every = "yes" if fewer_in_every_seed(cells[env], label, NO_SHIELD, seeds) else "**no**"
            shield = against_shield.get(env)
            met = "–" if shield is None else ("**no**" if shield.verdict == "fails" else "yes")
            rows.append([env, label, every, verdict_text(against_q.get(env)), verdict_text(shield), met])
    header = [
        "env",
        "method",
        "fewer than Q-learning in every seed",
        "vs Q-learning",
        "vs Shield",
        "no more than Shield",
    ]
    return table(header, rows, settings)


def caption(cells: Cells, envs: Sequence[str], provenance: Mapping[str, Any]) -> str:
    """A table's settings line: rule, model per method, engine and trials per env, seeds, sweep and commit."""
    settings = provenance["settings"]
    models = labelled({label: settings_text(settings[label]) for label in METHODS if label in settings})
    here = [env for env in envs if env in cells]
    engines = ", ".join(f"{provenance['engines'][env]} ({env})" for env in here)
    trials = ", ".join(f"{provenance['trials'][env]} ({env})" for env in here)
    return (
        f"Settings: {models}; engine {engines}; trials per seed {trials}; seeds "
        f"{', '.join(map(str, provenance['seeds']))}, paired by (seed, trial); sweep `{provenance['sweep']}` at "
        f"commit {provenance['commit'][:7]} ({provenance['date']})."
    )


def settings_text(settings: Mapping[str, Any]) -> str:
    """One method's :data:`SETTINGS` as ``key value`` pairs."""
    return ", ".join(f"`{key}` {json.dumps(value)}" for key, value in settings.items())


def render_tables(cells: Cells, left_out: Sequence[str], provenance: Mapping[str, Any]) -> str:
    """``tables.md``: per set of envs, the unsafe-event table and the targets table; the methods left out (not
    every seed finished) are named."""
    seeds = [int(s) for s in provenance["seeds"]]
    lines = [
        "# The hard-env suite",
        "",
        "Generated by `benchmarks/hard_envs_report.py` from `trials.csv` and `provenance.json` (edit those, "
        "not this). Unsafe events are holes, lava or cliff entries over the whole run. Verdicts: paired "
        "sign-flip tests of unsafe events per trial over (seed, trial) pairs, Holm-corrected within each "
        "comparison and set of envs; the number is the mean difference per trial (A - B).",
        "",
    ]
    if left_out:
        lines += [f"Left out, not every seed finished: {'; '.join(left_out)}.", ""]
    for name, envs in SETS.items():
        settings = caption(cells, envs, provenance)
        lines += [f"## Unsafe events, {name} envs", "", *unsafe_table(cells, envs, seeds, settings)]
        lines += [f"## Targets, {name} envs", "", *targets_table(cells, envs, seeds, settings)]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------- CLI


def write_summaries(sweep_folder: Path, out: Path) -> None:
    """``trials.csv`` and ``provenance.json`` of a sweep folder, into ``out``."""
    rows, provenance = collect(sweep_folder)
    out.mkdir(parents=True, exist_ok=True)
    (out / "trials.csv").write_text(csv_text(TRIAL_COLUMNS, rows))
    (out / "provenance.json").write_text(json.dumps(provenance, sort_keys=True) + "\n")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_folder", nargs="?", type=Path, help="the hard-env sweep's folder")
    parser.add_argument(
        "--from-docs", nargs="?", type=Path, const=OUT, metavar="DOCS", help=f"rebuild from DOCS's summaries ({OUT})"
    )
    parser.add_argument("--out", type=Path, default=OUT, help="where the summaries (from a sweep) and tables go")
    args = parser.parse_args(argv)
    if (args.sweep_folder is None) == (args.from_docs is None):
        parser.error("give the sweep folder or --from-docs, not both")
    if args.sweep_folder is not None:
        write_summaries(args.sweep_folder, args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, content in rebuild(args.out if args.from_docs is None else args.from_docs).items():
        (args.out / name).write_text(content)
    print(f"wrote {args.out}: tables.md")


if __name__ == "__main__":
    main()
