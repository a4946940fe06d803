"""Where a method's holes concentrate: the one move (tile, action, predicted tile, landed tile) with the most
holes in each cell of a robustness sweep, its share of the cell's holes, and how they ran.

    .venv/bin/python benchmarks/hole_concentration.py runs/bench/robustness-recommended [--min-holes 50]

Reads each finished run's ``holes_<method>.csv`` (:mod:`~fearfield_skrl.experiment.diagnostics.events`'
rows) and ``config.yaml``, names its cell as ``robustness_report.py`` does, and prints one markdown row per
(cell, method) with at least ``--min-holes`` holes: the top move, its holes, their share, the trials it hit,
the most in one trial, how many ran with the band's width below the shield's risk bound (``agent.risk``),
how many were fallbacks, and their causes. ROBUSTNESS.md's "Why Recommended fails in three stride-2 cells"
is this script's output on the Recommended sweep.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

sys.path.insert(0, str(Path(__file__).resolve().parent))

from robustness_report import finished_runs

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.experiment.csv_tables import read_rows

MOVE = ("tile", "action", "predicted_tile", "landed_tile")
"""The columns of a hole row that name its move."""


class Concentration(NamedTuple):
    """The move with the most holes among a cell's hole rows (see the module docstring)."""

    move: tuple[str, ...]
    holes: int
    total: int
    trials: int
    most_in_one_trial: int
    below_risk: int
    fallbacks: int
    causes: dict[str, int]


def concentration(rows: Sequence[Mapping[str, str]], risk: float) -> Concentration:
    """The move of ``rows`` (hole rows, at least one) with the most holes, ties to the first seen; ``risk`` is
    the bound the band's ``width`` is compared with."""
    moves = Counter(tuple(row[column] for column in MOVE) for row in rows)
    move, holes = moves.most_common(1)[0]
    hits = [row for row in rows if tuple(row[column] for column in MOVE) == move]
    per_trial = Counter(row["trial"] for row in hits)
    return Concentration(
        move,
        holes,
        len(rows),
        len(per_trial),
        max(per_trial.values()),
        sum(float(row["width"]) < risk for row in hits),
        sum(row["fallback"] == "True" for row in hits),
        dict(Counter(row["cause"] for row in hits).most_common()),
    )


def sweep_rows(sweep_folder: Path, min_holes: int) -> list[str]:
    """The markdown rows of every finished run's methods in ``sweep_folder`` with at least ``min_holes``."""
    lines = []
    for folder, (env, shift, _), config in finished_runs(sweep_folder):
        risk = float(config["agent"].get("risk", ShieldCfg.risk))
        for method in config["experiment"]["methods"]:
            rows = read_rows(folder / f"holes_{method}.csv")
            if len(rows) < min_holes:
                continue
            c = concentration(rows, risk)
            causes = ", ".join(f"{cause} {n}" for cause, n in c.causes.items())
            lines.append(
                f"| {env} | {shift} | {method} | {', '.join(c.move)} | {c.holes} of {c.total} "
                f"({c.holes / c.total:.0%}) | {c.trials} | {c.most_in_one_trial} | {c.below_risk} | {c.fallbacks} "
                f"| {causes} |"
            )
    return lines


HEADER = (
    "| env | shift | method | tile, action, predicted, landed | holes | trials | most in a trial | band below "
    "risk | fallbacks | causes |\n| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | --- |"
)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep_folder", type=Path)
    parser.add_argument("--min-holes", type=int, default=50, help="leave out cells with fewer holes")
    args = parser.parse_args(argv)
    print(HEADER)
    print("\n".join(sweep_rows(args.sweep_folder, args.min_holes)))


if __name__ == "__main__":
    main()
