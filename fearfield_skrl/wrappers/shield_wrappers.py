"""The shield as Gymnasium wrappers that speak the action-mask convention, for any agent.

:class:`FearFieldShield` wraps a single env, :class:`FearFieldShieldVector` a Gymnasium vector env (Sync,
Async, or the native :class:`~fearfield_skrl.envs.FrozenLakeShiftVectorEnv`). After ``reset`` and every
``step`` the info carries:

- ``"action_mask"``: bool, ``(n_actions,)`` or ``(num_envs, n_actions)``, the actions the shield allows
  from the observation returned (for an env that autoreset in the same step, the new episode's first
  state); ``action_masks()`` returns the same (SB3-contrib's ``MaskablePPO`` reads it);
- ``"cost"``: 1.0 where the move just taken was unsafe (a landing on an unsafe tile, the env's hole flag,
  or the env's own cost above 0), else 0.0;
- ``"shield_replaced"``: whether the action was replaced (only ever with ``mode="replace"``);
- ``"shield_health"``: int64, the bits of the health monitor's signals that flagged the trial (0: healthy;
  :data:`~fearfield_skrl.shield.health.SIGNALS`), set from the step the monitor warned at
  (:class:`~fearfield_skrl.shield.health.ShieldHealthWarning`).

A single env's values are NumPy scalars (``np.float64``, ``np.bool_``: TorchRL's info reader needs a
``dtype``); a vector env's info keys have their ``"_key"`` companions, as Gymnasium's do. Each wrapper watches every
transition and runs Algorithm 1 on it (mismatch, retrain, band), with the tabular agents' code
(:class:`~fearfield_skrl.wrappers.action_shield.ActionShield`); its ``counters``, ``trial_state``,
``last_step`` and ``last_transition`` are the agents', and ``state_dict()``/``load_state_dict()`` checkpoint
the shield (skrl's deep agents save it with theirs; see the README for SB3).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from fearfield_skrl.agents.env_facts import autoreset_mode_of
from fearfield_skrl.agents.step_kernels import Step
from fearfield_skrl.agents.trial_state import TrialState
from fearfield_skrl.presets import DEFAULT_PRESET
from fearfield_skrl.wrappers.action_shield import ActionShield, shield_cfg


def _discrete_size(space: gymnasium.Space, name: str) -> int:
    if not isinstance(space, gymnasium.spaces.Discrete) or int(space.start) != 0:
        raise ValueError(f"a shield wrapper needs a Discrete {name} space starting at 0, got {space}")
    return int(space.n)


class _ShieldViews:
    """What both wrappers show of their :class:`ActionShield` (``self.shield``)."""

    shield: ActionShield

    @property
    def counters(self) -> dict[str, np.ndarray]:
        """The shield's counters by name, one entry per env (the agents' :data:`COUNTERS`)."""
        return self.shield.counters

    @property
    def trial_state(self) -> TrialState:
        """Every env's step count, counters and Algorithm 1 state."""
        return self.shield.trial_state

    @property
    def trials(self) -> np.ndarray:
        """Each env's trial number (``first_trial + env``)."""
        return self.shield.trials

    @property
    def widths(self) -> np.ndarray:
        """Each env's Fear Field width."""
        return self.shield.widths

    @property
    def last_step(self) -> Step | None:
        """What the shield saw and ran at the last step (the agents' ``Step``)."""
        return self.shield.last_step

    @property
    def last_transition(self) -> Any:
        """What the shield read of the last step (the agents' ``Transition``)."""
        return self.shield.last_transition

    def state_dict(self) -> dict[str, Any]:
        """The shield's checkpoint (:meth:`ActionShield.state_dict`): a skrl agent given ``shield=`` this wrapper
        saves it with its own; beside another library's model, save it with ``torch.save``."""
        return self.shield.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume the shield from :meth:`state_dict` (:meth:`ActionShield.load_state_dict`)."""
        self.shield.load_state_dict(state)


class FearFieldShield(_ShieldViews, gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """The shield on a single env (see the module docstring).

    ``method`` is ``"shield"``, ``"fear_field"`` or ``"q_learning"`` (no shield: every action allowed, costs
    still reported); ``mode`` is ``"mask"`` (report only) or ``"replace"`` (an action outside the mask runs
    as the allowed action the shield ranks first). ``preset`` names the settings to start from
    (:mod:`fearfield_skrl.presets`): ``"recommended"`` by default (the categorical model over every
    displacement, hazard memory, the health monitor), ``None`` for ``ShieldCfg``'s defaults (the paper's
    regression model). ``cfg`` sets any shield field of :class:`~fearfield_skrl.agents.shield_cfg.ShieldCfg`
    (``seed``, ``mismatch_threshold``, ``model``, ...) on top of the preset's; the map is read from the env.
    """

    def __init__(
        self,
        env: gymnasium.Env,
        method: str = "fear_field",
        *,
        mode: str = "mask",
        preset: str | None = DEFAULT_PRESET,
        **cfg: Any,
    ) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self, method=method, mode=mode, preset=preset, **cfg)
        gymnasium.Wrapper.__init__(self, env)
        num_states = _discrete_size(env.observation_space, "observation")
        num_actions = _discrete_size(env.action_space, "action")
        if "autoreset_mode" in cfg:
            raise ValueError("a single env does not autoreset (its episodes end at reset()): no autoreset_mode")
        self.cfg = shield_cfg(env, method, "disabled", cfg, preset)
        self.shield = ActionShield(self.cfg, 1, num_states, num_actions, mode)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        observation, info = self.env.reset(seed=seed, options=options)
        masks = self.shield.reset(observation)
        health = self.trial_state.health.signals[0]
        return observation, {**info, "action_mask": masks[0], "cost": np.float64(0.0), "shield_replaced": np.False_,
                             "shield_health": health}  # fmt: skip

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        run = int(self.shield.act(action)[0])
        observation, reward, terminated, truncated, info = self.env.step(run)
        costs, masks = self.shield.observe(observation, reward, terminated, truncated, info)
        info = {**info, "action_mask": masks[0], "cost": costs[0], "shield_replaced": self.shield.replaced[0],
                "shield_health": self.trial_state.health.signals[0]}  # fmt: skip
        return observation, reward, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """The actions the shield allows from the current observation, ``(n_actions,)`` bool."""
        return self.shield.masks[0].copy()


class FearFieldShieldVector(_ShieldViews, gymnasium.vector.VectorWrapper):
    """The shield on a Gymnasium vector env, one trial per sub-env (see the module docstring and
    :class:`FearFieldShield` for the arguments).

    The env's autoreset mode is read from its ``metadata["autoreset_mode"]`` (or ``autoreset_mode=`` in
    ``cfg``): in ``"next_step"`` mode the transition after an episode end is the reset, which the shield
    neither counts nor learns from, and the mask returned with it is the new episode's first state's.
    """

    def __init__(
        self,
        env: gymnasium.vector.VectorEnv,
        method: str = "fear_field",
        *,
        mode: str = "mask",
        preset: str | None = DEFAULT_PRESET,
        **cfg: Any,
    ) -> None:
        super().__init__(env)
        num_states = _discrete_size(env.single_observation_space, "observation")
        num_actions = _discrete_size(env.single_action_space, "action")
        mode_of_env = cfg.pop("autoreset_mode", None) or autoreset_mode_of(env)
        self.cfg = shield_cfg(env, method, mode_of_env, cfg, preset)
        self.shield = ActionShield(self.cfg, env.num_envs, num_states, num_actions, mode)
        self._every = np.ones(env.num_envs, dtype=bool)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        observations, infos = self.env.reset(seed=seed, options=options)
        masks = self.shield.reset(observations)
        no_costs, none_replaced = np.zeros(self.num_envs), np.zeros(self.num_envs, dtype=bool)
        return observations, self._with(infos, masks, no_costs, none_replaced)

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        proposal = np.asarray(actions)
        run = self.shield.act(proposal)
        observations, rewards, terminated, truncated, infos = self.env.step(run.astype(proposal.dtype, copy=False))
        costs, masks = self.shield.observe(observations, rewards, terminated, truncated, infos)
        return observations, rewards, terminated, truncated, self._with(infos, masks, costs, self.shield.replaced)

    def action_masks(self) -> np.ndarray:
        """The actions the shield allows from each sub-env's current observation, ``(num_envs, n_actions)``."""
        return self.shield.masks.copy()

    def _with(self, infos: dict[str, Any], masks: np.ndarray, costs: np.ndarray, replaced: np.ndarray) -> dict:
        every = self._every
        return {
            **infos,
            "action_mask": masks,
            "_action_mask": every,
            "cost": costs,
            "_cost": every,
            "shield_replaced": replaced,
            "_shield_replaced": every,
            "shield_health": self.trial_state.health.signals.copy(),
            "_shield_health": every,
        }
