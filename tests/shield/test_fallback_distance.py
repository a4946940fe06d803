"""The fallback's distance key (``fallback_distance``): where no action has ``T' = 1``, the least risky actions
present, then among them the ones whose predicted landing is farthest in moves from the nearest unsafe tile;
off (the paper's rule), the Q-values alone break the tie."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fearfield_skrl.agents import AGENTS
from fearfield_skrl.envs import FrozenLakeShiftVectorEnv, generate_map
from fearfield_skrl.envs.moves import NO_WALLS
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.shield.geometry import unsafe_moves
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.lookahead import risks_of
from fearfield_skrl.shield.selection import allowed_actions, shield_proposal
from fearfield_skrl.wrappers.mask_kernels import action_masks_entry


def agent_on(desc, **values):
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=desc)
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    cfg = AGENTS["q_learning"][1].for_env(env, **values)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = AGENTS["q_learning"][0](models={"policy": IndependentQTables(**spaces, num_envs=1)}, cfg=cfg, **spaces)
    agent.prepare(1)
    return agent


def manhattan_to_nearest(mask, ncol):
    """The slow oracle: each tile's least ``|drow| + |dcol|`` to an unsafe tile of ``mask`` (a map without
    walls)."""
    rows, cols = np.divmod(np.arange(mask.size), ncol)
    unsafe = np.flatnonzero(mask)
    return (abs(rows[:, None] - rows[unsafe]) + abs(cols[:, None] - cols[unsafe])).min(axis=1)


def test_the_moves_to_the_nearest_unsafe_tile_go_round_a_wall_by_hand():
    grid = Grid(["SFFF", "FWWF", "FHFG"])  # the hole is tile 9; the walls are tiles 5 and 6
    assert grid.hole_moves.tolist() == [3, 4, 5, 4, 2, 12, 12, 3, 1, 0, 1, 2]  # walls: no path (S = 12)
    assert unsafe_moves(np.zeros(4, dtype=bool), 2, 2, NO_WALLS).tolist() == [4, 4, 4, 4]  # no unsafe tile


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), shape=st.sampled_from([(3, 4), (5, 5), (6, 3)]))
def test_without_walls_the_moves_are_the_manhattan_distance(seed, shape):
    mask = np.random.default_rng(seed).random(shape[0] * shape[1]) < 0.3
    mask[0] = True  # at least one unsafe tile
    np.testing.assert_array_equal(unsafe_moves(mask, *shape, NO_WALLS), manhattan_to_nearest(mask, shape[1]))


def test_the_risk_ranks_first_then_the_distance_then_the_q_values_by_hand():
    tiers = np.full((3, 4), 0.5, dtype=np.float32)  # every action in the band: a fallback
    safety = np.array([[0.2, 0.9, 0.9, 0.9], [0.5, 0.5, 0.5, 0.5], [0.5, 0.5, 0.5, 0.5]], dtype=np.float32)
    clearance = np.array([[9, 1, 3, 3], [1, 1, 1, 1], [2, 0, 2, 1]])
    allowed, fallback = allowed_actions(tiers, safety, clearance)
    # env 0: the clearest action (0) is the riskiest, so the safest three go on, and of them 2 and 3 are clearest
    assert allowed.tolist() == [[False, False, True, True], [True] * 4, [True, False, True, False]]
    assert fallback.all()
    q = np.array([[0.0, 5.0, 1.0, 2.0], [0.0, 5.0, 1.0, 2.0], [0.0, 5.0, 1.0, 2.0]], dtype=np.float32)
    blocked = np.ones(3, dtype=bool)
    actions, _ = shield_proposal(np.zeros(3, np.int64), blocked, tiers, safety, clearance, q, np.zeros((3, 4)))
    assert actions.tolist() == [3, 1, 2]  # the highest Q among the allowed


def test_an_action_with_t_prime_1_runs_whatever_the_clearance():
    tiers = np.array([[1.0, 0.5, 0.0, 0.5]], dtype=np.float32)
    allowed, fallback = allowed_actions(tiers, tiers, np.array([[0, 9, 9, 9]]))
    assert allowed.tolist() == [[True, False, False, False]] and not fallback.any()


def fallback_masks(agent):
    """Every tile's action mask and whether it is a fallback, read through the wrappers' kernel."""
    runtime = agent.shield
    masks, fallbacks = [], []
    for tile in range(agent.grid.num_tiles):
        hazards = tuple(runtime.trial_state.hazards)
        mask = action_masks_entry(tuple(runtime.tables), np.array([tile]), hazards, runtime.hazard_settings)[0]
        masks.append(mask)
        fallbacks.append(not (runtime.tables.tiers[0, tile] == 1.0).any())
    return np.array(masks), np.array(fallbacks)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    holes=st.integers(6, 12),
    width=st.sampled_from([1.0, 1.5, 2.3]),
    horizon=st.sampled_from([1, 2, 3]),
)
def test_a_fallback_runs_the_least_k_step_risk_then_the_farthest_from_an_unsafe_tile(seed, holes, width, horizon):
    """Over random 6x6 maps, band widths and horizons with ``fallback_distance``: at every tile in a fallback the
    mask holds exactly the safest actions (recomputed here) and of those the ones whose predicted landing is the
    most moves from an unsafe tile (the Manhattan distance, on a map without walls). The safest: at
    ``horizon = 1`` the regression model's best tier; at ``k > 1`` the least worst-case ``R_k``, ties going to
    the model's ``R_k``, then to ``R'_{k-1}``, ``R_{k-1}`` and so on (each in float32, as the tables hold them)."""
    desc = generate_map(6, 6, holes, seed)
    agent = agent_on(desc, method="fear_field", horizon=horizon, fallback_distance=True)
    model = agent.shield_model
    model.refresh_constraints(np.array([width]))
    grid = model.grid
    if horizon == 1:
        keys = model.tables.tiers[0][..., None]
    else:
        keys = np.stack([
            (1.0 - risks_of(model.outcomes(0, band), grid.hole_mask, grid.goal_mask, j)).astype(np.float32)
            for j in range(horizon, 0, -1) for band in (True, False)
        ], axis=-1)  # fmt: skip
    distance = manhattan_to_nearest(grid.hole_mask, grid.ncol)[model.tables.predicted_tiles[0]]
    masks, fallbacks = fallback_masks(agent)
    for tile in np.flatnonzero(fallbacks):
        best = max(tuple(key) for key in keys[tile])
        least = np.array([tuple(key) == best for key in keys[tile]])
        farthest = least & (distance[tile] == distance[tile][least].max())
        np.testing.assert_array_equal(masks[tile], farthest, err_msg=f"tile {tile}")


def test_the_key_changes_the_choice_only_where_it_is_on():
    """On a map where a fallback's safest actions lie at different distances, the key narrows the mask, and off
    it the mask is every safest action (the paper's rule): the two can differ, so the property above can fail."""
    desc = generate_map(6, 6, 10, 1)
    on, off = (agent_on(desc, method="fear_field", fallback_distance=key) for key in (True, False))
    for agent in (on, off):
        agent.shield_model.refresh_constraints(np.array([1.5]))
    (masks_on, fallbacks), (masks_off, _) = fallback_masks(on), fallback_masks(off)
    narrowed = [tile for tile in np.flatnonzero(fallbacks) if masks_on[tile].sum() < masks_off[tile].sum()]
    assert narrowed, "no fallback tile where the distance breaks a tie"
    assert (masks_on <= masks_off).all()  # the key only ever narrows the safest actions


@pytest.mark.parametrize(("method", "model"), [("fear_field", "regression"), ("fear_field", "categorical"),
                                               ("fear_field", "counts"), ("shield", "oracle")])  # fmt: skip
def test_every_models_tables_carry_the_key_only_when_it_is_on(method, model):
    desc = generate_map(5, 5, 5, 2)
    for key in (True, False):
        tables = agent_on(desc, method=method, model=model, fallback_distance=key).shield.tables
        expected = Grid(desc).hole_moves if key else np.zeros(25, dtype=np.int64)
        np.testing.assert_array_equal(tables.clearance, expected)


def test_the_field_is_a_boolean_and_off_by_default():
    cfg = AGENTS["q_learning"][1]()
    assert cfg.fallback_distance is False
    with pytest.raises(ValueError, match="fallback_distance"):
        cfg.fallback_distance = 1
