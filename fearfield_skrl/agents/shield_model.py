"""The dynamics models' lifecycle: initialise, pretrain, retrain, and the predictions the shield caches.

One :class:`ShieldModel` serves all ``E`` envs (trials) of an agent: each env
has its own 1-H-1 MLP (:class:`~fearfield_skrl.shield.dynamics_model.StackedMLP`),
initialised and shuffled from its own random streams. After every change of a
model or a width, the landing tile predicted for every (tile, action) and its
tier in T' are cached, so the per-step shield is two array lookups.
"""

from __future__ import annotations

import numpy as np
import torch

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.random_streams import stream_bits, stream_keys, uniforms
from fearfield_skrl.shield.constraints import fear_field_tiers
from fearfield_skrl.shield.dynamics_model import StackedMLP, minibatch_order, train_stacked
from fearfield_skrl.shield.grid import NUM_MOVES, Grid
from fearfield_skrl.shield.prediction import predict_states


class ShieldModel:
    """Each env's dynamics model, its predicted moves, and the cached predicted tiles and tiers."""

    def __init__(self, grid: Grid, cfg: ShieldCfg, seed: int, trials: np.ndarray) -> None:
        self.grid = grid
        self.cfg = cfg
        self.trials = trials
        self.num_envs = len(trials)
        hidden = cfg.hidden_units
        init_draws = uniforms(stream_keys(seed, trials, "init"), 0, 3 * hidden + 1)
        self.model = StackedMLP.initialise(init_draws, hidden, NUM_MOVES)
        self._shuffle_keys = stream_keys(seed, trials, "shuffle")
        self._pretrain_keys = stream_keys(seed, trials, "pretrain")
        self._all_tiles = torch.arange(grid.num_tiles)
        self.refresh_predictions(np.zeros(self.num_envs, dtype=np.float32))

    def refresh_predictions(self, widths: np.ndarray) -> None:
        """Cache each env's predicted moves ``(E, A)`` and the landing tile of every (tile, action) ``(E, S, A)``."""
        self.predicted_moves = self.model.predict_deltas()
        """Each env's ``round(NN(a))`` for every action, a flat-index move (torch int64, ``(E, A)``)."""
        tiles = self._all_tiles.expand(self.num_envs, -1)
        landing = predict_states(tiles, self.predicted_moves.unsqueeze(1), self.grid.nrow, self.grid.ncol)
        self.predicted_tiles = landing.numpy()
        self.refresh_constraints(widths)

    def refresh_constraints(self, widths: np.ndarray) -> None:
        """Cache T' of every predicted landing tile ``(E, S, A)`` for each env's Fear Field width."""
        hole_mask = torch.from_numpy(self.grid.hole_mask)
        tiers = fear_field_tiers(
            torch.from_numpy(self.predicted_tiles), hole_mask, self.grid.hole_distance, torch.from_numpy(widths)
        )
        self.tiers = tiers.numpy()

    def pretrain(self, widths: np.ndarray) -> None:
        """SPEC §3: train on stride-1 dynamics until all actions are predicted exactly, at most N rounds."""
        cfg = self.cfg
        samples = cfg.pretrain_samples
        draws = uniforms(self._pretrain_keys, 0, samples)
        actions = torch.from_numpy((draws * NUM_MOVES).astype(np.int64).clip(0, NUM_MOVES - 1))
        targets = torch.from_numpy(self.grid.stride_one_deltas)[actions].to(torch.float32)
        counts = torch.full((self.num_envs,), samples)
        envs = torch.arange(self.num_envs)
        exact = torch.zeros(self.num_envs, dtype=torch.bool)
        expected = torch.from_numpy(self.grid.stride_one_deltas)
        for round_index in range(cfg.pretrain_max_rounds):
            seeds = stream_bits(self._pretrain_keys, samples + round_index, 1)[:, 0]
            self._train(envs, actions, targets, counts, seeds, train=~exact)
            exact = (self.model.predict_deltas() == expected).all(dim=-1)
            if exact.all():
                self.refresh_predictions(widths)
                return
        raise RuntimeError(
            f"pretraining left trials {self.trials[~exact.numpy()].tolist()} without exact stride-1 predictions "
            f"after {cfg.pretrain_max_rounds} rounds; raise pretrain_max_rounds or change the seed"
        )

    def retrain(
        self,
        envs: np.ndarray,
        actions: torch.Tensor,
        moves: torch.Tensor,
        counts: torch.Tensor,
        retrain_index: np.ndarray,
        widths: np.ndarray,
    ) -> None:
        """Algorithm 1 line 7: retrain ``envs``' models from their current weights on their buffers.

        ``retrain_index`` numbers each env's retrain within its trial (its shuffle seed depends on it alone).
        """
        seeds = stream_bits(self._shuffle_keys[envs], retrain_index, 1)[:, 0]
        self._train(torch.from_numpy(envs), actions, moves.to(torch.float32), counts, seeds)
        self.refresh_predictions(widths)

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
        subset = StackedMLP(self.model.params[envs].clone(), cfg.hidden_units, NUM_MOVES)
        order = minibatch_order(seeds, counts, cfg.epochs, actions.shape[1])
        train = torch.ones(envs.numel(), dtype=torch.bool) if train is None else train
        with torch.no_grad():
            train_stacked(subset, actions, targets, counts, order, train, cfg.batch_size, cfg.model_learning_rate)
        self.model.params[envs] = subset.params
