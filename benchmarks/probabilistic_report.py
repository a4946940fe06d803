"""The probabilistic shield's study tables from its sweep folder (PROBABILISTIC.md explains them).

    .venv/bin/python benchmarks/probabilistic_report.py runs/sweeps/probabilistic --commit SHA
        [--baselines runs/sweeps/probabilistic_baselines --baselines-commit SHA] [--out DIR]
    .venv/bin/python benchmarks/probabilistic_report.py --from-docs docs/probabilistic [--out DIR]
    .venv/bin/python benchmarks/probabilistic_report.py runs/sweeps/probabilistic-confirmation --commit SHA
    .venv/bin/python benchmarks/probabilistic_report.py --from-docs docs/probabilistic/confirmation

From the sweep folder it writes ``trials.csv`` and ``runs.csv`` (:data:`TRIAL_COLUMNS`, :data:`RUN_COLUMNS`:
every number the tables are made of), then, from those two files alone, ``tables.md``; ``--from-docs``
rebuilds ``tables.md`` from the committed pair, and a test checks that the committed ``tables.md`` is what
that gives. ``tables.md``: per env, each method's unsafe rate (unsafe events per 100 steps, the mean of per-trial
rates with a 95 % bootstrap interval over the 3 seeds x 20 trials), its unsafe events, the false-alarm share
(the share of phase-0 steps taken while adapting: the dynamics are stationary there), the phase-0 trials that
never converged, the detection delay (events.csv's ``detection_steps``: steps from a shift's first step to
the detector's first alarm, which is the first adapting step of a trial not adapting already; the median over
the trial-shifts with one), the settled calibration error (summary.json's ``ece_settled``, mean over seeds) and
the return (mean episode return per trial, with its interval), and the verdicts of the targets.

A sweep folder reads as its ``sweep.yaml`` records its seeds (``fearfield-sweep --seeds``). Runs on seeds
none of which is a development seed (:data:`DEVELOPMENT_SEEDS`) are a confirmation: their tables, made by
the same code, go to ``docs/probabilistic/confirmation/`` (the default ``--out``), their caption names them
confirmation seeds, and a section sets every paired cell's verdict on the development seeds (from
``--development``, default ``docs/probabilistic``) beside its verdict on the fresh seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from study_tables import RESAMPLES, SETTINGS, distinct, mean_interval, paired_values, read_csv_columns, settings_caption

from fearfield_skrl.experiment.csv_tables import csv_text, read_columns, read_rows
from fearfield_skrl.experiment.results.evidence import ALPHA, PairedVerdict, paired_verdicts
from fearfield_skrl.experiment.results.summary import bootstrap_interval
from fearfield_skrl.experiment.sweeps.file import load_sweep, recorded_seeds

SWEEP_FILE = Path(__file__).resolve().parents[1] / "configs" / "sweeps" / "probabilistic.yaml"
BASELINE_SWEEP_FILE = SWEEP_FILE.with_name("probabilistic_baselines.yaml")
OUT = Path(__file__).resolve().parents[1] / "docs" / "probabilistic"
CONFIRMATION_OUT = OUT / "confirmation"
DEVELOPMENT_SEEDS = (0, 1, 2)
"""The seeds the Fear Field's band rule was chosen on: it was replaced after a first run of this study on these
envs and seeds (issue 31: a rule chosen on some seeds is confirmed on fresh ones). Runs on other seeds alone
are a confirmation (:func:`is_confirmation`)."""
ENVS = ("slippery lake", "paper", "stochastic", "slippery", "gradual")
"""The sweep's envs, in its order (4 points each)."""
LABELS = (
    {"q_learning": "Q-learning", "shield": "Shield", "fear_field": "Fear Field"},
    {"shield": "Count Shield"},
    {"shield": "Categorical Shield", "fear_field": "Categorical FF"},
    {"fear_field": "Categorical FF 200/200"},
)
"""Each point's methods by label, in the order of an env's points."""
BASELINE_LABELS = (
    {"q_learning": "Q-learning, tuned"},
    {"fear_field": "Static band"},
    {"shield": "Shield, no penalty", "fear_field": "FF, no penalty"},
    {"shield": "Oracle"},
)
"""The same for :data:`BASELINE_SWEEP_FILE`'s points: the four baselines that learn or bound the method (not
:data:`BASELINES`, the two every method is compared with)."""
BASELINE_METHODS = {label for labels in BASELINE_LABELS for label in labels.values()}
BASELINE_SETTINGS = (
    "Baselines (`configs/sweeps/probabilistic_baselines.yaml`): Q-learning, tuned = epsilon_decay 2e-4 (epsilon "
    "0 after 2,000 steps); Static band = the Fear Field with fear_field_width static (the band always on at width "
    "1); Shield / FF, no penalty = block penalties 0; Oracle = the Shield with model oracle (the env's true "
    "dynamics of each episode), risk 0."
)
METHODS = [label for labels in (*LABELS, *BASELINE_LABELS) for label in labels.values()]


