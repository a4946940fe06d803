"""The experiment end to end: the CLI (once in a subprocess, else in process), --trial, --agent, resume."""

import json

import numpy as np
import pytest
import yaml
from cli_runner import run_reproduce as reproduce
from cli_runner import run_reproduce_subprocess

from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.run import run_experiment, run_method
from fearfield_skrl.experiment.running.run_folder import COLUMNS, read_episodes

TINY = {
    "experiment": {"trials": 2, "seed": 0, "bootstrap_resamples": 200},
    "env": {"map_name": "paper10x10", "schedule": [[8, 1], [8, 2], [4, 1]]},
    "agent": {"n_dataset": 120, "n_steps": 80, "epochs": 20},
}
OUTPUTS = (
    "config.yaml",
    "episodes.csv",
    "events.csv",
    "holes.csv",
    "summary.json",
    "table2.md",
    "figure4.png",
    "unsafe_by_phase.png",
    "shift_timeline.png",
    "band.png",
    "shift.gif",
    "run.json",
)


def tiny(**experiment):
    raw = {**TINY, "experiment": {**TINY["experiment"], **experiment}}
    return parse_config(raw)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tiny")
    (folder / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    result = run_reproduce_subprocess("--config", "tiny.yaml", "--out", "run", cwd=folder)  # the one smoke test
    assert result.returncode == 0, result.stderr
    return folder, result


def test_cli_writes_every_output_and_prints_table_2(tiny_run):
    folder, result = tiny_run
    for name in OUTPUTS:
        assert (folder / "run" / name).stat().st_size > 0, name
    assert "Unsafe states reached (this config, not the paper's)" in result.stdout  # a tiny config, not the paper's
    assert "0.77192" not in result.stdout and "| paper |" not in result.stdout and "60 %" not in result.stdout
    table = read_episodes(folder / "run" / "episodes.csv")
    assert len(table["trial"]) == 3 * 2 * 20  # methods x trials x episodes
    assert set(table["method"]) == {"q_learning", "shield", "fear_field"}
    summary = json.loads((folder / "run" / "summary.json").read_text())
    assert set(summary["methods"]) == {"q_learning", "shield", "fear_field"}
    assert summary["methods"]["shield"]["phases"][0]["unsafe_rate_mean"] == 0.0  # an exact shield at stride 1
    run = json.loads((folder / "run" / "run.json").read_text())
    assert set(run["timings"]) == {"q_learning", "shield", "fear_field"} and run["versions"]["skrl"]


def test_trial_alone_matches_its_rows_in_the_batch(tiny_run):
    folder, _ = tiny_run
    result = reproduce("--config", "tiny.yaml", "--out", "alone", "--trial", "1", cwd=folder)
    assert result.returncode == 0, result.stderr
    batch, alone = read_episodes(folder / "run" / "episodes.csv"), read_episodes(folder / "alone" / "episodes.csv")
    in_batch = batch["trial"] == 1
    assert batch["retrains"][in_batch].sum() > 0  # the comparison covers retraining
    for column in COLUMNS:
        np.testing.assert_array_equal(alone[column], batch[column][in_batch], err_msg=column)
    for name in ("events.csv", "holes.csv"):  # the shift diagnostics of a trial are its own too
        rows = [(folder / run / name).read_text().splitlines() for run in ("run", "alone")]
        trial_1 = [line for line in rows[0][1:] if line.split(",")[1] == "1"]
        assert rows[1][0] == rows[0][0] and rows[1][1:] == trial_1, name


def test_the_sarsa_agent_runs_the_same_experiment_into_its_own_folder(tmp_path):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump({**TINY, "experiment": {**TINY["experiment"], "trials": 1}}))
    result = reproduce("--config", "tiny.yaml", "--agent", "sarsa", "--methods", "q_learning", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "runs" / "tiny-sarsa"
    assert yaml.safe_load((folder / "config.yaml").read_text())["experiment"]["algorithm"] == "sarsa"
    sarsa = read_episodes(folder / "episodes.csv")
    q_learning = run_method(tiny(trials=1), "q_learning", progress=False).rows
    assert not np.array_equal(sarsa["return"], q_learning["return"])  # another update rule, other trajectories


def test_an_interrupted_run_resumes_without_recomputing(tmp_path):
    messages = []
    run_experiment(tiny(methods=["q_learning"]), tmp_path, progress=False, log=messages.append)
    first = tmp_path / "episodes_q_learning.csv"
    stamp = first.stat().st_mtime_ns
    run_experiment(tiny(methods=["q_learning", "shield"]), tmp_path, progress=False, log=messages.append)
    assert first.stat().st_mtime_ns == stamp
    assert any("q_learning: finished before, kept" in m for m in messages)
    assert (tmp_path / "episodes_shield.csv").exists()


def test_a_different_config_in_the_same_folder_is_refused(tiny_run):
    folder, _ = tiny_run
    result = reproduce("--config", "tiny.yaml", "--out", "run", "--seed", "1", cwd=folder)
    assert result.returncode == 2 and "holds results of a different config" in result.stderr


def test_a_bad_config_fails_before_any_work(tmp_path):
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump({**TINY, "agent": {"alpha": 0.4}}))
    result = reproduce("--config", "bad.yaml", "--out", "run", cwd=tmp_path)
    assert result.returncode == 2 and "'agent.alpha'" in result.stderr
    assert not (tmp_path / "run").exists()
    result = reproduce("--config", "bad.yaml", "--methods", "dqn", cwd=tmp_path)
    assert result.returncode == 2 and "unknown key(s) 'agent.alpha'" in result.stderr


def test_force_replaces_the_results_of_a_different_config(tmp_path):
    run_experiment(tiny(methods=["q_learning"]), tmp_path, progress=False, log=lambda _: None)
    before = read_episodes(tmp_path / "episodes.csv")
    run_experiment(tiny(methods=["q_learning"], seed=1), tmp_path, force=True, progress=False, log=lambda _: None)
    after = read_episodes(tmp_path / "episodes.csv")
    assert not np.array_equal(before["return"], after["return"])
    assert yaml.safe_load((tmp_path / "config.yaml").read_text())["experiment"]["seed"] == 1


def test_methods_run_at_once_write_each_as_it_finishes_and_a_failure_keeps_the_others(tmp_path, monkeypatch):
    import fearfield_skrl.experiment.running.run as run_module

    real = run_module.run_method

    def failing_shield(config, method, *args):
        if method == "shield":
            raise RuntimeError("the shield failed")
        return real(config, method, *args)

    monkeypatch.setattr(run_module, "run_method", failing_shield)
    with pytest.raises(RuntimeError, match="the shield failed"):
        run_experiment(tiny(), tmp_path, progress=False, log=lambda _: None, engine="compiled", threads=2)
    assert (tmp_path / "episodes_q_learning.csv").exists() and (tmp_path / "episodes_fear_field.csv").exists()
    assert not (tmp_path / "episodes_shield.csv").exists() and not (tmp_path / "episodes.csv").exists()
    monkeypatch.setattr(run_module, "run_method", real)
    messages = []
    run_experiment(tiny(), tmp_path, progress=False, log=messages.append, engine="compiled", threads=2)
    assert sum("finished before, kept" in message for message in messages) == 2
    sequential = tmp_path / "sequential"
    run_experiment(tiny(), sequential, progress=False, log=lambda _: None, engine="compiled", threads=1)
    for name in ("episodes.csv", "events.csv", "holes.csv", "table2.md"):
        assert (tmp_path / name).read_bytes() == (sequential / name).read_bytes(), name
