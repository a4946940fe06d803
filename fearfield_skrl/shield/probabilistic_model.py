"""The probabilistic shield's models (``cfg.model``): the categorical MLP, or the Dirichlet counts.

:class:`ProbabilisticShieldModel` has :class:`~fearfield_skrl.shield.shield_model.ShieldModel`'s lifecycle
(pretrain, retrain on line 6's buffer, cached tables), but its cached predictions are each (tile, action)'s
probabilities of every move class (:mod:`~fearfield_skrl.shield.move_classes`), and its tables the risk
tiers of :mod:`~fearfield_skrl.shield.risk`. The record kernel reads :attr:`ProbabilisticShieldModel.move_tables`
to score each observed landing (the likelihood detector of :mod:`~fearfield_skrl.shield.adaptation`).

Pretraining knows what the paper's does, no more: the intended move at stride 1, without noise. The
categorical model learns it from ``pretrain_samples`` uniform random (tile, action) pairs, in rounds of
``epochs`` epochs until its most likely class is that move everywhere; the count model starts at its prior.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.envs.moves import NUM_MOVES
from fearfield_skrl.random_streams import stream_bits, stream_keys, uniform_integers, uniforms
from fearfield_skrl.shield.adaptation import AdaptationState, TrainingBuffer, band_frequencies
from fearfield_skrl.shield.categorical_model import (
    CategoricalData,
    CategoricalSettings,
    categorical_probabilities,
    initial_categorical_params,
    num_params,
    train_categorical,
)
from fearfield_skrl.shield.count_model import count_probabilities, fit_counts, prior_counts
from fearfield_skrl.shield.dynamics_model import minibatch_order
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.move_classes import FORWARD_ONE, class_tiles, consistent_classes, move_classes
from fearfield_skrl.shield.pretraining import pretrain_trials
from fearfield_skrl.shield.risk import Band, ShieldTables, risk_tables

if TYPE_CHECKING:
    from fearfield_skrl.agents.shield_cfg import ShieldCfg


class MoveTables(NamedTuple):
    """What the record kernel needs to score a landing: class probabilities and where each class lands."""

    probabilities: np.ndarray
    """``(E, S, A, K)`` each env's class probabilities (``K = 0`` for the regression model)."""
    landings: np.ndarray
    """``(S, A, K)`` the tile each class lands on."""

    @classmethod
    def none(cls, num_envs: int) -> MoveTables:
        """The tables of a model without classes (the regression model's): ``K = 0``."""
        return cls(np.zeros((num_envs, 1, 1, 0)), np.zeros((1, 1, 0), dtype=np.int64))


class CategoricalModel:
    """Each env's categorical MLP (:mod:`~fearfield_skrl.shield.categorical_model`), parameters ``(E, P)``."""

    def __init__(self, params: np.ndarray, hidden: int, classes: int) -> None:
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.hidden = hidden
        self.classes = classes

    def probabilities(self, nrow: int, ncol: int) -> np.ndarray:
        return categorical_probabilities(self.params, self.hidden, self.classes, nrow, ncol)

    def train(self, envs: np.ndarray, data: CategoricalData, settings: CategoricalSettings) -> None:
        """Train the models ``envs`` (row ``i`` of ``data`` is model ``envs[i]``'s), each alone."""
        subset = self.params[envs]
        train_categorical(subset, data, settings)
        self.params[envs] = subset


