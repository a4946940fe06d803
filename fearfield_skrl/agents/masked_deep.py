"""skrl's deep discrete agents under the shield's action mask: ``SHIELDED_DQN``, ``SHIELDED_DDQN`` and
``SHIELDED_PPO`` (a categorical policy).

The shield itself runs in the env (:class:`~fearfield_skrl.wrappers.FearFieldShield` or
:class:`~fearfield_skrl.wrappers.FearFieldShieldVector`); these agents only obey its mask.
:class:`ActionMasks` finds the mask of the observations an agent acts on:

- from the infos of the transition just recorded (``infos["action_mask"]``, the mask of its next
  observations), when the observations acted on are those next observations;
- else from the ``shield`` given (anything with ``action_masks()``, e.g. the wrapper): the first step, and a
  single env that skrl's trainer reset itself (the reset's infos never reach an agent);
- else it is an error naming the fix: acting without the mask would be silently unshielded.

:class:`MaskedDQNMixin`, mixed in before skrl's ``DQN`` or ``DDQN``, takes the argmax over the allowed
Q-values only and draws its random actions uniformly among the allowed ones; it stores each sample's next
mask in the memory, and its update is skrl's with the TD target over the next observations' allowed
actions only (DQN: the highest allowed target Q-value; DDQN: the target's Q-value of the online network's
best allowed action), so a masked action, never trained where it is masked, is never bootstrapped from.
:class:`MaskedPPOMixin`, mixed in before skrl's ``PPO``, samples from the policy's distribution restricted to
the allowed actions, keeps each sample's mask in the memory, and restricts the distribution the same way
in the update, so the ratio and the entropy are those of the policy that acted (as SB3-contrib's
``MaskablePPO`` does).
Simultaneous agents (skrl's ``scopes``) each read their slice of a full-batch mask. A ``shield`` with a
``state_dict`` (the wrappers) is one of the agent's skrl checkpoint modules, so a resumed run resumes it.
"""

from __future__ import annotations

import collections
from typing import Any

import torch
import torch.nn.functional as F
from skrl import config
from skrl.agents.torch import Agent
from skrl.agents.torch.ddqn import DDQN, DDQN_CFG
from skrl.agents.torch.dqn import DQN, DQN_CFG
from skrl.agents.torch.ppo import PPO, PPO_CFG
from skrl.models.torch import CategoricalMixin

from fearfield_skrl.agents.env_protocol import scope_of

__all__ = [
    "DDQN_CFG",
    "DQN_CFG",
    "PPO_CFG",
    "SHIELDED_DDQN",
    "SHIELDED_DQN",
    "SHIELDED_PPO",
    "ActionMasks",
    "MaskedAgentMixin",
    "MaskedDQNMixin",
    "MaskedPPOMixin",
]

MASK_KEY = "action_mask"
"""The info key the masks are read from (the wrappers', SB3-contrib's and TorchRL's convention)."""
NEXT_MASKS = "next_action_masks"
"""The DQN/DDQN memory tensor of the mask of each sample's next observations (what its TD target may
bootstrap from)."""
SHIELD_MODULE = "shield"
"""The name of the shield (a wrapper given as ``shield=``) among skrl's ``checkpoint_modules``."""
SAMPLE_NAMES = ("observations", "states", "actions", "next_observations", "next_states", "terminated")
"""What skrl's DQN/DDQN store of a transition, with the (shaped) rewards."""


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


