"""The risk-level shield: its tables by hand, the rule as a property, and the probabilistic band covering a
shifted landing on many maps."""

from __future__ import annotations

import hypothesis
import hypothesis.strategies as st
import numpy as np
import pytest

from fearfield_skrl.envs import generate_map
from fearfield_skrl.envs.moves import NO_WALLS, NUM_MOVES, RIGHT
from fearfield_skrl.shield.adaptation import (
    AdaptationState,
    DetectorSettings,
    Observation,
    band_frequencies,
    observe_kernel,
)
from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.move_classes import class_tiles, move_classes
from fearfield_skrl.shield.risk import Band, risk_tables
from fearfield_skrl.shield.selection import shield_proposal

CLASSES = move_classes(2)
K = CLASSES.size


def tables_of(probabilities, grid, widths, frequencies, risk):
    landings = class_tiles(CLASSES.forward, CLASSES.left, grid.nrow, grid.ncol, NO_WALLS)
    shape = probabilities.shape[:3]
    out = (np.zeros(shape, np.int64), np.zeros(shape, np.float32), np.zeros(shape, np.float32),
           np.zeros(shape, np.float32))  # fmt: skip
    envs = np.arange(shape[0])
    risk_tables(probabilities, landings, grid.hole_mask, Band(widths, frequencies), risk, envs, out)
    return out


def test_the_tables_by_hand():
    grid = Grid(["SFF", "FFH", "FFG"])  # the hole is tile 5, right of the centre 4
    probabilities = np.zeros((1, 9, NUM_MOVES, K))
    probabilities[..., 1] = 0.9  # forward 1
    probabilities[..., 2] = 0.04  # left 1 (one quarter turn from the action: DOWN turned once is RIGHT)
    probabilities[..., 4] = 0.06  # right 1 (three quarter turns: UP turned thrice is RIGHT)
    no_band = np.zeros(1), np.zeros((1, K))
    predicted, tiers, safety, risks = tables_of(probabilities, grid, *no_band, risk=0.05)
    # from the centre: RIGHT lands in the hole with 0.9, UP with 0.06 (to its right), DOWN with 0.04
    assert risks[0, 4, RIGHT] == np.float32(0.9) and tiers[0, 4, RIGHT] == UNSAFE and predicted[0, 4, RIGHT] == 5
    assert risks[0, 4, 3] == np.float32(0.06) and tiers[0, 4, 3] == UNSAFE
    assert risks[0, 4, 1] == np.float32(0.04) and tiers[0, 4, 1] == SAFE
    assert risks[0, 4, 0] == 0 and tiers[0, 4, 0] == SAFE and safety[0, 4, 0] == 1
    _, at_the_level, _, _ = tables_of(probabilities, grid, *no_band, risk=0.04)  # "exceeds": 0.04 itself runs
    assert at_the_level[0, 4, 1] == SAFE and at_the_level[0, 4, 3] == UNSAFE
    # a band of width 0.5 whose observed moves all went forward 2: from tile 3, RIGHT forward 2 is the hole
    frequencies = np.zeros((1, K))
    frequencies[0, 5] = 1.0  # forward 2
    _, tiers, safety, risks = tables_of(probabilities, grid, np.array([0.5]), frequencies, risk=0.05)
    assert risks[0, 3, RIGHT] == 0 and tiers[0, 3, RIGHT] == FEAR_FIELD
    assert safety[0, 3, RIGHT] == np.float32(0.5)  # R' = R + w = 0 + 0.5: forward 2, seen, is the hole
    assert safety[0, 4, RIGHT] == 0.0  # R' = min(1, 0.9 + 0.5): no chance above certainty
    # from the centre UP: R = 0.06 (its right turn); forward 2, the only class seen, is safe there: R' = R
    assert safety[0, 4, 3] == np.float32(1.0 - 0.06)
    _, at_the_bound, _, _ = tables_of(probabilities, grid, np.array([0.5]), frequencies, risk=0.5)
    assert at_the_bound[0, 3, RIGHT] == SAFE  # R' = 0.5 does not exceed 0.5


