"""The categorical dynamics model: one MLP per env from (tile features, action) to a softmax over move classes.

Each env's model is ``F -> H -> K`` with ReLU, in float64, its parameters one flat row
``[W1 (H x F), b1 (H), W2 (K x H), b2 (K)]`` (row-major, ``nn.Linear``'s weight then bias). The ``F = 2 + A``
inputs of a (tile, action) are the tile's row and column scaled to ``[-1, 1]`` and the action one-hot; the
``K`` outputs are the logits of the move classes (:mod:`fearfield_skrl.shield.move_classes`).

Training (:func:`train_categorical`) is minibatch Adam on the cross-entropy of the observed *landing*: a
sample's loss is ``-log sum_{k in C} p_k`` over the classes ``C`` consistent with where it landed (near a
border several classes land on one tile, and the data cannot tell them apart), so its gradient on the
logits is ``p - q`` with ``q_k = p_k [k in C] / sum_{j in C} p_j``. The Adam step is the regression model's
(:func:`~fearfield_skrl.shield.training_kernel.adam_step`), one fresh state per training call.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.envs.moves import NUM_MOVES
from fearfield_skrl.shield.training_kernel import adam_step

FEATURES = 2 + NUM_MOVES
"""Inputs per (tile, action): row, column and the action one-hot."""


def num_params(hidden: int, classes: int) -> int:
    """Parameters of one ``F -> hidden -> classes`` model."""
    return hidden * FEATURES + hidden + classes * hidden + classes


def output_biases(params: np.ndarray, hidden: int, classes: int) -> np.ndarray:
    """The output biases ``b2`` of every model of ``params`` ``(E, P)``, a view ``(E, K)``."""
    return params[:, num_params(hidden, classes) - classes :]


def classes_used(params: np.ndarray, hidden: int, classes: int) -> np.ndarray:
    """How many of the first classes each model uses ``(E,)``: those whose output bias is finite.

    A model uses a prefix of its classes; an unused class has the bias ``-inf``: its probability is 0, and the
    kernels skip it (its gradient and Adam's step on it would be 0: training never touches it).
    """
    return np.array([_classes_in_use(row, hidden, classes) for row in params], dtype=np.int64)


@kernel
def _classes_in_use(p: np.ndarray, hidden: int, classes: int) -> int:
    """How many of the first classes the model ``p`` uses: its leading finite output biases."""
    b2 = hidden * FEATURES + hidden + classes * hidden
    used = 0
    while used < classes and np.isfinite(p[b2 + used]):
        used += 1
    return used


def use_classes(params: np.ndarray, hidden: int, classes: int, used: np.ndarray) -> None:
    """Make model ``e`` of ``params`` use its first ``used[e]`` classes, in place: a class it starts to use
    gets the bias 0 (its weights are those it was initialised with), one beyond ``used[e]`` the bias ``-inf``
    (:func:`classes_used`)."""
    biases = output_biases(params, hidden, classes)
    beyond = np.arange(classes)[None, :] >= np.asarray(used)[:, None]
    biases[~beyond & ~np.isfinite(biases)] = 0.0
    biases[beyond] = -np.inf


def initial_categorical_params(draws: np.ndarray, hidden: int, classes: int) -> np.ndarray:
    """Weights as ``torch.nn.Linear`` draws them (uniform in ``+-1/sqrt(fan_in)``) from uniforms ``(E, P)``."""
    features = FEATURES
    fan_in = np.concatenate(
        [np.full(hidden * features + hidden, features), np.full(classes * hidden + classes, hidden)]
    ).astype(np.float64)
    return (2.0 * draws - 1.0) / np.sqrt(fan_in)


class CategoricalSettings(NamedTuple):
    hidden: int
    classes: int
    batch_size: int
    learning_rate: float
    nrow: int
    ncol: int


class CategoricalData(NamedTuple):
    """Each model's samples (row ``e`` is model ``e``'s)."""

    tiles: np.ndarray
    """``(E, N)`` the tile each sample acted from."""
    actions: np.ndarray
    """``(E, N)`` the action."""
    consistent: np.ndarray
    """``(E, N)`` int64 bit sets: bit ``k`` is set where class ``k`` is consistent with the sample's landing."""
    counts: np.ndarray
    """How many of each row's samples are used (the first ``counts[e]``)."""
    order: np.ndarray
    """``(E, epochs, N)``: each epoch's sample order, a permutation of ``0 .. counts[e] - 1``."""


