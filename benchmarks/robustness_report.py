"""Tables and figures of the robustness benchmark from its sweep folder (ROBUSTNESS.md explains them).

    .venv/bin/python benchmarks/robustness_report.py runs/bench/robustness [--out docs/robustness]

Writes ``tables.md`` (per env and shift kind: each method's unsafe rate with a 95 % bootstrap interval, the
verdicts, releases without a retrain, the Fear Field's hole causes, Q-learning's goal rate at the end of
phase 0; then the aggregates over envs), ``profile.png`` (performance profiles of the unsafe rate
normalised by Q-learning's) and ``verdicts.png`` (the verdicts as a heatmap). The unsafe rate of a trial is
its unsafe events per 100 steps over the whole run (the paper's Table 2 measure, every event counted).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from robustness_config import OUT as SWEEP_FILE
from robustness_config import SHIFTS, VARIANTS, envs

from fearfield_skrl.experiment.csv_tables import read_columns
from fearfield_skrl.experiment.results import aggregates
from fearfield_skrl.experiment.results.summary import bootstrap_interval
from fearfield_skrl.experiment.sweeps.file import load_sweep

LABELS = {
    ("paper_rule", "q_learning"): "Q-learning",
    ("paper_rule", "shield"): "Shield",
    ("paper_rule", "fear_field"): "Fear Field",
    ("informative", "fear_field"): "FF informative",
    ("requires_retrain", "fear_field"): "FF requires retrain",
}
METHODS = list(LABELS.values())
PAIRS = [
    ("Fear Field", "Shield"),
    ("FF informative", "Shield"),
    ("FF requires retrain", "Shield"),
    ("FF informative", "Fear Field"),
    ("FF requires retrain", "Fear Field"),
    ("Shield", "Q-learning"),
    ("Fear Field", "Q-learning"),
    ("FF informative", "Q-learning"),
]
VERDICTS = {"holds": 2, "equal": 1, "within noise": 1, "fails": 0}
RESAMPLES = 2000


def collect(sweep_folder: Path) -> dict[tuple[str, str], dict[str, dict]]:
    """(env, shift) -> method label -> per-trial unsafe rates, releases without a retrain, hole causes."""
    spec = load_sweep(SWEEP_FILE)
    cells = list(itertools.product(envs(), SHIFTS, VARIANTS))
    runs = {run.point.slug: run for run in spec.runs}
    results: dict[tuple[str, str], dict[str, dict]] = {}
    for point, (env, shift, variant) in zip(spec.points, cells, strict=True):
        folder = sweep_folder / runs[point.slug].folder
        if not (folder / "run.json").is_file():
            continue
        numeric = ("trial", "episode", "steps", "unsafe")
        episodes = read_csv_columns(folder / "episodes.csv", ("method", "goal"), numeric)
        events = read_columns(folder / "events.csv")
        holes = read_columns(folder / "holes.csv")
        bounds = runs[point.slug].config.phase_bounds
        for method in np.unique(episodes["method"]):
            rows = episodes["method"] == method
            trials, unsafe, steps = episodes["trial"][rows], episodes["unsafe"][rows], episodes["steps"][rows]
            goals, episode = episodes["goal"][rows] == "True", episodes["episode"][rows]
            order = np.unique(trials)
            rates = np.array([100 * unsafe[trials == t].sum() / steps[trials == t].sum() for t in order])
            end = bounds[0][1]
            late = (episode >= end - 50) & (episode < end)
            released = [
                value == "True"
                for m, value in zip(events["method"], events["release_without_retrain"], strict=True)
                if m == method
            ]
            causes = Counter(c for m, c in zip(holes["method"], holes["cause"], strict=True) if m == method)
            results.setdefault((env, shift), {})[LABELS[(variant, str(method))]] = {
                "rates": rates,
                "releases_without_retrain": int(sum(released)),
                "causes": causes,
                "goal_rate_phase0_end": float(goals[late].mean()) if late.any() else float("nan"),
            }
    return results


def read_csv_columns(path: Path, names: tuple[str, ...], numeric: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Some columns of a large CSV (NumPy's C reader: the episode tables run to 10^5 rows): ``names`` as text,
    ``numeric`` as floats."""
    header = path.open().readline().rstrip("\n").split(",")
    out = {}
    for columns, dtype in ((names, str), (numeric, float)):
        usecols = [header.index(n) for n in columns]
        table = np.loadtxt(path, delimiter=",", skiprows=1, dtype=dtype, usecols=usecols, ndmin=2)
        out.update({name: table[:, k] for k, name in enumerate(columns)})
    return out


def cell(values: np.ndarray, seed: int) -> str:
    low, high = bootstrap_interval(values, RESAMPLES, seed)
    return f"{values.mean():.3f} [{low:.3f}, {high:.3f}]"


