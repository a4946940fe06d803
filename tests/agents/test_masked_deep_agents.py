"""skrl's DQN and DDQN under the shield's mask, and SB3-contrib's MaskablePPO through the wrapper."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from skrl.agents.torch.ddqn import DDQN, DDQN_CFG
from skrl.agents.torch.dqn import DQN, DQN_CFG
from skrl.agents.torch.ppo import PPO_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.models.torch import CategoricalMixin, DeterministicMixin, Model
from skrl.trainers.torch import SequentialTrainer
from stock import QUIET, TINY

from fearfield_skrl.agents.masked_deep import SHIELDED_DDQN, SHIELDED_DQN, SHIELDED_PPO, ActionMasks
from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.models import OneHotQNetwork
from fearfield_skrl.wrappers import FearFieldShield, FearFieldShieldVector


class OnlyAllowed:
    """Between skrl and a shield wrapper: every action must be one the wrapper's mask allows (counted)."""

    def check(self, actions):
        masks = np.asarray(self.env.action_masks()).reshape(-1, 4)
        actions = np.asarray(actions).reshape(-1)
        assert masks[np.arange(actions.size), actions].all(), (masks, actions)
        self.checked += actions.size


class OnlyAllowedVector(OnlyAllowed, gymnasium.vector.VectorWrapper):
    def __init__(self, env):
        super().__init__(env)
        self.checked = 0

    def step(self, actions):
        self.check(actions)
        return self.env.step(actions)


class OnlyAllowedSingle(OnlyAllowed, gymnasium.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.checked = 0

    def step(self, action):
        self.check(action)
        return self.env.step(action)


def deep_agent(agent_class, cfg_class, env, shield, epsilon):
    cfg = cfg_class()
    cfg.exploration_scheduler = lambda *_: epsilon
    cfg.learning_starts = 50
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    models = {
        name: OneHotQNetwork(env.observation_space, env.action_space) for name in ("q_network", "target_q_network")
    }
    return agent_class(
        models=models,
        memory=RandomMemory(memory_size=5000, num_envs=env.num_envs),
        cfg=cfg,
        observation_space=env.observation_space,
        action_space=env.action_space,
        device=env.device,
        shield=shield,
    )


@pytest.mark.parametrize(("agent_class", "cfg_class"), [(SHIELDED_DQN, DQN_CFG), (SHIELDED_DDQN, DDQN_CFG)])
@pytest.mark.parametrize("epsilon", [1.0, 0.1])
def test_deep_agent_never_takes_a_masked_action_on_a_vector_env(agent_class, cfg_class, epsilon):
    shield = FearFieldShieldVector(gymnasium.make_vec(ENV_ID, 4), "fear_field", seed=0)
    checker = OnlyAllowedVector(shield)
    env = wrap_env(checker)
    agent = deep_agent(agent_class, cfg_class, env, shield, epsilon)
    SequentialTrainer(env=env, agents=agent, cfg={**QUIET, "timesteps": 600}).train()
    assert checker.checked == 4 * 600
    assert shield.counters["holes"].sum() == 0
    blocked = shield.action_masks()
    assert blocked.shape == (4, 4)


def test_deep_agent_on_a_single_env_the_trainer_resets():
    # TINY: the start's mask forbids RIGHT (the hole), the goal's allows it; a stale mask would show here
    shield = FearFieldShield(gymnasium.make(ENV_ID, max_episode_steps=20, desc=TINY), "shield", seed=0)
    checker = OnlyAllowedSingle(shield)
    env = wrap_env(checker)
    agent = deep_agent(SHIELDED_DQN, DQN_CFG, env, shield, 1.0)
    SequentialTrainer(env=env, agents=agent, cfg={**QUIET, "timesteps": 400}).train()
    assert checker.checked == 400 and shield.counters["holes"][0] == 0
    assert shield.trial_state.steps[0] == 400 and shield.counters["goals"][0] > 5  # episodes ended, resets ran


def test_deep_agent_without_a_mask_source_refuses_to_act_unshielded():
    shield = FearFieldShieldVector(gymnasium.make_vec(ENV_ID, 2), "shield", seed=0)
    env = wrap_env(shield)
    agent = deep_agent(SHIELDED_DQN, DQN_CFG, env, None, 1.0)
    with pytest.raises(RuntimeError, match="pass shield="):
        SequentialTrainer(env=env, agents=agent, cfg={**QUIET, "timesteps": 5}).train()


def test_maskable_ppo_trains_and_reads_the_mask(monkeypatch):
    from sb3_contrib import MaskablePPO

    calls = []
    original = FearFieldShield.action_masks
    monkeypatch.setattr(FearFieldShield, "action_masks", lambda self: calls.append(1) or original(self))
    env = FearFieldShield(gymnasium.make(ENV_ID), "fear_field", seed=0)
    model = MaskablePPO("MlpPolicy", env, n_steps=256, batch_size=64, seed=0, verbose=0)
    model.learn(total_timesteps=2048)
    assert len(calls) >= 2048
    assert env.trial_state.steps[0] >= 2048 and env.counters["holes"][0] == 0


class CategoricalPolicy(CategoricalMixin, Model):
    """A categorical policy on the one-hot tile, as in skrl's discrete PPO examples."""

    def __init__(self, observation_space, action_space):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device="cpu")
        CategoricalMixin.__init__(self, unnormalized_log_prob=True)
        self.net = torch.nn.Linear(observation_space.n, action_space.n)

    def compute(self, inputs, role=""):
        tiles = inputs["observations"].reshape(-1).long()
        return self.net(torch.nn.functional.one_hot(tiles, self.observation_space.n).float()), {}


