"""Retraining 1 and 50 dynamics models with the compiled kernel, beside torch.optim.Adam + autograd.

    .venv/bin/python benchmarks/retrain.py [--envs 50] [--samples 1000] [--epochs 100] [--repeats 3]

Both train 1-12-1 MLPs on the same data in the same minibatch order (batch 6,
the last partial batch kept), in float64; the reference keeps the weights of
all models as stacked tensors with autograd and ``torch.optim.Adam``. Over
16,700 steps a few models' weights drift apart at the 1e-4 level: where a
gradient is near zero, Adam divides it by its own tiny running scale, so
rounding differences between the two summation orders become steps of size
~lr. The
kernel's first call (numba compiles it, or loads it from its on-disk cache) is
timed apart. Best of ``--repeats`` (the machine is shared and noisy); the
ratios are what to compare.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from fearfield_skrl.shield.dynamics_model import StackedMLP, minibatch_order
from fearfield_skrl.shield.shield_model import initial_params

HIDDEN = 12


def kernel(params, actions, targets, counts, order, batch_size):
    model = StackedMLP(params.copy(), HIDDEN)
    model.train(np.arange(len(counts)), actions, targets, counts, order, batch_size, 1e-3)
    return model.params


def autograd_adam(params, actions, targets, counts, order, batch_size):
    h = HIDDEN
    weights = torch.from_numpy(params)
    w1 = weights[:, :h].clone().unsqueeze(1).requires_grad_()  # (E, 1, H)
    b1 = weights[:, h : 2 * h].clone().unsqueeze(1).requires_grad_()
    w2 = weights[:, 2 * h : 3 * h].clone().unsqueeze(-1).requires_grad_()  # (E, H, 1)
    b2 = weights[:, 3 * h :].clone().unsqueeze(1).requires_grad_()  # (E, 1, 1)
    optimiser = torch.optim.Adam([w1, b1, w2, b2], lr=1e-3)
    order, n = torch.from_numpy(order), actions.shape[1]
    actions, targets = torch.from_numpy(actions), torch.from_numpy(targets)
    for epoch in range(order.shape[1]):
        x_epoch = torch.gather(actions, 1, order[:, epoch]).double().unsqueeze(-1)
        y_epoch = torch.gather(targets, 1, order[:, epoch]).unsqueeze(-1)
        for start in range(0, n, batch_size):
            x, y = x_epoch[:, start : start + batch_size], y_epoch[:, start : start + batch_size]
            out = torch.baddbmm(b2, torch.relu(torch.baddbmm(b1, x, w1)), w2)
            loss = ((out - y) ** 2).mean(dim=(1, 2)).sum()  # each env's own MSE; envs do not interact
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return torch.cat([w1.squeeze(1), b1.squeeze(1), w2.squeeze(-1), b2.reshape(-1, 1)], dim=1).detach().numpy()


def best_time(function, repeats, *args):
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        result = function(*args)
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=50)
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--epochs", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    trials = np.arange(args.envs)
    params = initial_params(0, trials, HIDDEN)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 4, (args.envs, args.samples))
    targets = np.array([-2.0, 20.0, 2.0, -20.0])[actions]
    counts = np.full(args.envs, args.samples)
    order = minibatch_order(trials.astype(np.uint64) + np.uint64(1), counts, args.epochs, args.samples)
    steps = args.epochs * -(-args.samples // 6)

    start = time.perf_counter()
    kernel(params[:1], actions[:1, :6], targets[:1, :6], counts[:1] * 0 + 6, order[:1, :1, :6] % 6, 6)
    print(f"kernel's first call (compile, or load numba's cache): {time.perf_counter() - start:6.3f} s")
    print(f"models x {steps} Adam steps (batch 6, {args.epochs} epochs of {args.samples} samples), float64")
    results = {}
    for envs in (1, args.envs):
        run = (params[:envs], actions[:envs], targets[:envs], counts[:envs], order[:envs], 6)
        ours, ours_params = best_time(kernel, args.repeats, *run)
        reference, reference_params = best_time(autograd_adam, 1, *run)
        results[envs] = ours
        difference = np.abs(ours_params - reference_params).max(1) / np.abs(reference_params).max(1)
        print(
            f"{envs:3d} model(s): kernel {ours:8.4f} s   torch.optim.Adam + autograd {reference:7.2f} s   "
            f"speed-up {reference / ours:6.1f}x   relative weight difference per model: "
            f"median {np.median(difference):.1e}, max {difference.max():.1e}"
        )


if __name__ == "__main__":
    main()