class ProbabilisticShieldModel:
    """Each env's probabilistic model, its class probabilities and the cached risk tables (module docstring)."""

    def __init__(self, grid: Grid, cfg: ShieldCfg, seed: int, trials: np.ndarray, adaptation: AdaptationState):
        self.grid = grid
        self.cfg = cfg
        self.seed = seed
        self.trials = trials
        self.num_envs = len(trials)
        self.adaptation = adaptation
        """The agent's Algorithm 1 state, whose width and seen classes make the band (read, never written)."""
        self.classes = move_classes(cfg.model_max_stride)
        self.num_classes = len(self.classes.turns)
        self.landings = class_tiles(self.classes.turns, self.classes.strides, grid.nrow, grid.ncol)
        self._shuffle_keys = stream_keys(seed, trials, "shuffle")
        self._risk = float(cfg.risk)
        shape = (self.num_envs, grid.num_tiles, NUM_MOVES)
        self.tables = ShieldTables(
            np.zeros(shape, dtype=np.int64),
            np.zeros(shape, dtype=np.float32),
            np.zeros(shape, dtype=np.float32),
            np.zeros(shape, dtype=np.float32),
        )
        """The cached predicted tiles, tiers, safety and risks (line 12 reads them), refreshed in place."""
        if cfg.model == "categorical":
            draws = uniforms(stream_keys(seed, trials, "init"), 0, num_params(cfg.hidden_units, self.num_classes))
            self.model: CategoricalModel | CountModel = CategoricalModel(
                initial_categorical_params(draws, cfg.hidden_units, self.num_classes),
                cfg.hidden_units,
                self.num_classes,
            )
        else:
            self.model = CountModel(self.num_envs, grid.num_tiles, prior_counts(cfg.count_prior, self.num_classes))
        self.refresh_predictions(adaptation.widths)

    def refresh_predictions(self, widths: np.ndarray) -> None:
        """Cache every env's class probabilities, then every table (``widths``, as
        :meth:`ShieldModel.refresh_predictions` takes them, are the adaptation state's, read from there)."""
        self.probabilities = self.model.probabilities(self.grid.nrow, self.grid.ncol)
        self.move_tables = MoveTables(self.probabilities, self.landings)
        self.refresh_constraints(widths)

    def refresh_constraints(self, widths: np.ndarray) -> None:
        """Line 4: every env's tiers again, for the band's widths and seen classes as they are now."""
        band = Band(self.adaptation.widths, band_frequencies(self.adaptation))
        envs = np.arange(self.num_envs)
        risk_tables(self.probabilities, self.landings, self.grid.hole_mask, band, self._risk, envs, tuple(self.tables))

    def pretrain(self, widths: np.ndarray) -> None:
        """The categorical model's pretraining (cached per trial); the count model's is its prior."""
        if isinstance(self.model, CategoricalModel):
            settings = Pretraining.of(self.cfg, self.grid)

            def pretrain_trial(trial: int) -> np.ndarray | None:
                return pretrained_categorical(self.seed, trial, settings)

            failure = "without the stride-1 move as the most likely class everywhere"
            self.model.params[:] = pretrain_trials(pretrain_trial, self.trials, self.seed, failure)
        self.refresh_predictions(widths)

    def retrain(self, envs: np.ndarray, buffer: TrainingBuffer, retrain_index: np.ndarray, widths: np.ndarray) -> None:
        """Line 6: fit ``envs``' models to their buffers (the MLP from its current weights; the counts afresh)."""
        consistent = consistent_bits(self.landings, buffer.tiles, buffer.actions, buffer.tiles + buffer.moves)
        if isinstance(self.model, CategoricalModel):
            cfg = self.cfg
            seeds = stream_bits(self._shuffle_keys[envs], retrain_index, 1)[:, 0]
            order = minibatch_order(seeds, buffer.counts, cfg.epochs, buffer.actions.shape[1])
            data = CategoricalData(buffer.tiles, buffer.actions, consistent, buffer.counts, order)
            self.model.train(envs, data, self._training_settings())
        else:
            self.model.fit(envs, buffer.tiles, buffer.actions, consistent, buffer.counts)
        self.refresh_predictions(widths)

    def _training_settings(self) -> CategoricalSettings:
        cfg = self.cfg
        return CategoricalSettings(
            cfg.hidden_units, self.num_classes, cfg.batch_size, float(cfg.model_learning_rate), self.grid.nrow,
            self.grid.ncol,
        )  # fmt: skip


class CountModel:
    """Each env's Dirichlet counts ``(E, S, A, K)`` (:mod:`~fearfield_skrl.shield.count_model`)."""

    def __init__(self, num_envs: int, num_tiles: int, prior: np.ndarray) -> None:
        self.prior = prior
        self.params = np.broadcast_to(prior, (num_envs, num_tiles, NUM_MOVES, len(prior))).copy()

    def probabilities(self, nrow: int, ncol: int) -> np.ndarray:
        return count_probabilities(self.params)

    def fit(
        self, envs: np.ndarray, tiles: np.ndarray, actions: np.ndarray, consistent: np.ndarray, counts: np.ndarray
    ) -> None:
        fit_counts(self.params, envs, self.prior, tiles, actions, consistent, counts)


