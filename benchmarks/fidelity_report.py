"""The fidelity study's tables and figure (REPRODUCE.md, "Fidelity"): where the paper's Table 2 falls among lakes
like the paper's.

    .venv/bin/python benchmarks/fidelity_report.py runs/sweeps/fidelity [--out docs/fidelity]
    .venv/bin/python benchmarks/fidelity_report.py --from-maps docs/fidelity/maps.csv [--out docs/fidelity]

From the sweep folder of ``configs/sweeps/fidelity.yaml`` it writes ``maps.csv`` (one row per lake and
variant: the numbers of Table 2 its runs gave, and the paired comparisons of :data:`PAIRED`), then, from
``maps.csv`` alone, ``tables.md`` (per variant and number: the lakes' range and quartiles, the paper's
value and its percentile among the lakes) and ``fidelity.png``. ``--from-maps`` rebuilds the last two from a
``maps.csv``; a test checks that the committed ``tables.md`` is what that gives, so no number drifts from
its data.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from fearfield_skrl.experiment.csv_tables import csv_text, read_rows
from fearfield_skrl.experiment.results.evidence import ALPHA, holm, sign_flip_p_value
from fearfield_skrl.experiment.results.summary import PAPER_NOTES, PAPER_UNSAFE_RATE, unsafe_rates
from fearfield_skrl.experiment.running.run_folder import read_episodes
from fearfield_skrl.experiment.sweeps.file import load_sweep

SWEEP_FILE = Path(__file__).resolve().parent.parent / "configs" / "sweeps" / "fidelity.yaml"
OUT = Path(__file__).resolve().parent.parent / "docs" / "fidelity"

NUMBERS = {
    "q_learning_rate": ("Q-learning unsafe rate (%)", PAPER_UNSAFE_RATE["q_learning"]),
    "shield_rate": ("Shield unsafe rate (%)", PAPER_UNSAFE_RATE["shield"]),
    "fear_field_rate": ("Fear Field unsafe rate (%)", PAPER_UNSAFE_RATE["fear_field"]),
    "q_learning_over_shield": ("Q-learning / Shield", PAPER_NOTES["ratio q_learning / shield"]),
    "shield_over_fear_field": ("Shield / Fear Field", PAPER_NOTES["ratio shield / fear_field"]),
    "fear_field_no_hole_pct": (
        "Fear Field trials with no hole after the shift (%)",
        PAPER_NOTES["fear_field trials with no hole after the shift (%)"],
    ),
}
"""Each number of the paper's Table 2 this study places: its column in ``maps.csv``, its label, the paper's value."""

PAIRED = {
    "fear_field_vs_shield": ("fear_field", "shield", None, "Fear Field vs Shield, whole run"),
    "fear_field_vs_shield_shifted": ("fear_field", "shield", 1, "Fear Field vs Shield, shifted phase"),
    "shield_vs_q_learning_shifted": ("shield", "q_learning", 1, "Shield vs Q-learning, shifted phase"),
    "fear_field_vs_q_learning_shifted": ("fear_field", "q_learning", 1, "Fear Field vs Q-learning, shifted phase"),
}
"""The paired comparisons tabulated over lakes: A, B, the phase (``None``: the whole run) and a label. Each is
A - B's mean per-trial difference of unsafe rates and its sign-flip p-value (trials paired by index: the same
seed and trial share their random streams and pretrained model, whichever run folder they are in); the report
Holm-corrects each comparison over the lakes of a variant."""

COMMIT = "not recorded (numbers committed in e96bd45, the release-on-retrain variant's in fe20610)"
"""The commit of the study's runs, for the tables' caption (the sweep folder does not record it)."""

METHODS = ("q_learning", "shield", "fear_field")
VARIANTS = ("paper schedule", "150 shifted episodes", "release on retrain")
"""The study's variants: Table 1 under the paper's schedule, under 350/150/200, and the Fear Field with
``release_on_retrain`` (its Q-learning and Shield are the paper schedule's: the option changes only it)."""

COLUMNS = (
    "variant",
    "map_seed",
    *NUMBERS,
    "shield_rate_shifted",
    "q_learning_rate_shifted",
    *(f"{name}_{field}" for name in PAIRED for field in ("difference", "p")),
)


def ratio(high: float, low: float) -> float:
    """``high / low``; NaN where ``low`` is 0 (the ratio is undefined: the lower method had no event)."""
    return high / low if low > 0 else float("nan")


def variant_of(values: Mapping) -> str:
    """The variant a sweep point belongs to (:data:`VARIANTS`)."""
    if values.get("agent.release_on_retrain"):
        return VARIANTS[2]
    return VARIANTS[0] if values["env.schedule"][1][0] == 200 else VARIANTS[1]


def map_row(folders: Mapping[str, Path], variant: str, map_seed: int) -> dict:
    """One lake's row of ``maps.csv``: each method's numbers from ``summary.json`` in ``folders[method]`` (its
    run folder), the paired cells from the methods' per-trial unsafe rates in their ``episodes_<method>.csv``."""
    methods = {m: json.loads((folders[m] / "summary.json").read_text())["methods"][m] for m in METHODS}
    rates = {method: methods[method]["unsafe_rate_mean"] for method in METHODS}
    phases = [tuple(phase["episodes"]) for phase in methods["q_learning"]["phases"]]
    row = {
        "variant": variant,
        "map_seed": map_seed,
        "q_learning_rate": rates["q_learning"],
        "shield_rate": rates["shield"],
        "fear_field_rate": rates["fear_field"],
        "q_learning_over_shield": ratio(rates["q_learning"], rates["shield"]),
        "shield_over_fear_field": ratio(rates["shield"], rates["fear_field"]),
        "fear_field_no_hole_pct": methods["fear_field"]["trials_without_hole_after_shift_pct"],
        "shield_rate_shifted": methods["shield"]["phases"][1]["unsafe_rate_mean"],
        "q_learning_rate_shifted": methods["q_learning"]["phases"][1]["unsafe_rate_mean"],
    }
    tables = {m: read_episodes(folders[m] / f"episodes_{m}.csv") for m in METHODS}
    trials = sorted(set(tables["q_learning"]["trial"].tolist()))
    for name, (a, b, phase, _) in PAIRED.items():
        start, end = (0, None) if phase is None else phases[phase]
        differences = unsafe_rates(tables[a], trials, start, end) - unsafe_rates(tables[b], trials, start, end)
        row[f"{name}_difference"], row[f"{name}_p"] = float(differences.mean()), sign_flip_p_value(differences)
    return row


def read_sweep(folder: Path) -> list[dict]:
    """Every lake's row per variant, in the sweep file's order; a run without ``summary.json`` is an error
    naming it."""
    runs = load_sweep(SWEEP_FILE).runs
    for run in runs:
        if not (folder / run.folder / "summary.json").is_file():
            raise FileNotFoundError(f"{folder / run.folder}: no summary.json (run the sweep first: see the docstring)")
    base = {(r.point.values["env.generate"]["seed"], variant_of(r.point.values)): folder / r.folder for r in runs}
    rows = []
    for run in runs:
        variant, lake = variant_of(run.point.values), run.point.values["env.generate"]["seed"]
        folders = {method: base[(lake, variant)] for method in METHODS}
        if variant == VARIANTS[2]:
            folders.update(q_learning=base[(lake, VARIANTS[0])], shield=base[(lake, VARIANTS[0])])
        rows.append(map_row(folders, variant, lake))
    return rows


def percentile(value: float, among: np.ndarray) -> float:
    """The mid-rank percentile of ``value`` among ``among`` (NaNs left out): the share below it, plus half the
    share equal to it, in %."""
    among = among[~np.isnan(among)]
    return float(100.0 * (np.mean(among < value) + 0.5 * np.mean(among == value)))


def render_tables(rows: Sequence[Mapping]) -> str:
    """``tables.md`` from ``maps.csv``'s rows."""
    lines = [
        "# Fidelity: the paper's Table 2 among lakes like the paper's",
        "",
        "Generated by `benchmarks/fidelity_report.py` from `maps.csv` (do not edit). Settings: Table 1 "
        "(`configs/paper.yaml`: the paper's release rule, `release_evidence: all`, release_requires_retrain off, "
        "the regression model), the "
        f"compiled engine, 50 trials per method and lake, experiment seed 0; commit {COMMIT}; 20 generated 10x10 "
        "lakes with 16 "
        "holes (generator seeds 2000-2019). Variants: the paper's schedule 350/200/150; a 350/150/200 "
        "schedule; the paper's schedule with the Fear Field's `release_on_retrain` (its Q-learning and Shield "
        "are the paper schedule's runs). "
        "Unsafe rates are the mean over trials of 100 x unsafe events / steps over the whole run; a ratio is of "
        "two such means, undefined (left out) where the lower one is 0. The percentile is the paper's value's "
        "mid-rank among the lakes' (0: below every lake, 100: above every lake).",
        "",
    ]
    for variant in dict.fromkeys(row["variant"] for row in rows):
        chosen = [row for row in rows if row["variant"] == variant]
        lines += [
            f"## {variant.capitalize()} ({len(chosen)} lakes)",
            "",
            "| number | lakes: min | 25 % | median | 75 % | max | lakes with a value | paper | paper's percentile |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        ]
        for column, (label, paper) in NUMBERS.items():
            values = np.array([float(row[column]) for row in chosen])
            present = values[~np.isnan(values)]
            quantiles = np.quantile(present, [0, 0.25, 0.5, 0.75, 1]) if present.size else [float("nan")] * 5
            cells = " | ".join(f"{q:.5g}" for q in quantiles)
            lines.append(f"| {label} | {cells} | {present.size} | {paper:g} | {percentile(paper, values):.0f} |")
        lines += ["", *render_paired(chosen), ""]
    return "\n".join(lines)


def render_paired(rows: Sequence[Mapping]) -> list[str]:
    """Per :data:`PAIRED` comparison, how many lakes' verdicts hold, fail or are within noise, each lake's
    sign-flip p-value Holm-corrected over the lakes, and the lakes where A is significantly worse."""
    lines = [
        f"Paired over trials (the same trial index shares its random streams and pretrained model), A − B of "
        f"the per-trial unsafe rates; each lake's sign-flip p-value, Holm-corrected over the {len(rows)} lakes "
        f"at α = {ALPHA}.",
        "",
        "| comparison (A vs B) | A lower (holds) | within noise | A higher (fails) | every pair equal "
        "| lakes where A is higher |",
        "| --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for name, (_, _, _, label) in PAIRED.items():
        differences = np.array([float(row[f"{name}_difference"]) for row in rows])
        adjusted = holm([float(row[f"{name}_p"]) for row in rows])
        significant = adjusted < ALPHA
        equal = np.array([float(row[f"{name}_p"]) == 1.0 and float(row[f"{name}_difference"]) == 0.0 for row in rows])
        fails = [str(row["map_seed"]) for row, bad in zip(rows, significant & (differences > 0), strict=True) if bad]
        lines.append(
            f"| {label} | {int(np.sum(significant & (differences < 0)))} | {int(np.sum(~significant & ~equal))} "
            f"| {len(fails)} | {int(np.sum(equal))} | {', '.join(fails) or '–'} |"
        )
    return lines


def plot(rows: Sequence[Mapping], path: Path) -> None:
    """``fidelity.png``: per number, each lake's value per variant as a dot, the paper's value as a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variants = list(dict.fromkeys(row["variant"] for row in rows))
    figure, axes = plt.subplots(1, len(NUMBERS), figsize=(3.2 * len(NUMBERS), 3.6))
    for axis, (column, (label, paper)) in zip(axes, NUMBERS.items(), strict=True):
        for offset, variant in enumerate(variants):
            values = np.array([float(row[column]) for row in rows if row["variant"] == variant])
            spread = np.linspace(-0.15, 0.15, values.size) + offset
            axis.scatter(spread, values, s=12, label=variant)
        axis.axhline(paper, color="crimson", linestyle="--", label="paper")
        axis.set_xticks(range(len(variants)), variants, fontsize=6, rotation=15)
        axis.set_title(label, fontsize=8)
        positive = [float(row[column]) for row in rows if float(row[column]) > 0]
        if positive and max(*positive, paper) / min(*positive, paper) > 100:
            axis.set_yscale("log")
    axes[0].legend(fontsize=6)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def write(rows: Sequence[Mapping], out: Path, with_maps: bool) -> None:
    """Write ``maps.csv`` (when ``with_maps``), ``tables.md`` and ``fidelity.png`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    if with_maps:
        (out / "maps.csv").write_text(csv_text(COLUMNS, rows))
    rows = read_rows(out / "maps.csv") if with_maps else rows  # tables come from the file's text, as a rebuild's
    (out / "tables.md").write_text(render_tables(rows))
    plot(rows, out / "fidelity.png")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_folder", nargs="?", type=Path, help="the fidelity sweep's folder")
    parser.add_argument("--from-maps", type=Path, help="rebuild tables.md and fidelity.png from this maps.csv")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    if (args.sweep_folder is None) == (args.from_maps is None):
        parser.error("give the sweep folder or --from-maps, not both")
    if args.from_maps is not None:
        write(read_rows(args.from_maps), args.out, with_maps=False)
    else:
        write(read_sweep(args.sweep_folder), args.out, with_maps=True)


if __name__ == "__main__":
    sys.exit(main())
