"""The stacked MLPs: initialisation, prediction, and batched training against torch's Adam + autograd."""

import numpy as np
import pytest
import torch

from fearfield_skrl.random_streams import stream_keys, uniforms
from fearfield_skrl.shield.dynamics_model import StackedMLP, minibatch_order, train_stacked

HIDDEN = 12


def fresh_models(num_envs):
    return StackedMLP.initialise(uniforms(stream_keys(0, np.arange(num_envs), "init"), 0, 3 * HIDDEN + 1), HIDDEN)


def training_data(num_envs, n=1000):
    rng = np.random.default_rng(0)
    actions = torch.from_numpy(rng.integers(0, 4, (num_envs, n)))
    targets = torch.tensor([-2.0, 20.0, 2.0, -20.0])[actions]
    return actions, targets


def reference_training(params, actions, targets, order, count, epochs, batch_size):
    net = StackedMLP(params.unsqueeze(0).clone(), HIDDEN).as_linear_layers(0)
    optimiser = torch.optim.Adam(net.parameters(), lr=1e-3)
    for epoch in range(epochs):
        index = order[epoch, :count]
        for start in range(0, count, batch_size):
            batch = index[start : start + batch_size]
            loss = torch.nn.functional.mse_loss(net(actions[batch].float().unsqueeze(-1)), targets[batch].unsqueeze(-1))
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return torch.cat([p.detach().reshape(-1) for p in net.parameters()])


def test_initialisation_follows_nn_linear_bounds():
    params = fresh_models(200).params
    assert params[:, : 2 * HIDDEN].abs().max() <= 1.0
    assert params[:, 2 * HIDDEN :].abs().max() <= 1 / np.sqrt(HIDDEN)
    assert params[:, : 2 * HIDDEN].abs().max() > 0.9  # spread over the whole range, not a narrow one


def test_predictions_round_half_to_even():
    params = torch.zeros(1, 3 * HIDDEN + 1)
    params[0, -1] = 2.5  # output 2.5 for every action
    assert StackedMLP(params, HIDDEN).predict_deltas().tolist() == [[2, 2, 2, 2]]


@pytest.mark.parametrize("counts", [[1000, 997, 5, 0]])
def test_batched_training_equals_adam_with_autograd(counts):
    epochs, batch_size = 3, 6  # float32 rounding grows over many Adam steps; 3 epochs keep it below 1e-5
    models = fresh_models(len(counts))
    start = models.params.clone()
    actions, targets = training_data(len(counts))
    counts = torch.tensor(counts)
    order = minibatch_order(np.arange(len(counts)) + 11, counts, epochs, actions.shape[1])
    train_stacked(models, actions, targets, counts, order, torch.ones(len(counts), dtype=torch.bool), batch_size, 1e-3)
    for env, count in enumerate(counts.tolist()):
        expected = reference_training(start[env], actions[env], targets[env], order[env], count, epochs, batch_size)
        got = models.params[env]
        # the layouts differ: ours [w1, b1, w2, b2] is nn.Linear's order (weight, bias, weight, bias) flattened
        torch.testing.assert_close(got, expected, atol=1e-5, rtol=0)
    assert torch.equal(models.params[3], start[3])  # no samples: untouched


def test_training_is_the_same_alone_or_in_a_batch_bit_for_bit():
    actions, targets = training_data(5)
    counts = torch.tensor([1000, 990, 1000, 400, 1000])
    order = minibatch_order(np.arange(5) + 3, counts, 4, 1000)
    batch = fresh_models(5)
    train_stacked(batch, actions, targets, counts, order, torch.ones(5, dtype=torch.bool), 6, 1e-3)
    alone = StackedMLP(fresh_models(5).params[3:4].clone(), HIDDEN)
    train_stacked(alone, actions[3:4], targets[3:4], counts[3:4], order[3:4], torch.ones(1, dtype=torch.bool), 6, 1e-3)
    assert torch.equal(alone.params[0], batch.params[3])


def test_envs_not_in_training_stay_exactly_as_they_are():
    models = fresh_models(3)
    start = models.params.clone()
    actions, targets = training_data(3)
    counts = torch.full((3,), 1000)
    order = minibatch_order(np.arange(3), counts, 1, 1000)
    train_stacked(models, actions, targets, counts, order, torch.tensor([True, False, True]), 6, 1e-3)
    assert torch.equal(models.params[1], start[1]) and not torch.equal(models.params[0], start[0])


def test_shuffles_are_permutations_seeded_per_env():
    counts = torch.tensor([10, 7])
    order = minibatch_order(np.array([5, 6]), counts, 3, 10)
    assert sorted(order[1, 0, :7].tolist()) == list(range(7)) and order[1, 0, 7:].tolist() == [7, 8, 9]
    assert not torch.equal(order[0, 0], order[0, 1])  # reshuffled every epoch
    assert torch.equal(minibatch_order(np.array([6]), counts[1:], 3, 10)[0], order[1])
