"""The risk-level shield: its tables by hand, the rule as a property, and the probabilistic band covering a
shifted landing on many maps."""

from __future__ import annotations

import hypothesis
import hypothesis.strategies as st
import numpy as np

from fearfield_skrl.envs import generate_map
from fearfield_skrl.envs.moves import NUM_MOVES, RIGHT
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
K = len(CLASSES.turns)


def tables_of(probabilities, grid, widths, frequencies, risk):
    landings = class_tiles(CLASSES.turns, CLASSES.strides, grid.nrow, grid.ncol)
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
    # a band of width 0.5 whose observed moves all went forward 2: from tile 3, RIGHT forward 2 is the hole
    frequencies = np.zeros((1, K))
    frequencies[0, 5] = 1.0  # forward 2
    _, tiers, safety, risks = tables_of(probabilities, grid, np.array([0.5]), frequencies, risk=0.05)
    assert risks[0, 3, RIGHT] == 0 and tiers[0, 3, RIGHT] == FEAR_FIELD
    assert safety[0, 3, RIGHT] == np.float32(0.5)  # R' = 0.5 * 0 + 0.5 * 1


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
    actions, fallback = shield_proposal(np.zeros(36, np.int64), blocked, tiers[0], safety[0], q, rng.random((36, 4)))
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
    landings = class_tiles(CLASSES.turns, CLASSES.strides, side, side)
    probabilities = np.full((1, side * side, NUM_MOVES, K), 1e-6)
    probabilities[..., 1] = 1.0 - (K - 1) * 1e-6
    tile = (side // 2) * side + side // 2
    landed = landings[tile, RIGHT, 5]  # forward 2
    state = AdaptationState.zeros(1, 32, 1, K)
    settings = DetectorSettings(0.0, 1000, 800, True, 1, 0, -1.0, False, False, True, True, np.log(1000.0))
    observation = Observation(
        np.zeros(1, np.int64), np.array([tile]), np.array([RIGHT]), np.array([landings[tile, RIGHT, 1]]),
        np.array([landed]), np.zeros(1, bool), np.ones(1, bool), np.array([probabilities[0, tile, RIGHT, 5]]),
        probabilities[:, tile, RIGHT], (landings[tile, RIGHT] == landed)[None],
    )  # fmt: skip
    outcome = observe_kernel(state, settings, observation, side, side)
    assert state.adapting[0] and outcome.widths_changed and state.widths[0] > 0.99
    _, tiers, _, _ = tables_of(probabilities, grid, state.widths, band_frequencies(state), risk=0.05)
    unsafe_at_stride_2 = grid.hole_mask[landings[:, :, 5]]
    assert (tiers[0][unsafe_at_stride_2] < SAFE).all()
    safe_everywhere = ~grid.hole_mask[landings].any(-1)
    assert (tiers[0][safe_everywhere] == SAFE).all()
