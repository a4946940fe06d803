"""The robustness benchmark's report: its per-trial summary from run folders, the paired and Holm-corrected
verdicts, the equal-weight tail aggregates, and the committed tables rebuilt from the committed summaries."""

from __future__ import annotations

import json
import os
import runpy
from pathlib import Path

import numpy as np
import pytest
import yaml

from fearfield_skrl.experiment.csv_tables import read_rows
from fearfield_skrl.experiment.results import aggregates, evidence
from fearfield_skrl.experiment.running.run_folder import COLUMNS, write_episodes

ROOT = Path(__file__).resolve().parents[2]
REPORT = runpy.run_path(str(ROOT / "benchmarks" / "robustness_report.py"))
DEVELOPMENT_SWEEP = ROOT / "runs" / "bench" / "robustness-fl"
"""A finished sweep folder of six FrozenLake-v1 points (the first three methods only); not in git."""


def cells(spec: dict[tuple[str, str], dict[str, list[float]]], steps: int = 10**6) -> dict:
    """Cells (as ``trials.csv`` reads back) from per-trial unsafe rates: ``spec`` maps (env, shift) to method
    label to rates; each trial has ``steps`` steps (so the Shield's rule-of-three floor is far below 1)."""
    rows = []
    for (env, shift), methods in spec.items():
        for method, rates in methods.items():
            for trial, rate in enumerate(rates):
                row = dict.fromkeys(REPORT["TRIAL_COLUMNS"], "0")
                row.update(env=env, shift=shift, method=method, trial=str(trial), steps=str(steps))
                row.update(unsafe=repr(float(rate) * steps / 100), unsafe_rate=repr(float(rate)), fallback_holes="")
                rows.append(row)
    return REPORT["cells_of"](rows)


def test_every_cell_weighs_the_same_whatever_its_trial_count():
    # a 20-trial cell (18 x 0, 2 x 10) and a 60-trial cell (54 x 0, 6 x 1), the Shield at 1 in both
    spec = {
        ("a", "stride2"): {"Shield": [1.0] * 20, "Fear Field": [0.0] * 18 + [10.0] * 2},
        ("b", "stride2"): {"Shield": [1.0] * 60, "Fear Field": [0.0] * 54 + [1.0] * 6},
    }
    scores = REPORT["pooled"](cells(spec), "Fear Field", "all")
    band_means = REPORT["band_means"]
    # by hand: the mean of the cell means (1.0 + 0.1) / 2; the worst 10 % of the weight is cell a's two 10s
    # (weight 2/40) and cell b's six 1s (weight 6/120): (0.05 x 10 + 0.05 x 1) / 0.1
    assert band_means(scores.normalised[0], scores.weights, [(0.0, 1.0)])[0] == pytest.approx(0.55)
    assert band_means(scores.normalised[0], scores.weights, [(0.9, 1.0)])[0] == pytest.approx(5.5)
    # pooled with equal trial weights they would be 26 / 80 and the worst 8 of 80, (20 + 6) / 8
    assert band_means(scores.normalised[0], np.ones(80), [(0.0, 1.0)])[0] == pytest.approx(26 / 80)
    assert band_means(scores.normalised[0], np.ones(80), [(0.9, 1.0)])[0] == pytest.approx(3.25)
    table = "\n".join(REPORT["aggregates_table"](REPORT["pooled_scores"](cells(spec)), "settings"))
    assert "| all | Fear Field | 2 | 0.55 [" in table and "| 5.5 [" in table


def test_the_band_mean_is_the_cvar_and_the_iqm_of_equal_weights():
    values = np.random.default_rng(3).exponential(size=40)
    weights = np.ones(40)
    assert REPORT["band_means"](values, weights, [(0.9, 1.0)])[0] == pytest.approx(evidence.cvar(values, 0.9))
    assert REPORT["band_means"](values, weights, [(0.25, 0.75)])[0] == pytest.approx(
        aggregates.interquartile_mean(values)
    )



