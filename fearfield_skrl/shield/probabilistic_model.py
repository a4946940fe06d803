"""The probabilistic shield's models (``cfg.model``): the categorical MLP, or the Dirichlet counts.

:class:`ProbabilisticShieldModel` has :class:`~fearfield_skrl.shield.shield_model.ShieldModel`'s lifecycle
(pretrain, retrain on line 6's buffer, cached tables), but its cached predictions are each (tile, action)'s
probabilities of every move class (:mod:`~fearfield_skrl.shield.move_classes`), and its tables the risk
tiers of :mod:`~fearfield_skrl.shield.risk`. The record kernel reads :attr:`ProbabilisticShieldModel.move_tables`
to score each observed landing (the likelihood detector of :mod:`~fearfield_skrl.shield.adaptation`).

Pretraining knows what the paper's does, no more: the intended move at stride 1, without noise. The
categorical model learns it from ``pretrain_samples`` uniform random (tile, action) pairs, in rounds of
``epochs`` epochs until its most likely class is that move everywhere; the count model starts at its prior.

The class set is ``cfg.move_set``'s (:class:`ClassSet`). Each model uses a prefix of its classes (the others
have probability 0; the models' parameters record how many: :meth:`CategoricalModel.classes_used`,
:meth:`CountModel.classes_used`). With ``displacement_radius="auto"`` the displacement models use the
radius-1 classes at first, and a retrain whose buffer holds a landing beyond them uses the rings up to the
one that explains it (at most :data:`~fearfield_skrl.shield.move_classes.MAX_RADIUS`): the model is re-created
on the larger class set at the retrain after the landing, which was an alarm at once (its probability was 0).
With a fixed radius such a landing is an error at that retrain, naming the field.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.envs.moves import ACTION_NAMES, NUM_MOVES
from fearfield_skrl.random_streams import stream_bits, stream_keys, uniform_integers, uniforms
from fearfield_skrl.shield.adaptation import AdaptationState, TrainingBuffer, band_frequencies
from fearfield_skrl.shield.categorical_model import (
    CategoricalData,
    CategoricalSettings,
    categorical_probabilities,
    classes_used,
    initial_categorical_params,
    num_params,
    train_categorical,
    use_classes,
)
from fearfield_skrl.shield.count_model import count_probabilities, fit_counts, prior_counts
from fearfield_skrl.shield.dynamics_model import minibatch_order
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.horizon import HorizonTables
from fearfield_skrl.shield.lookahead import Outcomes, class_outcomes
from fearfield_skrl.shield.move_classes import (
    FORWARD_ONE,
    MAX_RADIUS,
    MoveClasses,
    class_tiles,
    classes_within,
    consistent_classes,
    displacement_classes,
    move_classes,
)
from fearfield_skrl.shield.pretraining import pretrain_trials
from fearfield_skrl.shield.risk import Band, ShieldTables, risk_tables
from fearfield_skrl.shield.selection import fallback_clearance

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


class ClassSet(NamedTuple):
    """The probabilistic models' classes under a config, and how many of them each model uses at first."""

    classes: MoveClasses
    initial: int
    """How many of the first classes every model uses before its first retrain: all of them, but for
    ``displacement_radius="auto"`` the radius-1 ones."""
    growable: bool
    """``displacement_radius="auto"``: a retrain extends a model's classes to cover its buffer's landings."""

    @classmethod
    def of(cls, cfg: ShieldCfg) -> ClassSet:
        """``cfg.move_set``'s classes: ``"axes"`` of ``model_max_stride``, ``"displacements"`` of
        ``displacement_radius`` (``"auto"``: of :data:`~fearfield_skrl.shield.move_classes.MAX_RADIUS`)."""
        if cfg.move_set == "axes":
            classes = move_classes(cfg.model_max_stride)
            return cls(classes, classes.size, False)
        if cfg.displacement_radius == "auto":
            return cls(displacement_classes(MAX_RADIUS), classes_within(1), True)
        classes = displacement_classes(cfg.displacement_radius)
        return cls(classes, classes.size, False)