class Value(DeterministicMixin, Model):
    def __init__(self, observation_space, action_space):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device="cpu")
        DeterministicMixin.__init__(self)
        self.net = torch.nn.Linear(observation_space.n, 1)

    def compute(self, inputs, role=""):
        tiles = inputs["observations"].reshape(-1).long()
        return self.net(torch.nn.functional.one_hot(tiles, self.observation_space.n).float()), {}


def shielded_ppo(env, shield, rollouts=64):
    cfg = PPO_CFG()
    cfg.rollouts, cfg.learning_epochs, cfg.mini_batches = rollouts, 2, 1
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    models = {
        "policy": CategoricalPolicy(env.observation_space, env.action_space),
        "value": Value(env.observation_space, env.action_space),
    }
    return SHIELDED_PPO(
        models=models,
        memory=RandomMemory(memory_size=rollouts, num_envs=env.num_envs),
        cfg=cfg,
        observation_space=env.observation_space,
        action_space=env.action_space,
        device=env.device,
        shield=shield,
    )


def test_shielded_ppo_acts_and_learns_under_the_mask():
    shield = FearFieldShieldVector(gymnasium.make_vec(ENV_ID, 4), "fear_field", seed=0)
    checker = OnlyAllowedVector(shield)
    env = wrap_env(checker)
    agent = shielded_ppo(env, shield)
    first_update_log_probs = []
    act = agent.policy.act

    def spy(inputs, role=""):
        actions, outputs = act(inputs, role=role)
        if "taken_actions" in inputs and not first_update_log_probs:
            stored = agent.memory.get_tensor_by_name("log_prob")
            first_update_log_probs.append((outputs["log_prob"].sum().item(), stored.sum().item()))
        return actions, outputs

    agent.policy.act = spy
    SequentialTrainer(env=env, agents=agent, cfg={**QUIET, "timesteps": 256}).train()
    assert checker.checked == 4 * 256 and shield.counters["holes"].sum() == 0
    masks = agent.memory.get_tensor_by_name("action_masks")
    actions = agent.memory.get_tensor_by_name("actions").long()
    assert torch.gather(masks, -1, actions).all() and not masks.all()  # acted masks stored with their samples
    ((updated, stored),) = first_update_log_probs
    assert updated == pytest.approx(stored, rel=1e-5)  # before any step the update sees the policy that acted


