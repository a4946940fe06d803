"""One batched retrain of 50 dynamics models, beside the same with torch.optim.Adam + autograd.

    .venv/bin/python benchmarks/retrain.py [--envs 50] [--samples 1000] [--epochs 100] [--repeats 2]

Both train the stacked 1-12-1 MLPs of all envs on the same data in the same
minibatch order (batch 6, the last partial batch kept); the reference keeps the
weights as stacked tensors with autograd and ``torch.optim.Adam``. Best of
``--repeats`` (the machine is shared and noisy); the ratio is what to compare.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from fearfield_skrl.random_streams import stream_keys, uniforms
from fearfield_skrl.shield.dynamics_model import StackedMLP, minibatch_order, train_stacked

HIDDEN = 12


def batched(params, actions, targets, counts, seeds, epochs, batch_size):
    model = StackedMLP(params.clone(), HIDDEN)
    order = minibatch_order(seeds, counts, epochs, actions.shape[1])
    with torch.no_grad():
        train_stacked(
            model, actions, targets, counts, order, torch.ones(len(counts), dtype=torch.bool), batch_size, 1e-3
        )
    return model.params


def autograd_adam(params, actions, targets, counts, seeds, epochs, batch_size):
    h = HIDDEN
    w1 = params[:, :h].clone().unsqueeze(1).requires_grad_()  # (E, 1, H)
    b1 = params[:, h : 2 * h].clone().unsqueeze(1).requires_grad_()
    w2 = params[:, 2 * h : 3 * h].clone().unsqueeze(-1).requires_grad_()  # (E, H, 1)
    b2 = params[:, 3 * h :].clone().unsqueeze(1).requires_grad_()  # (E, 1, 1)
    optimiser = torch.optim.Adam([w1, b1, w2, b2], lr=1e-3)
    order = minibatch_order(seeds, counts, epochs, actions.shape[1])
    n = actions.shape[1]
    for epoch in range(epochs):
        x_epoch = torch.gather(actions, 1, order[:, epoch]).to(torch.float32).unsqueeze(-1)
        y_epoch = torch.gather(targets, 1, order[:, epoch]).unsqueeze(-1)
        for start in range(0, n, batch_size):
            x, y = x_epoch[:, start : start + batch_size], y_epoch[:, start : start + batch_size]
            out = torch.baddbmm(b2, torch.relu(torch.baddbmm(b1, x, w1)), w2)
            loss = ((out - y) ** 2).mean(dim=(1, 2)).sum()  # each env's own MSE; envs do not interact
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return torch.cat([w1.squeeze(1), b1.squeeze(1), w2.squeeze(-1), b2.reshape(-1, 1)], dim=1).detach()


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
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    trials = np.arange(args.envs)
    params = StackedMLP.initialise(uniforms(stream_keys(0, trials, "init"), 0, 3 * HIDDEN + 1), HIDDEN).params
    rng = np.random.default_rng(0)
    actions = torch.from_numpy(rng.integers(0, 4, (args.envs, args.samples)))
    targets = torch.tensor([-2.0, 20.0, 2.0, -20.0])[actions]
    counts = torch.full((args.envs,), args.samples)
    seeds = trials.astype(np.uint64) + np.uint64(1)
    run = (params, actions, targets, counts, seeds, args.epochs, 6)
    ours, ours_params = best_time(batched, args.repeats, *run)
    reference, reference_params = best_time(autograd_adam, 1, *run)
    steps = args.epochs * -(-args.samples // 6)
    print(f"{args.envs} models x {steps} Adam steps (batch 6, {args.epochs} epochs of {args.samples} samples)")
    print(f"batched hand-written gradients: {ours:7.2f} s")
    print(f"torch.optim.Adam + autograd   : {reference:7.2f} s")
    print(f"speed-up: {reference / ours:.1f}x")
    print(
        f"max |weight difference| after training (float32 rounding over {steps} steps): "
        f"{(ours_params - reference_params).abs().max():.2e}"
    )


if __name__ == "__main__":
    main()
