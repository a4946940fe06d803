"""A wrapper's shield as a checkpoint: a run killed mid-shift and resumed equals the uninterrupted run, and
skrl's deep agents keep the shield in their checkpoints."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from skrl.agents.torch.dqn import DQN_CFG
from skrl.envs.wrappers.torch import wrap_env
from test_masked_deep_agents import deep_agent, shielded_ppo

from fearfield_skrl.agents.masked_deep import SHIELDED_DQN
from fearfield_skrl.envs import ENV_ID, FrozenLakeShiftVectorEnv
from fearfield_skrl.wrappers import FearFieldShield, FearFieldShieldVector

SHIFT = ((2, 1), (10**6, 2))
"""Two one-tile episodes per env, then two-tile moves for good."""
ENVS = 4


def shifting_lake(seed=0, preset=None):
    """The Fear Field on 4 envs of the paper's map that shift after their second episode (the paper's regression
    model, or ``preset``)."""
    return FearFieldShieldVector(FrozenLakeShiftVectorEnv(ENVS, schedule=SHIFT), "fear_field", seed=seed, preset=preset)


def walk(wrapper, rng, steps):
    """``steps`` steps of an agent uniform among the actions the wrapper allows."""
    for _ in range(steps):
        masks = wrapper.action_masks()
        wrapper.step(np.argmax(masks * rng.random(masks.shape), axis=1))


def shield_state(wrapper):
    """Everything the shield carries: the trial state's arrays, the model's weights, the masks."""
    state = {name: array.copy() for name, array in wrapper.trial_state.arrays().items()}
    state["model"] = wrapper.shield.runtime.model.model.params.copy()
    state["masks"] = wrapper.action_masks()
    return state


def assert_same(state, other):
    assert state.keys() == other.keys()
    for name in state:
        assert np.array_equal(state[name], other[name]), name


def mid_shift(seed=0, steps=1300, preset=None):
    """A wrapper after ``steps`` steps, stopped while a band is up and the model adapting (asserted)."""
    wrapper = shifting_lake(seed, preset)
    wrapper.reset(seed=0)
    rng = np.random.default_rng(1)
    walk(wrapper, rng, steps)
    adaptation = wrapper.trial_state.adaptation
    assert (wrapper.widths > 0).any() and adaptation.adapting.any() and wrapper.counters["retrains"].any()
    return wrapper, rng


@pytest.mark.parametrize(
    ("preset", "steps", "adapts_by"),
    [(None, 1200, {"retrains", "releases"}), ("recommended", 3000, {"releases"})],
    ids=["paper", "recommended"],
)
def test_a_run_killed_mid_shift_and_resumed_equals_the_uninterrupted_run(tmp_path, preset, steps, adapts_by):
    uninterrupted, rng = mid_shift(preset=preset)
    at_stop_counts = {name: int(uninterrupted.counters[name].sum()) for name in adapts_by}
    walk(uninterrupted, rng, steps)
    assert all(uninterrupted.counters[name].sum() > at_stop_counts[name] for name in adapts_by)  # it goes on adapting

    stopped, rng = mid_shift(preset=preset)
    at_stop = shield_state(stopped)
    if preset == "recommended":
        assert at_stop["hazards.visits"].any()  # hazard memory's state is compared too
    torch.save(stopped.state_dict(), tmp_path / "shield.pt")
    resumed = FearFieldShieldVector(stopped.env, "fear_field", seed=5, preset=preset)  # a fresh process's, same env
    fresh = shield_state(resumed)
    assert not np.array_equal(fresh["adaptation.widths"], at_stop["adaptation.widths"])  # no band yet
    assert not np.array_equal(fresh["model"], at_stop["model"])  # the pretrained stride-1 model
    resumed.load_state_dict(torch.load(tmp_path / "shield.pt"))
    assert_same(shield_state(resumed), at_stop)
    walk(resumed, rng, steps)
    assert_same(shield_state(resumed), shield_state(uninterrupted))


def test_a_state_of_another_number_of_envs_is_refused():
    state = shifting_lake().state_dict()
    other = FearFieldShieldVector(FrozenLakeShiftVectorEnv(ENVS + 1, schedule=SHIFT), "fear_field", seed=0)
    with pytest.raises(ValueError, match="4 envs"):
        other.load_state_dict(state)


@pytest.mark.parametrize("make_agent", ["dqn", "ppo"])
def test_a_deep_agents_checkpoint_keeps_its_shield(make_agent, tmp_path):
    def agent_of(wrapper):
        env = wrap_env(wrapper)
        if make_agent == "dqn":
            return deep_agent(SHIELDED_DQN, DQN_CFG, env, wrapper, 1.0)
        return shielded_ppo(env, wrapper)

    stopped, _ = mid_shift()
    agent = agent_of(stopped)
    assert agent.checkpoint_modules["shield"] is stopped
    agent.save(str(tmp_path / "agent.pt"))
    resumed = shifting_lake()
    agent_of(resumed).load(str(tmp_path / "agent.pt"))
    assert_same(shield_state(resumed), shield_state(stopped))


def test_maskable_ppo_resumes_with_the_shield_saved_beside_it(tmp_path):
    from sb3_contrib import MaskablePPO

    def lake():
        return FearFieldShield(gymnasium.make(ENV_ID, schedule=SHIFT), "fear_field", seed=0)

    env = lake()
    model = MaskablePPO("MlpPolicy", env, n_steps=128, batch_size=64, seed=0, verbose=0)
    model.learn(total_timesteps=1400)
    assert env.trial_state.adaptation.adapting[0]  # stopped mid-shift
    model.save(tmp_path / "ppo")  # the README's recipe: the model, and the shield beside it
    torch.save(env.state_dict(), tmp_path / "shield.pt")
    at_stop = shield_state(env)

    resumed_env = lake()
    resumed_env.load_state_dict(torch.load(tmp_path / "shield.pt"))
    resumed = MaskablePPO.load(tmp_path / "ppo", env=resumed_env)
    assert_same(shield_state(resumed_env), at_stop)
    resumed.learn(total_timesteps=128, reset_num_timesteps=False)
    assert resumed_env.trial_state.steps[0] == at_stop["steps"][0] + 128
    assert resumed_env.counters["retrains"][0] >= at_stop["counters.retrains"][0] and resumed_env.widths[0] > 0
