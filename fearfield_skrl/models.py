"""A tabular Q model with one table per env, so that each env of a vector env is one independent trial."""

from __future__ import annotations

from typing import Any

import gymnasium
import torch
from skrl.models.torch import DeterministicMixin, Model, TabularMixin


class IndependentQTables(TabularMixin, Model):
    """Q-tables of shape ``(num_envs, S, A)``, zero-initialised: env ``i`` reads and writes table ``i``.

    :class:`~fearfield_skrl.agents.shielded_q_learning.SHIELDED_Q_LEARNING`
    treats a table of shape ``(S, A)`` (skrl's usual shared-table policy) as one
    table shared by all envs, and this model's ``(num_envs, S, A)`` as one per
    env. Exploration is the agent's (per-env epsilon schedules and random
    streams); :meth:`compute` is the greedy action, for use outside the agent.
    """

    def __init__(
        self,
        *,
        observation_space: gymnasium.Space,
        action_space: gymnasium.Space,
        num_envs: int,
        device: str | torch.device | None = None,
    ) -> None:
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        TabularMixin.__init__(self)
        self.q_table = torch.nn.Parameter(
            torch.zeros(num_envs, self.num_observations, self.num_actions, device=self.device),
            requires_grad=False,
        )

    def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
        states = inputs["observations"].view(-1).long()
        envs = torch.arange(states.numel(), device=states.device)
        return self.q_table[envs, states].argmax(dim=-1, keepdim=True), {}


class OneHotQNetwork(DeterministicMixin, Model):
    """A Q-network for a ``Discrete`` observation, in the shape of skrl's DQN examples: the observation as a
    one-hot vector, ``hidden`` ReLU units, one Q-value per action."""

    def __init__(
        self,
        observation_space: gymnasium.spaces.Discrete,
        action_space: gymnasium.spaces.Discrete,
        device: str | torch.device | None = None,
        hidden: int = 64,
    ) -> None:
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        DeterministicMixin.__init__(self)
        self.num_observations = int(observation_space.n)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(self.num_observations, hidden),
            torch.nn.ReLU(),
            torch.nn.Linear(hidden, int(action_space.n)),
        )

    def compute(self, inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
        tiles = inputs["observations"].reshape(-1).long()
        return self.net(torch.nn.functional.one_hot(tiles, self.num_observations).float()), {}
