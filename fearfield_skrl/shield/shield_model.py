"""The dynamics models' lifecycle: initialise, pretrain (cached), retrain, and the predictions the shield caches.

One :class:`ShieldModel` serves all ``E`` envs (trials) of an agent: each env
has its own 1-H-1 MLP (:class:`~fearfield_skrl.shield.dynamics_model.StackedMLP`),
initialised and shuffled from its own random streams. After every change of a
model or a width, the landing tile predicted for every (tile, action) and its
tier in T' are cached, so the per-step shield is two array lookups.

Pretraining depends only on the trial's streams, the stride-1 moves and the
training settings, never on the method: Shield and Fear Field trial ``i``
start from the same model, so :func:`pretrained_model` computes it once per
process and serves it from a cache after that.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np
import torch

from fearfield_skrl.envs.moves import NUM_MOVES, flat_moves
from fearfield_skrl.random_streams import stream_bits, stream_keys, uniform_integers, uniforms
from fearfield_skrl.shield.adaptation import AdaptationState, TrainingBuffer
from fearfield_skrl.shield.constraints import fear_field_tiers
from fearfield_skrl.shield.dynamics_model import StackedMLP, minibatch_order
from fearfield_skrl.shield.geometry import WIDTH_DTYPE
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.horizon import HorizonTables
from fearfield_skrl.shield.lookahead import Outcomes, regression_outcomes
from fearfield_skrl.shield.oracle_model import OracleShieldModel
from fearfield_skrl.shield.prediction import predict_states
from fearfield_skrl.shield.pretraining import pretrain_trials
from fearfield_skrl.shield.probabilistic_model import MoveTables, ProbabilisticShieldModel
from fearfield_skrl.shield.risk import ShieldTables
from fearfield_skrl.shield.selection import fallback_clearance

if TYPE_CHECKING:
    from fearfield_skrl.agents.shield_cfg import ShieldCfg


class ShieldModel:
    """Each env's dynamics model, its predicted moves, and the cached predicted tiles and tiers."""

    def __init__(self, grid: Grid, cfg: ShieldCfg, seed: int, trials: np.ndarray) -> None:
        self.grid = grid
        self.cfg = cfg
        self.seed = seed
        self.trials = trials
        self.num_envs = len(trials)
        self.model = StackedMLP(initial_params(seed, trials, cfg.hidden_units), cfg.hidden_units, NUM_MOVES)
        self._shuffle_keys = stream_keys(seed, trials, "shuffle")
        self._all_tiles = torch.arange(grid.num_tiles)
        self.move_tables = MoveTables.none(self.num_envs)
        """No move classes: the record kernel scores no landings (the distance detector compares tiles)."""
        self._clearance = fallback_clearance(grid.hole_moves, cfg.fallback_distance)
        self._horizon = HorizonTables()
        self.refresh_predictions(np.zeros(self.num_envs, dtype=WIDTH_DTYPE))

    def refresh_predictions(self, widths: np.ndarray) -> None:
        """Cache each env's predicted moves ``(E, A)`` and the landing tile of every (tile, action) ``(E, S, A)``."""
        self.predicted_moves = self.model.predict_moves()
        """Each env's ``round(NN(a))`` for every action, a flat-index move (int64, ``(E, A)``)."""
        tiles = self._all_tiles.expand(self.num_envs, -1)
        moves = torch.from_numpy(self.predicted_moves).unsqueeze(1)
        self.predicted_tiles = predict_states(tiles, moves, self.grid.nrow, self.grid.ncol, self.grid.walls).numpy()
        self._risks = self.grid.hole_mask[self.predicted_tiles].astype(np.float32)
        self.refresh_constraints(widths)

    def outcomes(self, env: int, band: bool = False) -> Outcomes:
        """Env ``env``'s model: its predicted tile of every (tile, action), with its band (every tile within the
        width of the last :meth:`refresh_constraints`) or as it is, as the look-ahead and the model checker
        read it."""
        width = float(self._widths[env]) if band else 0.0
        return regression_outcomes(self.predicted_tiles[env], width, self.grid.nrow, self.grid.ncol)

    def refresh_constraints(self, widths: np.ndarray) -> None:
        """Cache T' of every predicted landing tile ``(E, S, A)`` for each env's Fear Field width (with
        ``cfg.horizon > 1``, the k-step tiers of :mod:`~fearfield_skrl.shield.horizon`)."""
        self._widths = np.array(widths, dtype=np.float64)
        hole_mask = torch.from_numpy(self.grid.hole_mask)
        tiers = fear_field_tiers(
            torch.from_numpy(self.predicted_tiles), hole_mask, self.grid.hole_distance, torch.from_numpy(widths)
        )
        self.tiers = tiers.numpy()
        self.tables = ShieldTables(self.predicted_tiles, self.tiers, self.tiers, self._risks, self._clearance)
        """The cached predicted tiles, tiers, safety (the tiers: the best tier present runs), risks and
        clearance (line 12 reads them)."""
        if self.cfg.horizon > 1:
            self.tables = ShieldTables(
                self.predicted_tiles, self.tiers, self.tiers.copy(), self._risks.copy(), self._clearance
            )
            self._horizon.apply(
                self.tables, self.outcomes, self.grid, self.cfg.horizon, float(self.cfg.risk),
                self.predicted_tiles, self._widths[:, None],
            )  # fmt: skip

    def pretrain(self, widths: np.ndarray) -> None:
        """Pretraining (docs/METHOD.md §3) for every env: its cached :func:`pretrained_model`, fresh starts
        included; an error naming the trials and the seed where none became exact."""
        cfg = self.cfg
        settings = (cfg.hidden_units, cfg.pretrain_samples, cfg.pretrain_max_rounds, cfg.pretrain_max_starts)

        def pretrain_trial(trial: int) -> np.ndarray | None:
            training = (cfg.epochs, cfg.batch_size, cfg.model_learning_rate)
            return pretrained_model(self.seed, trial, self.grid.ncol, *settings, *training)

        failure = (
            f"without exact stride-1 predictions after {cfg.pretrain_max_starts} fresh starts of "
            f"{cfg.pretrain_max_rounds} rounds each"
        )
        self.model.params[:] = pretrain_trials(pretrain_trial, self.trials, self.seed, failure)
        self.refresh_predictions(widths)

    def retrain(self, envs: np.ndarray, buffer: TrainingBuffer, retrain_index: np.ndarray, widths: np.ndarray) -> None:
        """Algorithm 1 line 6: retrain ``envs``' models from their current weights on their buffers (the
        actions and moves; the model does not read tiles).

        ``retrain_index`` numbers each env's retrain within its trial (its shuffle seed depends on it alone).
        """
        cfg = self.cfg
        seeds = stream_bits(self._shuffle_keys[envs], retrain_index, 1)[:, 0]
        order = minibatch_order(seeds, buffer.counts, cfg.epochs, buffer.actions.shape[1])
        self.model.train(
            envs, buffer.actions, buffer.moves, buffer.counts, order, cfg.batch_size, cfg.model_learning_rate
        )
        self.refresh_predictions(widths)