@kernel
def _features(tile: int, action: int, nrow: int, ncol: int, out: np.ndarray) -> None:
    out[:] = 0.0
    out[0] = 2.0 * (tile // ncol) / max(nrow - 1, 1) - 1.0
    out[1] = 2.0 * (tile % ncol) / max(ncol - 1, 1) - 1.0
    out[2 + action] = 1.0


@kernel
def _forward(
    p: np.ndarray,
    x: np.ndarray,
    hidden: int,
    classes: int,
    used: int,
    h: np.ndarray,
    probs: np.ndarray,
    on: np.ndarray,
) -> int:
    """Hidden activations ``h`` and class probabilities ``probs`` of one input ``x`` (in place), the softmax
    over the first ``used`` classes (the others 0). Returns how many hidden units the ReLU passes, listed in
    ``on`` (in place, in order).

    Each class's logit is its bias plus its weights times the passed units in their order: a shut unit would add
    an exact 0, and the classes are summed side by side, unit by unit, so that no class waits on another's sum."""
    features = x.shape[0]
    b1 = hidden * features
    w2 = b1 + hidden
    b2 = w2 + classes * hidden
    active = 0
    for j in range(hidden):
        total = p[b1 + j]
        for i in range(features):
            total += p[j * features + i] * x[i]
        h[j] = total if total > 0.0 else 0.0
        if total > 0.0:
            on[active] = j
            active += 1
    for k in range(used):
        probs[k] = p[b2 + k]
    for a in range(active):
        j = on[a]
        unit = h[j]
        for k in range(used):
            probs[k] += p[w2 + k * hidden + j] * unit
    largest = -np.inf
    for k in range(used):
        largest = max(largest, probs[k])
    norm = 0.0
    for k in range(used):
        probs[k] = math.exp(probs[k] - largest)
        norm += probs[k]
    for k in range(used):
        probs[k] /= norm
    probs[used:] = 0.0
    return active


@kernel
def categorical_probabilities(params: np.ndarray, hidden: int, classes: int, nrow: int, ncol: int) -> np.ndarray:
    """Every env's class probabilities for every (tile, action), float64 ``(E, S, A, K)``."""
    num_envs = params.shape[0]
    out = np.empty((num_envs, nrow * ncol, NUM_MOVES, classes))
    x = np.empty(FEATURES)
    h = np.empty(hidden)
    on = np.empty(hidden, dtype=np.int64)
    for e in range(num_envs):
        used = _classes_in_use(params[e], hidden, classes)
        for tile in range(nrow * ncol):
            for action in range(NUM_MOVES):
                _features(tile, action, nrow, ncol, x)
                _forward(params[e], x, hidden, classes, used, h, out[e, tile, action], on)
    return out


@kernel(nogil=True)
def train_categorical(params: np.ndarray, data: CategoricalData, settings: CategoricalSettings) -> None:
    """Train every model of ``params`` ``(E, P)`` in place, each alone with a fresh Adam state, on the
    cross-entropy of its samples' landings (the module docstring); a model with no samples is left as it is.
    A model trains the classes it uses (:func:`classes_used`) and the layers before them, nothing else.

    Model ``e`` uses its first ``counts[e]`` samples in the order ``data.order[e, epoch]``, in minibatches of
    ``batch_size``, the last partial batch kept.
    """
    tiles, actions, consistent, counts, order = data
    hidden, classes, batch_size, learning_rate, nrow, ncol = settings
    features = FEATURES
    size = params.shape[1]
    b1 = hidden * features
    w2 = b1 + hidden
    b2 = w2 + classes * hidden
    x = np.empty(features)
    h = np.empty(hidden)
    probs = np.empty(classes)
    d_hidden = np.empty(hidden)
    on = np.empty(hidden, dtype=np.int64)
    grad = np.zeros(size)
    for e in range(params.shape[0]):
        n = counts[e]
        if n == 0:
            continue
        p = params[e]
        used = _classes_in_use(p, hidden, classes)
        trained = w2 + used * hidden  # W1, b1 and the used rows of W2; then the used part of b2
        m = np.zeros(size)
        v = np.zeros(size)
        step = 0
        for epoch in range(order.shape[1]):
            for start in range(0, n, batch_size):
                stop = min(start + batch_size, n)
                grad[:] = 0.0
                scale = 1.0 / (stop - start)
                for i in range(start, stop):
                    sample = order[e, epoch, i]
                    _features(tiles[e, sample], actions[e, sample], nrow, ncol, x)
                    active = _forward(p, x, hidden, classes, used, h, probs, on)
                    bits = consistent[e, sample]
                    mass = 0.0
                    for k in range(used):
                        if (bits >> k) & 1:
                            mass += probs[k]
                    d_hidden[:] = 0.0
                    for k in range(used):
                        target = probs[k] / mass if (bits >> k) & 1 else 0.0
                        dz = scale * (probs[k] - target)
                        grad[b2 + k] += dz
                        row = w2 + k * hidden
                        for j in range(hidden):  # every unit, so the loop vectorizes: a shut one adds an exact 0 to
                            grad[row + j] += dz * h[j]  # its weight's gradient, and its d_hidden is never read
                            d_hidden[j] += dz * p[row + j]
                    for a in range(active):
                        j = on[a]
                        grad[b1 + j] += d_hidden[j]
                        for i in range(features):
                            if x[i] != 0.0:
                                grad[j * features + i] += d_hidden[j] * x[i]
                step += 1
                adam_step(p[:trained], grad[:trained], m[:trained], v[:trained], step, learning_rate)
                last = b2 + used
                adam_step(p[b2:last], grad[b2:last], m[b2:last], v[b2:last], step, learning_rate)
