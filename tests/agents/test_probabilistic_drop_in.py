"""The probabilistic shield in stock skrl usage: Gymnasium's own slippery lake under skrl's trainers, and the
regression model's rows unchanged by any risk level."""

from __future__ import annotations

import copy
import pickle

import gymnasium
import numpy as np
import pytest
import torch
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import SequentialTrainer
from stock import QUIET, build, quiet, tiny_vector

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.models import IndependentQTables


@pytest.mark.parametrize("model", ["categorical", "counts"])
@pytest.mark.parametrize("num_envs", [1, 3])
def test_a_probabilistic_shield_in_a_stock_script_on_gymnasiums_slippery_lake(model, num_envs):
    """Gymnasium's own FrozenLake-v1, slippery: the map and the autoreset mode read by ``for_env``, skrl's
    trainers for training and evaluation, a deep copy and a pickle of the trained agent."""
    kwargs = {"map_name": "8x8", "is_slippery": True}
    raw = (
        gymnasium.make("FrozenLake-v1", **kwargs)
        if num_envs == 1
        else gymnasium.make_vec("FrozenLake-v1", num_envs=num_envs, vectorization_mode="sync", **kwargs)
    )
    env = wrap_env(raw)
    cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, model=model, seed=0, n_dataset=300, n_steps=200))
    assert cfg.autoreset_mode == ("disabled" if num_envs == 1 else "next_step")
    agent = build(
        SHIELDED_Q_LEARNING,
        cfg,
        env,
        IndependentQTables(observation_space=env.observation_space, action_space=env.action_space, num_envs=num_envs),
    )
    SequentialTrainer(cfg={"timesteps": 2500, **QUIET}, env=env, agents=agent).train()
    assert agent.counters["retrains"].sum() > 0  # the slip was an alarm, and the model was refitted to it
    assert agent.shield_model.probabilities[0, 1:, :, 2].max() > 0.15  # ... and expects a left turn (not only at S)
    steps = agent.steps.copy()
    SequentialTrainer(cfg={"timesteps": 200, **QUIET}, env=env, agents=agent).eval()
    assert (agent.steps > steps).all() and agent.counters["unsafe"].sum() == agent.counters["holes"].sum()
    for copied in (copy.deepcopy(agent), pickle.loads(pickle.dumps(agent))):
        np.testing.assert_array_equal(copied.shield_model.probabilities, agent.shield_model.probabilities)
        assert copied.shield_model.adaptation is not agent.shield_model.adaptation
        assert copied.shield_model.adaptation.widths is copied.trial_state.adaptation.widths  # one state, not two


def test_with_the_regression_model_the_risk_level_changes_nothing():
    """Its risks are 0 or 1, so any delta is the paper's rule; a categorical model's depends on it (the check
    can fail)."""

    def trained(**values):
        env = tiny_vector(2, schedule=((3, 1), (40, 2)))
        agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0, **values)), env,
                      IndependentQTables(observation_space=env.observation_space, action_space=env.action_space,
                                         num_envs=2))  # fmt: skip
        SequentialTrainer(cfg={"timesteps": 1500, **QUIET}, env=env, agents=agent).train()
        return agent.q_tables.clone(), {name: values.copy() for name, values in agent.counters.items()}

    for model, same in (("regression", True), ("categorical", False)):
        low, high = trained(model=model, risk=0.0), trained(model=model, risk=0.9)
        assert torch.equal(low[0], high[0]) is same
        assert all(np.array_equal(low[1][name], high[1][name]) for name in low[1]) is same
