"""The stacked MLPs: initialisation, prediction, and the compiled training kernel against torch's Adam + autograd."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import NUM_MOVES, FrozenLakeShiftVectorEnv
from fearfield_skrl.envs.moves import flat_moves
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.random_streams import stream_bits, stream_keys, uniforms
from fearfield_skrl.shield.adaptation import TrainingBuffer
from fearfield_skrl.shield.dynamics_model import StackedMLP, minibatch_order
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.shield_model import ShieldModel, initial_params, pretrained_model

HIDDEN = 12


def fresh_models(num_envs, seed=0):
    return StackedMLP(initial_params(seed, np.arange(num_envs), HIDDEN), HIDDEN)


def training_data(num_envs, n=1000):
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 4, (num_envs, n))
    targets = np.array([-2.0, 20.0, 2.0, -20.0])[actions]
    return actions, targets


def reference_training(model, env, actions, targets, order, count, batch_size):
    """``torch.optim.Adam`` + autograd on ``nn.Sequential(Linear(1, 12), ReLU(), Linear(12, 1))``, float64."""
    net = model.as_linear_layers(env)
    optimiser = torch.optim.Adam(net.parameters(), lr=1e-3)
    inputs = torch.from_numpy(actions).double().unsqueeze(-1)
    outputs = torch.from_numpy(targets).unsqueeze(-1)
    for epoch in range(order.shape[0]):
        index = torch.from_numpy(order[epoch, :count])
        for start in range(0, count, batch_size):
            batch = index[start : start + batch_size]
            loss = torch.nn.functional.mse_loss(net(inputs[batch]), outputs[batch])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    return torch.cat([p.detach().reshape(-1) for p in net.parameters()]).numpy()


def test_initialisation_follows_nn_linear_bounds():
    params = fresh_models(200).params
    assert params.dtype == np.float64
    assert np.abs(params[:, : 2 * HIDDEN]).max() <= 1.0
    assert np.abs(params[:, 2 * HIDDEN :]).max() <= 1 / np.sqrt(HIDDEN)
    assert np.abs(params[:, : 2 * HIDDEN]).max() > 0.9  # spread over the whole range, not a narrow one


def test_predictions_round_half_to_even():
    params = np.zeros((2, 3 * HIDDEN + 1))
    params[0, -1], params[1, -1] = 2.5, 3.5  # output 2.5 (3.5) for every action
    assert StackedMLP(params, HIDDEN).predict_moves().tolist() == [[2, 2, 2, 2], [4, 4, 4, 4]]


def test_the_kernel_equals_adam_with_autograd_over_the_full_16700_steps():
    # 1000 samples, batch 6 (the last partial batch of 4 kept), 100 epochs: 167 x 100 Adam steps
    model = fresh_models(1, seed=3)
    start = StackedMLP(model.params.copy(), HIDDEN)
    actions, targets = training_data(1)
    order = minibatch_order(np.array([11]), np.array([1000]), 100, 1000)
    model.train(np.array([0]), actions, targets, np.array([1000]), order, 6, 1e-3)
    expected = reference_training(start, 0, actions[0], targets[0], order[0], 1000, 6)
    # the layouts agree: [w1, b1, w2, b2] is nn.Linear's (weight, bias, weight, bias) flattened
    np.testing.assert_allclose(model.params[0], expected, rtol=1e-6, atol=0)
    assert not np.allclose(model.params[0], start.params[0])  # it did train


@pytest.mark.parametrize("count", [997, 5])
def test_the_kernel_equals_adam_with_autograd_on_partial_buffers(count):
    model = fresh_models(1, seed=4)
    start = StackedMLP(model.params.copy(), HIDDEN)
    actions, targets = training_data(1)
    order = minibatch_order(np.array([2]), np.array([count]), 5, 1000)
    model.train(np.array([0]), actions, targets, np.array([count]), order, 6, 1e-3)
    expected = reference_training(start, 0, actions[0], targets[0], order[0], count, 6)
    np.testing.assert_allclose(model.params[0], expected, rtol=1e-6, atol=0)


def test_a_model_trained_alone_equals_the_same_model_trained_among_50_bit_for_bit():
    actions, targets = training_data(50)
    counts = np.random.default_rng(1).integers(1, 1001, 50)
    order = minibatch_order(np.arange(50) + 3, counts, 4, 1000)
    batch = fresh_models(50)
    batch.train(np.arange(50), actions, targets, counts, order, 6, 1e-3)
    alone = StackedMLP(fresh_models(50).params[17:18].copy(), HIDDEN)
    alone.train(np.array([0]), actions[17:18], targets[17:18], counts[17:18], order[17:18], 6, 1e-3)
    assert np.array_equal(alone.params[0], batch.params[17])


def test_models_not_in_training_stay_exactly_as_they_are():
    models = fresh_models(3)
    start = models.params.copy()
    actions, targets = training_data(2)
    counts = np.array([1000, 0])
    order = minibatch_order(np.arange(2), counts, 1, 1000)
    models.train(np.array([0, 2]), actions, targets, counts, order, 6, 1e-3)
    assert np.array_equal(models.params[1], start[1])  # not named
    assert np.array_equal(models.params[2], start[2])  # named, but no samples
    assert not np.array_equal(models.params[0], start[0])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**64 - 1), count=st.one_of(st.integers(0, 3), st.integers(4, 1200)))
def test_shuffles_are_torch_randperms_of_a_generator_seeded_per_env(seed, count):
    generator = torch.Generator()
    generator.manual_seed(seed & 0x7FFF_FFFF_FFFF_FFFF)
    expected = [torch.randperm(count, generator=generator).numpy() for _ in range(3)]
    order = minibatch_order(np.array([seed], dtype=np.uint64), np.array([count]), 3, count + 2)
    for epoch in range(3):
        assert np.array_equal(order[0, epoch, :count], expected[epoch])
        assert order[0, epoch, count:].tolist() == [count, count + 1]


def test_shuffles_are_permutations_seeded_per_env():
    counts = np.array([10, 7])
    order = minibatch_order(np.array([5, 6]), counts, 3, 10)
    assert sorted(order[1, 0, :7].tolist()) == list(range(7)) and order[1, 0, 7:].tolist() == [7, 8, 9]
    assert not np.array_equal(order[0, 0], order[0, 1])  # reshuffled every epoch
    assert np.array_equal(minibatch_order(np.array([6]), counts[1:], 3, 10)[0], order[1])


def test_pretraining_reaches_exact_stride_one_moves_and_is_cached():
    settings = (0, 5, 10, HIDDEN, 1000, 10, 1, 100, 6, 1e-3)
    params = pretrained_model(*settings)
    assert StackedMLP(params[None].copy(), HIDDEN).predict_moves().tolist() == [[-1, 10, 1, -10]]
    assert pretrained_model(*settings) is params and not params.flags.writeable
    assert pretrained_model(0, 5, 10, HIDDEN, 6, 1, 1, 1, 6, 1e-3) is None  # too little training: not exact


STUCK_SEED = 1661838117173784235
"""A seed whose first model (4x4 map, trial 0) no round of the paper's pretraining makes exact."""


