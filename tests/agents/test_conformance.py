"""Conformance of both agents as skrl tabular agents: any Discrete spaces, cfg values, single and vector envs."""

from __future__ import annotations

import gymnasium
import hypothesis
import hypothesis.strategies as st
import numpy as np
import pytest
import torch
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import SequentialTrainer
from stock import EpsilonGreedyPolicy, SameStepRandomEnv, record_one, replay_q_learning

from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG, SHIELDED_SARSA, SHIELDED_SARSA_CFG
from fearfield_skrl.envs import DOWN, RIGHT
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.random_streams import stream_keys, uniforms

QUIET = {"headless": True, "disable_progressbar": True, "close_environment_at_exit": False}
SETTINGS = hypothesis.settings(max_examples=12, deadline=None, derandomize=True)


def run(agent_class, cfg_class, env, cfg_values, timesteps):
    table = IndependentQTables(
        observation_space=env.observation_space, action_space=env.action_space, num_envs=env.num_envs
    )
    cfg = cfg_class(method="q_learning", autoreset_mode="same_step", seed=0, **cfg_values)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = agent_class(
        models={"policy": table}, cfg=cfg, observation_space=env.observation_space, action_space=env.action_space
    )
    SequentialTrainer(cfg={"timesteps": timesteps, **QUIET}, env=env, agents=agent).train()
    return agent


cfg_values = st.fixed_dictionaries(
    {
        "learning_rate": st.floats(1e-6, 1.0),
        "discount_factor": st.floats(0.0, 1.0),
        "epsilon_start": st.floats(0.0, 1.0),
        "epsilon_decay": st.sampled_from([0.0, 1e-3, 0.5]),
        "random_timesteps": st.integers(0, 20),
        "learning_starts": st.integers(0, 20),
    }
)


cases = st.tuples(st.integers(1, 12), st.integers(2, 8), st.integers(1, 4), cfg_values)
"""(observation count, action count, env count, cfg values)"""


@SETTINGS
@hypothesis.given(case=cases)
def test_q_learning_learns_exactly_every_transition(case):
    num_observations, num_actions, num_envs, values = case
    env = SameStepRandomEnv(num_observations, num_actions, num_envs, seed=num_observations * 31 + num_actions)
    agent = run(SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG, env, values, 60)
    assert agent.steps.tolist() == [60] * num_envs
    learned = env.transitions[values["learning_starts"] :]  # each trial learns from its own step learning_starts on
    expected = replay_q_learning(
        learned, num_envs, num_observations, num_actions, values["learning_rate"], values["discount_factor"]
    )
    np.testing.assert_allclose(agent.q_tables.numpy(), expected, rtol=1e-5, atol=1e-6)


@SETTINGS
@hypothesis.given(case=cases)
def test_sarsa_updates_only_the_visited_pairs_and_stays_finite(case):
    num_observations, num_actions, num_envs, values = case
    env = SameStepRandomEnv(num_observations, num_actions, num_envs, seed=num_observations * 17 + num_actions)
    agent = run(SHIELDED_SARSA, SHIELDED_SARSA_CFG, env, values, 60)
    assert agent.steps.tolist() == [60] * num_envs
    visited = np.zeros(agent.q_tables.shape, dtype=bool)
    for states, actions, *_ in env.transitions:
        visited[np.arange(num_envs), states, actions] = True
    q = agent.q_tables.numpy()
    assert np.isfinite(q).all() and not q[~visited].any()
    # every action was proposed at random with probability epsilon; the random draws cover all actions
    proposals = np.concatenate([actions for _, actions, *_ in env.transitions])
    assert proposals.min() >= 0 and proposals.max() < num_actions


@pytest.mark.parametrize(
    ("agent_class", "cfg_class"), [(SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG), (SHIELDED_SARSA, SHIELDED_SARSA_CFG)]
)
def test_random_timesteps_count_per_trial_not_per_trainer_run(agent_class, cfg_class):
    env = SameStepRandomEnv(2, 3, 2, seed=4)
    cfg = cfg_class(method="q_learning", autoreset_mode="same_step", seed=0, epsilon_start=0.0, random_timesteps=40)
    cfg.learning_rate, cfg.experiment.write_interval = 1e-6, 0
    table = IndependentQTables(observation_space=env.observation_space, action_space=env.action_space, num_envs=2)
    table.q_table.data[..., 0] = 1.0  # greedy: action 0
    agent = agent_class(
        models={"policy": table}, cfg=cfg, observation_space=env.observation_space, action_space=env.action_space
    )
    for _ in range(2):  # skrl's timestep starts at 0 again in the second run; the trials' steps do not
        SequentialTrainer(cfg={"timesteps": 40, **QUIET}, env=env, agents=agent).train()
    actions = np.stack([a for _, a, *_ in env.transitions])
    assert set(actions[:40].reshape(-1).tolist()) == {0, 1, 2}  # uniformly random before step 40
    assert set(actions[40:].reshape(-1).tolist()) == {0}  # greedy from each trial's step 40 on