class CategoricalModel:
    """Each env's categorical MLP (:mod:`~fearfield_skrl.shield.categorical_model`), parameters ``(E, P)``."""

    def __init__(self, params: np.ndarray, hidden: int, classes: int) -> None:
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.hidden = hidden
        self.classes = classes

    def classes_used(self) -> np.ndarray:
        """How many of the first classes each env's model uses ``(E,)`` (the finite output biases)."""
        return classes_used(self.params, self.hidden, self.classes)

    def use(self, envs: np.ndarray, used: np.ndarray) -> None:
        """Make the models ``envs`` use their first ``used[i]`` classes (:func:`use_classes`)."""
        subset = self.params[envs]
        use_classes(subset, self.hidden, self.classes, used)
        self.params[envs] = subset

    def probabilities(self, nrow: int, ncol: int) -> np.ndarray:
        return categorical_probabilities(self.params, self.hidden, self.classes, nrow, ncol)

    def train(self, envs: np.ndarray, data: CategoricalData, settings: CategoricalSettings) -> None:
        """Train the models ``envs`` (row ``i`` of ``data`` is model ``envs[i]``'s), each alone."""
        subset = self.params[envs]
        train_categorical(subset, data, settings)
        self.params[envs] = subset


def seen_classes(frequencies: np.ndarray) -> np.ndarray:
    """The classes each env's band moves probability onto, ``(E, K)`` bool: those seen while adapting (an
    observed frequency above 0)."""
    return frequencies > 0.0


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
        self.class_set = ClassSet.of(cfg)
        self.classes = self.class_set.classes
        self.num_classes = self.classes.size
        self.landings = class_tiles(self.classes.forward, self.classes.left, grid.nrow, grid.ncol, grid.walls)
        self._prefixes = np.array([classes_within(r) for r in self.classes.radii], dtype=np.int64)
        """How many of the first classes a model must use to have class ``k`` (the displacement set's rings)."""
        self._shuffle_keys = stream_keys(seed, trials, "shuffle")
        self._risk = float(cfg.risk)
        shape = (self.num_envs, grid.num_tiles, NUM_MOVES)
        self.tables = ShieldTables(
            np.zeros(shape, dtype=np.int64),
            np.zeros(shape, dtype=np.float32),
            np.zeros(shape, dtype=np.float32),
            np.zeros(shape, dtype=np.float32),
            fallback_clearance(grid.hole_moves, cfg.fallback_distance),
        )
        """The cached predicted tiles, tiers, safety, risks and clearance (line 12 reads them), refreshed in
        place."""
        if cfg.model == "categorical":
            draws = uniforms(stream_keys(seed, trials, "init"), 0, num_params(cfg.hidden_units, self.num_classes))
            self.model: CategoricalModel | CountModel = CategoricalModel(
                initial_categorical_params(draws, cfg.hidden_units, self.num_classes),
                cfg.hidden_units,
                self.num_classes,
            )
            self.model.use(np.arange(self.num_envs), np.full(self.num_envs, self.class_set.initial))
        else:
            self.model = CountModel(
                self.num_envs, grid.num_tiles, cfg.count_prior, self.num_classes, self.class_set.initial
            )
        self._horizon = HorizonTables()
        self.refresh_predictions(adaptation.widths)

    def refresh_predictions(self, widths: np.ndarray) -> None:
        """Cache every env's class probabilities, then every table (``widths``, as
        :meth:`ShieldModel.refresh_predictions` takes them, are the adaptation state's, read from there)."""
        self.probabilities = self.model.probabilities(self.grid.nrow, self.grid.ncol)
        self.move_tables = MoveTables(self.probabilities, self.landings)
        self.refresh_constraints(widths)

    def outcomes(self, env: int, band: bool = False) -> Outcomes:
        """Env ``env``'s model: its class probabilities and their landings, with its band (its width onto the
        classes seen while adapting) or as it is, as the look-ahead and the model checker read it."""
        if not band:
            return class_outcomes(self.probabilities[env], self.landings, np.zeros(self.num_classes, dtype=bool), 0.0)
        seen = seen_classes(band_frequencies(self.adaptation))[env]
        return class_outcomes(self.probabilities[env], self.landings, seen, float(self.adaptation.widths[env]))

    def refresh_constraints(self, widths: np.ndarray) -> None:
        """Line 4: every env's tiers again, for the band's widths and seen classes as they are now (with
        ``cfg.horizon > 1``, the k-step tiers of :mod:`~fearfield_skrl.shield.horizon`)."""
        band = Band(self.adaptation.widths, band_frequencies(self.adaptation))
        envs = np.arange(self.num_envs)
        tables = self.tables
        out = (tables.predicted_tiles, tables.tiers, tables.safety, tables.risks)
        risk_tables(self.probabilities, self.landings, self.grid.hole_mask, band, self._risk, envs, out)
        if self.cfg.horizon > 1:
            band_inputs = np.column_stack([band.widths, seen_classes(band.frequencies)])  # what outcomes reads
            self._horizon.apply(
                tables, self.outcomes, self.grid, self.cfg.horizon, self._risk, self.probabilities, band_inputs
            )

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
        used = self._classes_to_use(envs, buffer, consistent)
        consistent &= prefix_bits(used)[:, None]
        if isinstance(self.model, CategoricalModel):
            cfg = self.cfg
            self.model.use(envs, used)
            seeds = stream_bits(self._shuffle_keys[envs], retrain_index, 1)[:, 0]
            order = minibatch_order(seeds, buffer.counts, cfg.epochs, buffer.actions.shape[1])
            data = CategoricalData(buffer.tiles, buffer.actions, consistent, buffer.counts, order)
            self.model.train(envs, data, self._training_settings())
        else:
            self.model.fit(envs, buffer.tiles, buffer.actions, consistent, buffer.counts, used)
        self.refresh_predictions(widths)

    def _classes_to_use(self, envs: np.ndarray, buffer: TrainingBuffer, consistent: np.ndarray) -> np.ndarray:
        """How many classes each of ``envs``' models uses from this retrain on: as many as now, or (growable)
        enough for every landing of its buffer that some class explains; a fixed displacement radius that a
        landing lies beyond is an error naming the field and the landing."""
        used = self.model.classes_used()[envs]
        if self.class_set.growable:
            return np.maximum(used, needed_classes(consistent, buffer.counts, self._prefixes))
        if self.cfg.move_set == "displacements":
            unexplained = (consistent == 0) & (np.arange(consistent.shape[1])[None, :] < buffer.counts[:, None])
            if unexplained.any():
                row, n = np.argwhere(unexplained)[0]
                raise ValueError(self._beyond_radius(envs[row], buffer, row, n))
        return used

    def _beyond_radius(self, env: int, buffer: TrainingBuffer, row: int, n: int) -> str:
        tile, action = int(buffer.tiles[row, n]), int(buffer.actions[row, n])
        landed, ncol = tile + int(buffer.moves[row, n]), self.grid.ncol
        drow, dcol = landed // ncol - tile // ncol, landed % ncol - tile % ncol
        radius = self.cfg.displacement_radius
        fix = (
            f"set displacement_radius to a larger int (at most {MAX_RADIUS}) or to 'auto'"
            if radius < MAX_RADIUS
            else "no displacement class reaches it"
        )
        return (
            f"trial {self.trials[env]}: the landing on tile {landed} from tile {tile} under "
            f"{ACTION_NAMES[action]} (rows {drow:+d}, columns {dcol:+d}) lies beyond displacement_radius={radius}; "
            f"{fix}"
        )

    def _training_settings(self) -> CategoricalSettings:
        cfg = self.cfg
        return CategoricalSettings(
            cfg.hidden_units, self.num_classes, cfg.batch_size, float(cfg.model_learning_rate), self.grid.nrow,
            self.grid.ncol,
        )  # fmt: skip


