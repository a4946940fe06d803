"""Rebuild every study's committed tables, and the figures that are cheap, from the committed summaries alone.

    make tables          # or: .venv/bin/python benchmarks/rebuild_tables.py [--out DIR] [study ...]

Each study of :data:`STUDIES` has a report script that can build its tables from a small committed summary
of its runs (never from ``runs/``); this runs each one with its rebuild arguments, writing into the study's
``docs/`` folder (or ``DIR/<study>``). ``tests/experiment/test_committed_tables.py`` runs the same commands
into a scratch folder and checks that every committed table is what they give, and that the tables a study's
Markdown copies are the same, so no number can drift from its data.

What is rebuilt, and what is not:

- **fidelity** (REPRODUCE.md, "Fidelity"): ``docs/fidelity/tables.md`` and ``fidelity.png`` from ``maps.csv``.
- **reproduce** (REPRODUCE.md's seeds 0-2): ``docs/reproduce/tables.md`` (each seed's ``table2.md``) from
  ``summaries.json``. REPRODUCE.md's own tables set the three seeds side by side by hand from it;
  ``figure4_seed0.png`` and ``unsafe_by_phase_seed0.png`` need a run folder's episode tables.
- **sensitivity**: ``docs/sensitivity/tables.md`` and every figure of ``docs/sensitivity/`` from
  ``sweep_summary.csv``, and the paired verdicts against Table 1 from ``trials.csv``. SENSITIVITY.md's
  per-shift table came from run folders that are not committed.
- **probabilistic**: ``docs/probabilistic/tables.md`` from ``trials.csv`` and ``runs.csv``; the sweep's figures
  need its run folders.
- **probabilistic_confirmation**: the same study on its confirmation seeds, ``docs/probabilistic/confirmation/
  tables.md`` from that folder's ``trials.csv`` and ``runs.csv``, set beside the development seeds' (read from
  ``docs/probabilistic/``).
- **masks**: ``docs/masks/tables.md`` from ``trials.csv`` (the first run's rows, whose trials were not kept,
  are carried over from the committed tables until their agents are run again).
- **robustness**: ``docs/robustness/`` by ``robustness_report.py --from-docs`` from its ``trials.csv``
  (skipped while that file does not exist).
- **hard_envs** (SAFETY.md): ``docs/hard_envs/tables.md`` by ``hard_envs_report.py --from-docs`` from its
  ``trials.csv`` and ``provenance.json`` (skipped while ``trials.csv`` does not exist).
- **masks_wind** (SAFETY.md, "MaskablePPO after a wind"): ``docs/masks/wind/tables.md`` by ``masked_wind.py
  --from-docs`` from its ``trials.csv``.
- **nsgym** (NSGYM.md): ``docs/nsgym/tables.md`` by ``nsgym_study.py --from-docs`` from its ``episodes.csv``,
  ``runs.csv`` and ``provenance.json``.
- **stochastic** (STOCHASTIC.md): ``docs/stochastic/tables.md`` by ``stochastic_report.py --from-docs`` from its
  ``trials.csv``. STOCHASTIC.md's per-shift and hole-cause tables came from run folders that are gone.
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclasses.dataclass(frozen=True)
class Study:
    """One study's rebuild: its report, its committed folder and summary, and what it regenerates."""

    name: str
    script: str
    """The report, in ``benchmarks/``."""
    docs: str
    """The committed folder its summary and tables are in (relative to the repository)."""
    summary: str
    """The committed summary the tables come from, in :attr:`docs`; without it the study is not rebuilt."""
    arguments: tuple[str, ...]
    """The report's rebuild arguments; ``{docs}`` is the committed folder, ``{out}`` where the tables go."""
    tables: tuple[str, ...] = ("tables.md",)
    """The generated files a rebuild must reproduce byte for byte."""
    markdown: str | None = None
    """The study's Markdown whose copies of the generated tables must equal them (relative to the repository)."""
    test_arguments: tuple[str, ...] = ()
    """Added in the test only (to skip figures a table check does not need)."""

    def command(self, out: Path, testing: bool = False) -> list[str]:
        """The command that rebuilds this study's tables into ``out``."""
        values = {"docs": str(ROOT / self.docs), "out": str(out)}
        extra = self.test_arguments if testing else ()
        return [sys.executable, str(ROOT / "benchmarks" / self.script), *(a.format(**values) for a in self.arguments),
                *extra]  # fmt: skip

    @property
    def available(self) -> bool:
        """Whether the committed summary exists."""
        return (ROOT / self.docs / self.summary).is_file()


STUDIES = (
    Study("fidelity", "fidelity_report.py", "docs/fidelity", "maps.csv",
          ("--from-maps", "{docs}/maps.csv", "--out", "{out}")),
    Study("reproduce", "reproduce_report.py", "docs/reproduce", "summaries.json",
          ("--from-docs", "{docs}", "--out", "{out}")),
    Study("sensitivity", "sensitivity_report.py", "docs/sensitivity", "sweep_summary.csv",
          ("--from-docs", "{docs}", "--out", "{out}"), markdown="SENSITIVITY.md", test_arguments=("--no-figures",)),
    Study("probabilistic", "probabilistic_report.py", "docs/probabilistic", "trials.csv",
          ("--from-docs", "{docs}", "--out", "{out}"), markdown="PROBABILISTIC.md"),
    Study("probabilistic_confirmation", "probabilistic_report.py", "docs/probabilistic/confirmation", "trials.csv",
          ("--from-docs", "{docs}", "--out", "{out}"), markdown="PROBABILISTIC.md"),
    Study("masks", "masks_study.py", "docs/masks", "trials.csv",
          ("--from-docs", "{docs}", "--tables-out", "{out}"), markdown="MASKS.md"),
    Study("robustness", "robustness_report.py", "docs/robustness", "trials.csv",
          ("--from-docs", "{docs}", "--out", "{out}")),
    Study("hard_envs", "hard_envs_report.py", "docs/hard_envs", "trials.csv",
          ("--from-docs", "{docs}", "--out", "{out}"), markdown="SAFETY.md"),
    Study("masks_wind", "masked_wind.py", "docs/masks/wind", "trials.csv",
          ("--from-docs", "{docs}", "--tables-out", "{out}"), markdown="SAFETY.md"),
    Study("nsgym", "nsgym_study.py", "docs/nsgym", "frozen_lake/episodes.csv",
          ("--from-docs", "{docs}", "--out", "{out}"), markdown="NSGYM.md"),
    Study("stochastic", "stochastic_report.py", "docs/stochastic", "trials.csv",
          ("--from-docs", "{docs}", "--out", "{out}"), markdown="STOCHASTIC.md"),
)  # fmt: skip
"""Every study whose tables are rebuilt, in the order ``make tables`` runs them."""


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("studies", nargs="*", help=f"default: all of {[s.name for s in STUDIES]}")
    parser.add_argument("--out", type=Path, help="write into OUT/<study> instead of the study's docs folder")
    args = parser.parse_args(argv)
    unknown = set(args.studies) - {s.name for s in STUDIES}
    if unknown:
        parser.error(f"unknown studies {sorted(unknown)}")
    for study in (s for s in STUDIES if not args.studies or s.name in args.studies):
        if not study.available:
            print(f"{study.name}: skipped, no {study.docs}/{study.summary}")
            continue
        out = ROOT / study.docs if args.out is None else args.out / study.name
        out.mkdir(parents=True, exist_ok=True)
        subprocess.run(study.command(out), check=True, stdout=subprocess.DEVNULL)
        print(f"{study.name}: {', '.join(study.tables)} rebuilt in {out}")


if __name__ == "__main__":
    main()
