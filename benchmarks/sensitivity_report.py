"""The sensitivity study's one-parameter-at-a-time tables and figures (SENSITIVITY.md) from its committed summary.

    .venv/bin/python benchmarks/sensitivity_report.py --from-docs docs/sensitivity [--out DIR]
    .venv/bin/python benchmarks/sensitivity_report.py --trials-from runs/sweeps/sensitivity --commit SHA

``docs/sensitivity/sweep_summary.csv`` is the sweep's own ``sweep_summary.csv`` (one row per point and
method over the 150 trials of its 3 seeds; ``fearfield-sweep configs/sweeps/sensitivity.yaml`` writes it).
From it alone this writes ``tables.md`` (per swept key, the points that differ from Table 1 in that key only)
and the sweep's figures (``<key>.png``, ``heatmap.png``, ``pareto.png``, by
:func:`~fearfield_skrl.experiment.sweeps.figures.plot_sweep`). A test checks that the committed
``tables.md`` is what that gives and that SENSITIVITY.md's copies of its tables are the same.
The per-shift table of SENSITIVITY.md ("At the shift") was computed from the run folders' ``events.csv``,
which are gone: it is not rebuilt.

**Paired against Table 1.** ``--trials-from SWEEP_FOLDER`` first writes ``trials.csv`` (one row per point,
method, seed and trial: its steps and unsafe events over the whole run and from the shift on) from a sweep
folder of ``configs/sweeps/sensitivity.yaml``, with ``--commit`` the commit it ran at. Where ``trials.csv``
is in the folder, ``tables.md`` gains a section that tests every point against Table 1 per method
(:func:`paired_rows`): the per-trial unsafe rates paired by (seed, trial), whose trials share their random
streams and pretrained models at every point, a sign-flip test Holm-corrected over the points of one method
and score.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import yaml

from fearfield_skrl.experiment.csv_tables import csv_text, read_rows
from fearfield_skrl.experiment.results.evidence import ALPHA, paired_verdicts
from fearfield_skrl.experiment.results.tables import LABELS
from fearfield_skrl.experiment.sweeps.figures import base_name, one_at_a_time, plot_sweep, value_label
from fearfield_skrl.experiment.sweeps.file import load_sweep

ROOT = Path(__file__).resolve().parent.parent
SWEEP_FILE = ROOT / "configs" / "sweeps" / "sensitivity.yaml"
OUT = ROOT / "docs" / "sensitivity"
TRIALS = 150
"""Trials per row: 3 seeds x 50."""
COMMIT = "0671e07"
"""The commit that holds the committed ``sweep_summary.csv`` (the sweep's rerun with the exact band)."""
TRIAL_COLUMNS = ("point", "method", "seed", "trial", "steps", "unsafe", "steps_after_shift", "unsafe_after_shift",
                 "commit")  # fmt: skip
"""``trials.csv``'s columns (:func:`collect_trials`)."""
SCORES = {"whole run": ("unsafe", "steps"), "from the shift on": ("unsafe_after_shift", "steps_after_shift")}
"""The two paired scores: a trial's unsafe events per 100 steps over these (events, steps) columns."""
HEADER = (
    "| value | method | unsafe rate, % [95 % CI] | holes | trials with no hole after the shift | shifted phase: "
    "convergence episode (median) / never converged | retrains per trial | Fear Field blocks per trial |"
)


def typed_cell(text: str) -> object:
    """A cell of ``sweep_summary.csv`` read back as the value it was written from (the inverse of
    :func:`~fearfield_skrl.experiment.csv_tables.cell_text`): empty is ``None``, then an int, a float, JSON or
    YAML (a list, a bool), else the text."""
    if text == "":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return yaml.safe_load(text)


def typed_rows(path: Path) -> list[dict]:
    """``sweep_summary.csv``'s rows with every cell read back as the value it was written from."""
    return [{column: typed_cell(text) for column, text in row.items()} for row in read_rows(path)]


def key_table(key: str, rows: Sequence[Mapping], base: object, base_label: str) -> list[str]:
    """The table of one swept key: its values in increasing order, the Fear Field's row before the Shield's."""
    order = sorted(rows, key=lambda row: (row[key], row["method"] != "fear_field"))
    lines = [HEADER, "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in order:
        value = value_label(row[key]) + (f" ({base_label})" if row[key] == base else "")
        rate = f"{float(row['unsafe_rate_mean']):.5f} [{float(row['unsafe_rate_ci95_low']):.5f}, "
        rate += f"{float(row['unsafe_rate_ci95_high']):.5f}]"
        convergence = f"{float(row['phase1_convergence_median']):.1f} / {row['phase1_never_converged']}"
        lines.append(
            f"| {value} | {LABELS[row['method']]} | {rate} | {row['holes']} | "
            f"{float(row['no_hole_after_shift_pct']):.0f} % | {convergence} | {int(row['retrains']) / TRIALS:.1f} | "
            f"{int(row['fear_field_blocks']) / TRIALS:.0f} |"
        )
    return lines


def point_name(values: Mapping[str, object], base: str) -> str:
    """A point's label: its values by each key's last part, or ``base`` (the sweep's :func:`base_name`) for the
    base point."""
    return ", ".join(f"{key.rsplit('.', 1)[-1]}={value_label(v)}" for key, v in values.items()) or base


def collect_trials(sweep_folder: Path, commit: str) -> list[dict]:
    """``trials.csv``'s rows from the finished runs of the sensitivity sweep in ``sweep_folder``, in the
    sweep's order: each (point, method, seed, trial)'s steps and unsafe events over the whole run and from the
    shift (the first episode after phase 0) on."""
    rows, spec = [], load_sweep(SWEEP_FILE)
    for run in spec.runs:
        folder = sweep_folder / run.folder
        if not (folder / "run.json").is_file():
            continue
        shift = run.config.phase_bounds[0][1]
        episodes = read_rows(folder / "episodes.csv")
        totals: dict[tuple[str, int], list[int]] = {}
        for row in episodes:
            total = totals.setdefault((row["method"], int(row["trial"])), [0, 0, 0, 0])
            after = int(row["episode"]) >= shift
            steps, unsafe = int(row["steps"]), int(row["unsafe"])
            total[0] += steps
            total[1] += unsafe
            total[2] += steps * after
            total[3] += unsafe * after
        for (method, trial), (steps, unsafe, steps_after, unsafe_after) in totals.items():
            rows.append({
                "point": point_name(run.point.values, base_name(spec)), "method": method, "seed": run.seed,
                "trial": trial,
                "steps": steps, "unsafe": unsafe, "steps_after_shift": steps_after,
                "unsafe_after_shift": unsafe_after, "commit": commit,
            })  # fmt: skip
    return rows


def paired_rows(trials: Sequence[Mapping], base: str) -> list[str]:
    """The table of every point against the base point (labelled ``base``), per method and score
    (:data:`SCORES`): the per-trial unsafe rates (per 100 steps) paired by (seed, trial), A the point and B the
    base, a sign-flip test Holm-corrected over the points of one method and score. A point is tested on the
    pairs both ran."""
    rates: dict[tuple[str, str, str], dict[tuple[str, str], float]] = {}
    for row in trials:
        for score, (events, steps) in SCORES.items():
            key = (score, row["method"], row["point"])
            rates.setdefault(key, {})[(row["seed"], row["trial"])] = 100 * int(row[events]) / max(int(row[steps]), 1)
    points = list(dict.fromkeys(row["point"] for row in trials if row["point"] != base))
    methods = list(dict.fromkeys(row["method"] for row in trials))
    lines = [
        "| score | method | point | pairs | mean A − B, per 100 steps | p (Holm) | verdict |",
        "| --- | --- | --- | ---: | ---: | ---: | --- |",
    ]
    for score in SCORES:
        for method in methods:
            base_rates = rates.get((score, method, base), {})
            cells = {}
            for point in points:
                mine = rates.get((score, method, point), {})
                common = sorted(set(mine) & set(base_rates))
                if common:
                    cells[point] = (np.array([mine[k] for k in common]), np.array([base_rates[k] for k in common]))
            for point, verdict in paired_verdicts(cells).items():
                lines.append(
                    f"| {score} | {LABELS[method]} | {point} | {verdict.pairs} | {verdict.mean_difference:+.5f} | "
                    f"{verdict.p_holm:.3g} | {verdict.verdict} |"
                )
    return lines


def render(rows: Sequence[Mapping], trials: Sequence[Mapping] = ()) -> str:
    """``tables.md`` from the typed rows of ``sweep_summary.csv`` and, where given, ``trials.csv``'s rows."""
    spec = load_sweep(SWEEP_FILE)
    label = base_name(spec)
    lines = [
        "# The sensitivity study: one parameter at a time",
        "",
        "Generated by `benchmarks/sensitivity_report.py` from `sweep_summary.csv` (do not edit). Settings: "
        "`configs/sweeps/sensitivity.yaml` around Table 1 (`configs/paper.yaml`); the paper's release rule (every "
        "step counts: the sweep predates `release_evidence`, whose `all` is that rule), release_requires_retrain "
        "off (it did not exist yet), the regression model, skrl's step loop (the compiled engine came later and "
        f"gave the same file byte for byte); seeds 0, 1, 2 x 50 trials = {TRIALS} per row; numbers committed in "
        f"{COMMIT}. The unsafe rate is the mean of the per-trial rates with a 95 % bootstrap interval over trials; "
        "retrains and Fear Field blocks are per trial.",
        "",
    ]
    for key in spec.swept_keys:
        base = spec.base_value(key)
        lines += [
            f"#### `{key}` ({label}: {value_label(base)})",
            "",
            f"![{key}](docs/sensitivity/{key}.png)",
            "",
            *key_table(key, one_at_a_time(spec, rows, key), base, label),
            "",
        ]
    if trials:
        seeds = ", ".join(sorted({str(row["seed"]) for row in trials}))
        commits = ", ".join(sorted({str(row["commit"]) for row in trials}))
        lines += [
            f"## Paired against {label}",
            "",
            f"Generated from `trials.csv`. Settings: the sweep's (above: the paper's release rule, "
            f"`release_evidence: all`; release_requires_retrain off; the regression model), the compiled engine; "
            f"seeds {seeds} x 50 trials, run at commit {commits}. Every point against {label} per method: the "
            f"per-trial unsafe rates (per 100 steps) paired by (seed, trial), A the point and B {label}, a "
            f"sign-flip permutation test Holm-corrected over the {len(set(r['point'] for r in trials)) - 1} "
            f'points of each method and score at α = {ALPHA}; "holds": the point is safer, "fails": less '
            f"safe. Scores: the whole run, and from the shift (episode {spec.base_config.phase_bounds[0][1]}) on.",
            "",
            *paired_rows(trials, label),
            "",
        ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--from-docs", type=Path, default=OUT, help="the folder of the committed sweep_summary.csv")
    parser.add_argument("--trials-from", type=Path, help="write trials.csv into --from-docs from this sweep folder")
    parser.add_argument("--commit", help="the commit the sweep ran at (with --trials-from)")
    parser.add_argument("--out", type=Path, default=None, help="where tables.md and the figures go (default: it)")
    parser.add_argument("--no-figures", action="store_true", help="write tables.md only")
    args = parser.parse_args(argv)
    out = args.out or args.from_docs
    if args.trials_from is not None:
        if args.commit is None:
            parser.error("--commit is needed with --trials-from: a run folder does not record its commit")
        (args.from_docs / "trials.csv").write_text(
            csv_text(TRIAL_COLUMNS, collect_trials(args.trials_from, args.commit))
        )
    rows = typed_rows(args.from_docs / "sweep_summary.csv")
    trials = read_rows(args.from_docs / "trials.csv") if (args.from_docs / "trials.csv").is_file() else []
    out.mkdir(parents=True, exist_ok=True)
    (out / "tables.md").write_text(render(rows, trials))
    if not args.no_figures:
        with tempfile.TemporaryDirectory() as scratch:
            plot_sweep(load_sweep(SWEEP_FILE), rows, Path(scratch))
            for figure in (Path(scratch) / "figures").iterdir():
                shutil.copyfile(figure, out / figure.name)


if __name__ == "__main__":
    sys.exit(main())