TRIAL_COLUMNS = ("env", "method", "seed", "trial", "unsafe_rate", "return", "unsafe", "phase0_steps",
                 "phase0_adapting", "detections")  # fmt: skip
"""``trials.csv``: one row per (env, method, seed, trial): its unsafe rate (per 100 steps) and mean episode
return, its unsafe events, its phase-0 steps and adapting steps, and its detection delays (a JSON list)."""
RUN_COLUMNS = tuple(dict.fromkeys(("env", "method", "seed", "never_converged", "ece_settled", *SETTINGS)))
"""``runs.csv``: one row per (env, method, seed): the phase-0 trials that never converged, the settled ECE
(empty: none) and the settings the run recorded (its ``config.yaml`` and ``run.json``; the commit as given);
each column once (the settings hold the seed too)."""


def collect(
    sweep_folder: Path, commit: str, sweep_file: Path = SWEEP_FILE, point_labels: tuple[dict, ...] = LABELS
) -> tuple[list[dict], list[dict]]:
    """The rows of ``trials.csv`` and ``runs.csv`` from the finished runs of ``sweep_file`` in ``sweep_folder``,
    in the sweep's order, its points labelled by ``point_labels`` (each env's in turn), on the seeds the folder
    records (the file's where it records none); ``commit`` is the commit the sweep ran at (a run folder does not
    record it)."""
    spec = load_sweep(sweep_file, seeds=recorded_seeds(sweep_folder))
    cells = [(env, labels) for env in ENVS for labels in point_labels]
    trial_rows, run_rows = [], []
    for point, (env, labels) in zip(spec.points, cells, strict=True):
        for run in (run for run in spec.runs if run.point.slug == point.slug):
            folder = sweep_folder / run.folder
            if not (folder / "run.json").is_file():
                continue
            numeric = ("trial", "episode", "steps", "unsafe", "return", "adapting_steps")
            episodes = read_csv_columns(folder / "episodes.csv", ("method",), numeric)
            events = read_columns(folder / "events.csv")
            alarms = list(zip(events["method"], events["trial"], events["detection_steps"], strict=True))
            summary = json.loads((folder / "summary.json").read_text())
            timings = json.loads((folder / "run.json").read_text())["timings"]
            phase0_end = run.config.phase_bounds[0][1]
            for method, label in labels.items():
                rows = episodes["method"] == method
                for trial in np.unique(episodes["trial"][rows]):
                    mine = rows & (episodes["trial"] == trial)
                    phase0 = mine & (episodes["episode"] < phase0_end)
                    trial_rows.append({
                        "env": env, "method": label, "seed": run.seed, "trial": int(trial),
                        "unsafe_rate": float(100 * episodes["unsafe"][mine].sum() / episodes["steps"][mine].sum()),
                        "return": float(episodes["return"][mine].mean()),
                        "unsafe": int(episodes["unsafe"][mine].sum()),
                        "phase0_steps": int(episodes["steps"][phase0].sum()),
                        "phase0_adapting": int(episodes["adapting_steps"][phase0].sum()),
                        "detections": [int(d) for m, t, d in alarms if m == method and int(t) == trial and d],
                    })  # fmt: skip
                calibration = summary.get("calibration", {}).get(method) or {}
                run_rows.append({
                    "env": env, "method": label, "seed": run.seed,
                    "never_converged": summary["methods"][method]["phases"][0]["never_converged"],
                    "ece_settled": calibration.get("ece_settled"),
                    "model": run.config.agent.get("model", "regression"),
                    "release_evidence": run.config.agent["release_evidence"],
                    "release_requires_retrain": run.config.agent.get("release_requires_retrain", False),
                    "engine": timings[method]["engine"], "commit": commit,
                })  # fmt: skip
    return trial_rows, run_rows


