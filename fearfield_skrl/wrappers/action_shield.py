"""The shield of ``E`` envs as an action mask, NumPy in and out: what both Gymnasium wrappers run.

An :class:`ActionShield` holds a :class:`~fearfield_skrl.agents.shield_runtime.ShieldRuntime` (the same
model, trial state and Algorithm 1 step as the tabular agents) and follows the env's episodes:

- :meth:`~ActionShield.reset` takes the observations of a reset and makes their masks;
- :meth:`~ActionShield.act` takes the agent's actions, counts them against the masks and returns the actions
  to run (replaced where outside the mask, with ``mode="replace"``);
- :meth:`~ActionShield.observe` takes the env's step, runs Algorithm 1's step on it (mismatch, retrain,
  band), counts it, and makes the masks of the next observations; it returns each env's cost (1.0 on an
  unsafe landing).

Its :attr:`~ActionShield.last_step`, :attr:`~ActionShield.last_transition`, :attr:`~ActionShield.trials`
and :attr:`~ActionShield.trial_state` are the agents' (:class:`~fearfield_skrl.agents.shielded_agent.Step`,
:class:`~fearfield_skrl.agents.shielded_agent.Transition`), so the experiment's
:class:`~fearfield_skrl.experiment.diagnostics.step_trace.StepTrace` records a wrapper as it records an agent.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from fearfield_skrl.agents.checkpoint import load_runtime_state, runtime_state
from fearfield_skrl.agents.env_protocol import read_env_step
from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.agents.shield_runtime import ShieldRuntime
from fearfield_skrl.agents.shielded_agent import Transition
from fearfield_skrl.agents.step_kernels import RecordSettings, Step, unshielded_step
from fearfield_skrl.agents.trial_state import TrialState
from fearfield_skrl.envs.moves import NUM_MOVES
from fearfield_skrl.presets import preset_settings
from fearfield_skrl.random_streams import stream_keys
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.wrappers.mask_kernels import action_masks_entry, masked_step_entry

MODES = ("mask", "replace")
"""What ``mode`` accepts: only report the mask, or also replace an action outside it."""

AGENT_FIELDS = frozenset(
    {
        "exploration",
        "adapt_in_eval",
        "discount_factor",
        "learning_rate",
        "epsilon_start",
        "epsilon_decay",
        "epsilon_floor",
        "shield_penalty",
        "fear_field_penalty",
        "random_timesteps",
        "learning_starts",
    }
)
""":class:`ShieldCfg` fields that configure the tabular agent's learning, not the shield: a wrapper refuses
them (it has no agent to apply them to)."""


def shield_cfg(env: Any, method: str, autoreset_mode: str, values: dict[str, Any], preset: str | None) -> ShieldCfg:
    """The shield's config for ``env``: ``method``, the map read from the env, the fields of ``preset``
    (:func:`~fearfield_skrl.presets.preset_settings`) and ``values`` on top (any :class:`ShieldCfg` field but
    :data:`AGENT_FIELDS`); an unknown or agent-only name is an error naming it."""
    names = {f.name for f in dataclasses.fields(ShieldCfg)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"unknown shield setting(s) {unknown}; known: {sorted(names - AGENT_FIELDS)}")
    refused = sorted(set(values) & AGENT_FIELDS)
    if refused:
        raise ValueError(f"{refused} configure the tabular agent's learning; a shield wrapper has no agent")
    settings = {**preset_settings(preset), **values}
    return ShieldCfg.for_env(env, method=method, autoreset_mode=autoreset_mode, **settings)


class ActionShield:
    """The shield of ``num_envs`` envs under ``cfg`` (see the module docstring).

    ``mode`` is one of :data:`MODES`. The envs' observations are ``num_states`` tiles (those of
    ``cfg.desc``, with a shield) and, with a shield, their actions the 4 grid moves.
    ``cfg.autoreset_mode`` says which transitions are resets (``"next_step"``: the one after an episode
    end, whose action the env ignores).
    """

    def __init__(self, cfg: ShieldCfg, num_envs: int, num_states: int, num_actions: int, mode: str = "mask") -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if cfg.autoreset_mode == "auto":
            raise ValueError("an ActionShield needs the env's autoreset mode, not 'auto'")
        self.cfg = cfg
        self.replace = mode == "replace"
        self.num_actions = num_actions
        self.shielded = cfg.method != "q_learning"
        if self.shielded and num_actions != NUM_MOVES:
            raise ValueError(f"method {cfg.method!r} needs the {NUM_MOVES} grid moves, got {num_actions} actions")
        self._grid = Grid(cfg.desc, cfg.unsafe_tiles) if cfg.desc is not None else None
        if self._grid is not None and self._grid.num_tiles != num_states:
            raise ValueError(f"the map has {self._grid.num_tiles} tiles but the observation space {num_states}")
        self.num_states = num_states
        self.trials = cfg.first_trial + np.arange(num_envs)
        self._start(cfg.seed if cfg.seed is not None else int(torch.randint(0, 2**62, (1,)).item()), pretrain=True)
        forget = self.runtime.forgetting.at_alarm
        self._settings = tuple(tuple(RecordSettings(self.shielded, mode, 0, forget)) for mode in (False, True))
        self._active = np.ones(num_envs, dtype=bool)
        self.tiles = np.zeros(num_envs, dtype=np.int64)
        """Each env's current tile (the last observation)."""
        self.masks = np.ones((num_envs, num_actions), dtype=bool)
        """Each env's mask at its current tile: the actions the shield allows."""
        self.last_step: Step | None = None
        """What the last :meth:`act` decided (``None`` before the first)."""
        self.last_transition: Transition | None = None
        """What the last :meth:`observe` read (``None`` before the first)."""

    def _start(self, seed: int, pretrain: bool) -> None:
        """A fresh runtime of the trials under ``seed`` (its model pretrained, or as initialised)."""
        self.seed = seed
        """The base seed of the random streams (``cfg.seed``, or drawn from torch's global generator)."""
        self.runtime = ShieldRuntime(self.cfg, self._grid, seed, self.trials, pretrain=pretrain)
        """The model, every trial's state and Algorithm 1's step (the agents' code)."""
        self._keys = stream_keys(seed, self.trials, "explore")

    def state_dict(self) -> dict[str, Any]:
        """What resuming needs: every trial's state, the seed and the model's weights
        (:func:`~fearfield_skrl.agents.checkpoint.runtime_state`), and each env's tile (``"tiles"``)."""
        state = runtime_state(self.runtime, self.seed)
        state["tiles"] = torch.from_numpy(self.tiles.copy())
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from ``state`` (:meth:`state_dict`'s, of a shield of as many envs under the same config):
        the trials' state, seed and model as saved, the masks of the saved tiles, no step acted yet."""
        saved_envs = int(state["steps"].numel())
        if saved_envs != self.trials.size:
            raise ValueError(f"a shield state of {saved_envs} envs for a shield of {self.trials.size} envs")
        self._start(int(state["seed"]), pretrain=False)
        load_runtime_state(self.runtime, state)
        self.tiles = state["tiles"].numpy().copy()
        self._refresh_masks()
        self.last_step = self.last_transition = None

    @property
    def trial_state(self) -> TrialState:
        """Every trial's step count, counters and Algorithm 1 state (the runtime's arrays)."""
        return self.runtime.trial_state

    @property
    def counters(self) -> dict[str, np.ndarray]:
        """The :data:`~fearfield_skrl.agents.trial_state.COUNTERS` by name (the trial state's arrays)."""
        return self.runtime.counters

    @property
    def widths(self) -> np.ndarray:
        """Each env's Fear Field width."""
        return self.runtime.widths

    @property
    def replaced(self) -> np.ndarray:
        """Where the last :meth:`act` runs another action than the agent's, ``(E,)`` bool (only ever in
        ``"replace"`` mode: a stepping env's proposal outside its mask)."""
        step = self.last_step
        if step is None:
            raise RuntimeError("no act() yet")
        return step.actions != step.proposals

    def reset(self, observations: Any) -> np.ndarray:
        """After a reset to ``observations`` (every env's; a partial reset returns the others' current ones):
        the next transitions are real ones; the masks of every env's tile, a copy."""
        self.tiles = self._tiles(observations)
        self.trial_state.after_reset[:] = False
        self._refresh_masks()
        return self.masks.copy()

    def act(self, actions: Any) -> np.ndarray:
        """The actions to run for the agent's ``actions`` from the current tiles (see
        :func:`~fearfield_skrl.wrappers.mask_kernels.masked_step`); outside ``"replace"`` mode, ``actions``."""
        proposal = np.asarray(actions).reshape(-1).astype(np.int64)
        if proposal.size != self.tiles.size or not ((proposal >= 0) & (proposal < self.num_actions)).all():
            raise ValueError(f"expected {self.tiles.size} actions in [0, {self.num_actions}), got {proposal.tolist()}")
        stepping = ~self.trial_state.after_reset
        if self.shielded:
            runtime = self.runtime
            self.last_step = masked_step_entry(
                tuple(runtime.tables), self.tiles, stepping, proposal, self.replace, self._keys, runtime.trial_plain,
                runtime.hazard_settings,
            )  # fmt: skip
            runtime.warn_health()
        else:
            self.last_step = unshielded_step(self.tiles, stepping, proposal)
        return self.last_step.actions

    def observe(
        self, observations: Any, rewards: Any, terminated: Any, truncated: Any, infos: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """The env's step after :meth:`act`: one step of Algorithm 1 and the counts, then the next masks.

        Returns each env's cost (1.0 where its move counted as unsafe: a landing on an unsafe tile of the map,
        the env's ``infos["hole"]``, or its ``infos["cost"]`` above 0) and the new masks (a copy)."""
        step = self.last_step
        if step is None:
            raise RuntimeError("observe() needs an act() first")
        mode = self.cfg.autoreset_mode
        next_tiles, ended, cut = (np.asarray(value).reshape(-1) for value in (observations, terminated, truncated))
        reading, _ = read_env_step(infos, next_tiles, ended, cut, self.num_states, mode, step.stepping)
        unsafe = self.counters["unsafe"].copy()
        settings = self._settings[mode == "next_step"]
        outcome = self.runtime.record(step, tuple(reading), settings, self._active)
        self.last_transition = Transition(
            np.asarray(rewards, dtype=np.float64).reshape(-1),
            reading.terminated,
            outcome.landed_tiles,
            outcome.bootstrap_tiles,
            outcome.learning_envs,
        )
        self.tiles = reading.next_tiles
        self._refresh_masks()
        return (self.counters["unsafe"] > unsafe).astype(np.float64), self.masks.copy()

    def _tiles(self, observations: Any) -> np.ndarray:
        tiles = np.asarray(observations).reshape(-1).astype(np.int64)
        if tiles.size != self.trials.size:
            raise ValueError(f"expected {self.trials.size} observations, got {tiles.size}")
        if not ((tiles >= 0) & (tiles < self.num_states)).all():
            raise ValueError(f"observations must be tiles in [0, {self.num_states}), got {tiles.tolist()}")
        return tiles

    def _refresh_masks(self) -> None:
        if self.shielded:
            runtime = self.runtime
            hazards = tuple(runtime.trial_state.hazards)
            self.masks = action_masks_entry(tuple(runtime.tables), self.tiles, hazards, runtime.hazard_settings)
