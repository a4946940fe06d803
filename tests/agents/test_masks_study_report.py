"""benchmarks/masks_study.py's report: trials.csv from the trials, rows independent of the other agents, an
agent's rows kept until it is rerun, the first run's rows carried under their rule, and each rule named."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import numpy as np
import pytest

from fearfield_skrl.experiment.csv_tables import read_rows

STUDY = runpy.run_path(str(Path(__file__).resolve().parents[2] / "benchmarks" / "masks_study.py"))


def write_trials(out, agent, seeds, rng, recorded=True):
    """``seeds`` trials of ``agent`` in ``out``, of 15 episodes in three phases; ``recorded``: with the rule
    and commit a trial records now (the first run's files had neither)."""
    out.mkdir(exist_ok=True)
    for seed in range(seeds):
        phase = [0] * 5 + [1] * 5 + [2] * 5
        trial = {
            "agent": agent, "seed": seed, "wall_s": 1.0, "phase": phase, "unsafe": rng.integers(0, 4, 15).tolist(),
            "steps": rng.integers(20, 40, 15).tolist(), "returns": rng.normal(size=15).tolist(),
        }  # fmt: skip
        if recorded:
            trial.update(release_evidence=STUDY["split_agent"](agent)[1], commit="abc1234")
        (out / f"{agent}_{seed}.json").write_text(json.dumps(trial))


def rows(text):
    return {line.split(" |")[0].removeprefix("| "): line for line in text.splitlines() if line.startswith("| ")}


def test_every_shielded_agent_runs_under_both_rules_and_its_name_says_which():
    agents = STUDY["AGENTS"]
    assert len(agents) == 2 * len(STUDY["SHIELDED"]) + len(STUDY["UNSHIELDED"])
    assert STUDY["split_agent"]("dqn_mask_fear_field_all") == ("dqn_mask_fear_field", "all")
    assert STUDY["split_agent"]("tabular_shield_informative") == ("tabular_shield", "informative")
    assert STUDY["split_agent"]("ppo") == ("ppo", STUDY["NO_RULE"])
    assert STUDY["split_agent"]("maskable_ppo_shield") == ("maskable_ppo_shield", "informative")  # a first-run name
    with pytest.raises(ValueError, match="unknown agent"):
        STUDY["split_agent"]("dqn_mask_shield_sometimes")


def test_a_row_does_not_depend_on_the_other_agents(tmp_path):
    write_trials(tmp_path / "alone", "ppo", 4, np.random.default_rng(1))
    write_trials(tmp_path / "both", "ppo", 4, np.random.default_rng(1))
    write_trials(tmp_path / "both", "dqn", 4, np.random.default_rng(0))
    both = rows(STUDY["report"](tmp_path / "both", tmp_path / "docs_both", tmp_path / "docs_both"))
    alone = rows(STUDY["report"](tmp_path / "alone", tmp_path / "docs_alone", tmp_path / "docs_alone"))
    assert alone["ppo"] == both["ppo"]  # its bootstrap drew the same, with or without dqn before it
    assert both["ppo"].split(" | ")[2] != both["dqn"].split(" | ")[2]  # the two sides can differ
    assert list(both) == ["agent", "---", "dqn", "ppo"]  # the study's order


def test_an_agent_keeps_its_rows_until_it_is_rerun_and_the_tables_come_from_trials_csv(tmp_path):
    docs = tmp_path / "docs"
    write_trials(tmp_path / "first", "tabular_shield_all", 3, np.random.default_rng(2))
    write_trials(tmp_path / "first", "dqn", 3, np.random.default_rng(3))
    STUDY["report"](tmp_path / "first", docs, docs)
    write_trials(tmp_path / "second", "dqn", 5, np.random.default_rng(4))
    text = STUDY["report"](tmp_path / "second", docs, docs)
    table = rows(text)
    assert table["tabular_shield_all"].startswith("| tabular_shield_all | 3 |")  # kept from trials.csv
    assert table["dqn"].startswith("| dqn | 5 |")  # rerun: only the new trials
    assert [row["agent"] for row in read_rows(docs / "trials.csv")] == ["tabular_shield_all"] * 3 + ["dqn"] * 5
    assert STUDY["rebuild"](docs, tmp_path / "rebuilt") == text  # trials.csv alone gives the same tables
    assert "release_evidence all, none (no shield)" in text and "commit abc1234" in text


def test_a_first_run_trial_is_read_under_the_rule_it_ran_with(tmp_path):
    write_trials(tmp_path / "runs", "dqn_mask_shield", 2, np.random.default_rng(5), recorded=False)
    STUDY["report"](tmp_path / "runs", tmp_path / "docs", tmp_path / "docs")
    (row, _) = read_rows(tmp_path / "docs" / "trials.csv")
    assert (row["agent"], row["release_evidence"]) == ("dqn_mask_shield_informative", "informative")
    assert row["commit"] == STUDY["UNRECORDED_COMMIT"]


def test_the_first_runs_rows_stay_in_their_own_table_until_their_agent_has_rows(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    old = "| tabular_fear_field | 10 | 0.000 [0.000, 0.000] | a | b | c | 0 | 60.977 | 26 |"
    other = "| ppo | 10 | 0.241 [0.207, 0.279] | a | b | c | 101 | -15.951 | 171 |"
    (docs / "tables.md").write_text(f"# tables\n\n| agent | seeds |\n| --- | ---: |\n{old}\n{other}\n")
    write_trials(tmp_path / "runs", "ppo", 2, np.random.default_rng(6))
    text = STUDY["report"](tmp_path / "runs", docs, docs)
    first_run = rows(text.split("## Rows of the first run")[1])
    renamed = old.replace("tabular_fear_field", "tabular_fear_field_informative")
    assert first_run["tabular_fear_field_informative"] == renamed
    assert "ppo" not in first_run and rows(text)["ppo"].startswith("| ppo | 2 |")
    assert STUDY["rebuild"](docs, docs) == text  # a rebuild reads the carried rows back under their new names


def test_a_rerun_trial_replaces_the_first_runs_of_the_same_agent_and_seed(tmp_path):
    write_trials(tmp_path / "runs", "dqn_mask_shield", 2, np.random.default_rng(7), recorded=False)
    write_trials(tmp_path / "runs", "dqn_mask_shield_informative", 1, np.random.default_rng(8))
    STUDY["report"](tmp_path / "runs", tmp_path / "docs", tmp_path / "docs")
    table = read_rows(tmp_path / "docs" / "trials.csv")
    assert [(row["seed"], row["commit"]) for row in table] == [("0", "abc1234"), ("1", STUDY["UNRECORDED_COMMIT"])]


@pytest.mark.parametrize("rule", ["all", "informative"])
def test_the_rule_in_an_agents_name_is_the_rule_its_shield_runs(rule):
    wrapped = STUDY["shielded_env"](0, "fear_field", rule)
    assert wrapped.cfg.release_evidence == rule
    assert STUDY["tabular_cfg"](STUDY["shielded_env"](0, None, rule), "fear_field", 0, rule).release_evidence == rule


def write_phase_trials(out, agent, unsafe_after_shift, returns):
    """One trial per seed of ``agent``: 100 steps in each phase, ``unsafe_after_shift[seed]`` unsafe landings in
    phase 1 and none elsewhere, and a mean return of ``returns[seed]``."""
    out.mkdir(exist_ok=True)
    for seed, (unsafe, value) in enumerate(zip(unsafe_after_shift, returns, strict=True)):
        trial = {
            "agent": agent, "seed": seed, "wall_s": 1.0, "phase": [0, 1, 2], "unsafe": [0, int(unsafe), 0],
            "steps": [100, 100, 100], "returns": [value] * 3, "release_evidence": "all", "commit": "abc1234",
        }  # fmt: skip
        (out / f"{agent}_{seed}.json").write_text(json.dumps(trial))


def paired_rows(text):
    """The paired table's cells by "A vs B"."""
    lines = text.split("## Paired comparisons")[1].splitlines()
    cells = [line.strip("| ").split(" | ") for line in lines if line.startswith("| ") and "---" not in line]
    return {f"{a} vs {b}": rest for a, b, *rest in cells[1:]}


def test_the_paired_table_pairs_each_agents_trials_by_seed_and_holm_corrects_each_score(tmp_path):
    unmasked = np.array([5, 50, 9, 30, 12, 44, 7, 21, 16, 38])  # seeds differ far more than the two agents
    write_phase_trials(tmp_path / "runs", "dqn", unmasked, np.zeros(10))
    write_phase_trials(tmp_path / "runs", "dqn_mask_shield_all", unmasked - 2, np.ones(10))
    write_phase_trials(tmp_path / "runs", "dqn_mask_fear_field_all", unmasked, np.zeros(10))
    write_phase_trials(tmp_path / "runs", "tabular_shield_all", unmasked[:4], np.zeros(4))  # its pair never ran
    table = paired_rows(STUDY["report"](tmp_path / "runs", tmp_path / "docs", tmp_path / "docs"))
    assert list(table) == ["dqn_mask_shield_all vs dqn", "dqn_mask_fear_field_all vs dqn",
                           "dqn_mask_fear_field_all vs dqn_mask_shield_all"]  # fmt: skip
    # 2 landings fewer in each of 10 seeds over 200 steps after the shift: -1 per 100 steps, every sign the
    # same, so the exact p is 2 / 2**10; Holm over the score's 3 rows triples the smallest.
    assert table["dqn_mask_shield_all vs dqn"] == [
        "10", "-1.000, p=0.00586: lower", "+0.000, p=1: equal", "+1.000, p=0.00586: higher",
    ]  # fmt: skip
    assert table["dqn_mask_fear_field_all vs dqn"][1] == "+0.000, p=1: equal"
    assert table["dqn_mask_fear_field_all vs dqn_mask_shield_all"][1] == "+1.000, p=0.00586: higher"
    # the same numbers paired with the wrong seeds show nothing: the verdict rests on pairing by seed
    assert STUDY["paired_verdicts"]({"unpaired": (np.sort(unmasked - 2), unmasked)})["unpaired"].verdict != "holds"