def make_shield_model(
    grid: Grid, cfg: ShieldCfg, seed: int, trials: np.ndarray, adaptation: AdaptationState
) -> ShieldModel | ProbabilisticShieldModel | OracleShieldModel:
    """The shield's model of ``cfg.model``: the paper's regression MLP, a probabilistic one (whose band
    reads ``adaptation``), or the oracle (the env's true dynamics, no model)."""
    if cfg.model == "regression":
        return ShieldModel(grid, cfg, seed, trials)
    if cfg.model == "oracle":
        return OracleShieldModel(grid, cfg, len(trials))
    return ProbabilisticShieldModel(grid, cfg, seed, trials, adaptation)


def initial_params(seed: int, trials: np.ndarray, hidden: int, start: int = 0) -> np.ndarray:
    """Each trial's freshly initialised model (``nn.Linear``'s distribution) for its fresh start ``start``:
    outputs ``start * P .. start * P + P - 1`` of its ``init`` stream, ``P = 3 * hidden + 1`` parameters."""
    count = 3 * hidden + 1
    return StackedMLP.initialise(uniforms(stream_keys(seed, trials, "init"), start * count, count), hidden).params


@functools.lru_cache(maxsize=1024)
def pretrained_model(
    seed: int,
    trial: int,
    ncol: int,
    hidden: int,
    samples: int,
    max_rounds: int,
    max_starts: int,
    epochs: int,
    batch_size: int,
    learning_rate: float,
) -> np.ndarray | None:
    """Trial ``trial``'s model after pretraining, read-only; ``None`` if no fresh start became exact.

    ``samples`` uniform random actions at stride 1 (targets ``-1, ncol, 1, -ncol``) from the trial's
    ``pretrain`` stream; rounds of ``epochs`` epochs on the same data, each reshuffled from that stream,
    until all four predictions are exact, at most ``max_rounds``. A model still inexact after them (one
    stuck where no round moves it) starts afresh from the next draw of the trial's ``init`` stream, on the
    same data with new shuffles, at most ``max_starts`` starts in all. Start 0 is the paper's pretraining;
    every draw depends on ``(seed, trial)`` alone, so a restart is deterministic.
    """
    trials = np.array([trial])
    keys = stream_keys(seed, trials, "pretrain")
    actions = uniform_integers(keys, 0, samples, NUM_MOVES)
    expected = flat_moves(ncol)
    targets = expected[actions].astype(np.float64)
    counts = np.array([samples])
    for start in range(max_starts):
        model = StackedMLP(initial_params(seed, trials, hidden, start), hidden, NUM_MOVES)
        for round_index in range(max_rounds):
            shuffle_index = samples + start * max_rounds + round_index
            order = minibatch_order(stream_bits(keys, shuffle_index, 1)[:, 0], counts, epochs, samples)
            model.train(np.array([0]), actions, targets, counts, order, batch_size, learning_rate)
            if np.array_equal(model.predict_moves()[0], expected):
                params = model.params[0].copy()
                params.flags.writeable = False
                return params
    return None