def results_of(trial_rows: list[dict], run_rows: list[dict]) -> dict[str, dict[str, dict]]:
    """env -> method label -> its per-trial unsafe rates and returns (in the rows' order, paired by (seed,
    trial)) and the pooled counts, from the rows of ``trials.csv`` and ``runs.csv`` (as text or as made)."""
    results: dict[str, dict[str, dict]] = {}
    for row in trial_rows:
        cell = results.setdefault(row["env"], {}).setdefault(row["method"], _empty())
        cell["pairs"].append((int(row["seed"]), int(row["trial"])))
        cell["rates"].append(float(row["unsafe_rate"]))
        cell["returns"].append(float(row["return"]))
        cell["unsafe"] += int(row["unsafe"])
        cell["phase0_steps"] += int(row["phase0_steps"])
        cell["phase0_adapting"] += int(row["phase0_adapting"])
        detections = row["detections"]
        cell["detections"] += json.loads(detections) if isinstance(detections, str) else detections
        cell["trials"] += 1
    for row in run_rows:
        cell = results[row["env"]][row["method"]]
        cell["never_converged"] += int(row["never_converged"])
        if row["ece_settled"] not in (None, ""):
            cell["ece"].append(float(row["ece_settled"]))
    return results


def _empty() -> dict:
    return {"rates": [], "pairs": [], "returns": [], "unsafe": 0, "phase0_steps": 0, "phase0_adapting": 0,
            "never_converged": 0, "trials": 0, "detections": [], "ece": []}  # fmt: skip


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
            f"| {label} | {mean_interval(cell['rates'], index)} | {cell['unsafe']} | {adapting:.1f} | "
            f"{cell['never_converged']} of {cell['trials']} | {delay} | {ece} | "
            f"{mean_interval(cell['returns'], index + 100, 3)} |"
        )
    return lines


def paired_rates(a: dict, b: dict) -> tuple[np.ndarray, np.ndarray]:
    """The per-trial unsafe rates of cells ``a`` and ``b`` on the (seed, trial) pairs both ran, in pair order."""
    return paired_values(*(dict(zip(cell["pairs"], cell["rates"], strict=True)) for cell in (a, b)))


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
        categorical, regression = paired_rates(paper["Categorical FF"], paper["Fear Field"])
        paired = paired_verdicts({"paper": (categorical, regression)})["paper"]
        low, high = bootstrap_interval(regression, RESAMPLES, 0)
        inside = low <= categorical.mean() <= high
        measured = (f"{categorical.mean():.5f} vs [{low:.5f}, {high:.5f}] (categorical <= regression, paired over "
                    f"{paired.pairs} trials: {paired.verdict}, p = {paired.p_value:.3g})")  # fmt: skip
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


def paired_cells(results: dict[str, dict[str, dict]]) -> dict[tuple[str, str, str], PairedVerdict]:
    """(env, A, B) -> A's verdict against B, for every method A against each of :data:`BASELINES` B in every
    env, on the per-trial unsafe rates paired by (seed, trial) (the same seed and trial share their random
    streams); the cells are one family, Holm-corrected."""
    cells = {}
    for env, methods in results.items():
        for baseline in (b for b in BASELINES if b in methods):
            for label in (m for m in METHODS if m in methods and m != baseline and m not in BASELINES[:1]):
                cells[(env, label, baseline)] = paired_rates(methods[label], methods[baseline])
    verdicts = paired_verdicts({_cell_name(key): pair for key, pair in cells.items()})
    return {key: verdicts[_cell_name(key)] for key in cells}


def _cell_name(key: tuple[str, str, str]) -> str:
    env, a, b = key
    return f"{env}: {a} vs {b}"


def paired_comparisons(results: dict[str, dict[str, dict]]) -> list[str]:
    """The table of :func:`paired_cells`, with what it tests."""
    cells = paired_cells(results)
    lines = [
        f"Per env, each method against Q-learning and against the Shield: the per-trial unsafe rates paired by "
        f"(seed, trial), A − B per 100 steps, a sign-flip permutation test Holm-corrected over the "
        f"{len(cells)} cells of this table at α = {ALPHA}.",
        "",
        "| env | A vs B | pairs | mean A − B | p (Holm) | verdict |",
        "| --- | --- | ---: | ---: | ---: | --- |",
    ]
    for (env, a, b), v in cells.items():
        lines.append(f"| {env} | {a} vs {b} | {v.pairs} | {v.mean_difference:+.4f} | {v.p_holm:.3g} | {v.verdict} |")
    return lines