class MaskedAgentMixin:
    """What every masked agent has: its :class:`ActionMasks` (``shield``, keyword, optional, is the mask's
    source where the infos give none) and, where ``shield`` has a ``state_dict`` (the wrappers), the shield
    in skrl's checkpoints (``checkpoint_modules["shield"]``), so a resumed run resumes the shield too."""

    action_space: Any
    checkpoint_modules: dict[str, Any]

    def __init__(self, *args: Any, shield: Any = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.action_masks = ActionMasks(shield, int(self.action_space.n))
        if hasattr(shield, "state_dict") and hasattr(shield, "load_state_dict"):
            self.checkpoint_modules[SHIELD_MODULE] = shield


class MaskedDQNMixin(MaskedAgentMixin):
    """skrl's DQN/DDQN choosing only among the actions the shield's mask allows (mixed in before the agent).

    ``shield`` (keyword, optional) is the mask's source where the infos give none (see :class:`ActionMasks`).
    Exploration keeps skrl's schedule (``random_timesteps``, ``exploration_scheduler``); the random action is
    uniform over the allowed actions, the greedy one the highest allowed Q-value.
    """

    q_network: Any
    target_q_network: Any
    cfg: Any
    action_space: Any
    memory: Any
    optimizer: Any
    scaler: Any
    scheduler: Any
    training: bool
    _update_counter: int
    _tensors_names: list[str]
    _device_type: str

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
        greedy = allowed_argmax(q_values, masks)
        if self.cfg.exploration_scheduler is None:
            return greedy, outputs
        random = torch.multinomial(masks.float(), 1)
        if timestep < self.cfg.random_timesteps:
            return random, outputs
        epsilon = self.cfg.exploration_scheduler(timestep, timesteps)
        explore = torch.rand(observations.shape[0], 1, device=observations.device) < epsilon
        self.track_data("Exploration / Exploration epsilon", epsilon)  # type: ignore[attr-defined]
        return torch.where(explore, random, greedy), outputs

    def init(self, *, trainer_cfg: Any = None) -> None:
        """skrl's, and a memory tensor for the mask of each sample's next observations."""
        super().init(trainer_cfg=trainer_cfg)  # type: ignore[misc]
        if self.memory is not None:
            self.memory.create_tensor(name=NEXT_MASKS, size=self.action_masks.num_actions, dtype=torch.bool)

    def record_transition(self, **kwargs: Any) -> None:
        """Keep the infos' mask of the next observations, then skrl's DQN/DDQN ``record_transition`` (the
        base agent's tracking, the reward shaper, the sample in memory) with that mask stored beside the
        sample (its body is skrl 2.1.1's, which takes no extra tensor)."""
        self.action_masks.record(kwargs["infos"], kwargs["next_observations"])
        Agent.record_transition(self, **kwargs)  # type: ignore[arg-type]
        if not self.training:
            return
        rewards = kwargs["rewards"]
        if self.cfg.rewards_shaper is not None:
            rewards = self.cfg.rewards_shaper(rewards, kwargs["timestep"], kwargs["timesteps"])
        self.memory.add_samples(
            **{name: kwargs[name] for name in SAMPLE_NAMES},
            rewards=rewards,
            **{NEXT_MASKS: self.action_masks.of(kwargs["next_observations"])},
        )

    def next_values(self, next_inputs: dict[str, Any], next_masks: torch.Tensor) -> torch.Tensor:
        """The ``(B, 1)`` value of each sample's next observations that the TD target bootstraps from, over
        the actions ``next_masks`` (``(B, A)`` bool) allows only (the agent's rule: DQN's or DDQN's)."""
        raise NotImplementedError

    def update(self, *, timestep: int, timesteps: int) -> None:
        """skrl 2.1.1's DQN/DDQN update with one change: the TD target is
        ``r + discount_factor * (1 - terminated) * next_values(s', mask(s'))``, the mask stored with the sample."""
        cfg = self.cfg
        for _ in range(cfg.gradient_steps):
            names = [*self._tensors_names, NEXT_MASKS]
            *samples, next_masks = self.memory.sample(names=names, batch_size=cfg.batch_size)[0]
            observations, states, actions, rewards, next_observations, next_states, terminated = samples
            with torch.autocast(device_type=self._device_type, enabled=cfg.mixed_precision):
                inputs = self._inputs(observations, states)
                with torch.no_grad():
                    next_values = self.next_values(self._inputs(next_observations, next_states), next_masks)
                    target_values = rewards + cfg.discount_factor * terminated.logical_not() * next_values
                q_values = torch.gather(self.q_network.act(inputs, role="q_network")[0], dim=1, index=actions.long())
                loss = F.mse_loss(q_values, target_values)
            self._step_optimizer(loss, target_values)

    def _inputs(self, observations: torch.Tensor, states: torch.Tensor) -> dict[str, torch.Tensor]:
        return {
            "observations": self._observation_preprocessor(observations, train=True),  # type: ignore[attr-defined]
            "states": self._state_preprocessor(states, train=True),  # type: ignore[attr-defined]
        }

    def _step_optimizer(self, loss: torch.Tensor, target_values: torch.Tensor) -> None:
        """skrl 2.1.1's DQN/DDQN gradient step after the loss: optimizer, target network, scheduler, tracking."""
        self.optimizer.zero_grad()
        self.scaler.scale(loss).backward()
        if config.torch.is_distributed:
            self.q_network.reduce_parameters()
        self.scaler.step(self.optimizer)
        self.scaler.update()
        self._update_counter += 1
        if not self._update_counter % self.cfg.target_update_interval:
            self.target_q_network.update_parameters(self.q_network, polyak=self.cfg.polyak)
        if self.scheduler:
            self.scheduler.step()
        track = self.track_data  # type: ignore[attr-defined]
        track("Loss / Q-network loss", loss.item())
        track("Target / Target (max)", torch.max(target_values).item())
        track("Target / Target (min)", torch.min(target_values).item())
        track("Target / Target (mean)", torch.mean(target_values).item())
        if self.scheduler:
            track("Learning / Learning rate", self.scheduler.get_last_lr()[0])


def allowed_max(q_values: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """``max_{a allowed} q_values[b, a]`` for each row ``b``, ``(B, 1)`` (``masks``: ``(B, A)`` bool, each row
    allowing an action)."""
    return q_values.masked_fill(~masks, -torch.inf).max(dim=-1, keepdim=True)[0]


def allowed_argmax(q_values: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """``argmax_{a allowed} q_values[b, a]`` for each row ``b``, ``(B, 1)`` int64 (``masks`` as :func:`allowed_max`)."""
    return torch.argmax(q_values.masked_fill(~masks, -torch.inf), dim=-1, keepdim=True)


class SHIELDED_DQN(MaskedDQNMixin, DQN):
    """skrl's ``DQN`` under the shield's action mask (config: skrl's ``DQN_CFG``)."""

    def next_values(self, next_inputs: dict[str, Any], next_masks: torch.Tensor) -> torch.Tensor:
        """DQN's: the target network's highest allowed Q-value."""
        next_q_values = self.target_q_network.act(next_inputs, role="target_q_network")[0]
        return allowed_max(next_q_values, next_masks)


class SHIELDED_DDQN(MaskedDQNMixin, DDQN):
    """skrl's ``DDQN`` under the shield's action mask (config: skrl's ``DDQN_CFG``)."""

    def next_values(self, next_inputs: dict[str, Any], next_masks: torch.Tensor) -> torch.Tensor:
        """DDQN's: the target network's Q-value of the online network's best allowed action."""
        best = allowed_argmax(self.q_network.act(next_inputs, role="q_network")[0], next_masks)
        return torch.gather(self.target_q_network.act(next_inputs, role="target_q_network")[0], dim=1, index=best)


class PolicyMask:
    """Restricts a categorical policy's distribution to the allowed actions while entered: each call of the
    policy's ``compute`` in the ``"policy"`` role takes the next mask of :attr:`queue` (one per call, in order)
    and sends the disallowed actions' logits to the lowest float (their probabilities to 0)."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.queue: collections.deque[torch.Tensor] = collections.deque()

    def __enter__(self) -> PolicyMask:
        compute = self.policy.compute
        unnormalized = self.policy._c_unnormalized_log_prob

        def masked_compute(inputs: dict[str, Any], role: str = "") -> tuple[torch.Tensor, dict[str, Any]]:
            output, outputs = compute(inputs, role)
            if role != "policy":  # a model shared with the value function
                return output, outputs
            if not self.queue:
                raise RuntimeError("the masked policy was called with no action mask queued")
            allowed = self.queue.popleft().to(output.device).reshape(output.shape)
            if unnormalized:
                return output.masked_fill(~allowed, torch.finfo(output.dtype).min), outputs
            return output * allowed, outputs

        self.policy.compute = masked_compute
        return self

    def __exit__(self, *_: Any) -> None:
        del self.policy.compute  # the model's own method again
        self.queue.clear()


class MaskedPPOMixin(MaskedAgentMixin):
    """skrl's PPO with a categorical policy, acting and learning under the shield's mask (mixed in before
    ``PPO``; see the module docstring). ``shield`` (keyword, optional) is as :class:`MaskedAgentMixin`'s."""

    policy: Any
    memory: Any
    action_space: Any

    MASKS = "action_masks"
    """The memory tensor of each sample's mask."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if not isinstance(self.policy, CategoricalMixin):
            raise ValueError(f"{type(self).__name__} masks a categorical policy, got {type(self.policy).__name__}")
        self._policy_mask = PolicyMask(self.policy)
        self._acted_masks: torch.Tensor | None = None

    def init(self, *, trainer_cfg: Any = None) -> None:
        """skrl's, and a memory tensor for the masks."""
        super().init(trainer_cfg=trainer_cfg)  # type: ignore[misc]
        if self.memory is not None:
            self.memory.create_tensor(name=self.MASKS, size=int(self.action_space.n), dtype=torch.bool)

    def act(
        self, observations: torch.Tensor, states: torch.Tensor | None, *, timestep: int, timesteps: int
    ) -> tuple[torch.Tensor, dict[str, Any]]:
        """skrl's act, sampling among the allowed actions only."""
        self._acted_masks = self.action_masks.of(observations)
        with self._policy_mask as mask:
            mask.queue.append(self._acted_masks)
            return super().act(observations, states, timestep=timestep, timesteps=timesteps)  # type: ignore[misc]

    def record_transition(self, **kwargs: Any) -> None:
        """skrl's, storing the acted mask with the sample; then keep the infos' mask of the next observations."""
        memory, masks = self.memory, self._acted_masks
        add_samples = memory.add_samples
        memory.add_samples = lambda **tensors: add_samples(**tensors, **{self.MASKS: masks})
        try:
            super().record_transition(**kwargs)  # type: ignore[misc]
        finally:
            del memory.add_samples
        self.action_masks.record(kwargs["infos"], kwargs["next_observations"])

    def update(self, *, timestep: int, timesteps: int) -> None:
        """skrl's update, with each mini-batch's stored masks restricting the policy it evaluates."""
        memory, policy_mask = self.memory, self._policy_mask
        sample = memory.sample

        def sample_with_masks(names: list[str], **kwargs: Any) -> list[list[torch.Tensor]]:
            batches = sample(names=[*names, self.MASKS], **kwargs)
            policy_mask.queue.clear()
            policy_mask.queue.extend(batch[-1] for batch in batches)
            return [batch[:-1] for batch in batches]

        memory.sample = sample_with_masks
        try:
            with policy_mask:
                super().update(timestep=timestep, timesteps=timesteps)  # type: ignore[misc]
        finally:
            del memory.sample


class SHIELDED_PPO(MaskedPPOMixin, PPO):
    """skrl's ``PPO`` (a categorical policy) under the shield's action mask (config: skrl's ``PPO_CFG``)."""