def test_a_stuck_pretraining_starts_afresh_deterministically():
    assert pretrained_model(STUCK_SEED, 0, 4, HIDDEN, 1000, 10, 1, 100, 6, 1e-3) is None  # the paper's alone
    params = pretrained_model(STUCK_SEED, 0, 4, HIDDEN, 1000, 10, 10, 100, 6, 1e-3)
    assert params is not None
    assert StackedMLP(params[None].copy(), HIDDEN).predict_moves().tolist() == [[-1, 4, 1, -4]]
    pretrained_model.cache_clear()
    assert np.array_equal(pretrained_model(STUCK_SEED, 0, 4, HIDDEN, 1000, 10, 10, 100, 6, 1e-3), params)
    count = 3 * HIDDEN + 1  # the parameters of one model: a fresh start takes the stream's next `count` outputs
    draws = uniforms(stream_keys(STUCK_SEED, np.array([0]), "init"), 0, 2 * count)
    np.testing.assert_array_equal(
        initial_params(STUCK_SEED, np.array([0]), HIDDEN, 1), StackedMLP.initialise(draws[:, count:], HIDDEN).params
    )
    np.testing.assert_array_equal(
        initial_params(STUCK_SEED, np.array([0]), HIDDEN, 0), StackedMLP.initialise(draws[:, :count], HIDDEN).params
    )