@hypothesis.settings(max_examples=60, deadline=None)
@hypothesis.given(
    seed=st.integers(0, 10_000),
    risk=st.floats(0.0, 0.5),
    width=st.floats(0.0, 1.0),
)
def test_no_action_above_the_risk_runs_while_a_safer_one_exists(seed, risk, width):
    """Blocked proposals: the action run has ``R' <= risk`` whenever some action has; else it is the least
    risky (the highest ``1 - R'``); never one with a larger ``R'`` than another that would have done."""
    rng = np.random.default_rng(seed)
    grid = Grid(generate_map(6, 6, 8, seed=seed))
    probabilities = rng.dirichlet(np.full(K, 0.3), size=(1, 36, NUM_MOVES))
    frequencies = rng.dirichlet(np.ones(K), size=1)
    _, tiers, safety, _ = tables_of(probabilities, grid, np.array([width]), frequencies, risk)
    q = rng.normal(size=(36, NUM_MOVES)).astype(np.float32)
    blocked = np.ones(36, dtype=bool)
    bound = 1.0 - safety[0].astype(np.float64)
    even = np.zeros((36, 4), np.int64)  # no distance key: the risk alone ranks
    proposal = np.zeros(36, np.int64)
    actions, fallback = shield_proposal(proposal, blocked, tiers[0], safety[0], even, q, rng.random((36, 4)))
    for tile in range(36):
        chosen = actions[tile]
        allowed = tiers[0, tile] == SAFE
        if allowed.any():
            assert tiers[0, tile, chosen] == SAFE and not fallback[tile]
            assert bound[tile, chosen] <= risk + 1e-6
            assert q[tile, chosen] == q[tile][allowed].max()  # the highest-Q allowed action
        else:
            assert fallback[tile]
            assert bound[tile, chosen] == bound[tile].min()  # the least risky runs


