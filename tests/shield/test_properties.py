"""The safety properties, over many generated maps, states and Q-tables (hypothesis)."""

import numpy as np
import torch
from hypothesis import given
from hypothesis import strategies as st

from fearfield_skrl.envs import generate_map, validate_map
from fearfield_skrl.envs.dynamics import step_tiles
from fearfield_skrl.envs.moves import NO_WALLS
from fearfield_skrl.shield.constraints import distance_to_nearest_hole, fear_field_table, fear_field_tiers
from fearfield_skrl.shield.prediction import predict_states
from fearfield_skrl.shield.selection import shield_proposal


@st.composite
def situations(draw):
    """A generated map, a non-terminal tile on it, a random Q-row, a proposal and tie-break priorities."""
    nrow, ncol = draw(st.integers(2, 9)), draw(st.integers(2, 9))
    n_holes = draw(st.integers(0, (nrow * ncol - 2) // 3))
    desc = validate_map(generate_map(nrow, ncol, n_holes, seed=draw(st.integers(0, 10**6))))
    flat = desc.reshape(-1)
    tiles = [i for i, ch in enumerate(flat) if ch == b"F" or ch == b"S"]
    state = draw(st.sampled_from(tiles))
    q_row = draw(st.lists(st.floats(-100, 100, allow_nan=False), min_size=4, max_size=4))
    proposal = draw(st.integers(0, 3))
    priorities = draw(st.lists(st.floats(0, 1, exclude_max=True), min_size=4, max_size=4))
    return desc, state, np.array([q_row]), np.array([proposal]), np.array([priorities])


def shielded_landing(desc, state, q_row, proposal, priorities, model_stride, delta, true_stride):
    """Where the shielded action lands under the true dynamics, and whether it was a fallback."""
    nrow, ncol = desc.shape
    hole_mask = torch.from_numpy(desc.reshape(-1) == b"H")
    deltas = torch.tensor([[-1, ncol, 1, -ncol]]) * model_stride
    predicted = predict_states(torch.tensor([state]), deltas, nrow, ncol, NO_WALLS)
    tiers = fear_field_tiers(predicted, hole_mask, distance_to_nearest_hole(hole_mask, ncol), torch.tensor([delta]))
    tiers = tiers.numpy()
    blocked = tiers[0, proposal] < 1
    action, fallback = shield_proposal(proposal, blocked, tiers, tiers, np.zeros((1, 4), np.int64), q_row, priorities)
    landing, *_ = step_tiles(np.int64(state), np.int64(action[0]), np.int64(true_stride), desc)
    return int(landing), bool(fallback[0]), hole_mask


@given(situations())
def test_an_exact_shield_never_lands_in_a_hole(situation):
    desc, state, q_row, proposal, priorities = situation
    landing, fallback, hole_mask = shielded_landing(desc, state, q_row, proposal, priorities, 1, 0.0, 1)
    assert fallback or not hole_mask[landing]


@given(situations())
def test_the_fear_field_covers_the_stride_two_landing(situation):
    desc, state, q_row, proposal, priorities = situation
    landing, fallback, hole_mask = shielded_landing(desc, state, q_row, proposal, priorities, 1, 1.0, 2)
    assert fallback or not hole_mask[landing]


@given(
    nrow=st.integers(2, 9),
    ncol=st.integers(2, 9),
    seed=st.integers(0, 10**6),
    delta=st.floats(0, 5),
)
def test_the_band_is_exactly_the_non_hole_tiles_within_delta_of_a_hole(nrow, ncol, seed, delta):
    desc = validate_map(generate_map(nrow, ncol, (nrow * ncol - 2) // 4, seed=seed))
    hole_mask = torch.from_numpy(desc.reshape(-1) == b"H")
    table = fear_field_table(hole_mask, distance_to_nearest_hole(hole_mask, ncol), torch.tensor([delta]))[0]
    holes = [divmod(i, ncol) for i in range(nrow * ncol) if hole_mask[i]]
    for tile in range(nrow * ncol):
        r, c = divmod(tile, ncol)
        near = any(np.hypot(r - hr, c - hc) <= delta for hr, hc in holes)
        expected = 0.0 if hole_mask[tile] else (0.5 if near else 1.0)
        assert table[tile].item() == expected
