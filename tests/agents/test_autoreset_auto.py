"""``autoreset_mode="auto"`` (the default without ``for_env``) reads the mode at the first episode end."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import SequentialTrainer
from stock import EpsilonGreedyPolicy, SameStepRandomEnv, replay_q_learning

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.models import IndependentQTables

QUIET = {"headless": True, "disable_progressbar": True, "close_environment_at_exit": False}
MAP = ["SFF", "FHF", "FFG"]


def trained(env, method: str, autoreset_mode: str | None, timesteps: int = 400, table=None, desc=MAP):
    """An agent trained by skrl's SequentialTrainer on ``env``; the cfg built by hand (no ``for_env``)."""
    values = {} if autoreset_mode is None else {"autoreset_mode": autoreset_mode}
    cfg = SHIELDED_Q_LEARNING_CFG(method=method, desc=desc, seed=0, **values)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    table = table or EpsilonGreedyPolicy(env.observation_space, env.action_space, initial=0.0)
    agent = SHIELDED_Q_LEARNING(
        models={"policy": table}, cfg=cfg, observation_space=env.observation_space, action_space=env.action_space
    )
    SequentialTrainer(cfg={"timesteps": timesteps, **QUIET}, env=env, agents=agent).train()
    return agent


@pytest.mark.parametrize(
    ("vectorization_mode", "expected", "other"),
    [(None, "same_step", "next_step"), ("sync", "next_step", "same_step")],
    ids=["native-same-step", "sync-next-step"],
)
@pytest.mark.parametrize("method", ["q_learning", "fear_field"])
def test_auto_learns_exactly_what_the_envs_own_mode_implies(vectorization_mode, expected, other, method):
    def make():
        kwargs = {} if vectorization_mode is None else {"vectorization_mode": vectorization_mode}
        return wrap_env(gymnasium.make_vec(ENV_ID, num_envs=3, desc=MAP, **kwargs))

    auto, right, wrong = (trained(make(), method, mode) for mode in (None, expected, other))
    assert auto.cfg.autoreset_mode == "auto" and auto.autoreset_mode == expected
    assert torch.equal(auto.q_tables, right.q_tables)
    assert auto.steps.tolist() == right.steps.tolist()
    for name, counts in auto.counters.items():
        assert counts.tolist() == right.counters[name].tolist(), name
    assert not torch.equal(auto.q_tables, wrong.q_tables)  # the modes differ on this run, so auto chose


def test_auto_on_an_env_that_resets_in_place_without_final_obs_learns_every_transition():
    env = SameStepRandomEnv(num_observations=9, num_actions=4, num_envs=3)
    table = IndependentQTables(observation_space=env.observation_space, action_space=env.action_space, num_envs=3)
    agent = trained(env, "q_learning", None, timesteps=300, table=table)
    assert agent.autoreset_mode == "same_step"
    expected = replay_q_learning(env.transitions, 3, 9, 4, agent.cfg.learning_rate, agent.cfg.discount_factor)
    np.testing.assert_allclose(agent.q_tables.numpy(), expected, rtol=1e-6)


def test_auto_stays_undecided_until_an_episode_ends_and_a_single_env_is_disabled():
    single = wrap_env(gymnasium.make(ENV_ID, desc=MAP))
    assert trained(single, "shield", None, timesteps=5).autoreset_mode == "disabled"
    corridor = ["SFFFFFFFFF", "FFFFFFFFFG"]
    vector = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=2, desc=corridor))
    agent = trained(vector, "q_learning", None, timesteps=5, desc=corridor)  # an episode needs 10 steps or more
    assert agent.autoreset_mode == "auto"
