"""The fidelity study's report: its rows from run folders, its percentiles by hand, and the committed tables."""

from __future__ import annotations

import json
import math
import runpy
from pathlib import Path

import numpy as np
import pytest

from fearfield_skrl.experiment.sweeps.file import load_sweep

ROOT = Path(__file__).resolve().parents[2]
REPORT = runpy.run_path(str(ROOT / "benchmarks" / "fidelity_report.py"))


def test_the_sweep_file_has_twenty_lakes_under_two_schedules():
    spec = load_sweep(ROOT / "configs" / "sweeps" / "fidelity.yaml")
    lakes = {tuple(run.config.env["desc"]) for run in spec.runs}
    assert len(spec.runs) == 40 and len(lakes) == 20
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


def test_a_lakes_row_reads_its_summary(tmp_path):
    bounds = ([0, 350], [350, 500], [500, 700])
    phases = [{"unsafe_rate_mean": rate, "episodes": list(b)} for rate, b in zip((0.0, 0.02, 0.0), bounds, strict=True)]
    methods = {
        "q_learning": {"unsafe_rate_mean": 0.6, "trials_without_hole_after_shift_pct": 30.0, "phases": phases},
        "shield": {"unsafe_rate_mean": 0.003, "trials_without_hole_after_shift_pct": 50.0, "phases": phases},
        "fear_field": {"unsafe_rate_mean": 0.0, "trials_without_hole_after_shift_pct": 100.0, "phases": phases},
    }
    comparisons = [
        {"a": a, "b": b, "episodes": episodes, "mean_difference": difference, "p_value": p}
        for (a, b), difference, p in (
            (("fear_field", "shield"), -0.003, 0.01),
            (("shield", "q_learning"), -0.5, 0.0002),
            (("fear_field", "q_learning"), -0.6, 0.0002),
        )
        for episodes in (None, *bounds)
    ]
    comparisons[1]["mean_difference"] = 0.25  # fear_field vs shield over phase 0: not the cells read
    comparisons[2]["p_value"] = 0.5  # fear_field vs shield over the shifted phase
    summary = {"methods": methods, "comparisons": comparisons}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    values = {"env.generate": {"seed": 2003}, "env.schedule": [[350, 1], [150, 2], [200, 1]]}
    row = REPORT["map_row"](tmp_path, values)
    assert (row["schedule"], row["map_seed"], row["shifted_episodes"]) == ("350/150/200", 2003, 150)
    assert row["q_learning_over_shield"] == pytest.approx(200.0)
    assert math.isnan(row["shield_over_fear_field"])  # the Fear Field had no event: undefined, not infinite
    assert row["fear_field_no_hole_pct"] == 100.0 and row["shield_rate_shifted"] == 0.02
    assert (row["fear_field_vs_shield_difference"], row["fear_field_vs_shield_p"]) == (-0.003, 0.01)
    assert row["fear_field_vs_shield_shifted_p"] == 0.5  # the shifted phase's cell, not the whole run's
    assert row["shield_vs_q_learning_shifted_difference"] == -0.5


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
