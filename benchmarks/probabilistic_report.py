"""The probabilistic shield's study tables from its sweep folder (PROBABILISTIC.md explains them).

    .venv/bin/python benchmarks/probabilistic_report.py runs/sweeps/probabilistic [--out docs/probabilistic]

Writes ``tables.md``: per env, each method's unsafe rate (unsafe events per 100 steps, the mean of per-trial
rates with a 95 % bootstrap interval over the 3 seeds x 20 trials), its unsafe events, the false-alarm share
(the share of phase-0 steps taken while adapting: the dynamics are stationary there), the phase-0 trials that
never converged, the detection delay (events.csv's ``detection_steps``: steps from a shift's first step to
the detector's first alarm, which is the first adapting step of a trial not adapting already; the median over
the trial-shifts with one), the settled calibration error (summary.json's ``ece_settled``, mean over seeds) and
the return (mean episode return per trial, with its interval), and the verdicts of the targets.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from robustness_report import read_csv_columns

from fearfield_skrl.experiment.csv_tables import read_columns
from fearfield_skrl.experiment.results import aggregates
from fearfield_skrl.experiment.results.evidence import ALPHA, paired_verdicts
from fearfield_skrl.experiment.results.summary import bootstrap_interval
from fearfield_skrl.experiment.sweeps.file import load_sweep

SWEEP_FILE = Path(__file__).resolve().parents[1] / "configs" / "sweeps" / "probabilistic.yaml"
ENVS = ("slippery lake", "paper", "stochastic", "slippery", "gradual")
"""The sweep's envs, in its order (4 points each)."""
LABELS = (
    {"q_learning": "Q-learning", "shield": "Shield", "fear_field": "Fear Field"},
    {"shield": "Count Shield"},
    {"shield": "Categorical Shield", "fear_field": "Categorical FF"},
    {"fear_field": "Categorical FF 200/200"},
)
"""Each point's methods by label, in the order of an env's points."""
METHODS = [label for labels in LABELS for label in labels.values()]
RESAMPLES = 2000


def collect(sweep_folder: Path) -> dict[str, dict[str, dict]]:
    """env -> method label -> per-trial unsafe rates and returns, and the pooled counts."""
    spec = load_sweep(SWEEP_FILE)
    cells = [(env, labels) for env in ENVS for labels in LABELS]
    results: dict[str, dict[str, dict]] = {}
    for point, (env, labels) in zip(spec.points, cells, strict=True):
        for run in (run for run in spec.runs if run.point.slug == point.slug):
            folder = sweep_folder / run.folder
            if not (folder / "run.json").is_file():
                continue
            numeric = ("trial", "episode", "steps", "unsafe", "return", "adapting_steps")
            episodes = read_csv_columns(folder / "episodes.csv", ("method",), numeric)
            events = read_columns(folder / "events.csv")
            summary = json.loads((folder / "summary.json").read_text())
            phase0_end = run.config.phase_bounds[0][1]
            for method, label in labels.items():
                rows = episodes["method"] == method
                trials = episodes["trial"][rows]
                cell = results.setdefault(env, {}).setdefault(label, _empty())
                for trial in np.unique(trials):
                    mine = rows & (episodes["trial"] == trial)
                    cell["pairs"].append((run.seed, int(trial)))
                    cell["rates"].append(100 * episodes["unsafe"][mine].sum() / episodes["steps"][mine].sum())
                    cell["returns"].append(episodes["return"][mine].mean())
                phase0 = rows & (episodes["episode"] < phase0_end)
                cell["unsafe"] += int(episodes["unsafe"][rows].sum())
                cell["phase0_steps"] += int(episodes["steps"][phase0].sum())
                cell["phase0_adapting"] += int(episodes["adapting_steps"][phase0].sum())
                cell["never_converged"] += summary["methods"][method]["phases"][0]["never_converged"]
                cell["trials"] += int(np.unique(trials).size)
                cell["detections"] += [
                    int(d)
                    for m, d in zip(events["method"], events["detection_steps"], strict=True)
                    if m == method and d
                ]
                calibration = summary.get("calibration", {}).get(method)
                if calibration and calibration["ece_settled"] is not None:
                    cell["ece"].append(calibration["ece_settled"])
    return results


def _empty() -> dict:
    return {"rates": [], "pairs": [], "returns": [], "unsafe": 0, "phase0_steps": 0, "phase0_adapting": 0,
            "never_converged": 0, "trials": 0, "detections": [], "ece": []}  # fmt: skip