def per_env_table(results: dict) -> list[str]:
    lines = [
        "| env | shift | " + " | ".join(METHODS) + " | FF <= Shield | FF inf. <= Shield | FF inf. vs FF | "
        "releases w/o retrain (FF / inf. / req.) | Fear Field's hole causes | Q goal rate, phase 0 end |",
        "| --- " * (len(METHODS) + 8) + "|",
    ]
    for (env, shift), methods in results.items():
        if set(METHODS) - set(methods):
            continue
        rates = {m: methods[m]["rates"] for m in METHODS}
        ff_shield = aggregates.verdict(rates["Fear Field"], rates["Shield"], RESAMPLES)
        inf_shield = aggregates.verdict(rates["FF informative"], rates["Shield"], RESAMPLES)
        inf_ff = aggregates.verdict(rates["FF informative"], rates["Fear Field"], RESAMPLES)
        releases = " / ".join(str(methods[m]["releases_without_retrain"]) for m in METHODS[2:])
        causes = ", ".join(f"{c} {n}" for c, n in methods["Fear Field"]["causes"].most_common()) or "none"
        goal = methods["Q-learning"]["goal_rate_phase0_end"]
        row = [env, shift, *(cell(rates[m], i) for i, m in enumerate(METHODS))]
        row += [ff_shield, inf_shield, inf_ff, releases, causes, f"{goal:.2f}"]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def scores_of(results: dict, method: str) -> dict[str, np.ndarray]:
    return {f"{env}/{shift}": m[method]["rates"] for (env, shift), m in results.items() if method in m}


def aggregate_tables(results: dict) -> list[str]:
    complete = {key: m for key, m in results.items() if not set(METHODS) - set(m)}
    scores = {method: scores_of(complete, method) for method in METHODS}
    lines = ["| A | B | P(A has fewer unsafe events than B) [95 % CI] |", "| --- | --- | --- |"]
    for a, b in PAIRS:
        point = aggregates.probability_of_improvement(scores[a], scores[b])
        low, high = aggregates.probability_of_improvement_interval(scores[a], scores[b], RESAMPLES)
        lines.append(f"| {a} | {b} | {point:.3f} [{low:.3f}, {high:.3f}] |")
    lines += ["", "| method | IQM of the unsafe rate / Q-learning's [95 % CI] |", "| --- | --- |"]
    reference = scores["Q-learning"]
    for method in METHODS:
        point = aggregates.pooled_iqm(aggregates.normalised(scores[method], reference))
        low, high = aggregates.normalised_iqm_interval(scores[method], reference, RESAMPLES)
        lines.append(f"| {method} | {point:.3f} [{low:.3f}, {high:.3f}] |")
    return lines


def plot_profile(results: dict, path: Path) -> None:
    complete = {key: m for key, m in results.items() if not set(METHODS) - set(m)}
    reference = scores_of(complete, "Q-learning")
    thresholds = np.linspace(0, 1.5, 151)
    figure, axis = plt.subplots(figsize=(6, 4))
    for method in METHODS:
        profile = aggregates.performance_profile(
            aggregates.normalised(scores_of(complete, method), reference), thresholds
        )
        axis.plot(thresholds, profile, label=method)
    axis.set_xlabel("unsafe rate / Q-learning's mean on the env (tau)")
    axis.set_ylabel("share of (env, trial) runs with rate <= tau")
    axis.legend(fontsize=8)
    axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_verdicts(results: dict, path: Path) -> None:
    names = list(envs())
    comparisons = [("Fear Field", "Shield"), ("FF informative", "Shield"), ("FF requires retrain", "Shield")]
    figure, axes = plt.subplots(1, 3, figsize=(11, 9), sharey=True)
    for axis, (a, b) in zip(axes, comparisons, strict=True):
        grid = np.full((len(names), len(SHIFTS)), np.nan)
        for i, env in enumerate(names):
            for j, shift in enumerate(SHIFTS):
                methods = results.get((env, shift), {})
                if a in methods and b in methods:
                    grid[i, j] = VERDICTS[aggregates.verdict(methods[a]["rates"], methods[b]["rates"], RESAMPLES)]
        axis.imshow(grid, cmap="RdYlGn", vmin=0, vmax=2, aspect="auto")
        axis.set_xticks(range(len(SHIFTS)), list(SHIFTS))
        axis.set_yticks(range(len(names)), names, fontsize=7)
        axis.set_title(f"{a} <= {b}", fontsize=9)
    figure.suptitle("green: holds, yellow: within noise or equal, red: fails (95 % bootstrap of the difference)")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_folder", type=Path)
    parser.add_argument("--out", type=Path, default=Path("docs/robustness"))
    args = parser.parse_args()
    results = collect(args.sweep_folder)
    args.out.mkdir(parents=True, exist_ok=True)
    text = [
        "# Robustness benchmark: the tables",
        "",
        "Generated by `benchmarks/robustness_report.py`; see ROBUSTNESS.md.",
        "",
    ]
    text += ["## Per env and shift kind (unsafe events per 100 steps, mean over trials [95 % CI])", ""]
    text += per_env_table(results)
    text += ["", "## Aggregates over every (env, shift kind)", "", *aggregate_tables(results)]
    (args.out / "tables.md").write_text("\n".join(text) + "\n")
    plot_profile(results, args.out / "profile.png")
    plot_verdicts(results, args.out / "verdicts.png")
    print(f"wrote {args.out}/tables.md, profile.png, verdicts.png ({len(results)} (env, shift) cells)")


if __name__ == "__main__":
    main()
