"""What a stock skrl script is made of, written in the shape of skrl's own tabular examples (not copied).

Also an env in the shape of skrl's test envs: random observations, random episode ends, resets in the
same step and no infos, as Isaac Lab-style vector envs behave; it records every transition it produced.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import torch
from skrl.envs.wrappers.torch import wrap_env
from skrl.models.torch import Model, TabularMixin

from fearfield_skrl.envs import ENV_ID

QUIET = {"headless": True, "disable_progressbar": True, "close_environment_at_exit": False}
"""A skrl trainer's cfg for a test: no window, no progress bar, the env left open."""
TINY = ["SH", "FG"]  # from S: RIGHT is the hole, DOWN then RIGHT the goal


class EpsilonGreedyPolicy(TabularMixin, Model):
    """skrl's usual tabular policy: one ``(S, A)`` Q-table, argmax with probability 1 - epsilon."""

    def __init__(self, observation_space, action_space, device=None, epsilon=0.1, initial=1.0):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        TabularMixin.__init__(self)
        self.epsilon = epsilon
        self.q_table = torch.nn.Parameter(
            torch.full((self.num_observations, self.num_actions), initial, device=self.device), requires_grad=False
        )

    def compute(self, inputs, role=""):
        states = inputs["observations"].view(-1).long()
        actions = torch.argmax(self.q_table[states], dim=-1, keepdim=True)
        explore = torch.rand(actions.shape[0], device=self.device) < self.epsilon
        actions[explore] = torch.randint(self.num_actions, (int(explore.sum()), 1), device=self.device)
        return actions, {}


def build(agent_class, cfg, env, table=None):
    """An agent as a stock script makes it: ``table`` (skrl's epsilon-greedy table of zeros by default) as
    its policy, the env's spaces and device."""
    table = table or EpsilonGreedyPolicy(env.observation_space, env.action_space, initial=0.0)
    return agent_class(
        models={"policy": table},
        cfg=cfg,
        observation_space=env.observation_space,
        action_space=env.action_space,
        device=env.device,
    )


def quiet(cfg):
    """``cfg`` with skrl's writer and checkpoints off."""
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    return cfg


def tiny_vector(num_envs, **kwargs):
    """The shifting lake on the 2x2 map :data:`TINY`, ``num_envs`` at once, skrl-wrapped."""
    return wrap_env(gymnasium.make_vec(ENV_ID, num_envs=num_envs, desc=TINY, **kwargs))


class SameStepRandomEnv:
    """A skrl-wrapped-style env (torch in, torch out) whose episodes end at random and reset in the same step.

    Rewards are distinct per (step, env), so a replay of :attr:`transitions` can check every one was learned.
    """

    def __init__(self, num_observations: int, num_actions: int, num_envs: int, seed: int = 0, end_rate=0.1):
        self.observation_space = gymnasium.spaces.Discrete(num_observations)
        self.action_space = gymnasium.spaces.Discrete(num_actions)
        self.state_space = None
        self.num_envs = num_envs
        self.num_agents = 1
        self.device = torch.device("cpu")
        self.end_rate = end_rate
        self.random = np.random.default_rng(seed)
        self.observations = self._sample()
        self.transitions: list[tuple[np.ndarray, ...]] = []

    def _sample(self) -> torch.Tensor:
        return torch.from_numpy(self.random.integers(0, self.observation_space.n, self.num_envs)).reshape(-1, 1)

    def reset(self):
        return self.observations, {}

    def state(self):
        return None

    def step(self, actions):
        actions = actions.reshape(-1).numpy().copy()
        assert ((actions >= 0) & (actions < self.action_space.n)).all()
        previous = self.observations.reshape(-1).numpy().copy()
        rewards = self.random.normal(size=self.num_envs).astype(np.float32)
        terminated = self.random.random(self.num_envs) < self.end_rate
        truncated = ~terminated & (self.random.random(self.num_envs) < self.end_rate)
        self.observations = self._sample()
        self.transitions.append((previous, actions, rewards, self.observations.reshape(-1).numpy().copy(), terminated))
        as_column = lambda values, dtype: torch.from_numpy(values).reshape(-1, 1).to(dtype)  # noqa: E731
        return (
            self.observations,
            as_column(rewards, torch.float32),
            as_column(terminated, torch.bool),
            as_column(truncated, torch.bool),
            {},
        )

    def render(self, *args, **kwargs):
        pass

    def close(self):
        pass


def replay_q_learning(transitions, num_envs, num_states, num_actions, learning_rate, discount_factor, initial=0.0):
    """Independent Q-learning tables ``(E, S, A)`` after learning every transition in order (float32, as skrl)."""
    q = np.full((num_envs, num_states, num_actions), initial, dtype=np.float32)
    for states, actions, rewards, next_states, terminated in transitions:
        for env in range(num_envs):
            s, a, s_next = states[env], actions[env], next_states[env]
            bootstrap = 0.0 if terminated[env] else discount_factor * q[env, s_next].max()
            q[env, s, a] += learning_rate * (rewards[env] + bootstrap - q[env, s, a])
    return q


def record_one(agent, state, action, reward, next_state, terminated=False, infos=None):
    """skrl's record_transition then post_interaction for one env's transition, as a trainer calls them."""
    agent.record_transition(
        observations=torch.tensor([[state]]),
        states=None,
        actions=action,
        rewards=torch.tensor([[reward]]),
        next_observations=torch.tensor([[next_state]]),
        next_states=None,
        terminated=torch.tensor([[terminated]]),
        truncated=torch.tensor([[False]]),
        infos={} if infos is None else infos,
        timestep=0,
        timesteps=1,
    )
    agent.post_interaction(timestep=0, timesteps=1)