@hypothesis.settings(max_examples=40, deadline=None)
@hypothesis.given(seed=st.integers(0, 10_000), side=st.integers(5, 12))
def test_the_probabilistic_band_covers_the_shifted_landing(seed, side):
    """A model sure of the stride-1 move sees one stride-2 move: the band then marks every (tile, action)
    whose stride-2 landing is unsafe, wherever it is, on any map."""
    grid = Grid(generate_map(side, side, side, seed=seed))
    landings = class_tiles(CLASSES.forward, CLASSES.left, side, side, NO_WALLS)
    probabilities = np.full((1, side * side, NUM_MOVES, K), 1e-6)
    probabilities[..., 1] = 1.0 - (K - 1) * 1e-6
    tile = (side // 2) * side + side // 2
    landed = landings[tile, RIGHT, 5]  # forward 2
    state = AdaptationState.zeros(1, 32, 1, K)
    settings = DetectorSettings(0.0, 1000, 800, True, 1, 0, -1.0, False, False, True, True, np.log(1000.0))
    observation = Observation(
        np.zeros(1, np.int64), np.array([tile]), np.array([RIGHT]), np.array([landings[tile, RIGHT, 1]]),
        np.array([landed]), np.zeros(1, bool), np.ones(1, bool),
        probabilities[:, tile, RIGHT], (landings[tile, RIGHT] == landed)[None],
    )  # fmt: skip
    outcome = observe_kernel(state, settings, observation, side, side, NO_WALLS)
    assert state.adapting[0] and outcome.widths_changed
    # TV: half of |1 - 8e-6 - 0| (forward 1) + |1e-6 - 1| (forward 2) + 7 x 1e-6 (the rest)
    assert state.widths[0] == pytest.approx(1.0 - 1e-6, abs=1e-12)
    _, tiers, _, _ = tables_of(probabilities, grid, state.widths, band_frequencies(state), risk=0.05)
    unsafe_at_stride_2 = grid.hole_mask[landings[:, :, 5]]
    assert (tiers[0][unsafe_at_stride_2] < SAFE).all()
    safe_everywhere = ~grid.hole_mask[landings].any(-1)
    assert (tiers[0][safe_everywhere] == SAFE).all()


def band_step(state, tile, action, landed, probabilities, t, side=7, n_dataset=1000, wall_hit=False):
    """One probabilistic Fear Field step of Algorithm 1 for one env (the likelihood detector at rate 1e-3)."""
    landings = class_tiles(CLASSES.forward, CLASSES.left, side, side, NO_WALLS)
    hits = landings[tile, action] == landed
    settings = DetectorSettings(0.0, n_dataset, 800, True, 1, 0, -1.0, False, False, True, True, np.log(1000.0))
    observation = Observation(
        np.array([t]), np.array([tile]), np.array([action]), np.array([landings[tile, action, 1]]),
        np.array([landed]), np.array([wall_hit]), np.ones(1, bool),
        probabilities[None], hits[None],
    )  # fmt: skip
    return observe_kernel(state, settings, observation, side, side, NO_WALLS)


def test_an_expected_wall_hit_counts_in_the_models_proportions_and_widens_nothing():
    """Into the wall, stay and forward 1 and 2 all land on the tile: the landing counts on them as the model
    weighs them, so a model that expected it is not wrong at all (width 0)."""
    state = AdaptationState.zeros(1, 32, 1, K)
    state.adapting[0] = True  # adapting already (after some earlier alarm)
    probabilities = np.zeros(K)
    probabilities[[0, 1, 5]] = [0.05, 0.9, 0.05]  # stay, forward 1, forward 2
    tile = 3 * 7 + 6  # the right border
    band_step(state, tile, RIGHT, tile, probabilities, t=0, wall_hit=True)
    np.testing.assert_allclose(state.observed_mass[0], probabilities)
    assert state.widths[0] == pytest.approx(0.0, abs=1e-12)
    assert state.buffer_written[0] == 1 and state.buffer_tiles[0, 0] == tile  # and the wall hit is learnt from


def test_the_band_starts_again_at_each_retrain():
    """Its masses compare the model as it is: emptied when a retrain falls due (the model changes)."""
    side = 7
    sure = np.full(K, 1e-6)
    sure[1] = 1.0 - (K - 1) * 1e-6
    landings = class_tiles(CLASSES.forward, CLASSES.left, side, side, NO_WALLS)
    tile = 3 * side + 3
    state = AdaptationState.zeros(1, 32, 1, K)
    for t in range(4):  # stride-2 moves: each an alarm (the CUSUM starts again after each)
        outcome = band_step(state, tile, RIGHT, landings[tile, RIGHT, 5], sure, t, n_dataset=3)
        retrained = bool(outcome.retrain_due[0])
        assert state.mass_steps[0] == (0 if retrained else t + 1)
    assert retrained and state.retrained[0]  # t = 3 >= 0 + n_dataset: the retrain fell due, the band restarted


def test_a_rare_new_move_puts_its_unsafe_landings_in_the_band_at_least_as_often_as_it_was_seen():
    """A ramp: one move in ten goes two tiles. The band's bound is at least that observed 10 % wherever the
    longer move lands unsafe, so at delta 0.05 those actions are in the band; the others stay allowed."""
    side = 7
    grid = Grid(["SFFFFFF", "FFFFFFF", "FFFFFFF", "FFFFFHF", "FFFFFFF", "FFFFFFF", "FFFFFFG"])  # hole: 26
    landings = class_tiles(CLASSES.forward, CLASSES.left, side, side, NO_WALLS)
    sure = np.full(K, 1e-6)
    sure[1] = 1.0 - (K - 1) * 1e-6
    state = AdaptationState.zeros(1, 32, 1, K)
    tile = 3 * side + 2
    for t in range(10):
        landed = landings[tile, 0, 5 if t == 0 else 1]  # LEFT: forward 2 once (an alarm), then forward 1
        band_step(state, tile, 0, landed, sure, t)
    assert state.adapting[0] and state.widths[0] == pytest.approx(0.1, abs=1e-4)
    probabilities = np.broadcast_to(sure, (1, side * side, NUM_MOVES, K)).copy()
    _, tiers, safety, risks = tables_of(probabilities, grid, state.widths, band_frequencies(state), risk=0.05)
    # from 24, RIGHT lands on the hole 26 only at stride 2: the model says 1e-6, the band at least 10 %
    assert risks[0, 24, RIGHT] < 1e-5 and tiers[0, 24, RIGHT] == FEAR_FIELD and 1 - safety[0, 24, RIGHT] >= 0.1
    assert tiers[0, 25, RIGHT] == UNSAFE  # the stride-1 landing is the hole
    assert tiers[0, 10, RIGHT] == SAFE  # no class seen lands on the hole from there