def test_band_means_of_many_resamples_are_each_rows_own_taken_a_block_at_a_time():
    rows = 3 * REPORT["BAND_ROWS"] + 5  # more than one block, and a last block that is not full
    random = np.random.default_rng(4)
    values = random.exponential(size=(rows, 30))
    values[:, ::4] = 0.0  # ties
    weights = np.repeat([1 / 20, 1 / 10], 15)  # cells of unequal size
    bands = [(0.0, 1.0), (0.9, 1.0), (0.25, 0.75)]
    blocked = REPORT["band_means"](values, weights, bands)
    for row in (0, REPORT["BAND_ROWS"], rows - 1):
        for band, of_all in zip(bands, blocked, strict=True):
            assert of_all.shape == (rows,)
            unblocked = REPORT["band_means"](values[row : row + 1], weights, [band])[0][0]  # one row: one block
            assert of_all[row] == pytest.approx(unblocked, rel=1e-12)  # tied values may sort apart: the last bit


def test_a_cell_where_the_shield_had_no_event_is_normalised_by_its_rule_of_three_rate():
    spec = {("a", "slip"): {"Shield": [0.0] * 20, "Fear Field": [0.01] * 20}}
    scores = REPORT["pooled"](cells(spec, steps=1000), "Fear Field", "all")
    floor = 100 * -np.log(0.05) / (20 * 1000)  # per 100 steps, over the Shield's 20,000 steps
    assert scores.normalised[0] == pytest.approx(np.full(20, 0.01 / floor))


def test_a_resample_normalises_by_the_shield_of_the_same_draw():
    shield = list(np.random.default_rng(1).exponential(size=20))
    scores = REPORT["pooled"](cells({("a", "ramp"): {"Shield": shield}}), "Shield", "all")
    means = REPORT["band_means"](scores.normalised, scores.weights, [(0.0, 1.0)])[0]
    assert means == pytest.approx(np.ones(REPORT["RESAMPLES"] + 1))  # the Shield over itself, resample by resample


def test_a_cells_rate_is_pooled_with_its_exact_interval():
    assert REPORT["rate_text"](np.array([0, 0]), np.array([400, 600])) == "0 [0, 0.3]"  # rule of three: 3 / 1000
    # 5 events in 1000 steps (the trials' own rates 1.0 and 0.375 average 0.6875, not shown); Garwood:
    # chi2(0.025; 10) / 2 = 1.62, chi2(0.975; 12) / 2 = 11.67 events, over 1000 steps
    assert REPORT["rate_text"](np.array([2, 3]), np.array([200, 800])) == "0.5 [0.162, 1.17]"


def test_every_table_states_its_settings():
    data = cells({("a", "stride2"): {"Shield": [0.1] * 3}, ("FrozenLake-v1", "slip"): {"Shield": [0.1] * 2}})
    rule = {"model": "regression", "release_evidence": "all", "release_requires_retrain": False}
    settings = {
        "Q-learning": {**rule, "fear_field_width": "max"},
        "Shield": {**rule, "fear_field_width": "max"},
        "Fear Field": {**rule, "fear_field_width": "max"},
        "FF informative": {**rule, "release_evidence": "informative", "fear_field_width": "max"},
        "FF requires retrain": {**rule, "release_requires_retrain": True, "fear_field_width": "max"},
        "Static band": {**rule, "fear_field_width": "static"},
        "Recommended": {**rule, "model": "categorical", "fear_field_width": "max", "move_set": "displacements",
                        "hazard_memory": True, "horizon": 1},
    }  # fmt: skip
    provenance = {"settings": settings, "engines": {"a": "compiled", "FrozenLake-v1": "skrl"}, "seeds": [1, 2]}
    provenance.update(sweep="robustness-s1", commit="0123456789abcdef", date="2026-12-21")
    assert REPORT["caption"](data, provenance) == (
        "Settings: release rule `release_evidence: all` for Shield / Fear Field / Static band / Recommended; "
        "`release_evidence: informative` for FF informative; `release_evidence: all` with "
        "`release_requires_retrain` for FF requires retrain; band width (`fear_field_width`) `max` for Fear Field / "
        "FF informative / FF requires retrain / Recommended; `static` for Static band; model categorical, "
        "regression; move classes (`move_set`) `axes`, hazard memory off, horizon 1 for Shield / Fear Field / FF "
        "informative / FF requires retrain / Static band; `displacements`, hazard memory on, horizon 1 for "
        "Recommended; engine compiled (a), skrl (FrozenLake-v1); trials per cell 3 (a), 2 (FrozenLake-v1); seeds "
        "1, 2; shift kinds stride2, slip; sweep `robustness-s1` at commit 0123456 (2026-12-21)."
    )
    many = {f"gen{i}": "60" for i in range(4)} | {"FrozenLake-v1": "20"}
    assert REPORT["grouped"](many) == "60 (4 envs), 20 (FrozenLake-v1)"