def test_a_model_that_never_pretrains_stops_the_run_naming_the_trial_and_seed():
    env = FrozenLakeShiftVectorEnv(num_envs=2, desc=["SFFF", "FHFH", "FFFH", "HFFG"])
    table = IndependentQTables(
        observation_space=env.single_observation_space, action_space=env.single_action_space, num_envs=2
    )
    cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, seed=STUCK_SEED, pretrain_max_starts=1)
    agent = SHIELDED_Q_LEARNING(
        models={"policy": table},
        cfg=cfg,
        observation_space=env.single_observation_space,
        action_space=env.single_action_space,
    )
    with pytest.raises(RuntimeError, match=rf"trials \[0\] of seed {STUCK_SEED} without exact .* after 1 fresh"):
        agent.prepare(2)
    cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, seed=STUCK_SEED)
    agent = SHIELDED_Q_LEARNING(
        models={"policy": table},
        cfg=cfg,
        observation_space=env.single_observation_space,
        action_space=env.single_action_space,
    )
    agent.prepare(2)  # the default fresh starts pretrain it
    assert agent.shield_model.predicted_moves.tolist() == [[-1, 4, 1, -4]] * 2


FAILING_WITH_ONE_START = {
    10: [
        256770879729023041,
        311840525814369866,
        420478385503858906,
        487811707168302529,
        591038196898222967,
        953254535509993499,
        1198122219812854478,
        1375015824036724321,
        1493052155695485003,
        1513795679695211178,
        1570500009445862612,
        1761811178869314443,
        1848010137061893884,
        1864315073885717489,
        1875325680452696832,
        1890738760033292123,
        2089957856209881715,
        2236388237391958195,
        2238702258045840619,
        2277597502042103529,
        2337249103604587682,
        2498661883809821136,
        2524679458438331601,
        2564007737182920385,
        2652185444012276681,
        2659810947010013198,
        2703759959461055799,
        2765611269128727827,
        2886651167796859691,
        2907141755125192768,
        3119102376869800534,
        3120772306135354996,
        3230565111431620986,
        3236651621209559710,
        3440907998738623909,
        3548604352077783123,
        3728614673812671874,
        3754659096466283873,
        3971782908649344709,
        3988817060474524037,
        4246015972738578461,
        4474921217285171347,
        4557551402825005242,
    ],
    4: [
        96819741542867623,
        487811707168302529,
        1397071297695682616,
        1493052155695485003,
        1890738760033292123,
        2089957856209881715,
        2236388237391958195,
        2277597502042103529,
        2886651167796859691,
        3119102376869800534,
        4604375455372879352,
    ],
}
"""Every seed among 10,000 (``benchmarks/pretrain_failures.py``) whose trial 0 the paper's pretraining alone
leaves inexact, by map width."""


def test_every_seed_that_fails_with_one_start_pretrains_with_fresh_starts():
    for ncol, seeds in FAILING_WITH_ONE_START.items():
        for seed in seeds:
            params = pretrained_model(seed, 0, ncol, HIDDEN, 1000, 10, 10, 100, 6, 1e-3)
            assert params is not None, (ncol, seed)
            assert StackedMLP(params[None].copy(), HIDDEN).predict_moves().tolist() == [[-1, ncol, 1, -ncol]]