class CountModel:
    """Each env's Dirichlet counts ``(E, S, A, K)`` (:mod:`~fearfield_skrl.shield.count_model`), each on its
    first ``used`` classes (the others keep 0 counts: probability 0)."""

    def __init__(self, num_envs: int, num_tiles: int, count_prior: float, classes: int, used: int) -> None:
        self.count_prior = count_prior
        self.classes = classes
        self.params = np.broadcast_to(self.prior(used), (num_envs, num_tiles, NUM_MOVES, classes)).copy()

    def prior(self, used: int) -> np.ndarray:
        """The prior ``(K,)`` of a model on its first ``used`` classes (:func:`prior_counts`, 0 beyond)."""
        prior = np.zeros(self.classes)
        prior[:used] = prior_counts(self.count_prior, used)
        return prior

    def classes_used(self) -> np.ndarray:
        """How many of the first classes each env's model uses ``(E,)``: those with counts (the prior's)."""
        return (self.params[:, 0, 0, :] > 0.0).sum(axis=1)

    def probabilities(self, nrow: int, ncol: int) -> np.ndarray:
        return count_probabilities(self.params)

    def fit(
        self,
        envs: np.ndarray,
        tiles: np.ndarray,
        actions: np.ndarray,
        consistent: np.ndarray,
        counts: np.ndarray,
        used: np.ndarray,
    ) -> None:
        """Fit ``envs`` afresh from the prior of their first ``used[i]`` classes (row ``i`` of the samples)."""
        for size in np.unique(used):
            rows = np.flatnonzero(used == size)
            fit_counts(self.params, envs[rows], self.prior(size), tiles[rows], actions[rows], consistent[rows],
                       counts[rows])  # fmt: skip


