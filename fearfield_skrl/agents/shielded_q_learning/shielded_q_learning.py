"""Shielded tabular Q-learning with model adaptation and the Fear Field, as a skrl agent.

Where each part of the method lives:

- proposal, epsilon schedule, tie-breaks: :mod:`fearfield_skrl.shield.selection`
  (:func:`epsilon_greedy`), called in :meth:`SHIELDED_Q_LEARNING.act`;
- prediction ``s + round(NN(a))`` clipped to the grid: :func:`~fearfield_skrl.shield.prediction.predict_states`;
- T and T' (Algorithm 1 line 12): :func:`~fearfield_skrl.shield.constraints.fear_field_tiers`;
- blocking, penalty update, highest-Q safe action (line 13): :meth:`SHIELDED_Q_LEARNING._shield`;
- Q-learning update (eq. 1): :meth:`SHIELDED_Q_LEARNING.update`;
- Algorithm 1 lines 2-11 and 15: :class:`~fearfield_skrl.shield.adaptation.Adaptation`,
  driven from :meth:`SHIELDED_Q_LEARNING.post_interaction`;
- the dynamics model and its (re)training: :mod:`fearfield_skrl.shield.dynamics_model`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
import torch
from skrl.agents.torch import Agent
from skrl.agents.torch.q_learning import Q_LEARNING
from skrl.memories.torch import Memory
from skrl.models.torch import Model
from skrl.utils import ScopedTimer

from fearfield_skrl.agents.shielded_q_learning.shielded_q_learning_cfg import SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs.maps import validate_map
from fearfield_skrl.random_streams import stream_bits, stream_keys, uniforms
from fearfield_skrl.shield.adaptation import Adaptation
from fearfield_skrl.shield.constraints import (
    SAFE,
    UNSAFE,
    distance_to_nearest_hole,
    fear_field_table,
    fear_field_tiers,
)
from fearfield_skrl.shield.dynamics_model import StackedMLP, minibatch_order, train_stacked
from fearfield_skrl.shield.prediction import predict_states, tile_distance
from fearfield_skrl.shield.selection import (
    block_penalty,
    epsilon_at,
    epsilon_greedy,
    q_learning_target,
    shield_proposal,
    td_step,
)

DRAWS_PER_STEP = 10
"""Uniforms a trial draws each step: explore?, random action, 4 greedy tie-break and 4 shield tie-break priorities."""

COUNTERS = ("holes", "goals", "shield_blocks", "fear_field_blocks", "fallbacks", "retrains")
"""Per-env running totals readable by a trainer (``agent.counters[name]``, shape ``(E,)``).

