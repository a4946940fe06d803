"""benchmarks/probabilistic_report.py: the rows of trials.csv and runs.csv from a run folder, by hand."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import pytest

from fearfield_skrl.experiment.csv_tables import csv_text

ROOT = Path(__file__).resolve().parents[2]
REPORT = runpy.run_path(str(ROOT / "benchmarks" / "probabilistic_report.py"))


def write_run(folder: Path) -> None:
    """A run folder of the paper lake's first point (Q-learning, Shield, Fear Field): two trials per method,
    one episode in each phase (episodes 0, 350, 550), the Shield's trial 1 with two alarms."""
    folder.mkdir(parents=True)
    header = ("method", "trial", "episode", "steps", "unsafe", "return", "adapting_steps")
    rows = [
        {"method": m, "trial": t, "episode": e, "steps": 100, "unsafe": t + e // 350, "return": float(e + t),
         "adapting_steps": 10 * t + (e > 0)}
        for m in ("q_learning", "shield", "fear_field") for t in (0, 1) for e in (0, 350, 550)
    ]  # fmt: skip
    (folder / "episodes.csv").write_text(csv_text(header, rows))
    alarms = [("shield", 1, "3"), ("shield", 1, "7"), ("shield", 0, ""), ("fear_field", 1, "5")]
    events = [{"method": m, "trial": t, "detection_steps": d} for m, t, d in alarms]
    (folder / "events.csv").write_text(csv_text(("method", "trial", "detection_steps"), events))
    phases = {m: {"phases": [{"never_converged": n}]} for m, n in (("q_learning", 2), ("shield", 1), ("fear_field", 0))}
    calibration = {"shield": {"ece_settled": 0.25}, "fear_field": {"ece_settled": None}}
    (folder / "summary.json").write_text(json.dumps({"methods": phases, "calibration": calibration}))
    timings = {m: {"engine": "compiled"} for m in ("q_learning", "shield", "fear_field")}
    (folder / "run.json").write_text(json.dumps({"timings": timings}))


def test_a_run_folders_rows_per_trial_and_per_run(tmp_path):
    spec = REPORT["load_sweep"](REPORT["SWEEP_FILE"])
    paper = spec.points[4]  # the paper's lake: Q-learning, Shield, Fear Field
    run = next(r for r in spec.runs if r.point.slug == paper.slug and r.seed == 0)
    write_run(tmp_path / run.folder)
    trials, runs = REPORT["collect"](tmp_path, "abc1234")
    shield = [row for row in trials if row["method"] == "Shield"]
    assert [(row["env"], row["seed"], row["trial"]) for row in shield] == [("paper", 0, 0), ("paper", 0, 1)]
    second = shield[1]
    assert second["unsafe"] == 1 + 2 + 2 and second["unsafe_rate"] == pytest.approx(100 * 5 / 300)
    assert second["return"] == pytest.approx((1 + 351 + 551) / 3)
    assert (second["phase0_steps"], second["phase0_adapting"]) == (100, 10)  # phase 0 is episode 0 alone
    assert second["detections"] == [3, 7] and shield[0]["detections"] == []  # its own trial's alarms only
    by_method = {row["method"]: row for row in runs}
    assert by_method["Shield"]["never_converged"] == 1 and by_method["Shield"]["ece_settled"] == 0.25
    assert by_method["Q-learning"]["ece_settled"] is None and by_method["Fear Field"]["ece_settled"] is None
    assert {row["release_evidence"] for row in runs} == {"all"} and {row["model"] for row in runs} == {"regression"}
    assert {(row["engine"], row["commit"]) for row in runs} == {("compiled", "abc1234")}
    cells = REPORT["results_of"](trials, runs)["paper"]
    assert cells["Shield"]["detections"] == [3, 7] and cells["Fear Field"]["detections"] == [5]
    assert cells["Q-learning"]["never_converged"] == 2 and cells["Shield"]["trials"] == 2


def test_the_baselines_sweep_is_labelled_by_its_own_points(tmp_path):
    """The baselines' sweep's paper-lake no-penalty point (its 7th) labels its Shield and Fear Field as the
    no-penalty baselines, and the report's tables name every baseline's settings."""
    spec = REPORT["load_sweep"](REPORT["BASELINE_SWEEP_FILE"])
    assert len(spec.points) == len(REPORT["ENVS"]) * len(REPORT["BASELINE_LABELS"])
    no_penalty = spec.points[6]
    run = next(r for r in spec.runs if r.point.slug == no_penalty.slug and r.seed == 0)
    assert run.config.methods == ("shield", "fear_field") and run.config.agent["shield_penalty"] == 0.0
    write_run(tmp_path / run.folder)
    trials, runs = REPORT["collect"](tmp_path, "abc1234", REPORT["BASELINE_SWEEP_FILE"], REPORT["BASELINE_LABELS"])
    assert {(row["env"], row["method"]) for row in trials} == {
        ("paper", "Shield, no penalty"),
        ("paper", "FF, no penalty"),
    }
    text = REPORT["render"](trials, runs)
    assert REPORT["BASELINE_SETTINGS"] in text and "| Shield, no penalty |" in text
    oracle = spec.points[7]
    assert oracle.values["agent.model"] == "oracle" and oracle.values["agent.risk"] == 0.0
