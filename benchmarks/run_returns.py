"""Paired returns of a run folder's entries: "A's return is no lower than B's", as the robustness benchmark tests it.

    .venv/bin/python benchmarks/run_returns.py RUN_FOLDER recommended:fear_field recommended:shield

Each ``A:B`` names two entries of the run (methods or variants, ``episodes_<name>.csv``). A trial's score is its
mean episode return; the pairs are the run's trials (the same (seed, trial) in both entries). Per pair of entries:
the mean returns, the mean difference A − B as a share of B's mean return (its magnitude), and the verdict of
``robustness_report.return_verdicts`` (the sign-flip test, "no worse" against ``RETURN_MARGIN``, a tenth of B's
mean return), Holm-corrected over the pairs given. It prints a Markdown table that states its settings.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from robustness_report import RETURN_MARGIN, return_magnitude, return_verdicts

from fearfield_skrl.experiment.running.config import load_config
from fearfield_skrl.experiment.running.run_folder import read_episodes


def trial_returns(folder: Path, entry: str) -> np.ndarray:
    """Each trial's mean episode return of ``entry`` in the run ``folder``, ordered by trial."""
    episodes = read_episodes(folder / f"episodes_{entry}.csv")
    _, index = np.unique(episodes["trial"], return_inverse=True)
    return np.bincount(index, weights=episodes["return"]) / np.bincount(index)


def returns_table(folder: Path, pairs: list[tuple[str, str]]) -> str:
    """The Markdown table of ``pairs`` (A, B) of the run ``folder`` (the module docstring)."""
    cells = {(f"{a} vs {b}", "return"): {"A": {"return": trial_returns(folder, a)}, "B": {"return": trial_returns(
        folder, b)}} for a, b in pairs}  # fmt: skip
    verdicts = return_verdicts(cells, "A", "B")
    config = load_config(folder / "config.yaml")
    lines = [
        f"Settings: the run's config.yaml (seed {config.seed}, {config.trials} trials, {config.episodes} episodes; "
        "the entries' agent keys in its `experiment.methods`); a trial's score is its mean episode return; paired "
        f'by trial; sign-flip test of the mean difference, Holm over the {len(pairs)} pairs; "no worse" is A lower '
        f"than B by less than {RETURN_MARGIN:g} of B's mean return (`benchmarks/run_returns.py`).",
        "",
        "| A vs B | pairs | mean return A | mean return B | mean (A − B) / B | p (Holm) | verdict "
        "| no worse (margin) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- | --- |",
    ]
    for ((name, _), cell), verdict in zip(cells.items(), verdicts.values(), strict=True):  # the cells' order
        a, b = cell["A"]["return"], cell["B"]["return"]
        relative = (a.mean() - b.mean()) / float(return_magnitude(b.mean()))
        no_worse = f"{'yes' if verdict.no_worse else 'no'} (p {verdict.p_no_worse_holm:.3g})"
        outcome = {"holds": "higher", "fails": "lower"}.get(verdict.verdict, verdict.verdict)  # lower was better
        lines.append(f"| {name} | {verdict.pairs} | {a.mean():.2f} | {b.mean():.2f} | {relative:+.3f} | "
                     f"{verdict.p_holm:.3g} | {outcome} | {no_worse} |")  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("pairs", nargs="+", help="A:B, two entries of the run")
    args = parser.parse_args()
    pairs = []
    for pair in args.pairs:
        a, sep, b = pair.partition(":")
        if not (sep and a and b):
            parser.error(f"a pair is A:B, got {pair!r}")
        pairs.append((a, b))
    print(returns_table(args.folder, pairs))


if __name__ == "__main__":
    main()
