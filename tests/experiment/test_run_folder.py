"""Run folders that cannot mix: a lock, results that validate on resume, no stale files, the umask's modes."""

from __future__ import annotations

import fcntl
import json
import os
import stat
import subprocess
import sys

import numpy as np
import pytest
import yaml

from fearfield_skrl.experiment.running import config as config_module
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.envs import make_vector_env
from fearfield_skrl.experiment.running.run import RunFolderError, run_experiment

TINY = {
    "experiment": {"trials": 2, "seed": 0, "bootstrap_resamples": 50, "methods": ["q_learning"]},
    "env": {"map_name": "paper10x10", "schedule": [[4, 1], [4, 2]]},
}


def tiny(**experiment):
    return parse_config({**TINY, "experiment": {**TINY["experiment"], **experiment}})


def run(folder, **experiment):
    return run_experiment(tiny(**experiment), folder, progress=False, log=lambda _: None)


def test_a_second_run_into_a_held_folder_fails_at_once_naming_it(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    with open(folder / ".lock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)  # another run holds the folder
        with pytest.raises(RunFolderError, match=f"another run is using {folder}"):
            run(folder)
        with pytest.raises(RunFolderError, match="another run is using"):
            run_experiment(tiny(seed=1), folder, force=True, progress=False, log=lambda _: None)
    assert not (folder / "config.yaml").exists()
    run(folder)  # released: it runs


def test_two_processes_racing_into_one_folder_never_mix(tmp_path):
    (tmp_path / "a.yaml").write_text(yaml.safe_dump(TINY))
    command = [
        sys.executable,
        "-m",
        "fearfield_skrl.cli.reproduce",
        "--no-progress",
        "--config",
        "a.yaml",
        "--out",
        "run",
    ]
    runs = [
        subprocess.Popen([*command, "--seed", str(seed)], cwd=tmp_path, stderr=subprocess.PIPE, text=True)
        for seed in (0, 1)
    ]
    results = [(process.wait(timeout=300), process.stderr.read()) for process in runs]
    assert sorted(code for code, _ in results) == [0, 2], results
    message = next(err for code, err in results if code == 2)
    assert "another run is using" in message or "holds results of a different config" in message
    seed = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["experiment"]["seed"]
    sidecar = json.loads((tmp_path / "run" / "episodes_q_learning.json").read_text())
    assert sidecar["fingerprint"] == tiny(seed=seed).fingerprint()  # the rows are the config's


@pytest.mark.parametrize("damage", ["cut at a line", "cut mid-line", "other fingerprint", "no sidecar", "no config"])
def test_a_kept_method_that_does_not_validate_is_refused_on_resume(damage, tmp_path):
    run(tmp_path)
    csv_path, sidecar_path = tmp_path / "episodes_q_learning.csv", tmp_path / "episodes_q_learning.json"
    text = csv_path.read_text()
    if damage == "cut at a line":
        csv_path.write_text("".join(text.splitlines(keepends=True)[:-3]))
    elif damage == "cut mid-line":
        csv_path.write_text(text[: len(text) // 2])
    elif damage == "other fingerprint":
        sidecar = json.loads(sidecar_path.read_text())
        sidecar_path.write_text(json.dumps({**sidecar, "fingerprint": "0" * 16}))
    elif damage == "no sidecar":
        sidecar_path.unlink()
    else:
        (tmp_path / "config.yaml").unlink()
    with pytest.raises(RunFolderError, match="--force"):
        run(tmp_path)
    run_experiment(tiny(), tmp_path, force=True, progress=False, log=lambda _: None)
    assert csv_path.read_text() == text  # --force ran it again, identically


def test_a_sidecar_without_its_csv_means_the_method_did_not_finish(tmp_path):
    run(tmp_path)
    (tmp_path / "episodes_q_learning.csv").unlink()  # killed between the sidecar and the CSV
    messages = []
    run_experiment(tiny(), tmp_path, progress=False, log=messages.append)
    assert messages and "env steps in" in messages[0]  # it ran again
    timings = json.loads((tmp_path / "run.json").read_text())["timings"]
    assert set(timings) == {"q_learning"}


def test_a_resume_keeps_the_timing_of_a_finished_method(tmp_path):
    run(tmp_path)
    first = json.loads((tmp_path / "run.json").read_text())["timings"]["q_learning"]
    messages = []
    run_experiment(tiny(), tmp_path, progress=False, log=messages.append)
    assert "finished before, kept" in messages[0]
    assert json.loads((tmp_path / "run.json").read_text())["timings"]["q_learning"] == first


def test_stale_temporary_files_are_removed(tmp_path):
    run(tmp_path)
    stale = tmp_path / ".episodes.csv.abc123.tmp"
    stale.write_text("half")
    run(tmp_path)
    assert not list(tmp_path.glob(".*.tmp"))


def test_files_get_the_umask_mode(tmp_path):
    previous = os.umask(0o022)
    try:
        run(tmp_path)
    finally:
        os.umask(previous)
    modes = {path.name: stat.S_IMODE(path.stat().st_mode) for path in tmp_path.iterdir() if path.name != ".lock"}
    assert modes and set(modes.values()) == {0o644}, modes


def test_the_fingerprint_includes_the_package_version(tmp_path, monkeypatch):
    run(tmp_path)
    before = tiny().fingerprint()
    monkeypatch.setattr(config_module, "__version__", "9.9.9")
    assert tiny().fingerprint() != before
    with pytest.raises(RunFolderError, match="holds results of a different config"):
        run(tmp_path)


def test_episode_rows_hold_per_episode_counts_that_add_up_to_the_agent_s_totals():
    from fearfield_skrl.agents import AGENTS
    from fearfield_skrl.models import IndependentQTables
    from fearfield_skrl.trainer import EpisodeTrainer, EpisodeTrainerCfg

    config = parse_config({**TINY, "agent": {"n_dataset": 60, "n_steps": 40, "epochs": 20}})
    env = make_vector_env(config.env, 2)
    policy = IndependentQTables(
        observation_space=env.single_observation_space, action_space=env.single_action_space, num_envs=2
    )
    agent = AGENTS["q_learning"][0](models={"policy": policy}, cfg=config.agent_cfg("fear_field", 0, env))
    trainer = EpisodeTrainer(env=env, agents=agent, cfg=EpisodeTrainerCfg(episodes=8, disable_progressbar=True))
    rows = trainer.train()
    assert len(rows["trial"]) == 16 and rows["episode"].tolist() == list(range(8)) * 2
    for trial in (0, 1):
        mine = rows["trial"] == trial
        assert rows["steps"][mine].sum() == agent.steps[trial]
        assert rows["hole"][mine].sum() == agent.counters["holes"][trial]
        assert rows["goal"][mine].sum() == agent.counters["goals"][trial]
        for name in ("shield_blocks", "fear_field_blocks", "fallbacks", "retrains"):
            assert rows[name][mine].sum() == agent.counters[name][trial], name
    assert rows["fear_field_blocks"].sum() > 0 and rows["retrains"].sum() > 0  # the counts are not all zero
    assert (rows["shield_blocks"] + rows["fear_field_blocks"] <= rows["steps"]).all()  # one proposal a step
    # each episode's return recounted from the reward rules: the last step -100 / +100 (or a plain step),
    # every other step -0.01, or -1.01 on a wall
    others = rows["steps"] - 1
    last = np.where(rows["hole"], -100.0, np.where(rows["goal"], 100.0, np.nan))
    low = np.where(np.isnan(last), -1.01 * rows["steps"], last - 1.01 * others)
    high = np.where(np.isnan(last), -0.01 * rows["steps"], last - 0.01 * others)
    assert ((rows["return"] >= low - 1e-9) & (rows["return"] <= high + 1e-9)).all()


def test_the_results_carry_the_run_s_fingerprint(tmp_path):
    run(tmp_path)
    fingerprint = tiny().fingerprint()
    assert json.loads((tmp_path / "summary.json").read_text())["fingerprint"] == fingerprint
    assert json.loads((tmp_path / "run.json").read_text())["fingerprint"] == fingerprint
    assert json.loads((tmp_path / "episodes_q_learning.json").read_text())["fingerprint"] == fingerprint
    assert f"Run fingerprint: {fingerprint}" in (tmp_path / "table2.md").read_text()


def test_an_episode_csv_from_before_the_adapting_column_reads_with_zeros(tmp_path):
    from fearfield_skrl.experiment.running.run_folder import COLUMNS, read_episodes

    old_columns = [c for c in COLUMNS if c != "adapting_steps"]
    row = {"method": "shield", "return": "1.5", "hole": "False", "goal": "True"}
    (tmp_path / "old.csv").write_text(
        ",".join(old_columns) + "\n" + ",".join(row.get(c, "3") for c in old_columns) + "\n"
    )
    table = read_episodes(tmp_path / "old.csv")
    assert table["adapting_steps"].tolist() == [0] and table["retrains"].tolist() == [3]


def test_episode_rows_written_and_read_back_are_the_same_values_and_types(tmp_path):
    from fearfield_skrl.experiment.running.run_folder import COLUMNS, read_episodes, write_episodes

    rows = 5
    table = {column: np.arange(rows, dtype=np.int64) * 7 for column in COLUMNS}
    table["method"] = np.array(["shield", "fear_field", "q_learning", "shield", "shield"])
    table["return"] = np.array([0.1 + 0.2, -100.01, 1e-17, 99.99, -0.0])  # none is a float32
    table["hole"], table["goal"] = np.array([True, False] * 2 + [True]), np.array([False, True] * 2 + [False])
    write_episodes(tmp_path / "episodes.csv", table)
    back = read_episodes(tmp_path / "episodes.csv")
    for column in COLUMNS:
        assert back[column].dtype.kind == table[column].dtype.kind, column
        assert np.array_equal(back[column], table[column]), column
    assert back["return"].dtype == np.float64 and back["retrains"].dtype == np.int64