def confirmation_comparisons(development: dict[str, dict[str, dict]], confirmation: dict[str, dict[str, dict]],
                             development_seeds: str) -> list[str]:  # fmt: skip
    """Every paired cell both seed sets ran, its verdict on the development seeds (``development``'s results,
    on ``development_seeds``) beside its verdict on the confirmation's, each Holm-corrected within its own seed
    set's family (:func:`paired_cells`), and whether the confirmation gives the development's verdict; then,
    per development verdict, how many of its cells the confirmation reproduces."""
    before, after = paired_cells(development), paired_cells(confirmation)
    shared = [key for key in after if key in before]
    same = {key: before[key].verdict == after[key].verdict for key in shared}
    lines = [
        f"Each paired cell above beside the same cell on the development seeds {development_seeds}, each "
        f"Holm-corrected within its own seed set's family ({len(before)} cells on the development seeds, "
        f"{len(after)} here) at α = {ALPHA}; reproduced: the fresh seeds give the development's verdict.",
        "",
        "| env | A vs B | development: mean A − B | development: verdict (p Holm) | confirmation: mean A − B "
        "| confirmation: verdict (p Holm) | reproduced |",
        "| --- | --- | ---: | --- | ---: | --- | --- |",
    ]
    for key in shared:
        (env, a, b), old, new = key, before[key], after[key]
        lines.append(
            f"| {env} | {a} vs {b} | {old.mean_difference:+.4f} | {old.verdict} ({old.p_holm:.3g}) | "
            f"{new.mean_difference:+.4f} | {new.verdict} ({new.p_holm:.3g}) | {'yes' if same[key] else 'no'} |"
        )
    kinds = dict.fromkeys(before[key].verdict for key in shared)
    counts = [
        f"{kind} {sum(same[k] for k in shared if before[k].verdict == kind)} of "
        f"{sum(before[k].verdict == kind for k in shared)}"
        for kind in kinds
    ]
    summary = (
        f"The confirmation reproduces {sum(same.values())} of the {len(shared)} development verdicts it tests: "
        f"{', '.join(counts)} (development verdict: reproduced of cells)."
    )
    untested = len(before) - len(shared)
    if untested:
        summary += f" The development's other {untested} cells (methods not run on these seeds) are not confirmed."
    return [*lines, "", summary]


def is_confirmation(run_rows: list[dict]) -> bool:
    """Whether the rows' seeds are fresh (none of :data:`DEVELOPMENT_SEEDS`) rather than development seeds (all
    of them among those); rows that mix the two raise ``ValueError``."""
    seeds = {int(row["seed"]) for row in run_rows}
    fresh = seeds - set(DEVELOPMENT_SEEDS)
    if fresh and fresh != seeds:
        raise ValueError(
            f"the runs mix development seeds {sorted(seeds - fresh)} with fresh seeds {sorted(fresh)}: a table "
            f"is of the development seeds {list(DEVELOPMENT_SEEDS)} or of fresh seeds alone"
        )
    return bool(fresh)


def seed_role(run_rows: list[dict]) -> str:
    """What the rows' seeds are, as the caption states it (:func:`is_confirmation`)."""
    if not is_confirmation(run_rows):
        return (
            "development seeds: the Fear Field's band rule was replaced after a first run of this study on these "
            "envs and seeds, so the tables are not a confirmation of it"
        )
    development = ", ".join(map(str, DEVELOPMENT_SEEDS))
    return (
        f"confirmation seeds {', '.join(distinct(run_rows, 'seed'))}: fresh seeds, none of the development seeds "
        f"({development}) the Fear Field's band rule was chosen on"
    )