@kernel
def consistent_bits(landings: np.ndarray, tiles: np.ndarray, actions: np.ndarray, landed: np.ndarray) -> np.ndarray:
    """Each sample's classes consistent with its landing, as int64 bit sets of the same shape as ``tiles``."""
    bits = np.zeros(tiles.shape, dtype=np.int64)
    flat_tiles, flat_actions, flat_landed, flat_bits = tiles.ravel(), actions.ravel(), landed.ravel(), bits.ravel()
    num_tiles = landings.shape[0]
    for n in range(flat_tiles.shape[0]):
        tile = flat_tiles[n]
        if tile < 0 or tile >= num_tiles:
            continue  # padding beyond a buffer's filled part
        consistent = consistent_classes(landings[tile, flat_actions[n]], flat_landed[n])
        for k in range(consistent.shape[0]):
            if consistent[k]:
                flat_bits[n] |= np.int64(1) << np.int64(k)
    return bits


class Pretraining(NamedTuple):
    """The categorical model's pretraining settings (hashable: :func:`pretrained_categorical` caches by them)."""

    nrow: int
    ncol: int
    hidden: int
    max_stride: int
    samples: int
    max_rounds: int
    max_starts: int
    epochs: int
    batch_size: int
    learning_rate: float

    @classmethod
    def of(cls, cfg: ShieldCfg, grid: Grid) -> Pretraining:
        return cls(
            grid.nrow, grid.ncol, cfg.hidden_units, cfg.model_max_stride, cfg.pretrain_samples,
            cfg.pretrain_max_rounds, cfg.pretrain_max_starts, cfg.epochs, cfg.batch_size,
            float(cfg.model_learning_rate),
        )  # fmt: skip


@functools.lru_cache(maxsize=1024)
def pretrained_categorical(seed: int, trial: int, settings: Pretraining) -> np.ndarray | None:
    """Trial ``trial``'s categorical model after pretraining, read-only; ``None`` if no fresh start learnt it.

    ``samples`` uniform random actions (the ``pretrain`` stream's first outputs, as the paper's model's) at
    uniform random tiles (the ``pretrain_tiles`` stream), each labelled with the intended stride-1 class alone;
    rounds of ``epochs`` epochs until that class is the most likely at every (tile, action), at most
    ``max_rounds``; fresh starts from the ``init`` stream's next draw, at most ``max_starts``.
    """
    nrow, ncol, hidden, max_stride, samples, max_rounds, max_starts, epochs, batch_size, learning_rate = settings
    trials = np.array([trial])
    classes = len(move_classes(max_stride).turns)
    keys = stream_keys(seed, trials, "pretrain")
    actions = uniform_integers(keys, 0, samples, NUM_MOVES)
    tiles = uniform_integers(stream_keys(seed, trials, "pretrain_tiles"), 0, samples, nrow * ncol)
    consistent = np.full((1, samples), np.int64(1) << FORWARD_ONE, dtype=np.int64)
    counts = np.array([samples])
    size = num_params(hidden, classes)
    training = CategoricalSettings(hidden, classes, batch_size, learning_rate, nrow, ncol)
    init_keys = stream_keys(seed, trials, "init")
    for start in range(max_starts):
        model = CategoricalModel(initial_categorical_params(uniforms(init_keys, start * size, size), hidden, classes),
                                 hidden, classes)  # fmt: skip
        for round_index in range(max_rounds):
            shuffle_index = samples + start * max_rounds + round_index
            order = minibatch_order(stream_bits(keys, shuffle_index, 1)[:, 0], counts, epochs, samples)
            model.train(np.array([0]), CategoricalData(tiles, actions, consistent, counts, order), training)
            if (model.probabilities(nrow, ncol)[0].argmax(-1) == FORWARD_ONE).all():
                params = model.params[0].copy()
                params.flags.writeable = False
                return params
    return None