def test_the_forest_plots_interval_is_a_paired_bootstrap_of_the_mean_difference():
    assert REPORT["paired_interval"](np.full(10, 0.25)) == (0.25, 0.25)
    low, high = REPORT["paired_interval"](np.array([-1.0, 1.0] * 50))  # sd 1 over 100 pairs: about +- 1.96 / 10
    assert low == pytest.approx(-0.196, abs=0.02) and high == pytest.approx(0.196, abs=0.02)


def test_the_fear_field_table_sums_releases_and_fallback_holes_over_trials():
    data = cells({("a", "slip"): {"Shield": [0.1, 0.2], "Fear Field": [0.0, 0.1]}})
    data[("a", "slip")]["Fear Field"]["releases_without_retrain"] = np.array([1.0, 2.0])
    data[("a", "slip")]["Fear Field"]["fallback_holes"] = np.array([4.0, 0.0])
    causes = [{"env": "a", "shift": "slip", "method": "Fear Field", "cause": "fallback", "holes": "4"}]
    others = " | ".join(["–"] * (len(REPORT["FEAR_FIELD_TYPES"]) - 1))  # the Fear Field-type methods that did not run
    assert f"| a | slip | 3 / 4 | {others} | fallback 4 |" in REPORT["fear_field_table"](data, causes, "settings")
    data[("a", "slip")]["Shield"]["goal_rate_at_shift"] = np.array([1.0, 0.5])
    assert "| a | slip | – | 0.75 | 0.00 | – |" in "\n".join(REPORT["goals_table"](data, "settings"))


def test_paired_verdicts_see_a_small_constant_advantage_that_unpaired_ones_miss():
    shield = list(np.linspace(0.0, 2.0, 20))  # trials differ widely
    fear_field = [rate - 0.01 for rate in shield]  # one hundredth lower, trial by trial
    data = cells({("a", "ramp"): {"Shield": shield, "Fear Field": fear_field}})
    verdict = REPORT["family_verdicts"](data, "Fear Field", "Shield")["a/ramp"]
    assert verdict.verdict == "holds" and verdict.pairs == 20
    assert aggregates.verdict(np.array(fear_field), np.array(shield)) == "within noise"  # the unpaired test


def test_holm_runs_within_a_comparison_over_its_cells():
    worse = {"Shield": [0.0] * 6, "Fear Field": [1.0] * 6}  # A higher in all 6 pairs: exact p = 2 / 64
    alike = {"Shield": [0.5] * 6, "Fear Field": [0.5] * 6}  # p = 1
    alone = REPORT["family_verdicts"](cells({("a", "slip"): worse}), "Fear Field", "Shield")["a/slip"]
    assert alone.p_value == pytest.approx(2 / 64) and alone.verdict == "fails"
    family = cells({("a", "slip"): worse, ("b", "slip"): alike, ("c", "ramp"): alike})
    verdicts = REPORT["family_verdicts"](family, "Fear Field", "Shield")
    assert verdicts["a/slip"].p_holm == pytest.approx(3 * 2 / 64) and verdicts["a/slip"].verdict == "within noise"
    counts = "\n".join(REPORT["counts_table"]({("Fear Field", "Shield"): verdicts}, "settings"))
    assert "| Fear Field vs Shield | all | 0 | 0 | 1 | 2 | 0 | 3 |" in counts
    assert "| Fear Field vs Shield | slip | 0 | 0 | 1 | 1 | 0 | 2 |" in counts
    assert "| Fear Field vs Shield | stride2 |" not in counts  # no cell of that kind


