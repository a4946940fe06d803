"""Bad input gives one clear error naming the key or argument, before any work starts."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
import torch
import yaml
from cli_runner import run_reproduce as reproduce
from PIL import Image

from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import FrozenLakeShiftEnv, FrozenLakeShiftVectorEnv, generate_map
from fearfield_skrl.experiment.running import run as runner
from fearfield_skrl.experiment.running.config import ConfigError, load_config, parse_config

SMALL = {"experiment": {"trials": 1, "episodes": 2, "bootstrap_resamples": 10}}


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_rewards_are_refused(value, tmp_path):
    with pytest.raises(ValueError, match="reward 'hole' must be finite"):
        FrozenLakeShiftEnv(rewards={"hole": value})
    with pytest.raises(ConfigError, match="reward 'hole' must be finite"):
        parse_config({"env": {"rewards": {"hole": value}}})
    (tmp_path / "nan.yaml").write_text("env:\n  rewards: {hole: .nan}\n")
    with pytest.raises(ConfigError, match="reward 'hole' must be finite"):
        load_config(tmp_path / "nan.yaml")


@pytest.mark.parametrize("value", [2.5, "100", True, 0])
def test_max_episode_steps_must_be_a_positive_int(value):
    with pytest.raises(ValueError, match="max_episode_steps must be a positive int"):
        FrozenLakeShiftVectorEnv(num_envs=1, max_episode_steps=value)
    with pytest.raises(ConfigError, match=r"env\.max_episode_steps must be an int"):
        parse_config({"env": {"max_episode_steps": value}})


@pytest.mark.parametrize("actions", [[2.5, 1.9], [True, False], ["a", "b"]])
def test_vector_env_actions_must_be_integers(actions):
    env = FrozenLakeShiftVectorEnv(num_envs=2)
    env.reset(seed=0)
    with pytest.raises(gymnasium.error.InvalidAction, match="actions must be integers"):
        env.step(np.array(actions))


def test_vector_env_step_before_reset_is_refused():
    with pytest.raises(gymnasium.error.ResetNeeded):
        FrozenLakeShiftVectorEnv(num_envs=2).step(np.array([0, 1]))


@pytest.mark.parametrize(
    ("env", "message"),
    [
        ({"schedule": [10, 1]}, r"env\.schedule must be a list of \[episodes, stride\] pairs"),
        ({"schedule": [[10, 1, 2]]}, r"env\.schedule must be a list of \[episodes, stride\] pairs"),
        ({"rewards": [1, 2]}, r"env\.rewards must be a mapping"),
        ({"generate": {"nrow": 3.0, "ncol": 4, "n_holes": 1}}, r"env\.generate: generate_map: nrow must be an int"),
    ],
)
def test_env_section_values_of_the_wrong_shape_name_the_key(env, message):
    with pytest.raises(ConfigError, match=message):
        parse_config({"env": env})


def test_generate_map_refuses_non_integers():
    with pytest.raises(ValueError, match="nrow must be an int"):
        generate_map(3.0, 4, 1)


def test_a_seed_beyond_64_bits_is_refused_before_the_run():
    with pytest.raises(ConfigError, match=r"experiment\.seed must be an int in \[0, 18446744073709551615\]"):
        parse_config({"experiment": {"seed": 2**64}})


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("experiment:\n  trials: 2\n  trials: 3\n", "the key 'trials' is repeated"),
        ("env: {}\nexperiment: {}\nenv: {}\n", "the key 'env' is repeated"),
        ("", "holds no config"),
        ("# only a comment\n", "holds no config"),
    ],
)
def test_yaml_repeated_keys_and_empty_files_are_refused(text, message, tmp_path):
    (tmp_path / "bad.yaml").write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_config(tmp_path / "bad.yaml")


def test_epsilon_floor_above_epsilon_start_is_refused_when_set_later():
    cfg = SHIELDED_Q_LEARNING_CFG()
    with pytest.raises(ValueError, match=r"epsilon_floor \(0.5\) must not exceed epsilon_start \(0.4\)"):
        cfg.epsilon_floor = 0.5
    cfg.epsilon_floor = 0.1
    with pytest.raises(ValueError, match=r"epsilon_floor \(0.1\) must not exceed epsilon_start \(0.05\)"):
        cfg.epsilon_start = 0.05
    assert (cfg.epsilon_start, cfg.epsilon_floor) == (0.4, 0.1)  # a refused value is not kept


def test_an_observation_outside_the_states_is_refused():
    env = gymnasium.make("fearfield/FrozenLakeShift-v0", desc=["SF", "FG"])
    from skrl.utils.model_instantiators.torch import tabular_model

    policy = tabular_model(observation_space=env.observation_space, action_space=env.action_space)
    cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0)
    cfg.experiment.write_interval = 0
    agent = SHIELDED_Q_LEARNING(
        models={"policy": policy}, cfg=cfg, observation_space=env.observation_space, action_space=env.action_space
    )
    agent.init()
    for bad in (-1, 4):
        with pytest.raises(ValueError, match=rf"observations must be states in \[0, 4\), got \[{bad}\]"):
            agent.act(torch.tensor([[bad]]), None, timestep=0, timesteps=1)


def test_cli_arguments_that_cannot_work_fail_before_any_work(tmp_path):
    (tmp_path / "small.yaml").write_text(yaml.safe_dump(SMALL))
    (tmp_path / "a_file").write_text("")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    cases = [
        (["--config", "missing.yaml"], "--config 'missing.yaml' is not a file"),
        (["--config", "small.yaml", "--out", ""], "--out must name a folder"),
        (["--config", "small.yaml", "--out", "a_file"], "is a file, not a folder"),
        (["--config", "small.yaml", "--out", "a_file/run"], "is a file, so no folder can be made under it"),
        (["--config", "small.yaml", "--seed", str(2**64)], "experiment.seed must be an int in"),
        (["--config", "small.yaml", "--tensorboard", "a_file"], "--tensorboard 'a_file': is a file, not a folder"),
        (["--config", "small.yaml", "--tensorboard", ""], "--tensorboard must name a folder"),
    ]
    if os.geteuid() != 0:  # root writes anywhere
        cases.append((["--config", "small.yaml", "--out", "locked/run"], "is not writable"))
    for args, message in cases:
        result = reproduce(*args, cwd=tmp_path)
        assert result.returncode == 2 and message in result.stderr, (args, result.stderr[-500:])
        assert "Traceback" not in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "locked", "small.yaml"]  # nothing made


BIG_RUN = """
import json, resource, sys
from pathlib import Path
resource.setrlimit(resource.RLIMIT_AS, (2 * 2**30, 2 * 2**30))
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.run import run_experiment
from fearfield_skrl.experiment.running.run_folder import read_episodes
config = parse_config({
    "experiment": {"trials": 2, "methods": ["fear_field"], "bootstrap_resamples": 10},
    "env": {"generate": {"nrow": 200, "ncol": 200, "n_holes": 12000, "seed": 0}, "schedule": [[1, 1], [2, 2]]},
})
out = Path(sys.argv[1])
run_experiment(config, out, progress=False, log=lambda line: None)
rows = read_episodes(out / "episodes.csv")
print(json.loads((out / "run.json").read_text())["pictures_failed"], len(rows["episode"]), int(rows["steps"].sum()))
"""


def test_a_200x200_shielded_run_with_its_pictures_fits_in_2_gib(tmp_path):
    # the shield needs no S x S table (distances follow from rows and columns), and the pictures are capped
    out = tmp_path / "run"
    result = subprocess.run([sys.executable, "-c", BIG_RUN, str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split()[-3:] == ["[]", "6", result.stdout.split()[-1]] and int(result.stdout.split()[-1]) > 0
    for name in ("band.png", "shift.gif", "figure4.png"):
        assert (out / name).stat().st_size > 0, name
    assert max(Image.open(out / "shift.gif").size) <= 600 + 34  # a caption strip above each frame


def test_a_picture_that_fails_is_reported_and_the_run_keeps_its_results(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise MemoryError("no room for the picture")

    monkeypatch.setattr(runner, "plot_band", broken)
    config = parse_config(
        {
            "experiment": {"trials": 1, "methods": ["fear_field"], "bootstrap_resamples": 10},
            "env": {"map_name": "paper10x10", "schedule": [[3, 1], [3, 2]]},
            "agent": {"n_dataset": 60, "n_steps": 40, "epochs": 20},
        }
    )
    said = []
    runner.run_experiment(config, tmp_path, progress=False, log=said.append)
    assert any("could not draw band.png (MemoryError: no room for the picture)" in line for line in said)
    assert json.loads((tmp_path / "run.json").read_text())["pictures_failed"] == ["band.png"]
    assert not (tmp_path / "band.png").exists()
    for name in ("episodes.csv", "summary.json", "table2.md", "events.csv", "figure4.png", "shift.gif"):
        assert (tmp_path / name).stat().st_size > 0, name


def test_a_map_of_another_shape_than_the_env_s_is_refused():
    env = FrozenLakeShiftVectorEnv(num_envs=1)  # 10x10
    wide = ["S" + "F" * 19] + ["F" * 20] * 3 + ["F" * 19 + "G"]  # 5x20: also 100 tiles
    with pytest.raises(ValueError, match="desc is 5x20 but the env's map is 10x10"):
        SHIELDED_Q_LEARNING_CFG.for_env(env, desc=wide)


def test_changing_the_method_after_the_agent_is_made_is_refused():
    env = gymnasium.make("fearfield/FrozenLakeShift-v0", desc=["SF", "FG"])
    from skrl.utils.model_instantiators.torch import tabular_model

    policy = tabular_model(observation_space=env.observation_space, action_space=env.action_space)
    cfg = SHIELDED_Q_LEARNING_CFG(method="q_learning", seed=0)
    cfg.experiment.write_interval = 0
    agent = SHIELDED_Q_LEARNING(
        models={"policy": policy}, cfg=cfg, observation_space=env.observation_space, action_space=env.action_space
    )
    agent.init()
    cfg.method = "shield"
    with pytest.raises(RuntimeError, match=r"cfg\.method changed from 'q_learning' to 'shield' after the agent"):
        agent.act(torch.tensor([[0]]), None, timestep=0, timesteps=1)


@pytest.mark.parametrize("vector", [False, True])
def test_a_negative_episode_index_is_refused_at_reset(vector):
    env = FrozenLakeShiftVectorEnv(num_envs=2) if vector else FrozenLakeShiftEnv()
    with pytest.raises(ValueError, match=r"options\['episode_index'\] must be >= 0"):
        env.reset(options={"episode_index": -1})


def test_vector_env_ignores_the_actions_of_held_envs():
    env = FrozenLakeShiftVectorEnv(num_envs=2)
    env.reset(seed=0)
    observations, *_ = env.step(np.array([9, 2]), mask=np.array([False, True]))  # env 0 is held: 9 is not run
    assert observations.tolist() == [0, 1]
    with pytest.raises(gymnasium.error.InvalidAction, match=r"actions must be in \[0, 3\], got \[9\]"):
        env.step(np.array([9, 2]))