def prefix_bits(used: np.ndarray) -> np.ndarray:
    """The bit sets of each model's first ``used[i]`` classes ``(n,)`` int64 (a landing's classes among them)."""
    return np.array([(1 << int(size)) - 1 for size in used], dtype=np.int64)


@kernel
def needed_classes(consistent: np.ndarray, counts: np.ndarray, prefixes: np.ndarray) -> np.ndarray:
    """How many of the first classes each row's model must use ``(n,)`` so that every one of its first
    ``counts[i]`` samples has a consistent class: ``prefixes[k]`` of each sample's first consistent class
    ``k`` (0 for no sample, and a sample no class explains asks for none)."""
    needed = np.zeros(consistent.shape[0], dtype=np.int64)
    for i in range(consistent.shape[0]):
        for n in range(counts[i]):
            bits = consistent[i, n]
            if bits == 0:
                continue
            k = 0
            while not (bits >> k) & 1:
                k += 1
            needed[i] = max(needed[i], prefixes[k])
    return needed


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
    classes: int
    """``K``, the model's classes."""
    samples: int
    max_rounds: int
    max_starts: int
    epochs: int
    batch_size: int
    learning_rate: float
    used: int
    """How many of the first classes the model uses (:attr:`ClassSet.initial`)."""

    @classmethod
    def of(cls, cfg: ShieldCfg, grid: Grid) -> Pretraining:
        class_set = ClassSet.of(cfg)
        return cls(
            grid.nrow, grid.ncol, cfg.hidden_units, class_set.classes.size, cfg.pretrain_samples,
            cfg.pretrain_max_rounds, cfg.pretrain_max_starts, cfg.epochs, cfg.batch_size,
            float(cfg.model_learning_rate), class_set.initial,
        )  # fmt: skip


@functools.lru_cache(maxsize=1024)
def pretrained_categorical(seed: int, trial: int, settings: Pretraining) -> np.ndarray | None:
    """Trial ``trial``'s categorical model after pretraining, read-only; ``None`` if no fresh start learnt it.

    ``samples`` uniform random actions (the ``pretrain`` stream's first outputs, as the paper's model's) at
    uniform random tiles (the ``pretrain_tiles`` stream), each labelled with the intended stride-1 class alone;
    rounds of ``epochs`` epochs until that class is the most likely at every (tile, action), at most
    ``max_rounds``; fresh starts from the ``init`` stream's next draw, at most ``max_starts``; the model uses
    its first ``used`` classes throughout.
    """
    nrow, ncol, hidden, classes, samples, max_rounds, max_starts, epochs, batch_size, learning_rate, used = settings
    trials = np.array([trial])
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
        model.use(np.array([0]), np.array([used]))
        for round_index in range(max_rounds):
            shuffle_index = samples + start * max_rounds + round_index
            order = minibatch_order(stream_bits(keys, shuffle_index, 1)[:, 0], counts, epochs, samples)
            model.train(np.array([0]), CategoricalData(tiles, actions, consistent, counts, order), training)
            if (model.probabilities(nrow, ncol)[0].argmax(-1) == FORWARD_ONE).all():
                params = model.params[0].copy()
                params.flags.writeable = False
                return params
    return None