def test_within_noise_with_non_inferiority_shown_is_no_worse_by_the_margin():
    shield = [0.5] * 20
    close = [0.5 + 1e-5 * (-1) ** trial for trial in range(20)]  # mean difference 0, far inside the margin
    far = [0.5 + 0.01 * (-1) ** trial for trial in range(20)]  # mean 0 too, but 10x the margin either way
    data = cells(
        {("a", "ramp"): {"Shield": shield, "Fear Field": close}, ("b", "ramp"): {"Shield": shield, "Fear Field": far}}
    )
    verdicts = REPORT["family_verdicts"](data, "Fear Field", "Shield")
    assert REPORT["verdict_text"](verdicts["a/ramp"]) == "no worse (margin 0.001)"
    assert REPORT["verdict_text"](verdicts["b/ramp"]) == "within noise"


def test_the_profiles_cross_where_their_difference_changes_sign():
    # normalised by the Shield's mean 1: the Fear Field is lower in most trials and far higher in one
    spec = {("a", "stride2"): {"Shield": [1.0] * 4, "Fear Field": [0.5, 0.5, 0.5, 3.0]}}
    assert REPORT["crossings"](cells(spec), "Fear Field", "Shield") == [(1.0, "Shield")]


def write_run(folder: Path, methods: list[str], agent: dict) -> None:
    """A finished run folder: two trials of 64 ten-step episodes (phases 60 / 2 / 2) per method; trial 1 has an
    unsafe event in episode 0 and in episode 60 (shifted); goals in phase-0 episodes 3-59 of trial 0 only;
    each episode's return is its index; the Fear Field's events and holes listed below; ``agent``, the config's
    agent section."""
    folder.mkdir(parents=True)
    schedule = [[60, 1], [2, 2], [2, 1]]
    config = {"experiment": {"seed": 3, "methods": methods, "episodes": 64}, "env": {"schedule": schedule}}
    (folder / "config.yaml").write_text(yaml.safe_dump({**config, "agent": agent}))
    (folder / "run.json").write_text(json.dumps({"timings": {m: {"engine": "compiled"} for m in methods}}))
    for method in methods:
        table = {column: np.zeros(128, dtype=int) for column in COLUMNS}
        table["method"] = np.array([method] * 128)
        table["trial"], table["episode"] = np.repeat([0, 1], 64), np.tile(np.arange(64), 2)
        table["steps"], table["return"] = np.full(128, 10), table["episode"].astype(float)
        table["unsafe"][[64, 124]] = 1
        table["hole"] = table["unsafe"]
        table["goal"] = np.zeros(128, dtype=bool)
        table["goal"][3:60] = True  # trial 0: 7 of the first 10 (before the window), all 50 of the window
        write_episodes(folder / f"episodes_{method}.csv", table)
        events = "trial,release_without_retrain\n0,True\n1,True\n1,True\n1,False\n" if method == "fear_field" else ""
        holes = (
            "trial,fallback,cause\n0,True,fallback\n0,True,fallback\n0,False,blind\n" if method != "q_learning" else ""
        )
        (folder / f"events_{method}.csv").write_text(events or "trial,release_without_retrain\n")
        (folder / f"holes_{method}.csv").write_text(holes or "trial,fallback,cause\n")