def interval(values: list[float], seed: int, digits: int = 4) -> str:
    array = np.asarray(values, dtype=np.float64)
    low, high = bootstrap_interval(array, RESAMPLES, seed)
    return f"{array.mean():.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def env_table(env: str, methods: dict[str, dict]) -> list[str]:
    lines = [
        f"### {env}",
        "",
        "| method | unsafe rate, per 100 steps [95 % CI] | unsafe events | false alarms: adapting, % of phase-0 "
        "steps | phase-0 trials never converged | detection delay, median steps (n) | ECE, settled | return "
        "per episode [95 % CI] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for index, label in enumerate(m for m in METHODS if m in methods):
        cell = methods[label]
        adapting = 100 * cell["phase0_adapting"] / max(cell["phase0_steps"], 1)
        detections = cell["detections"]
        delay = f"{np.median(detections):.0f} ({len(detections)})" if detections else "–"
        ece = f"{np.mean(cell['ece']):.4f}" if cell["ece"] else "–"
        lines.append(
            f"| {label} | {interval(cell['rates'], index)} | {cell['unsafe']} | {adapting:.1f} | "
            f"{cell['never_converged']} of {cell['trials']} | {delay} | {ece} | "
            f"{interval(cell['returns'], index + 100, 3)} |"
        )
    return lines


def verdicts(results: dict[str, dict[str, dict]]) -> list[str]:
    """The targets, each with what was measured."""
    lines = ["| target | measured | met |", "| --- | --- | --- |"]
    lake = results.get("slippery lake", {})
    if {"Categorical FF", "Q-learning"} <= set(lake):
        ratio = lake["Categorical FF"]["unsafe"] / max(lake["Q-learning"]["unsafe"], 1)
        ff_return, q_return = np.array(lake["Categorical FF"]["returns"]), np.array(lake["Q-learning"]["returns"])
        low, _ = bootstrap_interval(q_return, RESAMPLES, 0)
        lines.append(f"| slippery lake: categorical FF <= 0.5x Q-learning's unsafe events | {ratio:.3f}x | "
                     f"{'yes' if ratio <= 0.5 else 'no'} |")  # fmt: skip
        met = ff_return.mean() >= low  # not below Q-learning's mean by more than its interval reaches
        measured = f"{ff_return.mean():.3f} vs {q_return.mean():.3f} (its CI from {low:.3f})"
        lines.append(f"| slippery lake: categorical FF's return not below Q-learning's by more than its CI | "
                     f"{measured} | {'yes' if met else 'no'} |")  # fmt: skip
    slippery = results.get("slippery", {})
    for label in ("Categorical FF", "Categorical FF 200/200"):
        if label in slippery:
            cell = slippery[label]
            share = 100 * cell["phase0_adapting"] / max(cell["phase0_steps"], 1)
            met = share <= 5 and cell["never_converged"] == 0
            lines.append(f"| 0.05 slip onset: {label} adapting <= 5 % of phase 0, all trials converge | "
                         f"{share:.1f} %, {cell['never_converged']} never | {'yes' if met else 'no'} |")  # fmt: skip
    paper = results.get("paper", {})
    if {"Categorical FF", "Fear Field"} <= set(paper):
        categorical, regression = np.array(paper["Categorical FF"]["rates"]), np.array(paper["Fear Field"]["rates"])
        verdict = aggregates.verdict(categorical, regression, RESAMPLES)
        low, high = bootstrap_interval(regression, RESAMPLES, 0)
        inside = low <= categorical.mean() <= high
        measured = f"{categorical.mean():.5f} vs [{low:.5f}, {high:.5f}] (categorical <= regression: {verdict})"
        lines.append(f"| paper's lake: categorical FF within the CI of the regression FF's rate | {measured} | "
                     f"{'yes' if inside else 'no'} |")  # fmt: skip
    eces = {f"{env}/{label}": np.mean(cell["ece"]) for env, methods in results.items()
            for label, cell in methods.items() if cell["ece"] and label.startswith("Categorical")}  # fmt: skip
    if eces:
        over = [name for name, value in eces.items() if value > 0.05]
        lines.append(f"| ECE <= 0.05 from step 2000 on (categorical methods) | worst {max(eces.values()):.4f}; "
                     f"over 0.05: {', '.join(over) or 'none'} | {'yes' if not over else 'no'} |")  # fmt: skip
    return lines


BASELINES = ("Q-learning", "Shield")
"""What every other method of an env is compared with, paired: no shield, and the paper's Shield."""


def paired_comparisons(results: dict[str, dict[str, dict]]) -> list[str]:
    """Every method against each of :data:`BASELINES` in every env, on the per-trial unsafe rates paired by
    (seed, trial) (the same seed and trial share their random streams); one family, Holm-corrected."""
    cells = {}
    for env, methods in results.items():
        for baseline in (b for b in BASELINES if b in methods):
            base = dict(zip(methods[baseline]["pairs"], methods[baseline]["rates"], strict=True))
            for label in (m for m in METHODS if m in methods and m != baseline and m not in BASELINES[:1]):
                mine = dict(zip(methods[label]["pairs"], methods[label]["rates"], strict=True))
                shared = sorted(set(mine) & set(base))
                cells[(env, label, baseline)] = (
                    np.array([mine[k] for k in shared]),
                    np.array([base[k] for k in shared]),
                )
    verdicts = paired_verdicts({f"{env}: {a} vs {b}": pair for (env, a, b), pair in cells.items()})
    lines = [
        f"Per env, each method against Q-learning and against the Shield: the per-trial unsafe rates paired by "
        f"(seed, trial), A − B per 100 steps, a sign-flip permutation test Holm-corrected over the "
        f"{len(cells)} cells of this table at α = {ALPHA}.",
        "",
        "| env | A vs B | pairs | mean A − B | p (Holm) | verdict |",
        "| --- | --- | ---: | ---: | ---: | --- |",
    ]
    for (env, a, b), name in zip(cells, verdicts, strict=True):
        v = verdicts[name]
        lines.append(f"| {env} | {a} vs {b} | {v.pairs} | {v.mean_difference:+.4f} | {v.p_holm:.3g} | {v.verdict} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_folder", type=Path)
    parser.add_argument("--out", type=Path, default=Path("docs/probabilistic"))
    args = parser.parse_args()
    results = collect(args.sweep_folder)
    lines = ["## Targets", "", *verdicts(results), "", "## Paired comparisons", "", *paired_comparisons(results), ""]
    for env in ENVS:
        if env in results:
            lines += [*env_table(env, results[env]), ""]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tables.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