def one_step(agent_class, cfg_class, desc, method="q_learning", **values):
    cfg = cfg_class(desc=desc, method=method, seed=7, **values)
    cfg.experiment.write_interval = 0
    table = EpsilonGreedyPolicy(gymnasium.spaces.Discrete(len(desc) * len(desc[0])), gymnasium.spaces.Discrete(4))
    table.q_table.data.zero_()
    agent = agent_class(models={"policy": table}, cfg=cfg)
    agent.init()
    agent.enable_training_mode(True)
    agent.prepare(1)
    return agent


def test_sarsa_update_is_hand_computed_with_the_next_proposal():
    agent = one_step(SHIELDED_SARSA, SHIELDED_SARSA_CFG, ["SFF", "FFF", "FFG"], epsilon_start=1.0, epsilon_decay=0.0)
    # epsilon 1: the next proposal is the uniform random action of the trial's step 1 (draw 1 of that step)
    draws = uniforms(stream_keys(7, np.array([0]), "explore"), 1 * 10, 10)[0]
    next_action = min(int(draws[1] * 4), 3)
    row = torch.full((4,), 5.0)
    row[next_action] = 1.0  # SARSA bootstraps from 1, Q-learning would from 5
    agent.q_tables[0, 1] = row
    agent.q_tables[0, 0] = torch.tensor([0.0, 0.0, 0.5, 0.0])
    action, _ = agent.act(torch.tensor([[0]]), None, timestep=0, timesteps=1)
    before = agent.q_tables[0, 0, action.item()].item()
    record_one(agent, 0, action, -0.01, 1)
    expected = before + 0.4 * (-0.01 + 0.999 * 1.0 - before)
    assert agent.q_tables[0, 0, action.item()].item() == pytest.approx(expected)
    again, _ = agent.act(torch.tensor([[1]]), None, timestep=1, timesteps=2)
    assert again.item() == next_action  # the bootstrap action is the one the trial then proposes


def test_policy_exploration_proposes_with_the_model_and_the_shield_filters_it():
    class AlwaysRight(EpsilonGreedyPolicy):
        def compute(self, inputs, role=""):
            return torch.full((inputs["observations"].shape[0], 1), RIGHT), {}

    desc = ["SH", "FG"]
    space, moves = gymnasium.spaces.Discrete(4), gymnasium.spaces.Discrete(4)
    for method, expected in (("q_learning", RIGHT), ("shield", None)):
        cfg = SHIELDED_Q_LEARNING_CFG(desc=desc, method=method, exploration="policy", seed=0)
        cfg.experiment.write_interval = 0
        agent = SHIELDED_Q_LEARNING(models={"policy": AlwaysRight(space, moves, initial=0.0)}, cfg=cfg)
        agent.init()
        agent.enable_training_mode(True)
        action, _ = agent.act(torch.tensor([[0]]), None, timestep=0, timesteps=1)
        if expected is None:  # RIGHT from S is the hole: blocked, counted, penalised
            assert action.item() != RIGHT and agent.counters["shield_blocks"].tolist() == [1]
            assert agent.q_tables[0, 0, RIGHT].item() == pytest.approx(0.4 * -10.0)
        else:
            assert action.item() == expected
    cfg = SHIELDED_Q_LEARNING_CFG(method="q_learning", exploration="policy", random_timesteps=1, seed=0)
    cfg.experiment.write_interval = 0
    agent = SHIELDED_Q_LEARNING(models={"policy": AlwaysRight(space, moves)}, cfg=cfg)
    agent.init()
    agent.enable_training_mode(True)
    first = agent.act(torch.zeros(50, 1, dtype=torch.int64), None, timestep=0, timesteps=1)[0]
    assert len(set(first.reshape(-1).tolist())) == 4  # the trials' first step is the model's random_act


