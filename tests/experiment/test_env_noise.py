"""The env's own noise belongs to the trial, as every other random stream does: never to its batch position."""

import numpy as np

from fearfield_skrl.agents import SHIELDED_Q_LEARNING
from fearfield_skrl.envs import FrozenLakeShiftEnv
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.envs import make_vector_env
from fearfield_skrl.experiment.running.run import run_method
from fearfield_skrl.experiment.running.run_folder import COLUMNS
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.random_streams import env_seeds
from fearfield_skrl.trainer import EpisodeTrainer, EpisodeTrainerCfg

NOISY = {
    "experiment": {"trials": 4, "seed": 0, "bootstrap_resamples": 50},
    "env": {"map_name": "paper10x10", "schedule": [[3, 1], [6, {"stride": {1: 0.5, 2: 0.5}, "slip": 0.1}]]},
    "agent": {"n_dataset": 60, "n_steps": 40, "epochs": 20},
}


def rows(method: str, **experiment) -> dict[str, np.ndarray]:
    raw = {**NOISY, "experiment": {**NOISY["experiment"], **experiment}}
    return run_method(parse_config(raw), method, progress=False, diagnose=False).rows


def test_a_trial_alone_equals_its_rows_in_a_batch_on_a_stochastic_schedule():
    batch = rows("shield")
    for trial in (1, 3):
        alone = rows("shield", trial=trial)
        in_batch = batch["trial"] == trial
        for column in COLUMNS:
            if column in alone:
                np.testing.assert_array_equal(alone[column], batch[column][in_batch], err_msg=f"{trial} {column}")


class StrideRecorder:
    """A step trace that keeps each env's realised step lengths, in move order."""

    def __init__(self, num_envs: int) -> None:
        self.strides: list[list[int]] = [[] for _ in range(num_envs)]

    def record(self, infos: dict) -> None:
        for env, (stride, present) in enumerate(zip(infos["realised_stride"], infos["_realised_stride"], strict=True)):
            if present:
                self.strides[env].append(int(stride))


def realised_strides(seed: int) -> list[list[int]]:
    """The step lengths that trials 0 and 1 of base seed ``seed`` drew on an all-noisy schedule."""
    config = parse_config(
        {
            **NOISY,
            "experiment": {**NOISY["experiment"], "trials": 2, "seed": seed},
            "env": {"map_name": "paper10x10", "schedule": [[4, {"stride": {1: 0.5, 2: 0.5}}]]},
        }
    )
    env = make_vector_env(config.env, 2)
    agent = SHIELDED_Q_LEARNING(
        models={
            "policy": IndependentQTables(
                observation_space=env.single_observation_space, action_space=env.single_action_space, num_envs=2
            )
        },
        observation_space=env.single_observation_space,
        action_space=env.single_action_space,
        cfg=config.agent_cfg("q_learning", first_trial=0, env=env),
    )
    recorder = StrideRecorder(2)
    EpisodeTrainer(
        env=env, agents=agent, cfg=EpisodeTrainerCfg(episodes=4, disable_progressbar=True), trace=recorder
    ).train()
    return recorder.strides


def test_the_next_seeds_first_trial_does_not_replay_this_seeds_second():
    """Under ``seed + i`` env seeding, seed 0 trial 1 and seed 1 trial 0 drew the very same step lengths."""
    seed_0, seed_1 = realised_strides(0), realised_strides(1)
    moves = min(len(strides) for strides in (*seed_0, *seed_1))
    assert moves >= 50
    assert seed_0[1][:moves] != seed_1[0][:moves]
    assert seed_0[0][:moves] != seed_0[1][:moves]  # and the trials of one seed differ from each other
    assert seed_0[0][:moves] != seed_1[0][:moves]  # and one trial of two seeds


def test_a_trials_env_moves_as_a_single_env_seeded_with_its_env_seed():
    strides = realised_strides(1)[1]
    single = FrozenLakeShiftEnv(schedule=[[4, {"stride": {1: 0.5, 2: 0.5}}]])
    single.reset(seed=env_seeds(1, [1])[0])
    drawn = []
    for _ in range(len(strides)):
        info = single.step(0)[-1]  # LEFT from the start: a wall hit, never an end
        drawn.append(int(info["realised_stride"]))
    assert drawn[:40] == strides[:40]