def render(
    trial_rows: list[dict], run_rows: list[dict], development: tuple[list[dict], list[dict]] | None = None
) -> str:
    """``tables.md`` from the rows of ``trials.csv`` and ``runs.csv``: the settings caption, the targets, the
    paired comparisons and each env's table. A confirmation's (:func:`is_confirmation`) needs ``development``,
    the development seeds' rows of both files, and sets the two seed sets' verdicts side by side after its
    paired comparisons; the development seeds' tables take none."""
    if is_confirmation(run_rows) != (development is not None):
        raise ValueError("confirmation seeds' tables need the development seeds' rows, and only they take them")
    results = results_of(trial_rows, run_rows)
    per_seed = {(r["env"], r["method"], r["seed"]) for r in trial_rows}
    trials = f"{len(trial_rows) // max(len(per_seed), 1)} per seed, method and env"
    engines = {env: distinct([r for r in run_rows if r["env"] == env], "engine") for env in distinct(run_rows, "env")}
    lines = [
        "# The probabilistic shield: the study's tables",
        "",
        "Generated by `benchmarks/probabilistic_report.py` from `trials.csv` and `runs.csv` (do not edit). "
        f"{settings_caption(run_rows, trials)} Engine per env: "
        + "; ".join(f"{env} {', '.join(names)}" for env, names in engines.items())
        + f". Seeds: {seed_role(run_rows)}. Everything else is Table 1's (`configs/paper.yaml`) with risk 0.05 and "
        "false_alarm_rate 0.001 (`configs/sweeps/probabilistic.yaml`)."
        + (f" {BASELINE_SETTINGS}" if any(r["method"] in BASELINE_METHODS for r in run_rows) else ""),
        "",
        "## Targets",
        "",
        *verdicts(results),
        "",
        "## Paired comparisons",
        "",
        *paired_comparisons(results),
        "",
    ]
    if development is not None:
        seeds = ", ".join(distinct(development[1], "seed"))
        side_by_side = confirmation_comparisons(results_of(*development), results, seeds)
        lines += ["## Development and confirmation seeds", "", *side_by_side, ""]
    for env in ENVS:
        if env in results:
            lines += [*env_table(env, results[env]), ""]
    return "\n".join(lines)


def default_out(run_rows: list[dict]) -> Path:
    """Where the report writes without ``--out``: :data:`CONFIRMATION_OUT` for a confirmation's rows
    (:func:`is_confirmation`), else :data:`OUT`."""
    return CONFIRMATION_OUT if is_confirmation(run_rows) else OUT


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_folder", nargs="?", type=Path, help="the probabilistic sweep's folder")
    parser.add_argument("--commit", help="the commit the sweep ran at (with the sweep folder)")
    parser.add_argument("--baselines", type=Path, help="the baselines' sweep folder, joined to the sweep's rows")
    parser.add_argument("--baselines-commit", help="the commit the baselines' sweep ran at")
    parser.add_argument("--from-docs", type=Path, help="rebuild tables.md from this folder's trials.csv and runs.csv")
    parser.add_argument(
        "--development", type=Path, default=OUT,
        help="the development seeds' trials.csv and runs.csv, set beside a confirmation's (default: %(default)s)",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, help=f"default: {OUT}, or {CONFIRMATION_OUT} for confirmation seeds")
    args = parser.parse_args(argv)
    if (args.sweep_folder is None) == (args.from_docs is None):
        parser.error("give the sweep folder or --from-docs, not both")
    if args.sweep_folder is not None:
        if args.commit is None:
            parser.error("--commit is needed with the sweep folder: a run folder does not record its commit")
        trial_rows, run_rows = collect(args.sweep_folder, args.commit)
        if args.baselines is not None:
            if args.baselines_commit is None:
                parser.error("--baselines-commit is needed with --baselines")
            more = collect(args.baselines, args.baselines_commit, BASELINE_SWEEP_FILE, BASELINE_LABELS)
            trial_rows, run_rows = trial_rows + more[0], run_rows + more[1]
        source = args.out or default_out(run_rows)
        if is_confirmation(run_rows) and source.resolve() == args.development.resolve():
            parser.error(f"--out {source} holds the development seeds' tables: give a confirmation its own folder")
        source.mkdir(parents=True, exist_ok=True)
        (source / "trials.csv").write_text(csv_text(TRIAL_COLUMNS, trial_rows))
        (source / "runs.csv").write_text(csv_text(RUN_COLUMNS, run_rows))
    else:
        source = args.from_docs
    trial_rows, run_rows = read_rows(source / "trials.csv"), read_rows(source / "runs.csv")  # from the files' text
    development = None
    if is_confirmation(run_rows):
        development = (read_rows(args.development / "trials.csv"), read_rows(args.development / "runs.csv"))
    out = args.out or default_out(run_rows)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tables.md").write_text(render(trial_rows, run_rows, development))


if __name__ == "__main__":
    main()
