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

    Env ``e``'s first ``counts[e]`` positions are a fresh uniform permutation of
    its samples each epoch (``torch.randperm`` from a generator seeded by
    ``seeds[e]`` alone, so batching cannot change it); the rest is padding.
    """
    order = np.tile(np.arange(width, dtype=np.int64), (len(seeds), epochs, 1))
    generator = torch.Generator()
    for env, (seed, count) in enumerate(zip(np.asarray(seeds).tolist(), np.asarray(counts).tolist(), strict=True)):
        generator.manual_seed(int(seed) & 0x7FFF_FFFF_FFFF_FFFF)
        for epoch in range(epochs):
            order[env, epoch, :count] = torch.randperm(count, generator=generator).numpy()
    return order