``retrains`` counts retrains as they fall due (a deferred one runs before its env moves again)."""


class SHIELDED_Q_LEARNING(Q_LEARNING):
    """skrl's tabular Q-learning with a shield, model adaptation and the Fear Field (a drop-in for ``Q_LEARNING``).

    It subclasses :class:`skrl.agents.torch.q_learning.Q_LEARNING` so that a
    stock skrl script keeps working when ``Q_LEARNING``/``Q_LEARNING_CFG`` are
    swapped for ``SHIELDED_Q_LEARNING``/``SHIELDED_Q_LEARNING_CFG``: same
    constructor, same ``policy`` model and checkpoint wiring, same trainer hooks.

    **Tables.** The policy model's table of shape ``(S, A)`` (skrl's usual
    epsilon-greedy model) is one table shared by all envs; a table of shape
    ``(num_envs, S, A)`` (:class:`~fearfield_skrl.models.IndependentQTables`)
    gives each env its own, so each env is an independent trial: its own
    Q-table, epsilon, dynamics model, buffer, adaptation state and Fear Field,
    and random streams from ``(cfg.seed, cfg.first_trial + env)``.

    **Exploration** is the agent's, not the policy model's: epsilon at a
    trial's step t is ``max(epsilon_floor, epsilon_start - epsilon_decay * t)``,
    the random action uniform, greedy ties broken at random. In evaluation mode
    the proposal is greedy; the shield stays on, nothing learns.

    **Each step** (``act``): the proposal ``a`` runs if its predicted tile has
    ``T' = 1``; otherwise it is blocked: ``Q(s, a) += alpha * (p + gamma *
    max Q(s, .) - Q(s, a))`` with ``p = shield_penalty`` (``T' = 0``) or
    ``fear_field_penalty`` (``T' = 0.5``), and the highest-Q action of the
    updated row with ``T' = 1`` runs instead (else the best tier present: a
    fallback). After the env step (``post_interaction``): the Q update
    ``Q(s, a) += alpha * (r + gamma * max Q(s', .) * (1 - terminated) - Q(s, a))``
    and one step of Algorithm 1.

    **Vector envs** in SAME_STEP autoreset mode (the FrozenLakeShift vector
    env): the true landing state is read from ``infos["final_obs"]``. In
    Gymnasium's NEXT_STEP mode (the default of its Sync/Async vector envs) an
    env's episode ends without ``final_obs`` and its next transition is the
    reset, whose action the env ignores: the agent recognises it and neither
    learns from it nor counts it. Either way no reset transition reaches the
    Q-table or the model. A wall hit is read from ``infos["wall_hit"]``; an env that does not
    provide it has wall hits inferred: the robot did not move, or it stopped on
    the border in its action's direction after fewer tiles than predicted.

    **Checkpoints** (skrl's ``save``/``load``, module ``"trials"`` beside
    ``"policy"``) hold every env's step count, counters, model weights,
    retraining buffer, adaptation state and delta; the random streams are
    functions of those counts. Adam's moments are not saved: each training
    call starts a fresh Adam (SPEC §4), so none outlives a call.

    **Trainers** may hold envs still with :meth:`set_active_envs` (held envs
    neither act, learn, count steps nor draw random numbers) and, with
    ``cfg.defer_retraining``, batch the due retrains: :attr:`retrain_pending`
    then :meth:`run_pending_retrains`.
    """

    def __init__(
        self,
        *,
        models: dict[str, Model],
        memory: Memory | None = None,
        observation_space: gymnasium.Space | None = None,
        state_space: gymnasium.Space | None = None,
        action_space: gymnasium.Space | None = None,
        device: str | torch.device | None = None,
        cfg: SHIELDED_Q_LEARNING_CFG | Mapping[str, Any] | None = None,
    ) -> None:
        if cfg is None or isinstance(cfg, Mapping):
            cfg = SHIELDED_Q_LEARNING_CFG.from_dict(cfg or {})
        if not isinstance(cfg, SHIELDED_Q_LEARNING_CFG):
            raise TypeError(f"cfg must be a SHIELDED_Q_LEARNING_CFG or a dict, got {type(cfg).__name__}")
        super().__init__(
            models=models,
            memory=memory,
            observation_space=observation_space,
            state_space=state_space,
            action_space=action_space,
            device=device,
            cfg=cfg,
        )
        self.cfg: SHIELDED_Q_LEARNING_CFG
        if self.policy is None:
            raise ValueError("SHIELDED_Q_LEARNING needs a tabular 'policy' model")
        table = next(iter(self.policy.tables().values()))
        if table.dim() not in (2, 3):
            raise ValueError(f"the policy's Q-table must be (S, A) or (num_envs, S, A), got {tuple(table.shape)}")
        if table.device.type != "cpu":
            raise ValueError(f"SHIELDED_Q_LEARNING keeps its tables on the CPU (a tabular agent), got {table.device}")
        self.q_tables = table if table.dim() == 3 else table.unsqueeze(0)
        """The Q-table(s) as ``(tables, S, A)``: a view of the policy's parameter."""
        self._q = self.q_tables.detach().numpy()  # the same memory, for the per-step NumPy path
        self.shielded = cfg.method != "q_learning"
        self.knows_map = cfg.desc is not None
        if self.knows_map:
            desc = validate_map(cfg.desc)
            self.nrow, self.ncol = desc.shape
            self.hole_mask = torch.from_numpy(desc.reshape(-1) == b"H")
            self.goal_mask = torch.from_numpy(desc.reshape(-1) == b"G")
            self._hole_mask, self._goal_mask = self.hole_mask.numpy(), self.goal_mask.numpy()
            self.hole_distance = distance_to_nearest_hole(self.hole_mask, self.ncol)
            if self.q_tables.shape[1] != self.hole_mask.numel():
                raise ValueError(
                    f"the map has {self.hole_mask.numel()} tiles but the Q-table {self.q_tables.shape[1]} states"
                )
            self.stride_one_deltas = torch.tensor([-1, self.ncol, 1, -self.ncol])
        self.num_envs = 0
        self._active: torch.Tensor | None = None
        self.checkpoint_modules["trials"] = _TrialStateModule(self)

    # ------------------------------------------------------------------ per-env state

    def prepare(self, num_envs: int, pretrain: bool = True) -> None:
        """Create the per-env state of ``num_envs`` trials and pretrain their models (done on first ``act``).

        ``pretrain=False`` leaves the freshly initialised models (a checkpoint load replaces them).
        """
        if self.q_tables.shape[0] not in (1, num_envs):
            raise ValueError(f"{self.q_tables.shape[0]} Q-tables cannot serve {num_envs} envs (need 1 or {num_envs})")
        self.num_envs = num_envs
        trials = self.cfg.first_trial + np.arange(num_envs)
        self.trials = trials
        self._explore_keys = stream_keys(self.cfg.seed, trials, "explore")
        self._shuffle_keys = stream_keys(self.cfg.seed, trials, "shuffle")
        self._env_index = np.arange(num_envs)
        per_env_tables = self.q_tables.shape[0] == num_envs
        self._table_index = self._env_index if per_env_tables else np.zeros(num_envs, dtype=np.int64)
        self.steps = torch.zeros(num_envs, dtype=torch.int64)
        """Each trial's step count t (blocked proposals are not steps)."""
        self.counters = {name: torch.zeros(num_envs, dtype=torch.int64) for name in COUNTERS}
        # NumPy views of the same memory, for the per-step path
        self._steps = self.steps.numpy()
        self._counts = {name: value.numpy() for name, value in self.counters.items()}
        self.retrain_pending = torch.zeros(num_envs, dtype=torch.bool)
        self._after_reset = np.zeros(num_envs, dtype=bool)
        """Envs whose coming transition is a NEXT_STEP autoreset (the env ignores the action): not learned."""
        self.set_active_envs(None)
        self.adaptation = Adaptation(
            num_envs,
            self.cfg.buffer_size,
            self.cfg.n_dataset,
            self.cfg.n_steps,
            self.cfg.mismatch_threshold,
            fear_field=self.cfg.method == "fear_field",
        )
        if self.shielded:
            h = self.cfg.hidden_units
            self.model = StackedMLP.initialise(uniforms(stream_keys(self.cfg.seed, trials, "init"), 0, 3 * h + 1), h)
            self._all_states = torch.arange(self.hole_mask.numel())
            distances = tile_distance(self._all_states[:, None], self._all_states[None, :], self.ncol)
            self._tile_distances = distances.numpy()
            self._refresh_predictions()
            if pretrain:
                self._pretrain()

    def set_active_envs(self, mask: torch.Tensor | None) -> None:
        """Hold the envs where ``mask`` is False still (``None``: all active) until changed again."""
        if mask is None:
            self._active = torch.ones(self.num_envs, dtype=torch.bool)
        else:
            self._active = torch.as_tensor(mask, dtype=torch.bool).reshape(-1).clone()
        self._active_np = self._active.numpy()

    def _refresh_predictions(self) -> None:
        """Cache each env's model predictions: deltas ``(E, A)`` and landing tiles for every tile ``(E, S, A)``."""
        self.deltas = self.model.predict_deltas()
        states = self._all_states.expand(self.num_envs, -1)
        self._predicted_tiles = predict_states(states, self.deltas.unsqueeze(1), self.nrow, self.ncol).numpy()
        self.refresh_constraints()

    def refresh_constraints(self) -> None:
        """Cache T' of every predicted landing tile ``(E, S, A)``.

        The agent calls it whenever a model or a delta changes; call it after setting ``adaptation.widths`` by hand.
        """
        predicted = torch.from_numpy(self._predicted_tiles)
        self._tiers = fear_field_tiers(predicted, self.hole_mask, self.hole_distance, self.adaptation.delta).numpy()

    @property
    def delta(self) -> torch.Tensor:
        """Each env's Fear Field width (0 when not adapting or not the Fear Field method)."""
        return self.adaptation.delta

    @property
    def adapting(self) -> torch.Tensor:
        """Whether each env's model is being adapted."""
        return self.adaptation.adapting

    def constraint_tables(self) -> torch.Tensor:
        """Each env's current T' over all tiles ``(E, S)`` (e.g. to render the Fear Field band)."""
        return fear_field_table(self.hole_mask, self.hole_distance, self.adaptation.delta)

    # ------------------------------------------------------------------ skrl hooks

    def act(
        self, observations: torch.Tensor, states: torch.Tensor | None, *, timestep: int, timesteps: int
    ) -> tuple[torch.Tensor, dict[str, Any]]:
        """Propose epsilon-greedily, then shield the proposal (the per-step contract is in the class docstring)."""
        current = observations.reshape(-1).long().numpy()
        if self.num_envs != current.size:
            self.prepare(current.size)
        if self.cfg.defer_retraining and (self.retrain_pending & self._active).any():
            pending = self.retrain_pending.nonzero().squeeze(-1).tolist()
            raise RuntimeError(f"envs {pending} have a retrain pending: run_pending_retrains() or hold them")
        # the envs this step moves: active, and not in a NEXT_STEP reset transition
        self._stepping = self._active_np & ~self._after_reset
        self._stepping_index: slice | np.ndarray = (
            slice(None) if self._stepping.all() else np.flatnonzero(self._stepping)
        )
        draws = uniforms(self._explore_keys, self._steps * DRAWS_PER_STEP, DRAWS_PER_STEP)
        q_rows = self._q[self._table_index, current]
        if not self.training:
            epsilon = np.zeros(self.num_envs)
        elif timestep < self.cfg.random_timesteps:
            epsilon = np.ones(self.num_envs)
        else:
            epsilon = epsilon_at(self._steps, self.cfg.epsilon_start, self.cfg.epsilon_decay, self.cfg.epsilon_floor)
        proposal = epsilon_greedy(q_rows, epsilon, draws[:, :2], draws[:, 2:6])
        if self.shielded:
            action, predicted = self._shield(current, proposal, q_rows, draws[:, 6:10])
        else:
            action, predicted = proposal, None
        self._step = (current, action, predicted)
        return torch.from_numpy(action).unsqueeze(-1), {}

    def _shield(
        self, current: np.ndarray, proposal: np.ndarray, q_rows: np.ndarray, priorities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Block proposals predicted to land on ``T' < 1``; return the actions run and their predicted tiles.

        The predictions and tiers are :func:`predict_states` and :func:`fear_field_tiers`, cached per tile.
        """
        envs = self._env_index
        tiers = self._tiers[envs, current]
        proposal_tier = tiers[envs, proposal]
        blocked = (proposal_tier < SAFE) & self._stepping
        if not blocked.any():
            return proposal, self._predicted_tiles[envs, current, proposal]
        if self.training:
            q_rows = self._penalise(blocked, current, proposal, proposal_tier, q_rows)
        action, fallback = shield_proposal(proposal, blocked, tiers, q_rows, priorities)
        if self.training:
            self._counts["fallbacks"] += fallback
        return action, self._predicted_tiles[envs, current, action]

    def _penalise(
        self,
        blocked: np.ndarray,
        current: np.ndarray,
        proposal: np.ndarray,
        proposal_tier: np.ndarray,
        q_rows: np.ndarray,
    ) -> np.ndarray:
        """The blocked proposals' update ``Q(s,a) += alpha (p + gamma max Q(s,.) - Q(s,a))``; the updated rows.

        The next state is ``s`` itself and not terminal; the row is taken as it was before this update.
        """
        envs = self._env_index
        penalty = block_penalty(proposal_tier, self.cfg.shield_penalty, self.cfg.fear_field_penalty)
        target = penalty + self.cfg.discount_factor * q_rows.max(axis=-1)
        q_sa = q_rows[envs, proposal]
        updated = np.where(blocked, td_step(q_sa, target, self.cfg.learning_rate), q_sa)
        index = np.flatnonzero(blocked)  # only blocked entries: envs may share one table
        self._q[self._table_index[index], current[index], proposal[index]] = updated[index]
        unsafe = proposal_tier == UNSAFE
        self._counts["shield_blocks"] += blocked & unsafe
        self._counts["fear_field_blocks"] += blocked & ~unsafe
        q_rows[envs, proposal] = updated  # q_rows is this step's own copy of the rows
        return q_rows

    def record_transition(
        self,
        *,
        observations: torch.Tensor,
        states: torch.Tensor,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        next_observations: torch.Tensor,
        next_states: torch.Tensor,
        terminated: torch.Tensor,
        truncated: torch.Tensor,
        infos: Any,
        timestep: int,
        timesteps: int,
    ) -> None:
        """Keep the transition for ``post_interaction``, with the true landing state and the wall-hit flag."""
        Agent.record_transition(
            self,
            observations=observations,
            states=states,
            actions=actions,
            rewards=rewards,
            next_observations=next_observations,
            next_states=next_states,
            terminated=terminated,
            truncated=truncated,
            infos=infos,
            timestep=timestep,
            timesteps=timesteps,
        )
        if self.cfg.rewards_shaper is not None:
            rewards = self.cfg.rewards_shaper(rewards, timestep, timesteps)
        landed = _landing_states(next_observations.reshape(-1).long().numpy(), infos)
        hole, goal = self._hole_and_goal(infos, landed)
        ended = (terminated | truncated).reshape(-1).numpy()
        self._next_after_reset = ended & _autoresets_next_step(infos, self.num_envs)
        self._outcome = (
            rewards.reshape(-1).numpy(),
            landed,
            terminated.reshape(-1).numpy(),
            self._wall_hits(infos, landed),
            hole,
            goal,
        )

    def post_interaction(self, *, timestep: int, timesteps: int) -> None:
        """The Q update, then one step of Algorithm 1, then skrl's tracking and checkpoints."""
        if self.training and timestep >= self.cfg.learning_starts:
            with ScopedTimer() as timer:
                self.update(timestep=timestep, timesteps=timesteps)
            self.track_data("Stats / Algorithm update time (ms)", timer.elapsed_time_ms)
        _, landed, _, _, hole, goal = self._outcome
        stepping = self._stepping
        if self.shielded:
            self._adapt(landed)
        self._counts["holes"] += hole & stepping
        self._counts["goals"] += goal & stepping
        self._steps += stepping
        self._after_reset = self._next_after_reset & stepping
        if self.write_interval > 0:
            self._track_shield_data()
        Agent.post_interaction(self, timestep=timestep, timesteps=timesteps)

    def update(self, *, timestep: int, timesteps: int) -> None:
        """Eq. 1 for every active env; terminal transitions do not bootstrap, truncated ones do."""
        current, action, _ = self._step
        rewards, landed, terminated, *_ = self._outcome
        envs = self._stepping_index
        tables, current, action = self._table_index[envs], current[envs], action[envs]
        target = q_learning_target(
            rewards[envs], self._q[tables, landed[envs]], terminated[envs], self.cfg.discount_factor
        )
        self._q[tables, current, action] = td_step(self._q[tables, current, action], target, self.cfg.learning_rate)

    def track_data(self, tag: str, value: float) -> None:
        """Like skrl's, but keeps nothing when writing is off (skrl's own grows every step)."""
        if self.write_interval > 0:
            super().track_data(tag, value)

    def _track_shield_data(self) -> None:
        """skrl tracking tags (only called while skrl's writer is on)."""
        totals = {name: int(value.sum()) for name, value in self.counters.items()}
        self.track_data("Shield / Blocked actions (max)", totals["shield_blocks"])
        self.track_data("Fear Field / Blocked actions (max)", totals["fear_field_blocks"])
        self.track_data("Shield / Fallbacks (max)", totals["fallbacks"])
        self.track_data("Shield / Retrains (max)", totals["retrains"])
        self.track_data("Safety / Holes entered (max)", totals["holes"])
        self.track_data("Fear Field / Width (max)", float(self.adaptation.delta.max()))
        self.track_data("Shield / Adapting envs (max)", int(self.adaptation.adapting.sum()))

    # ------------------------------------------------------------------ Algorithm 1

    def _adapt(self, landed: np.ndarray) -> None:
        current, action, predicted = self._step
        error = self._tile_distances[landed, predicted]
        widths_before = self.adaptation.widths.copy() if self.adaptation.fear_field else None
        due = self.adaptation.observe(self._steps, error, action, landed - current, self._outcome[3], self._stepping)
        if widths_before is not None and not np.array_equal(widths_before, self.adaptation.widths):
            self.refresh_constraints()
        if due.any():
            self.retrain_pending |= torch.from_numpy(due)
            self._counts["retrains"] += due  # counted when due, so a deferred retrain counts at the same step
            if not self.cfg.defer_retraining:
                self.run_pending_retrains()

    def run_pending_retrains(self) -> None:
        """Retrain every env whose retrain is due, in one batched call, from its current weights."""
        envs = np.flatnonzero(self.retrain_pending.numpy())
        if envs.size == 0:
            return
        actions, deltas, counts = self.adaptation.training_data(envs)
        retrain_index = self._counts["retrains"][envs] - 1  # this retrain's number within its trial
        seeds = stream_bits(self._shuffle_keys[envs], retrain_index, 1)[:, 0]
        self._train(torch.from_numpy(envs), actions, deltas, counts, seeds)
        self.retrain_pending[torch.from_numpy(envs)] = False

    def _pretrain(self) -> None:
        """SPEC §3: train on stride-1 dynamics until all actions are predicted exactly, at most N rounds."""
        cfg = self.cfg
        pretrain_keys = stream_keys(cfg.seed, self.trials, "pretrain")
        samples = cfg.pretrain_samples
        actions = torch.from_numpy((uniforms(pretrain_keys, 0, samples) * 4).astype(np.int64).clip(0, 3))
        targets = self.stride_one_deltas[actions].to(torch.float32)
        counts = torch.full((self.num_envs,), samples)
        exact = torch.zeros(self.num_envs, dtype=torch.bool)
        envs = torch.arange(self.num_envs)
        for round_index in range(cfg.pretrain_max_rounds):
            seeds = stream_bits(pretrain_keys, samples + round_index, 1)[:, 0]
            self._train(envs, actions, targets, counts, seeds, train=~exact)
            exact = (self.deltas == self.stride_one_deltas).all(dim=-1)
            if exact.all():
                return
        raise RuntimeError(
            f"pretraining left trials {self.trials[~exact.numpy()].tolist()} without exact stride-1 predictions "
            f"after {cfg.pretrain_max_rounds} rounds; raise pretrain_max_rounds or change the seed"
        )

    def _train(
        self,
        envs: torch.Tensor,
        actions: torch.Tensor,
        targets: torch.Tensor,
        counts: torch.Tensor,
        seeds: np.ndarray,
        train: torch.Tensor | None = None,
    ) -> None:
        cfg = self.cfg
        subset = StackedMLP(self.model.params[envs].clone(), cfg.hidden_units)
        order = minibatch_order(seeds, counts, cfg.epochs, actions.shape[1])
        train = torch.ones(envs.numel(), dtype=torch.bool) if train is None else train
        with torch.no_grad():
            train_stacked(subset, actions, targets, counts, order, train, cfg.batch_size, cfg.model_learning_rate)
        self.model.params[envs] = subset.params
        self._refresh_predictions()

    # ------------------------------------------------------------------ helpers

    def _hole_and_goal(self, infos: Any, landed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Whether each env landed in a hole / on the goal: from the map if known, else from the infos."""
        if self.knows_map:
            return self._hole_mask[landed], self._goal_mask[landed]
        return _info_flags(infos, "hole", landed.size), _info_flags(infos, "goal", landed.size)

    def _wall_hits(self, infos: Any, landed: np.ndarray) -> np.ndarray:
        if isinstance(infos, Mapping) and "wall_hit" in infos:
            return _info_flags(infos, "wall_hit", landed.size)
        if not self.shielded:
            return np.zeros(landed.size, dtype=bool)
        current, action, predicted = self._step
        moved = self._tile_distances[landed, current]
        planned = self._tile_distances[predicted, current]
        row, col = landed // self.ncol, landed % self.ncol
        on_border = np.stack((col == 0, row == self.nrow - 1, col == self.ncol - 1, row == 0), axis=-1)
        at_wall = on_border[self._env_index, action]
        return (landed == current) | (at_wall & (moved < planned))


def _autoresets_next_step(infos: Any, num_envs: int) -> bool:
    """Whether a vector env autoresets in Gymnasium's NEXT_STEP mode: it ends episodes without ``final_obs``.

    A single env (plain scalar infos, one env) is reset by the skrl trainer itself, with no extra transition.
    """
    if not isinstance(infos, Mapping) or "final_obs" in infos:
        return False
    return num_envs > 1 or any(isinstance(value, np.ndarray) for value in infos.values())


def _info_flags(infos: Any, key: str, num_envs: int) -> np.ndarray:
    """A boolean info entry as a flat array (all False when the env does not provide it)."""
    if isinstance(infos, Mapping) and key in infos:
        return np.asarray(infos[key], dtype=bool).reshape(-1)
    return np.zeros(num_envs, dtype=bool)


def _landing_states(next_states: np.ndarray, infos: Any) -> np.ndarray:
    """The true landing states: ``infos["final_obs"]`` where an episode ended (SAME_STEP), else ``next_states``."""
    if not isinstance(infos, Mapping) or "final_obs" not in infos:
        return next_states
    final = np.asarray(infos["final_obs"])
    if final.dtype != object and final.size == next_states.size:  # every sub-env's landing (FrozenLakeShift)
        return final.astype(np.int64, copy=False).reshape(-1)
    ended = np.asarray(infos.get("_final_obs", np.ones(final.shape, dtype=bool)), dtype=bool).reshape(-1)
    landed = next_states.copy()
    landed[ended] = final.reshape(-1)[ended].astype(np.int64)
    return landed


class _TrialStateModule:
    """Adapter that lets skrl's checkpointing save and load the agent's per-env state."""

    def __init__(self, agent: SHIELDED_Q_LEARNING) -> None:
        self.agent = agent

    def state_dict(self) -> dict[str, Any]:
        agent = self.agent
        if agent.num_envs == 0:
            return {}
        state: dict[str, Any] = {
            "steps": agent.steps.clone(),
            "retrain_pending": agent.retrain_pending.clone(),
            "after_reset": torch.from_numpy(agent._after_reset.copy()),
            **{f"counter.{name}": value.clone() for name, value in agent.counters.items()},
            **{f"adaptation.{name}": value for name, value in agent.adaptation.state_dict().items()},
        }
        if agent.shielded:
            state["model"] = agent.model.params.clone()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not state:
            return
        agent = self.agent
        num_envs = int(state["steps"].numel())
        if agent.num_envs != num_envs:
            agent.prepare(num_envs, pretrain=False)
        agent.steps.copy_(state["steps"])
        agent.retrain_pending = state["retrain_pending"].clone()
        agent._after_reset = state["after_reset"].numpy().copy()
        for name in COUNTERS:
            agent.counters[name].copy_(state[f"counter.{name}"])
        agent.adaptation.load_state_dict({name: state[f"adaptation.{name}"] for name in Adaptation.STATE_NAMES})
        if agent.shielded:
            agent.model.params = state["model"].clone()
            agent._refresh_predictions()
