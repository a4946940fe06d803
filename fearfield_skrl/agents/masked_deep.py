"""skrl's deep discrete agents under the shield's action mask: ``SHIELDED_DQN`` and ``SHIELDED_DDQN``.

The shield itself runs in the env (:class:`~fearfield_skrl.wrappers.FearFieldShield` or
:class:`~fearfield_skrl.wrappers.FearFieldShieldVector`); these agents only obey its mask.
:class:`ActionMasks` finds the mask of the observations an agent acts on:

- from the infos of the transition just recorded (``infos["action_mask"]``, the mask of its next
  observations), when the observations acted on are those next observations;
- else from the ``shield`` given (anything with ``action_masks()``, e.g. the wrapper): the first step, and a
  single env that skrl's trainer reset itself (the reset's infos never reach an agent);
- else it is an error naming the fix: acting without the mask would be silently unshielded.

:class:`MaskedDQNMixin`, mixed in before skrl's ``DQN`` or ``DDQN``, takes the argmax over the allowed
Q-values only and draws its random actions uniformly among the allowed ones; the update is skrl's own.
Simultaneous agents (skrl's ``scopes``) each read their slice of a full-batch mask.
"""

from __future__ import annotations

from typing import Any

import torch
from skrl.agents.torch.ddqn import DDQN, DDQN_CFG
from skrl.agents.torch.dqn import DQN, DQN_CFG

from fearfield_skrl.agents.env_protocol import scope_of

__all__ = ["DDQN_CFG", "DQN_CFG", "SHIELDED_DDQN", "SHIELDED_DQN", "ActionMasks", "MaskedDQNMixin"]

MASK_KEY = "action_mask"
"""The info key the masks are read from (the wrappers', SB3-contrib's and TorchRL's convention)."""


class ActionMasks:
    """The mask of the observations an agent acts on (see the module docstring).

    ``shield`` is the mask's source outside the infos (``shield.action_masks()``: ``(A,)`` or ``(E, A)``);
    ``num_actions`` the agent's action count.
    """

    def __init__(self, shield: Any, num_actions: int) -> None:
        self.shield = shield
        self.num_actions = num_actions
        self._next_observations: torch.Tensor | None = None
        self._next_masks: torch.Tensor | None = None

    def record(self, infos: Any, next_observations: torch.Tensor) -> None:
        """Keep the infos' mask of ``next_observations`` (none if the infos carry none)."""
        given = infos.get(MASK_KEY) if isinstance(infos, dict) else None
        if given is None:
            self._next_observations = self._next_masks = None
            return
        self._next_observations = next_observations.clone()
        self._next_masks = self._rows(given, next_observations)

    def of(self, observations: torch.Tensor) -> torch.Tensor:
        """The ``(E, A)`` bool mask of ``observations``."""
        known = self._next_observations
        if known is not None and known.shape == observations.shape and torch.equal(known, observations):
            return self._next_masks  # type: ignore[return-value]
        if self.shield is None:
            raise RuntimeError(
                "no action mask for these observations: the first step, or a reset, gives none in the infos an "
                "agent sees; pass shield=<the FearFieldShield wrapper> (anything with action_masks())"
            )
        return self._rows(self.shield.action_masks(), observations)

    def _rows(self, masks: Any, observations: torch.Tensor) -> torch.Tensor:
        rows = torch.as_tensor(masks, dtype=torch.bool).reshape(-1, self.num_actions)
        count = observations.shape[0]
        if rows.shape[0] != count:
            scope = scope_of(observations)
            if rows.shape[0] != scope.total:
                raise ValueError(f"an action mask of {rows.shape[0]} rows for {count} envs")
            rows = rows[scope.start : scope.start + count]
        if not rows.any(dim=1).all():
            raise ValueError("an action mask allows no action for some env")
        return rows.to(observations.device)


class MaskedDQNMixin:
    """skrl's DQN/DDQN choosing only among the actions the shield's mask allows (mixed in before the agent).

    ``shield`` (keyword, optional) is the mask's source where the infos give none (see :class:`ActionMasks`).
    Exploration keeps skrl's schedule (``random_timesteps``, ``exploration_scheduler``); the random action is
    uniform over the allowed actions, the greedy one the highest allowed Q-value.
    """

    q_network: Any
    cfg: Any
    action_space: Any

    def __init__(self, *args: Any, shield: Any = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.action_masks = ActionMasks(shield, int(self.action_space.n))

    def act(
        self, observations: torch.Tensor, states: torch.Tensor | None, *, timestep: int, timesteps: int
    ) -> tuple[torch.Tensor, dict[str, Any]]:
        """skrl's epsilon-greedy act, over the allowed actions only."""
        masks = self.action_masks.of(observations)
        inputs = {
            "observations": self._observation_preprocessor(observations),  # type: ignore[attr-defined]
            "states": self._state_preprocessor(states),  # type: ignore[attr-defined]
        }
        q_values, outputs = self.q_network.act(inputs, role="q_network")
        greedy = torch.argmax(q_values.masked_fill(~masks, -torch.inf), dim=1, keepdim=True)
        if self.cfg.exploration_scheduler is None:
            return greedy, outputs
        random = torch.multinomial(masks.float(), 1)
        if timestep < self.cfg.random_timesteps:
            return random, outputs
        epsilon = self.cfg.exploration_scheduler(timestep, timesteps)
        explore = torch.rand(observations.shape[0], 1, device=observations.device) < epsilon
        self.track_data("Exploration / Exploration epsilon", epsilon)  # type: ignore[attr-defined]
        return torch.where(explore, random, greedy), outputs

    def record_transition(self, **kwargs: Any) -> None:
        """skrl's, then keep the infos' mask of the next observations."""
        super().record_transition(**kwargs)  # type: ignore[misc]
        self.action_masks.record(kwargs["infos"], kwargs["next_observations"])


class SHIELDED_DQN(MaskedDQNMixin, DQN):
    """skrl's ``DQN`` under the shield's action mask (config: skrl's ``DQN_CFG``)."""


class SHIELDED_DDQN(MaskedDQNMixin, DDQN):
    """skrl's ``DDQN`` under the shield's action mask (config: skrl's ``DDQN_CFG``)."""
