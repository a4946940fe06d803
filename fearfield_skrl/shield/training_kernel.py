"""The dynamics model's training as a compiled kernel: minibatch Adam on the MSE, one model at a time, float64.

The model is the 1-H-1 ReLU MLP of :mod:`fearfield_skrl.shield.dynamics_model`,
its parameters one flat row ``[w1 (H), b1 (H), w2 (H), b2 (1)]``. Its input
takes only ``A`` values (the actions), so a minibatch's gradient is a sum over
the ``A`` actions, weighted by how often each occurs in the batch and by the
sum of its targets: ``d(MSE)/d(output_a) = (2 / B) * (count_a * output_a -
target_sum_a)``. One Adam step is then ``A x H`` multiply-adds forward and
back, with no autograd and no per-step call overhead.

Each model is trained alone (a loop over models, each with its own fresh Adam
state and its own sample order), so a model's result never depends on which
other models share the call. The kernel releases the GIL, so models trained
in separate calls can train on separate threads. Everything is float64, as are the parameters the
agent keeps: predictions ``round(NN(a))`` are computed from the same float64
weights the training produced, so nothing is rounded to float32 in between.
Adam follows ``torch.optim.Adam`` (defaults but the learning rate) operation
for operation: ``denom = sqrt(v) / sqrt(1 - beta2^t) + eps``,
``p -= lr / (1 - beta1^t) * m / denom``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel

ADAM_BETA1 = 0.9
ADAM_BETA2 = 0.999
ADAM_EPS = 1e-8


class TrainingData(NamedTuple):
    """Each model's samples (row ``e`` is model ``e``'s)."""

    actions: np.ndarray
    """``(E, N)`` int64 inputs, in ``0 .. num_actions - 1``."""
    targets: np.ndarray
    """``(E, N)`` float64 targets (flat-index moves)."""
    counts: np.ndarray
    """How many of each row's samples are used (the first ``counts[e]``)."""
    order: np.ndarray
    """``(E, epochs, N)``: each epoch's sample order, a permutation of ``0 .. counts[e] - 1``."""


class TrainingSettings(NamedTuple):
    num_actions: int
    hidden: int
    batch_size: int
    learning_rate: float


@kernel(nogil=True)
def train_models(params: np.ndarray, data: TrainingData, settings: TrainingSettings) -> None:
    """Train every model of ``params``, in place, each alone with a fresh Adam state.

    ``params`` is ``(E, 3H + 1)`` float64. Model ``e`` uses its first ``counts[e]`` samples in the order
    ``data.order[e, epoch]``, in minibatches of ``batch_size``, the last partial batch kept. A model with
    no samples is left as it is.
    """
    actions, targets, counts, order = data
    num_actions, hidden, batch_size, learning_rate = settings
    num_models = params.shape[0]
    epochs = order.shape[1]
    num_params = params.shape[1]
    action_count = np.zeros(num_actions)
    target_sum = np.zeros(num_actions)
    hidden_out = np.zeros((num_actions, hidden))
    residual = np.zeros(num_actions)
    grad = np.zeros(num_params)
    for e in range(num_models):
        if counts[e] == 0:
            continue
        p = params[e]
        m = np.zeros(num_params)
        v = np.zeros(num_params)
        step = 0
        n = counts[e]
        for epoch in range(epochs):
            for start in range(0, n, batch_size):
                stop = min(start + batch_size, n)
                action_count[:] = 0.0
                target_sum[:] = 0.0
                for i in range(start, stop):
                    sample = order[e, epoch, i]
                    a = actions[e, sample]
                    action_count[a] += 1.0
                    target_sum[a] += targets[e, sample]
                scale = 2.0 / (stop - start)
                # forward for each action present, and d(loss)/d(output)
                for a in range(num_actions):
                    output = p[3 * hidden]
                    for j in range(hidden):
                        h = p[j] * a + p[hidden + j]
                        h = h if h > 0.0 else 0.0
                        hidden_out[a, j] = h
                        output += p[2 * hidden + j] * h
                    residual[a] = scale * (action_count[a] * output - target_sum[a])
                # backward
                grad[:] = 0.0
                for a in range(num_actions):
                    r = residual[a]
                    grad[3 * hidden] += r
                    for j in range(hidden):
                        h = hidden_out[a, j]
                        grad[2 * hidden + j] += r * h
                        if h > 0.0:
                            d_hidden = r * p[2 * hidden + j]
                            grad[j] += d_hidden * a
                            grad[hidden + j] += d_hidden
                step += 1
                adam_step(p, grad, m, v, step, learning_rate)


@kernel(ieee_division=True)
def adam_step(p: np.ndarray, grad: np.ndarray, m: np.ndarray, v: np.ndarray, step: int, learning_rate: float) -> None:
    """Adam step number ``step`` (from 1) on parameters ``p`` with moments ``m``, ``v``, in place, as
    ``torch.optim.Adam`` computes it (every dynamics model's training calls it). Its divisors are nonzero: the
    bias correction ``sqrt(1 - beta2^step)`` for ``step >= 1`` and ``sqrt(v) / correction + eps >= eps``, so it
    divides as IEEE does and its loop vectorizes."""
    correction1 = 1.0 - ADAM_BETA1**step
    correction2_sqrt = math.sqrt(1.0 - ADAM_BETA2**step)
    step_size = learning_rate / correction1
    for k in range(p.shape[0]):
        g = grad[k]
        m[k] = m[k] + (g - m[k]) * (1.0 - ADAM_BETA1)
        v[k] = v[k] * ADAM_BETA2 + (1.0 - ADAM_BETA2) * g * g
        denom = math.sqrt(v[k]) / correction2_sqrt + ADAM_EPS
        p[k] = p[k] - step_size * m[k] / denom