def test_collect_writes_one_row_per_trial_from_the_run_folders(tmp_path):
    sweep = tmp_path / "sweep"
    values = {"env.map_name": "paper10x10", "env.schedule": [[60, 1], [2, 2], [2, 1]]}
    points = [
        {"slug": "p0", "values": {**values, "experiment.methods": ["q_learning", "shield", "fear_field"]}},
        {
            "slug": "p1",
            "values": {**values, "experiment.methods": ["fear_field"], "agent.release_evidence": "informative"},
        },
    ]
    runs = [{"folder": "points/p0/seed-3"}, {"folder": "points/p1/seed-3"}, {"folder": "points/p2/seed-3"}]
    sweep.mkdir()
    (sweep / "sweep.yaml").write_text(yaml.safe_dump({"points": points, "runs": runs}))
    write_run(sweep / "points/p0/seed-3", ["q_learning", "shield", "fear_field"], {"release_evidence": "all"})
    write_run(sweep / "points/p1/seed-3", ["fear_field"], {"release_evidence": "informative"})  # p2 never ran: left out
    (tmp_path / "sweep.commit").write_text("abc1234\n")
    trials, causes, provenance = REPORT["collect"](sweep)
    assert [(row["method"], row["trial"]) for row in trials] == [
        (m, t) for m in ("Q-learning", "Shield", "Fear Field", "FF informative") for t in (0, 1)
    ]
    first, second = trials[4], trials[5]  # the Fear Field's
    assert (first["env"], first["shift"], first["seed"]) == ("paper", "stride2", 3)
    assert (first["steps"], first["unsafe"], second["unsafe"], second["unsafe_shifted"]) == (640, 0, 2, 1)
    assert second["unsafe_rate"] == pytest.approx(100 * 2 / 640) and second["steps_shifted"] == 20
    assert second["unsafe_rate_shifted"] == pytest.approx(100 * 1 / 20)
    assert first["goal_rate_at_shift"] == 1.0 and second["goal_rate_at_shift"] == 0.0
    assert first["return"] == pytest.approx(31.5)
    assert (first["releases_without_retrain"], second["releases_without_retrain"]) == (1, 2)
    assert (first["fallback_holes"], second["fallback_holes"]) == (2, 0)
    assert trials[2]["fallback_holes"] is None  # the Shield has no fallback
    assert {(row["method"], row["cause"]): row["holes"] for row in causes}[("Fear Field", "fallback")] == 2
    assert provenance["commit"] == "abc1234" and provenance["seeds"] == [3]
    assert provenance["settings"]["FF informative"]["release_evidence"] == "informative"
    assert provenance["engines"] == {"paper": "compiled"}
    assert provenance["runs"] == {"finished": 2, "in_sweep": 3}


@pytest.mark.skipif(not DEVELOPMENT_SWEEP.is_dir(), reason="runs/bench/robustness-fl is a local sweep folder")
def test_the_tables_from_a_sweep_are_what_its_summaries_give(tmp_path):
    swept, rebuilt = tmp_path / "swept", tmp_path / "rebuilt"
    REPORT["main"]([str(DEVELOPMENT_SWEEP), "--out", str(swept)])
    REPORT["main"](["--from-docs", str(swept), "--out", str(rebuilt)])
    assert (rebuilt / "tables.md").read_text() == (swept / "tables.md").read_text()
    # each method's whole-run and shifted-phase numbers agree with the run's own summary.json
    data = REPORT["cells_of"](read_rows(swept / "trials.csv"))
    for folder in sorted(DEVELOPMENT_SWEEP.glob("points/*/seed-0")):
        summary = json.loads((folder / "summary.json").read_text())["methods"]
        point = json.loads((folder.parent / "point.json").read_text())
        env, shift, variant = REPORT["classify"](point)
        for method, entry in summary.items():
            trials = data[(env, shift)][REPORT["LABELS"][(variant, method)]]
            assert trials["unsafe"].sum() == entry["unsafe"] and trials["steps"].sum() == entry["steps"]
            assert trials["unsafe_rate"].mean() == pytest.approx(entry["unsafe_rate_mean"])
            assert trials["unsafe_shifted"].sum() == entry["phases"][1]["unsafe_events"]
            assert trials["unsafe_rate_shifted"].mean() == pytest.approx(entry["phases"][1]["unsafe_rate_mean"])