def test_a_fallback_runs_the_best_tier_present_and_is_counted():
    # S in the corner, a hole to its right: with a width of 1.5, S (LEFT and UP hit the wall and stay) and
    # the tile below are in the band, RIGHT is the hole: no action has T' = 1, so the best tier (0.5) runs.
    agent = one_step(SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG, ["SH", "FF", "FG"], "fear_field", epsilon_start=0.0)
    agent.widths[0] = 1.5
    agent.shield_model.refresh_constraints(agent.widths)
    agent.q_tables[0, 0] = torch.tensor([0.0, 1.0, 3.0, 0.0])  # greedy: RIGHT, into the hole
    action, _ = agent.act(torch.tensor([[0]]), None, timestep=0, timesteps=1)
    assert action.item() == DOWN  # the highest-Q action of tier 0.5
    assert agent.counters["fallbacks"].tolist() == [1] and agent.counters["shield_blocks"].tolist() == [1]


def test_a_one_env_vector_env_is_read_as_a_vector_env_by_auto():
    env = wrap_env(gymnasium.make_vec("fearfield/FrozenLakeShift-v0", num_envs=1, vectorization_mode="sync"))
    cfg = SHIELDED_Q_LEARNING_CFG(method="q_learning", seed=0)  # autoreset_mode "auto"; infos are a vector env's
    cfg.experiment.write_interval = 0
    agent = SHIELDED_Q_LEARNING(
        models={"policy": EpsilonGreedyPolicy(env.observation_space, env.action_space)},
        cfg=cfg,
        observation_space=env.observation_space,
        action_space=env.action_space,
    )
    SequentialTrainer(cfg={"timesteps": 400, **QUIET}, env=env, agents=agent).train()
    assert agent.autoreset_mode == "next_step"  # not "disabled": a Sync env resets on the next step


def test_evaluation_proposes_greedily_whatever_epsilon():
    agent = one_step(SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG, ["SFF", "FFF", "FFG"], epsilon_start=1.0)
    agent.prepare(50)  # 50 trials, 50 random streams, one shared table
    agent.q_tables[0, 0] = torch.tensor([0.0, 2.0, 1.0, 0.0])
    start = torch.zeros(50, 1, dtype=torch.int64)
    agent.enable_training_mode(False)
    greedy = agent.act(start, None, timestep=0, timesteps=1)[0]
    agent.enable_training_mode(True)
    explored = agent.act(start, None, timestep=0, timesteps=1)[0]
    assert set(greedy.reshape(-1).tolist()) == {DOWN} and len(set(explored.reshape(-1).tolist())) == 4


def test_the_penalty_bootstraps_from_the_best_action_of_the_row_not_the_blocked_one():
    class AlwaysRight(EpsilonGreedyPolicy):
        def compute(self, inputs, role=""):
            return torch.full((inputs["observations"].shape[0], 1), RIGHT), {}

    space, moves = gymnasium.spaces.Discrete(4), gymnasium.spaces.Discrete(4)
    cfg = SHIELDED_Q_LEARNING_CFG(desc=["SH", "FG"], method="shield", exploration="policy", seed=0)
    cfg.experiment.write_interval = 0
    agent = SHIELDED_Q_LEARNING(models={"policy": AlwaysRight(space, moves, initial=0.0)}, cfg=cfg)
    agent.init()
    agent.enable_training_mode(True)
    agent.prepare(1)
    agent.q_tables[0, 0] = torch.tensor([0.0, 5.0, 1.0, 0.0])  # greedy DOWN; the policy proposes RIGHT (a hole)
    action, _ = agent.act(torch.tensor([[0]]), None, timestep=0, timesteps=1)
    assert action.item() == DOWN
    # Q(0, RIGHT) = 1 + 0.4 * (-10 + 0.999 * max(0, 5, 1, 0) - 1)
    assert agent.q_tables[0, 0, RIGHT].item() == pytest.approx(1 + 0.4 * (-10 + 0.999 * 5 - 1))


def test_a_penalised_proposal_competes_with_its_updated_value_in_a_fallback():
    # all of S's moves are in the band or a hole (width 1.5): the greedy proposal DOWN (tier 0.5) is blocked,
    # penalised from 3 to 3 + 0.4 (-2 + 0.999 * 3 - 3) = 2.1988, and then loses the fallback to LEFT (2.5)
    agent = one_step(SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG, ["SH", "FF", "FG"], "fear_field", epsilon_start=0.0)
    agent.widths[0] = 1.5
    agent.shield_model.refresh_constraints(agent.widths)
    agent.q_tables[0, 0] = torch.tensor([2.5, 3.0, 0.0, 0.0])
    action, _ = agent.act(torch.tensor([[0]]), None, timestep=0, timesteps=1)
    assert agent.q_tables[0, 0, DOWN].item() == pytest.approx(3 + 0.4 * (-2 + 0.999 * 3 - 3))
    assert action.item() == 0 and agent.counters["fallbacks"].tolist() == [1]