def test_shielded_ppo_needs_a_categorical_policy():
    env = wrap_env(FearFieldShieldVector(gymnasium.make_vec(ENV_ID, 2), "shield", seed=0))
    cfg = PPO_CFG()
    value = Value(env.observation_space, env.action_space)
    models = {"policy": value, "value": value}
    with pytest.raises(ValueError, match="categorical policy"):
        SHIELDED_PPO(models=models, cfg=cfg, observation_space=env.observation_space, action_space=env.action_space)


def test_simultaneous_deep_agents_each_read_their_slice_of_the_mask():
    shield = FearFieldShieldVector(gymnasium.make_vec(ENV_ID, 4), "fear_field", seed=0)
    checker = OnlyAllowedVector(shield)
    env = wrap_env(checker)
    agents = [deep_agent(SHIELDED_DQN, DQN_CFG, env, shield, 1.0) for _ in range(2)]
    for agent in agents:
        agent.memory = RandomMemory(memory_size=5000, num_envs=2)
    SequentialTrainer(env=env, agents=agents, scopes=[2, 2], cfg={**QUIET, "timesteps": 300}).train()
    assert checker.checked == 4 * 300 and shield.counters["holes"].sum() == 0


def test_dqn_greedy_is_the_best_allowed_q_value_and_exploration_is_uniform_over_the_allowed():
    shield = FearFieldShieldVector(gymnasium.make_vec(ENV_ID, 1, desc=TINY), "shield", seed=0)
    env = wrap_env(shield)
    env.reset()
    observations = torch.zeros((1, 1), dtype=torch.int64)  # the start: RIGHT is the hole
    for epsilon, expected in ((0.0, {0}), (1.0, {0, 1, 3})):
        agent = deep_agent(SHIELDED_DQN, DQN_CFG, env, shield, epsilon)
        agent.init()
        with torch.no_grad():
            agent.q_network.net[-1].weight.zero_()
            agent.q_network.net[-1].bias.copy_(torch.tensor([1.0, 0.0, 5.0, -1.0]))  # RIGHT is the best Q
        taken = {int(agent.act(observations, None, timestep=100, timesteps=200)[0]) for _ in range(200)}
        assert taken == expected, epsilon


def test_a_mask_that_allows_nothing_is_an_error_not_an_action():
    class Forbidding:
        def action_masks(self):
            return np.array([[True, False, True, True], [False, False, False, False]])

    masks = ActionMasks(Forbidding(), 4)
    with pytest.raises(ValueError, match="allows no action"):
        masks.of(torch.zeros((2, 1)))


TARGET_Q = [0.5, -1.0, 2.0, 1000.0]
"""The probe's target network's Q-values at every tile: the forbidden action 3 is by far the highest."""
ONLINE_Q = [3.0, 1.0, 2.0, 1000.0]
"""The probe's online network's Q-values at every tile (DDQN's argmax): 3, then 0 among the allowed."""


def q_agent(agent_class, cfg, space, memory_size):
    """``agent_class`` (a skrl DQN or DDQN, shielded or not) on one-hot Q-networks over ``space``, initialised
    and training, with ``cfg`` writing nothing."""
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    models = {name: OneHotQNetwork(space, space) for name in ("q_network", "target_q_network")}
    agent = agent_class(
        models=models, memory=RandomMemory(memory_size=memory_size, num_envs=1), cfg=cfg,
        observation_space=space, action_space=space, device="cpu",
    )  # fmt: skip
    agent.init()
    agent.enable_training_mode(True)
    return agent


