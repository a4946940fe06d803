"""The shield's dynamics model: one 1-H-1 ReLU MLP per env, stacked, in float64.

The model maps an action index (a float) to the robot's relative movement as
a flat-index move (eq. 6). All ``E`` envs' MLPs live in one float64 array
``(E, 3H + 1)`` laid out ``[w1 (H), b1 (H), w2 (H), b2 (1)]`` (``nn.Linear``'s
weight, bias, weight, bias, flattened). Training is the compiled kernel of
:mod:`fearfield_skrl.shield.training_kernel`, one model at a time; predictions
``round(NN(a))`` (half to even, as ``torch.round``) are computed from the same
float64 weights.
"""

from __future__ import annotations

import numpy as np
import torch

from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.training_kernel import TrainingData, TrainingSettings, train_models


class StackedMLP:
    """``E`` independent MLPs ``1 -> hidden -> 1`` with ReLU, as one flat float64 parameter array."""

    def __init__(self, params: np.ndarray, hidden: int, num_actions: int = 4) -> None:
        if params.ndim != 2 or params.shape[1] != 3 * hidden + 1:
            raise ValueError(f"expected parameters of shape (E, {3 * hidden + 1}), got {params.shape}")
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.hidden = hidden
        self.num_actions = num_actions

    @classmethod
    def initialise(cls, draws: np.ndarray, hidden: int, num_actions: int = 4) -> StackedMLP:
        """Weights as ``torch.nn.Linear`` draws them: uniform in ``+-1/sqrt(fan_in)``, from ``draws``.

        ``draws`` holds ``(E, 3H + 1)`` uniforms in ``[0, 1)`` (each env's own stream).
        """
        fan_in = np.concatenate([np.ones(2 * hidden), np.full(hidden + 1, hidden)])
        return cls((2.0 * draws - 1.0) / np.sqrt(fan_in), hidden, num_actions)

    def forward(self, actions: np.ndarray) -> np.ndarray:
        """Outputs ``(E, B)`` for action indices ``(E, B)`` (or ``(1, B)``, broadcast)."""
        h = self.hidden
        x = np.asarray(actions, dtype=np.float64)[..., None]
        params = self.params[:, None, :]
        hidden = np.maximum(params[..., :h] * x + params[..., h : 2 * h], 0.0)
        return (hidden * params[..., 2 * h : 3 * h]).sum(-1) + params[..., 3 * h]

    def predict_moves(self) -> np.ndarray:
        """Each env's predicted flat move for every action, ``round(NN(a))`` (half to even), int64 ``(E, A)``."""
        return np.round(self.forward(np.arange(self.num_actions)[None, :])).astype(np.int64)

    def as_linear_layers(self, env: int) -> torch.nn.Sequential:
        """Env ``env``'s MLP as float64 ``Linear(1, H) -> ReLU -> Linear(H, 1)`` (a copy)."""
        h = self.hidden
        net = torch.nn.Sequential(torch.nn.Linear(1, h), torch.nn.ReLU(), torch.nn.Linear(h, 1)).double()
        p = torch.from_numpy(self.params[env])
        with torch.no_grad():
            net[0].weight.copy_(p[:h].reshape(h, 1))
            net[0].bias.copy_(p[h : 2 * h])
            net[2].weight.copy_(p[2 * h : 3 * h].reshape(1, h))
            net[2].bias.copy_(p[3 * h :])
        return net

    def train(
        self,
        envs: np.ndarray,
        actions: np.ndarray,
        targets: np.ndarray,
        counts: np.ndarray,
        order: np.ndarray,
        batch_size: int,
        learning_rate: float,
    ) -> None:
        """Train the models ``envs`` (in place, each alone, a fresh Adam each) on their samples.

        Row ``i`` of ``actions``, ``targets`` ``(len(envs), N)``, ``counts`` and ``order`` (see
        :func:`minibatch_order`) belongs to model ``envs[i]``; the other models are not touched.
        """
        subset = self.params[envs]
        data = TrainingData(
            np.ascontiguousarray(actions, dtype=np.int64),
            np.ascontiguousarray(targets, dtype=np.float64),
            np.ascontiguousarray(counts, dtype=np.int64),
            order,
        )
        train_models(subset, data, TrainingSettings(self.num_actions, self.hidden, batch_size, float(learning_rate)))
        self.params[envs] = subset


def minibatch_order(seeds: np.ndarray, counts: np.ndarray, epochs: int, width: int) -> np.ndarray:
    """Each env's sample order for every epoch, int64 ``(E, epochs, width)`` (``width`` = samples held).

    Env ``e``'s first ``counts[e]`` positions are a fresh uniform permutation of its samples each epoch,
    from its seed ``seeds[e]`` alone (so batching cannot change it); the rest is padding. The permutations
    are ``torch.randperm``'s from a ``torch.Generator`` seeded with ``seeds[e]`` (epoch after epoch), drawn
    here without torch: that generator is MT19937 seeded with the seed's low 32 bits (``init_genrand``, as
    NumPy's legacy ``RandomState`` seeds it), and ``randperm(n)`` is the Fisher-Yates shuffle that swaps
    position ``i`` with ``i + output mod (n - i)``, one 32-bit output per swap (``tests/shield/
    test_dynamics_model.py`` checks it against ``torch.randperm``).
    """
    order = np.empty((len(seeds), epochs, width), dtype=np.int64)
    generator = np.random.MT19937()
    for env, (seed, count) in enumerate(zip(np.asarray(seeds).tolist(), np.asarray(counts).tolist(), strict=True)):
        generator.state = np.random.RandomState(int(seed) & 0xFFFF_FFFF).get_state(legacy=False)
        outputs = generator.random_raw(epochs * (count - 1)).astype(np.uint32) if count > 1 else _NO_OUTPUTS
        shuffled_epochs(order[env], outputs, count)
    return order


_NO_OUTPUTS = np.zeros(0, dtype=np.uint32)


@kernel
def shuffled_epochs(order: np.ndarray, outputs: np.ndarray, count: int) -> None:
    """Fill each row of ``order`` ``(epochs, width)`` with ``0 .. width - 1``, its first ``count`` entries
    shuffled as ``torch.randperm`` shuffles them: swap ``i`` with ``i + z`` for ``z = output mod (count -
    i)``, ``i = 0 .. count - 2``, taking the 32-bit ``outputs`` in turn, row after row."""
    k = 0
    for epoch in range(order.shape[0]):
        row = order[epoch]
        for i in range(row.shape[0]):
            row[i] = i
        for i in range(count - 1):
            z = np.int64(outputs[k] % np.uint32(count - i))
            k += 1
            row[i], row[i + z] = row[i + z], row[i]