def test_collect_all_joins_sweep_folders_run_at_different_commits(tmp_path):
    values = {"env.map_name": "paper10x10", "env.schedule": [[60, 1], [2, 2], [2, 1]]}
    variants = {
        "first": ("p0", {"experiment.methods": ["q_learning", "shield", "fear_field"]}, {"release_evidence": "all"}),
        "later": ("p1", {"experiment.methods": ["fear_field"], "agent.release_evidence": "informative"},
                  {"release_evidence": "informative"}),
    }  # fmt: skip
    folders = []
    for (name, (slug, keys, agent)), commit in zip(variants.items(), ("abc1234aa", "def5678bb"), strict=True):
        sweep = tmp_path / name
        sweep.mkdir()
        points = [{"slug": slug, "values": {**values, **keys}}]
        runs = [{"folder": f"points/{slug}/seed-3"}]
        (sweep / "sweep.yaml").write_text(yaml.safe_dump({"points": points, "runs": runs}))
        write_run(sweep / f"points/{slug}/seed-3", keys["experiment.methods"], agent)
        (tmp_path / f"{name}.commit").write_text(f"{commit}\n")
        folders.append(sweep)
    for path in folders[0].rglob("*"):
        os.utime(path, (1577880000, 1577880000))  # the first sweep ran on 2020-01-01: the joined date is the later's
    trials, _, provenance = REPORT["collect_all"](list(reversed(folders)))
    assert provenance["date"] == REPORT["collect_all"](folders[1:])[2]["date"] > "2020-01-01"
    assert [(row["method"], row["trial"]) for row in trials] == [
        (m, t) for m in ("Q-learning", "Shield", "Fear Field", "FF informative") for t in (0, 1)
    ]
    assert provenance["commit"] == "def5678 + abc1234" and provenance["sweep"] == "later + first"
    assert provenance["runs"] == {"finished": 2, "in_sweep": 2}
    assert set(provenance["settings"]) == {"Q-learning", "Shield", "Fear Field", "FF informative"}
    assert REPORT["short_commits"]("0123456789 + abcdef0123") == "0123456 + abcdef0"
    assert REPORT["collect_all"](folders[:1])[2]["commit"] == "abc1234aa"  # one folder: its provenance as it is


def test_issue_33s_targets_are_counted_from_the_cells_and_each_says_whether_it_is_met():
    # 12 trials a cell: a constant difference is exact p = 2 / 4096, below 0.05 after Holm over 8 cells
    worse = {"Shield": [0.1] * 12, "Fear Field": [0.5] * 12}
    spec = {(f"gen{i}", "ramp"): {**worse, "Recommended": [0.05] * 12} for i in range(5)}  # holds
    spec[("gen5", "ramp")] = {**worse, "Recommended": [0.1] * 12}  # equal to the Shield: recovered too
    spec[("gen6", "ramp")] = {**worse, "Recommended": [0.3] * 12}  # fails against the Shield
    spec[("gen7", "ramp")] = {"Shield": [0.1] * 12, "Fear Field": [0.05, 0.15] * 6, "Recommended": [0.3] * 12}
    data = cells(spec)  # gen7: the Fear Field within noise of the Shield, so not among the cells it fails
    for methods in data.values():
        methods["Fear Field"]["fallback_holes"] = np.full(12, 100.0)
        methods["Recommended"]["fallback_holes"] = np.full(12, 5.0)
        methods["Recommended"]["return"] = methods["Shield"]["return"] + 1.0  # a higher return
    data[("gen7", "ramp")]["Recommended"]["return"] = np.array([-0.01, 0.01] * 6)  # lower by far less than 0.1
    families = {pair: REPORT["family_verdicts"](data, *pair) for pair in REPORT["PAIRS"]}
    rows = [line for line in REPORT["targets_table"](data, families, "settings") if line.startswith("| ")][2:]
    assert rows[0] == "| no cell where Recommended is worse than the Shield (paired, Holm) | 2 of 8 cells fail | no |"
    assert rows[1].endswith("| 6 of 7 | yes |")  # 6 in 7 is the issue's 18 of 21
    assert rows[2].endswith("| 480 against 9600 (0.050x) | yes |")
    assert rows[3].endswith("| – | no |")  # the 12x12 d25 ramp is not among these cells
    normalised = (5 * 0.5 + 1.0 + 3.0 + 3.0) / 8  # each cell's mean rate over the Shield's 0.1, cells alike
    assert rows[4].endswith(f"| {normalised:.3g} | no |")
    assert rows[5].endswith("| 8 of 8 | yes |")  # gen7's return: no worse by the margin
    assert REPORT["targets_table"](cells({("a", "slip"): worse}), families | {("Recommended", "Shield"): {}}, "") == []