def bootstrap_probe(agent_class, cfg_class):
    """The target of a transition whose next tile forbids action 3: the agent learns from one transition
    (tile 0, action 0, reward 1, next tile 1, not terminal; the infos' mask of tile 1 forbids action 3) and
    its networks output :data:`ONLINE_Q` and :data:`TARGET_Q` everywhere; the TD target of its update."""
    agent = q_agent(agent_class, cfg_class(), gymnasium.spaces.Discrete(4), memory_size=8)
    with torch.no_grad():
        for name, values in (("q_network", ONLINE_Q), ("target_q_network", TARGET_Q)):
            agent.models[name].net[-1].weight.zero_()
            agent.models[name].net[-1].bias.copy_(torch.tensor(values))
    agent.record_transition(
        observations=torch.tensor([[0]]), states=None, actions=torch.tensor([[0]]), rewards=torch.tensor([[1.0]]),
        next_observations=torch.tensor([[1]]), next_states=None, terminated=torch.tensor([[False]]),
        truncated=torch.tensor([[False]]), infos={"action_mask": torch.tensor([[True, True, True, False]])},
        timestep=0, timesteps=10,
    )  # fmt: skip
    agent.update(timestep=0, timesteps=10)
    return agent.tracking_data["Target / Target (max)"][-1], agent.tracking_data["Target / Target (min)"][-1]


@pytest.mark.parametrize(
    ("agent_class", "cfg_class", "expected"),
    [
        (SHIELDED_DQN, DQN_CFG, 1.0 + 0.99 * 2.0),  # max over the allowed target Q-values: action 2
        (SHIELDED_DDQN, DDQN_CFG, 1.0 + 0.99 * 0.5),  # the target's Q of the allowed online argmax: action 0
    ],
)
def test_the_td_target_bootstraps_from_the_allowed_next_actions_only(agent_class, cfg_class, expected):
    unmasked = 1.0 + 0.99 * 1000.0  # what bootstrapping from the forbidden action 3 gives (skrl's target)
    assert abs(expected - unmasked) > 900
    highest, lowest = bootstrap_probe(agent_class, cfg_class)
    assert highest == pytest.approx(expected, abs=1e-5) and lowest == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize(
    ("agent_class", "stock_class", "cfg_class"), [(SHIELDED_DQN, DQN, DQN_CFG), (SHIELDED_DDQN, DDQN, DDQN_CFG)]
)
def test_under_a_mask_that_allows_everything_the_update_is_skrls(agent_class, stock_class, cfg_class):
    space = gymnasium.spaces.Discrete(6)
    rng = np.random.default_rng(0)
    transitions = [
        {
            "observations": torch.tensor([[int(rng.integers(6))]]), "states": None,
            "actions": torch.tensor([[int(rng.integers(6))]]), "rewards": torch.tensor([[float(rng.normal())]]),
            "next_observations": torch.tensor([[int(rng.integers(6))]]), "next_states": None,
            "terminated": torch.tensor([[bool(rng.random() < 0.2)]]), "truncated": torch.tensor([[False]]),
            "infos": {"action_mask": torch.ones((1, 6), dtype=torch.bool)}, "timestep": 0, "timesteps": 10,
        }
        for _ in range(20)
    ]  # fmt: skip
    results = []
    for make in (agent_class, stock_class):
        torch.manual_seed(0)
        cfg = cfg_class()
        cfg.gradient_steps, cfg.target_update_interval, cfg.batch_size = 2, 3, 8
        cfg.learning_rate_scheduler = torch.optim.lr_scheduler.StepLR
        cfg.learning_rate_scheduler_kwargs = {"step_size": 2, "gamma": 0.5}
        cfg.rewards_shaper = lambda rewards, *_: 2.0 * rewards
        agent = q_agent(make, cfg, space, memory_size=32)
        for transition in transitions:
            agent.record_transition(**transition)
        for _ in range(5):
            agent.update(timestep=0, timesteps=10)
        results.append((agent.q_network.state_dict(), agent.target_q_network.state_dict(), dict(agent.tracking_data)))
    (params, target_params, tracked), (stock_params, stock_target_params, stock_tracked) = results
    for name in params:
        assert torch.equal(params[name], stock_params[name]) and torch.equal(
            target_params[name], stock_target_params[name]
        )
    assert tracked == stock_tracked and len(tracked["Learning / Learning rate"]) == 10
