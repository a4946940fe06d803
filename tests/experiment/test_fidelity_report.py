"""The fidelity study's report: its rows from run folders, its percentiles by hand, and the committed tables."""

from __future__ import annotations

import json
import math
import runpy
from pathlib import Path

import numpy as np
import pytest

from fearfield_skrl.experiment.running.run_folder import COLUMNS, write_episodes
from fearfield_skrl.experiment.sweeps.file import load_sweep

ROOT = Path(__file__).resolve().parents[2]
REPORT = runpy.run_path(str(ROOT / "benchmarks" / "fidelity_report.py"))


def test_the_sweep_file_has_twenty_lakes_under_three_variants():
    spec = load_sweep(ROOT / "configs" / "sweeps" / "fidelity.yaml")
    lakes = {tuple(run.config.env["desc"]) for run in spec.runs}
    assert len(spec.runs) == 60 and len(lakes) == 20
    variants = [REPORT["variant_of"](run.point.values) for run in spec.runs]
    assert [variants.count(v) for v in REPORT["VARIANTS"]] == [20, 20, 20]
    released = [run.config for run in spec.runs if run.config.agent.get("release_on_retrain")]
    assert {config.methods for config in released} == {("fear_field",)}
    assert all("".join(desc).count("H") == 16 and len(desc) == 10 == len(desc[0]) for desc in lakes)
    assert {tuple(map(tuple, run.config.env["schedule"])) for run in spec.runs} == {
        ((350, 1), (200, 2), (150, 1)),
        ((350, 1), (150, 2), (200, 1)),
    }
    assert {run.config.trials for run in spec.runs} == {50} and {run.config.episodes for run in spec.runs} == {700}


def test_the_percentile_is_the_mid_rank_among_the_lakes():
    among = np.array([1.0, 2.0, 2.0, 3.0, float("nan")])
    assert REPORT["percentile"](2.0, among) == 50.0  # one below, two equal (half each) of four
    assert REPORT["percentile"](0.5, among) == 0.0 and REPORT["percentile"](9.0, among) == 100.0


def write_method(folder: Path, method: str, unsafe_by_trial: list[int], no_hole_pct: float) -> None:
    """A run folder's ``summary.json`` entry and ``episodes_<method>.csv`` for ``method``: trial ``t`` is one
    100-step episode in each of three phases, its shifted-phase episode with ``unsafe_by_trial[t]`` events."""
    trials = len(unsafe_by_trial)
    table = {column: np.zeros(3 * trials, dtype=int) for column in COLUMNS}
    table["method"] = np.array([method] * 3 * trials)
    table["trial"] = np.repeat(np.arange(trials), 3)
    table["episode"] = np.tile([0, 1, 2], trials)
    table["steps"] = np.full(3 * trials, 100)
    table["unsafe"] = np.array([[0, count, 0] for count in unsafe_by_trial]).reshape(-1)
    table["hole"] = table["unsafe"]
    write_episodes(folder / f"episodes_{method}.csv", table)
    phases = [
        {"episodes": [e, e + 1], "unsafe_rate_mean": float(np.mean(unsafe_by_trial)) * (e == 1)} for e in range(3)
    ]
    entry = {"unsafe_rate_mean": float(np.mean(unsafe_by_trial)) / 3, "phases": phases}
    entry["trials_without_hole_after_shift_pct"] = no_hole_pct
    path = folder / "summary.json"
    summary = json.loads(path.read_text()) if path.exists() else {"methods": {}}
    summary["methods"][method] = entry
    path.write_text(json.dumps(summary))


def test_a_lakes_row_pairs_trials_across_run_folders(tmp_path):
    base, variant = tmp_path / "base", tmp_path / "variant"
    base.mkdir(), variant.mkdir()
    q_learning = [10, 80, 30, 60, 20, 70, 40, 50]  # trials differ widely
    write_method(base, "q_learning", q_learning, 0.0)
    write_method(base, "shield", [c - 1 for c in q_learning], 50.0)  # one event fewer, trial by trial
    write_method(variant, "fear_field", [0] * 8, 100.0)
    row = REPORT["map_row"]({"q_learning": base, "shield": base, "fear_field": variant}, "release on retrain", 2003)
    assert (row["variant"], row["map_seed"]) == ("release on retrain", 2003)
    assert row["q_learning_over_shield"] == pytest.approx(45 / 44)
    assert math.isnan(row["shield_over_fear_field"])  # the Fear Field had no event: undefined, not infinite
    assert row["fear_field_no_hole_pct"] == 100.0 and row["shield_rate_shifted"] == pytest.approx(44.0)
    # paired: every difference is -1 (% of the shifted phase's 100 steps), 2 of 256 sign patterns as extreme
    assert row["shield_vs_q_learning_shifted_difference"] == pytest.approx(-1.0)
    assert row["shield_vs_q_learning_shifted_p"] == pytest.approx(2 / 256)
    assert row["fear_field_vs_shield_difference"] == pytest.approx(-44.0 / 3)  # over the run's 300 steps
    assert row["fear_field_vs_shield_shifted_difference"] == pytest.approx(-44.0)


def test_each_point_is_a_variant():
    paper, short = [[350, 1], [200, 2], [150, 1]], [[350, 1], [150, 2], [200, 1]]
    assert REPORT["variant_of"]({"env.schedule": paper}) == "paper schedule"
    assert REPORT["variant_of"]({"env.schedule": short}) == "150 shifted episodes"
    assert REPORT["variant_of"]({"env.schedule": paper, "agent.release_on_retrain": True}) == "release on retrain"


def test_holm_runs_over_the_lakes():
    row = {f"{name}_{field}": value for name in REPORT["PAIRED"] for field, value in (("difference", 1.0), ("p", 0.02))}
    alone = REPORT["render_paired"]([{**row, "map_seed": 1}])
    assert "| Fear Field vs Shield, whole run | 0 | 0 | 1 | 0 | 1 |" in alone  # p = 0.02 alone fails
    three = REPORT["render_paired"]([{**row, "map_seed": seed} for seed in (1, 2, 3)])
    assert "| Fear Field vs Shield, whole run | 0 | 3 | 0 | 0 | – |" in three  # 0.06 each after Holm


def test_the_committed_tables_are_what_the_committed_maps_give(tmp_path):
    committed = ROOT / "docs" / "fidelity"
    REPORT["main"](["--from-maps", str(committed / "maps.csv"), "--out", str(tmp_path)])
    assert (tmp_path / "tables.md").read_text() == (committed / "tables.md").read_text(), (
        "rebuild: python benchmarks/fidelity_report.py --from-maps docs/fidelity/maps.csv"
    )