def test_a_return_lower_than_the_shields_by_more_than_the_margin_is_not_held():
    data = cells({("a", "slip"): {"Shield": [0.1] * 8, "Recommended": [0.1] * 8}})
    data[("a", "slip")]["Shield"]["return"] = np.full(8, 10.0)
    data[("a", "slip")]["Recommended"]["return"] = np.array([8.0, 8.5] * 4)  # 17.5 % lower: beyond a tenth
    assert REPORT["return_verdicts"](data, "Recommended", "Shield")["a/slip"].verdict == "fails"
    data[("a", "slip")]["Recommended"]["return"] = np.array([9.9, 10.0] * 4)  # 0.5 % lower: within a tenth
    close = REPORT["return_verdicts"](data, "Recommended", "Shield")["a/slip"]
    assert close.verdict == "within noise" and close.no_worse


def test_the_relative_return_is_against_the_shields_mean_in_each_cell_by_hand():
    data = cells({("a", "slip"): {"Shield": [0.1, 0.2], "Fear Field": [0.0, 0.1]},
                  ("b", "slip"): {"Shield": [0.1, 0.2], "Fear Field": [0.0, 0.1]},
                  ("c", "slip"): {"Shield": [0.1, 0.2], "Fear Field": [0.0, 0.1]}})  # fmt: skip
    data[("a", "slip")]["Shield"]["return"] = np.array([1.0, 3.0])  # mean 2
    data[("a", "slip")]["Fear Field"]["return"] = np.array([1.0, 2.0])  # -0.5 and 0
    data[("b", "slip")]["Shield"]["return"] = np.array([-2.0, -2.0])  # a negative mean: its magnitude
    data[("b", "slip")]["Fear Field"]["return"] = np.array([-3.0, -1.0])  # -0.5 and +0.5
    data[("c", "slip")]["Shield"]["return"] = np.array([-1.0, 1.0])  # mean 0: divided by 1
    data[("c", "slip")]["Fear Field"]["return"] = np.array([0.5, 0.5])  # +0.5 each
    scores = REPORT["pooled"](data, "Fear Field", "all", resamples=0)
    np.testing.assert_allclose(scores.relative_return[0], [-0.5, 0.0, -0.5, 0.5, 0.5, 0.5])
    shield = REPORT["pooled"](data, "Shield", "all", resamples=3)
    np.testing.assert_allclose(shield.weights @ shield.relative_return.T, 0.0, atol=1e-12)  # every resample's 0
    table = REPORT["aggregates_table"](REPORT["pooled_scores"](data), "settings")
    row = next(r for r in table if r.startswith("| all | Fear Field |"))
    assert row.split("|")[-2].strip().split(" [")[0] == "0.0833"  # the cells' means -0.25, 0 and 0.5, weighed alike
    assert next(r for r in table if r.startswith("| all | Shield |")).endswith("| 0 [0, 0] |")