def pretrain_by_hand(seed: int, rounds: int, same_shuffle: bool) -> tuple[np.ndarray, int]:
    """The paper's pretraining of trial 0 (10 columns) written out: the params and the rounds it took."""
    trials = np.array([0])
    keys = stream_keys(seed, trials, "pretrain")
    actions = (uniforms(keys, 0, 1000) * 4).astype(np.int64).clip(0, 3)
    expected = np.array([-1, 10, 1, -10])
    counts = np.array([1000])
    model = StackedMLP(initial_params(seed, trials, HIDDEN), HIDDEN)
    for round_index in range(rounds):
        shuffle = stream_bits(keys, 1000 + (0 if same_shuffle else round_index), 1)[:, 0]
        order = minibatch_order(shuffle, counts, 100, 1000)
        model.train(np.array([0]), actions, expected[actions].astype(np.float64), counts, order, 6, 1e-3)
        if np.array_equal(model.predict_moves()[0], expected):
            return model.params[0], round_index + 1
    return model.params[0], rounds


def test_each_pretraining_round_reshuffles_from_its_own_stream_output():
    params, rounds = pretrain_by_hand(18, 10, same_shuffle=False)  # seed 18 needs a second round
    assert rounds == 2
    np.testing.assert_array_equal(pretrained_model(18, 0, 10, HIDDEN, 1000, 10, 1, 100, 6, 1e-3), params)
    same, _ = pretrain_by_hand(18, 2, same_shuffle=True)
    assert not np.array_equal(same, params)  # the rule is visible: one shuffle for both rounds differs


def test_each_retrain_of_a_trial_shuffles_by_its_own_number():
    grid = Grid(["SFFF", "FHFF", "FFFF", "FFFG"])
    model = ShieldModel(grid, SHIELDED_Q_LEARNING_CFG(epochs=3), seed=0, trials=np.array([0]))
    start = model.model.params.copy()
    actions = np.array([[0, 1, 2, 3] * 5])
    moves = np.array([[-2, 8, 2, -8] * 5])

    def retrained(index: int) -> np.ndarray:
        model.model.params[:] = start
        model.retrain(
            np.array([0]),
            TrainingBuffer(np.zeros_like(actions), actions, moves, np.array([20])),
            np.array([index]),
            np.zeros(1),
        )
        return model.model.params.copy()

    first, second, first_again = retrained(0), retrained(1), retrained(0)
    np.testing.assert_array_equal(first, first_again)
    assert not np.array_equal(first, second)


def test_line_6_a_retrain_on_the_buffer_learns_the_new_stride_and_the_shield_predicts_with_it():
    grid = Grid(["SFFFFF", "FHFFFF", "FFFFFF", "FFFFFF", "FFFFFF", "FFFFFG"])
    model = ShieldModel(grid, SHIELDED_Q_LEARNING_CFG(), seed=0, trials=np.array([0]))
    model.pretrain(np.zeros(1))
    assert model.predicted_moves.tolist() == [flat_moves(6, 1).tolist()]
    actions = np.random.default_rng(0).integers(0, NUM_MOVES, size=(1, 1000))
    buffer = TrainingBuffer(np.zeros_like(actions), actions, flat_moves(6, 2)[actions], np.array([1000]))
    model.retrain(np.array([0]), buffer, np.array([0]), np.zeros(1))
    assert model.predicted_moves.tolist() == [flat_moves(6, 2).tolist()]
    # from tile 14 (row 2, col 2): two tiles LEFT, DOWN, RIGHT, UP; and T' is the new prediction's
    assert model.predicted_tiles[0, 14].tolist() == [12, 26, 16, 2]
    assert model.tables.predicted_tiles is model.predicted_tiles and model.tables.tiers is model.tiers
    # its risk of an unsafe landing is 1 where the one predicted tile is a hole (from 9, two tiles LEFT: 7)
    np.testing.assert_array_equal(model.tables.risks, grid.hole_mask[model.predicted_tiles])
    assert model.tables.risks[0, 9, 0] == 1.0 and model.tables.safety is model.tiers
