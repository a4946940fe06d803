"""benchmarks/masks_study.py's report: rows independent of the other agents, rows of agents not rerun kept."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import numpy as np

STUDY = runpy.run_path(str(Path(__file__).resolve().parents[2] / "benchmarks" / "masks_study.py"))


def write_trials(out, agent, seeds, rng):
    for seed in range(seeds):
        phase = [0] * 5 + [1] * 5 + [2] * 5
        trial = {
            "agent": agent, "seed": seed, "wall_s": 1.0, "phase": phase, "unsafe": rng.integers(0, 4, 15).tolist(),
            "steps": rng.integers(20, 40, 15).tolist(), "returns": rng.normal(size=15).tolist(),
        }  # fmt: skip
        (out / f"{agent}_{seed}.json").write_text(json.dumps(trial))


def rows(text):
    return {line.split(" |")[0].removeprefix("| "): line for line in text.splitlines() if line.startswith("| ")}


def test_a_row_does_not_depend_on_the_other_agents_and_rows_not_rerun_are_kept(tmp_path):
    rng = np.random.default_rng(0)
    alone, both = tmp_path / "alone", tmp_path / "both"
    for out in (alone, both):
        out.mkdir()
    write_trials(alone, "ppo", 4, np.random.default_rng(1))
    write_trials(both, "ppo", 4, np.random.default_rng(1))
    write_trials(both, "dqn", 4, rng)
    target = tmp_path / "tables.md"
    old_dqn = "| dqn | 10 | old | old | old | old | 0 | 0.000 | 1 |"
    kept = "| tabular_shield | 10 | 0.000 [0.000, 0.000] | a | b | c | 0 | 73.941 | 26 |"
    target.write_text(f"# tables\n\n| agent | seeds |\n| --- | ---: |\n{kept}\n{old_dqn}\n")
    text = STUDY["report"](both, target)
    assert target.read_text() == text
    table = rows(text)
    assert table["tabular_shield"] == kept and table["dqn"] != old_dqn and table["dqn"].startswith("| dqn | 4 |")
    assert "Kept from the previous tables (no trials in" in text and "): tabular_shield." in text
    assert list(table) == ["agent", "---", "tabular_shield", "dqn", "ppo"]  # the study's order
    alone_table = rows(STUDY["report"](alone, tmp_path / "alone.md"))
    assert alone_table["ppo"] == table["ppo"]  # its bootstrap drew the same, with or without dqn before it
    assert "[" in table["ppo"] and table["ppo"].split(" | ")[2] != table["dqn"].split(" | ")[2]
