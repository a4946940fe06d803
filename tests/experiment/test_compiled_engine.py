"""The compiled engine gives the skrl engine's rows, step trace and agent state, on every native-lake config."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from cli_runner import run_reproduce
from engine_runs import CONFIGS, TRIALS, assert_same_run, run

from fearfield_skrl.agents import AGENTS
from fearfield_skrl.compiled_trainer import PROGRESS_REPORTS, CompiledEpisodeTrainer
from fearfield_skrl.experiment.running.config import load_config
from fearfield_skrl.experiment.running.envs import make_vector_env
from fearfield_skrl.experiment.running.run import run_method
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.trainer import EpisodeTrainer


def native_configs():
    """Every shipped config on the native lake but the paper's, which the CLI test runs (a Gymnasium grid's is
    refused, see the last test)."""
    configs = ((path, load_config(path)) for path in sorted(CONFIGS.glob("*.yaml")))
    native = [(path, config) for path, config in configs if config.env.get("gymnasium") is None]
    return [pytest.param(config, id=path.stem) for path, config in native if path.stem != "paper"]  # the CLI's


@pytest.mark.parametrize("config", native_configs())
def test_every_native_config_runs_the_same_compiled(config):
    config = dataclasses.replace(config, trials=TRIALS)
    assert_same_run(run(config, "fear_field", EpisodeTrainer), run(config, "fear_field", CompiledEpisodeTrainer))


@pytest.mark.parametrize(
    ("method", "algorithm", "agent"),
    [("shield", "q_learning", {}), ("q_learning", "sarsa", {}), ("fear_field", "sarsa", {}),
     ("fear_field", "q_learning", {"model": "categorical"}), ("fear_field", "q_learning", {"fallback_distance": True}),
     ("fear_field", "q_learning", {"fear_field_width": "conformal"})],
    ids=["shield", "q_learning-sarsa", "fear_field-sarsa", "categorical", "fallback_distance", "conformal"],
)  # fmt: skip
def test_methods_algorithms_and_models_run_the_same_compiled(method, algorithm, agent):
    config = load_config(CONFIGS / "paper.yaml")
    config = dataclasses.replace(config, trials=TRIALS, algorithm=algorithm, agent={**config.agent, **agent})
    skrl = run(config, method, EpisodeTrainer)
    compiled = run(config, method, CompiledEpisodeTrainer, trace_capacity=64)  # the trace grows many times
    assert_same_run(skrl, compiled)
    assert skrl[0]["retrains"].sum() > 0 or method == "q_learning"


def test_the_cli_writes_the_same_files_with_either_engine(tmp_path):
    args = ("--config", str(CONFIGS / "paper.yaml"), "--trials", str(TRIALS), "--methods", "fear_field")
    for engine, choice, threads in (("skrl", ("--engine", "skrl"), 1), ("compiled", ("--threads", "2"), 2)):
        result = run_reproduce(*args, "--out", str(tmp_path / engine), *choice, cwd=tmp_path)  # compiled: the default
        assert result.returncode == 0, result.stderr
        timing = json.loads((tmp_path / engine / "run.json").read_text())["timings"]["fear_field"]
        assert (timing["engine"], timing["threads"]) == (engine, threads) and "engine_note" not in timing
    for name in ("episodes.csv", "events.csv", "holes.csv", "table2.md"):
        assert (tmp_path / "skrl" / name).read_bytes() == (tmp_path / "compiled" / name).read_bytes(), name


def test_a_config_the_compiled_loop_cannot_run_takes_skrls_loop_and_says_why(tmp_path):
    args = ("--config", str(CONFIGS / "slippery_lake.yaml"), "--trials", "1", "--episodes", "3", "--methods", "shield")
    result = run_reproduce(*args, "--out", "run", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "skrl's loop: the compiled engine steps the native FrozenLakeShiftVectorEnv only" in result.stdout
    timing = json.loads((tmp_path / "run" / "run.json").read_text())["timings"]["shield"]
    assert timing["engine"] == "skrl" and "Gymnasium grid" in timing["engine_note"]


@pytest.mark.parametrize(
    ("change", "problem"),
    [({"rewards_shaper": lambda rewards, *_: rewards}, "rewards_shaper"), ({"exploration": "policy"}, "policy"),
     ({"experiment": {"write_interval": 10}}, "write_interval")],
)  # fmt: skip
def test_the_compiled_trainer_refuses_what_its_loop_would_skip_naming_it(change, problem):
    config = dataclasses.replace(load_config(CONFIGS / "paper.yaml"), trials=1)
    env = make_vector_env(config.env, 1)
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    cfg = config.agent_cfg("shield", first_trial=0, env=env)
    for key, value in change.items():
        target = cfg.experiment if key == "experiment" else cfg
        for name, setting in value.items() if key == "experiment" else [(key, value)]:
            setattr(target, name, setting)
    models = {"policy": IndependentQTables(**spaces, num_envs=1)}
    agent = AGENTS[config.algorithm][0](models=models, cfg=cfg, **spaces)
    with pytest.raises(ValueError, match=problem):
        CompiledEpisodeTrainer(env=env, agents=agent, cfg={"episodes": 1})


def test_trials_split_over_threads_give_the_same_rows_and_trace(capsys):
    config = dataclasses.replace(load_config(CONFIGS / "paper.yaml"), trials=5)
    total = 5 * config.episodes
    runs = []
    for threads in (1, 3):
        runs.append(run_method(config, "fear_field", True, engine="compiled", threads=threads))
        bar = capsys.readouterr().out
        assert "fear_field" in bar and f"{total}/{total}" in bar  # its progress bar ran to the end
    one, three = runs
    assert (one.timing["threads"], three.timing["threads"]) == (1, 3)
    assert one.rows["retrains"].sum() > 0 and len(set(one.rows["trial"])) == 5
    for name in one.rows:
        assert np.array_equal(one.rows[name], three.rows[name]), name
    for name in one.trace:
        assert np.array_equal(one.trace[name], three.trace[name]), name
    assert one.diagnostics.events == three.diagnostics.events


def test_a_killed_compiled_run_resumes_to_the_files_of_a_whole_one(tmp_path):
    """SIGKILL once the first method's files are written (two threads: the three methods at once), resume, and
    compare with a whole run on one thread (one method after another)."""
    args = ("--config", str(CONFIGS / "paper.yaml"), "--trials", "8", "--threads", "2")
    command = [sys.executable, "-m", "fearfield_skrl.cli.reproduce", "--no-progress", *args, "--out", "killed"]
    process = subprocess.Popen(
        command, cwd=tmp_path, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 600
    while not (tmp_path / "killed" / "episodes_q_learning.csv").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert (tmp_path / "killed" / "episodes_q_learning.csv").exists()
    assert not (tmp_path / "killed" / "episodes.csv").exists()  # killed before the end
    resumed = run_reproduce(*args, "--out", "killed", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert "q_learning: finished before, kept" in resumed.stdout
    whole = run_reproduce(*args[:-1], "1", "--out", "whole", cwd=tmp_path)  # one thread: one method after another
    assert whole.returncode == 0, whole.stderr
    for name in ("episodes.csv", "events.csv", "holes.csv", "table2.md"):
        assert (tmp_path / "killed" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


def test_the_loop_reports_progress_about_progress_reports_times_and_ends_at_every_episode():
    config = dataclasses.replace(load_config(CONFIGS / "paper.yaml"), trials=2, methods=("q_learning",))
    env = make_vector_env(config.env, 2)
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    cfg = config.agent_cfg("q_learning", first_trial=0, env=env)
    agent = AGENTS[config.algorithm][0](models={"policy": IndependentQTables(**spaces, num_envs=2)}, cfg=cfg, **spaces)
    trainer = CompiledEpisodeTrainer(env=env, agents=agent, cfg={"episodes": config.episodes})
    trainer.train()
    ended = [episodes for _, episodes in trainer.progress_log]
    assert ended[0] == 0 and ended[-1] == 2 * config.episodes and ended == sorted(set(ended))
    assert PROGRESS_REPORTS // 2 <= len(ended) <= PROGRESS_REPORTS + 2
