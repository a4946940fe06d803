"""benchmarks/probabilistic_report.py: the rows of trials.csv and runs.csv from a run folder, by hand."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import pytest
import yaml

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


def write_docs(folder: Path, seeds: tuple[int, ...], rates: dict[str, list[float]]) -> None:
    """A tiny ``trials.csv`` and ``runs.csv`` of the paper's lake: each method's per-trial unsafe rates, 4 trials
    per seed in (seed, trial) order."""
    folder.mkdir(parents=True)
    pairs = [(seed, trial) for seed in seeds for trial in range(4)]
    trials = [
        {"env": "paper", "method": method, "seed": seed, "trial": trial, "unsafe_rate": rate, "return": 1.0,
         "unsafe": 1, "phase0_steps": 100, "phase0_adapting": 0, "detections": []}
        for method, values in rates.items() for (seed, trial), rate in zip(pairs, values, strict=True)
    ]  # fmt: skip
    runs = [
        {"env": "paper", "method": method, "seed": seed, "never_converged": 0, "ece_settled": "",
         "release_evidence": "all", "release_requires_retrain": False, "model": "regression",
         "engine": "compiled", "commit": "abc1234"}
        for method in rates for seed in seeds
    ]  # fmt: skip
    (folder / "trials.csv").write_text(csv_text(REPORT["TRIAL_COLUMNS"], trials))
    (folder / "runs.csv").write_text(csv_text(REPORT["RUN_COLUMNS"], runs))


def side_by_side(text: str) -> dict[str, tuple[str, str, str]]:
    """The development and confirmation section's rows: "A vs B" -> (development verdict, confirmation verdict,
    reproduced), each verdict without its p-value."""
    section = text[text.index("## Development and confirmation seeds") :]
    rows = [line.split(" | ") for line in section.splitlines() if line.startswith("| paper |")]
    return {cells[1]: (cells[3].split(" (")[0], cells[5].split(" (")[0], cells[6].rstrip(" |")) for cells in rows}


def test_a_confirmation_sets_every_cells_verdicts_beside_the_developments(tmp_path):
    """On 12 pairs: the Shield is below Q-learning on both seed sets (holds, holds); the Fear Field is within
    noise of the Shield on the development seeds (+-0.001 in turn) and above it on the fresh ones (fails); the
    static band ran on the development seeds only, so its 2 cells are not confirmed."""
    q_learning = [1.0 + 0.01 * k for k in range(12)]
    shield = [0.5 + 0.01 * k for k in range(12)]
    development = {"Q-learning": q_learning, "Shield": shield, "Fear Field": [r + (-1) ** k * 1e-3 for k, r in
                   enumerate(shield)], "Static band": [0.1] * 12}  # fmt: skip
    write_docs(tmp_path / "development", (0, 1, 2), development)
    write_docs(tmp_path / "fresh", (3, 4, 5), {"Q-learning": q_learning, "Shield": shield,
                                                "Fear Field": [r + 2e-3 for r in shield]})  # fmt: skip
    out = tmp_path / "out"
    arguments = ["--from-docs", str(tmp_path / "fresh"), "--development", str(tmp_path / "development")]
    REPORT["main"]([*arguments, "--out", str(out)])
    text = (out / "tables.md").read_text()
    assert "Seeds: confirmation seeds 3, 4, 5: fresh seeds" in text and "seeds 3, 4, 5;" in text
    assert side_by_side(text) == {
        "Shield vs Q-learning": ("holds", "holds", "yes"),
        "Fear Field vs Q-learning": ("holds", "holds", "yes"),
        "Fear Field vs Shield": ("within noise", "fails", "no"),
    }
    assert "on the development seeds 0, 1, 2" in text and "(5 cells on the development seeds, 3 here)" in text
    assert "reproduces 2 of the 3 development verdicts it tests: holds 2 of 2, within noise 0 of 1" in text
    assert "The development's other 2 cells (methods not run on these seeds) are not confirmed." in text
    REPORT["main"](["--from-docs", str(tmp_path / "development"), "--out", str(tmp_path / "dev-out")])
    development_text = (tmp_path / "dev-out" / "tables.md").read_text()
    assert "Seeds: development seeds" in development_text and "## Development and confirmation" not in development_text


def test_a_table_is_of_one_seed_set(tmp_path):
    rates = {"Q-learning": [1.0] * 8, "Shield": [0.5] * 8}
    write_docs(tmp_path / "mixed", (2, 3), rates)
    with pytest.raises(ValueError, match=r"mix development seeds \[2\] with fresh seeds \[3\]"):
        REPORT["main"](["--from-docs", str(tmp_path / "mixed"), "--out", str(tmp_path / "out")])
    write_docs(tmp_path / "fresh", (3, 4), rates)
    write_docs(tmp_path / "development", (0, 1), rates)
    fresh, development = ([REPORT["read_rows"](tmp_path / kind / name) for name in ("trials.csv", "runs.csv")]
                          for kind in ("fresh", "development"))  # fmt: skip
    with pytest.raises(ValueError, match="need the development seeds' rows"):
        REPORT["render"](*fresh)  # a confirmation without the development it confirms
    with pytest.raises(ValueError, match="only they take them"):
        REPORT["render"](*development, fresh)  # development seeds confirm nothing


def test_a_sweep_folder_is_read_on_the_seeds_it_records(tmp_path):
    spec = REPORT["load_sweep"](REPORT["SWEEP_FILE"], seeds=[3, 4, 5])
    paper = spec.points[4]
    run = next(r for r in spec.runs if r.point.slug == paper.slug and r.seed == 3)
    write_run(tmp_path / run.folder)
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(spec.to_dict(), sort_keys=False))
    trials, runs = REPORT["collect"](tmp_path, "abc1234")
    assert {row["seed"] for row in trials} == {3} and {row["seed"] for row in runs} == {3}
    assert REPORT["is_confirmation"](runs) and REPORT["default_out"](runs) == REPORT["CONFIRMATION_OUT"]
    development = tmp_path / "development"
    with pytest.raises(SystemExit):  # a confirmation's files would replace the development's
        REPORT["main"]([str(tmp_path), "--commit", "abc1234", "--out", str(development), "--development",
                        str(development)])  # fmt: skip
    assert not development.exists()


def test_runs_csv_names_each_column_once():
    columns = REPORT["RUN_COLUMNS"]
    assert len(set(columns)) == len(columns) and "seed" in columns
    header = (ROOT / "docs" / "probabilistic" / "runs.csv").read_text().splitlines()[0].split(",")
    assert header == list(columns)
