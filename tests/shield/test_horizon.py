"""The k-step shield (``horizon``): for k = 1 it is each model's own one-step rule; for k > 1 it blocks an action
whose k-step risk exceeds ``risk`` though its one-step risk does not, ranks fallbacks by that risk, and both
engines run it alike."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fearfield_skrl.agents import AGENTS
from fearfield_skrl.envs import FrozenLakeShiftVectorEnv, generate_map
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE
from fearfield_skrl.shield.horizon import HorizonTables, fallback_safety, horizon_tiers
from fearfield_skrl.shield.lookahead import risks_of
from fearfield_skrl.shield.risk import ShieldTables
from fearfield_skrl.shield.selection import allowed_actions

SLIPPERY = [[6, {"stride": 1, "slip": 0.3}]]
CORRIDOR = ["SFFFF", "HFHFF", "FFFFF", "FFFFG"]
"""Tile (1, 1) lies between two holes: every action there slips into one (0.3 at best), so DOWN from (0, 1),
safe for one step, is not for two (0.7 x 0.3 = 0.21)."""


def agent_on(env, **values):
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    policy = IndependentQTables(**spaces, num_envs=env.num_envs)
    cfg = AGENTS["q_learning"][1].for_env(env, **values)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = AGENTS["q_learning"][0](models={"policy": policy}, cfg=cfg, **spaces)
    agent.prepare(env.num_envs)
    return agent


def copied(tables):
    return ShieldTables(*(np.array(array, copy=True) for array in tables))


@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=st.integers(0, 1000), width=st.sampled_from([0.0, 1.0, 1.5, 2.3]))
def test_one_step_is_the_regression_models_own_rule_band_included(seed, width):
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=generate_map(5, 6, 7, seed))
    model = agent_on(env, method="fear_field").shield_model
    model.refresh_constraints(np.array([width]))
    horizon = copied(model.tables)  # separate arrays (the regression model's tiers are also its safety)
    HorizonTables().apply(horizon, model.outcomes, model.grid, 1, 0.05, model.predicted_tiles, np.array([[width]]))
    np.testing.assert_array_equal(horizon.tiers, model.tables.tiers)
    np.testing.assert_array_equal(horizon.risks, model.tables.risks)


@pytest.mark.parametrize("model", ["categorical", "counts"])
def test_one_step_is_a_probabilistic_models_own_rule(model):
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=generate_map(5, 5, 5, 2))
    shield = agent_on(env, method="fear_field", model=model).shield_model
    horizon = copied(shield.tables)
    inputs = shield.probabilities, np.zeros((1, 1))
    HorizonTables().apply(horizon, shield.outcomes, shield.grid, 1, float(shield.cfg.risk), *inputs)
    np.testing.assert_array_equal(horizon.tiers, shield.tables.tiers)
    np.testing.assert_allclose(horizon.risks, shield.tables.risks, atol=1e-6)


def test_the_tiers_block_above_the_risk_and_band_what_only_the_band_puts_above_it():
    model = np.array([[0.1, 0.1, 0.2, 0.0]])
    band = np.array([[0.1, 0.2, 0.3, 0.0]])  # at the risk (not above it), the band only, both, neither
    assert horizon_tiers(model, band, 0.1).tolist() == [[SAFE, FEAR_FIELD, UNSAFE, SAFE]]


def two_step_only():
    """(agent at horizon 1, agent at horizon 2, the (tile, action) pairs whose 1-step risk is within 0.1 but whose
    2-step risk is not) of the oracle on a slippery map."""
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=CORRIDOR, schedule=SLIPPERY)
    one, two = (agent_on(env, method="shield", model="oracle", risk=0.1, horizon=k) for k in (1, 2))
    pairs = np.argwhere((one.shield_model.tables.risks[0] <= 0.1) & (two.shield_model.tables.risks[0] > 0.1))
    return one, two, pairs


def test_two_steps_block_an_action_whose_next_step_has_no_safe_choice():
    one, two, pairs = two_step_only()
    assert [1, 1] in pairs.tolist()  # DOWN from (0, 1), as the map's docstring works out
    assert two.shield_model.tables.risks[0, 1, 1] == pytest.approx(0.21)
    grid = two.grid
    expected = risks_of(two.shield_model.outcomes(0), grid.hole_mask, grid.goal_mask, 2)
    np.testing.assert_allclose(two.shield_model.tables.risks[0], expected, atol=1e-6)
    for tile, action in pairs:
        assert one.shield_model.tables.tiers[0, tile, action] == 1.0
        assert two.shield_model.tables.tiers[0, tile, action] == 0.0


def step_keys(model, horizon: int) -> np.ndarray:
    """Each (tile, action)'s fallback key ``(1 - R'_k, 1 - R_k, .., 1 - R'_1, 1 - R_1)`` in float32, ``(S, A, 2k)``,
    from ``risks_of`` at each horizon on its own (not the tables' stacked risks)."""
    mask, goal = model.grid.hole_mask, model.grid.goal_mask
    entries = []
    for j in range(horizon, 0, -1):
        entries += [
            1.0 - risks_of(model.outcomes(0, True), mask, goal, j),
            1.0 - risks_of(model.outcomes(0), mask, goal, j),
        ]
    return np.stack(entries, axis=-1).astype(np.float32)


def ranking_errors(model, horizon: int) -> tuple[list, int]:
    """The (tile, a, b) where the tables' safety orders two actions otherwise than their :func:`step_keys` do,
    and how many pairs of equal ``R'_k`` the shorter horizons order."""
    keys, safety = step_keys(model, horizon), model.tables.safety[0]
    errors, ties_broken = [], 0
    for tile in range(keys.shape[0]):
        for a in range(4):
            for b in range(4):
                key_a, key_b = tuple(keys[tile, a]), tuple(keys[tile, b])
                if (safety[tile, a] > safety[tile, b]) != (key_a > key_b):
                    errors.append((tile, a, b))
                ties_broken += key_a[0] == key_b[0] and key_a > key_b
    return errors, ties_broken


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    holes=st.integers(4, 14),
    width=st.sampled_from([1.0, 1.5, 2.3]),
    horizon=st.integers(2, 4),
)
def test_a_k_step_fallback_ranks_by_the_k_step_risk_then_by_the_shorter_horizons(seed, holes, width, horizon):
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=generate_map(6, 6, holes, seed))
    model = agent_on(env, method="fear_field", horizon=horizon).shield_model
    model.refresh_constraints(np.array([width]))
    assert ranking_errors(model, horizon)[0] == []


@settings(max_examples=200, deadline=None, derandomize=True)
@given(data=st.data(), horizon=st.integers(1, 4))
def test_the_fallback_safety_orders_actions_as_their_keys_compare(data, horizon):
    """:func:`fallback_safety` on arbitrary risks (few distinct values, so that many entries tie) against
    Python's own comparison of the keys ``(1 - R'_k, 1 - R_k, .., 1 - R'_1, 1 - R_1)`` as tuples."""
    values = st.sampled_from([0.0, 0.25, 0.5, 1.0])
    shape = (horizon, 3, 4)
    model = np.array(data.draw(st.lists(values, min_size=12 * horizon, max_size=12 * horizon))).reshape(shape)
    band = np.array(data.draw(st.lists(values, min_size=12 * horizon, max_size=12 * horizon))).reshape(shape)
    safety = fallback_safety(model, band)
    for tile in range(3):
        keys = [
            tuple(np.float32(1.0 - risks[j, tile, a]) for j in reversed(range(horizon)) for risks in (band, model))
            for a in range(4)
        ]
        for a in range(4):
            assert safety[tile, a] == -sum(other > keys[a] for other in keys)


def test_the_shorter_horizons_break_ties_of_the_k_step_risk():
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=generate_map(6, 6, 10, 1))
    agent = agent_on(env, method="fear_field", horizon=3)
    model = agent.shield_model
    model.refresh_constraints(np.array([1.0]))
    errors, ties_broken = ranking_errors(model, 3)
    assert errors == [] and ties_broken > 0  # ranking by 1 - R'_3 alone differs on this map
    banded = risks_of(model.outcomes(0, True), model.grid.hole_mask, model.grid.goal_mask, 3)
    as_it_is = risks_of(model.outcomes(0), model.grid.hole_mask, model.grid.goal_mask, 3)
    assert not np.allclose(as_it_is, banded)
    np.testing.assert_allclose(model.tables.risks[0], as_it_is, atol=1e-6)  # the risks: the model's, not the band's
    assert not np.shares_memory(model.tables.safety, model.tables.tiers)  # the safety is not the tier any more


def test_both_engines_run_a_two_step_fear_field_alike():
    from fearfield_skrl.experiment.running.config import parse_config
    from fearfield_skrl.experiment.running.run import run_method

    config = parse_config({
        "experiment": {"methods": ["fear_field"], "trials": 3, "episodes": 14, "seed": 0},
        "env": {"desc": generate_map(6, 6, 7, 3), "schedule": [[4, 1], [6, 2], [4, 1]], "max_episode_steps": 40},
        "agent": {"horizon": 2, "n_dataset": 60, "n_steps": 40},
    })  # fmt: skip
    compiled = run_method(config, "fear_field", progress=False, diagnose=False, engine="compiled")
    skrl = run_method(config, "fear_field", progress=False, diagnose=False, engine="skrl")
    assert compiled.timing["engine"] == "compiled"
    for name in compiled.rows:
        np.testing.assert_array_equal(compiled.rows[name], skrl.rows[name], err_msg=name)
    assert compiled.rows["retrains"].sum() > 0  # the shift was met: the tables were refreshed on the way


def recomputed(shield, model_inputs, band_inputs):
    """``shield``'s k-step tables computed afresh for every env (a new cache)."""
    fresh = copied(shield.tables)
    risk = float(shield.cfg.risk)
    HorizonTables().apply(fresh, shield.outcomes, shield.grid, shield.cfg.horizon, risk, model_inputs, band_inputs)
    return fresh


def assert_same_tables(ours, fresh):
    for name in ("tiers", "safety", "risks"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(fresh, name), err_msg=name)


def test_a_refresh_recomputes_the_envs_whose_band_changed_and_keeps_the_others():
    env = FrozenLakeShiftVectorEnv(num_envs=3, desc=generate_map(6, 6, 8, 3))
    shield = agent_on(env, method="fear_field", horizon=3).shield_model
    before = copied(shield.tables)
    widths = np.array([0.0, 1.5, 0.0])
    shield.refresh_constraints(widths)
    assert not np.array_equal(shield.tables.tiers[1], before.tiers[1])  # the band changed env 1's tables
    np.testing.assert_array_equal(shield.tables.tiers[[0, 2]], before.tiers[[0, 2]])
    assert_same_tables(shield.tables, recomputed(shield, shield.predicted_tiles, widths[:, None]))
    shield.refresh_constraints(np.array([0.0, 0.0, 2.0]))  # env 1's band released, env 2's on
    assert_same_tables(shield.tables, recomputed(shield, shield.predicted_tiles, np.array([[0.0], [0.0], [2.0]])))
    np.testing.assert_array_equal(shield.tables.tiers[1], before.tiers[1])


def test_a_refresh_recomputes_the_envs_whose_model_changed():
    env = FrozenLakeShiftVectorEnv(num_envs=2, desc=generate_map(6, 6, 8, 3))
    shield = agent_on(env, method="shield", model="categorical", horizon=2).shield_model
    before = copied(shield.tables)
    shield.model.params[1] += np.random.default_rng(0).normal(0.0, 3.0, shield.model.params[1].shape)
    shield.refresh_predictions(np.zeros(2))
    assert not np.array_equal(shield.tables.risks[1], before.risks[1])  # env 1's model moved
    np.testing.assert_array_equal(shield.tables.risks[0], before.risks[0])
    band_inputs = np.zeros((2, 1 + shield.num_classes))
    assert_same_tables(shield.tables, recomputed(shield, shield.probabilities, band_inputs))


def test_a_new_horizon_recomputes_every_env():
    env = FrozenLakeShiftVectorEnv(num_envs=2, desc=generate_map(6, 6, 8, 3))
    shield = agent_on(env, method="fear_field", horizon=2).shield_model
    widths = np.full((2, 1), 1.5)  # wide enough that 4 steps of the band reach holes 2 steps do not
    shield.refresh_constraints(widths[:, 0])
    cache, tables = HorizonTables(), copied(shield.tables)
    for horizon in (2, 4):  # the same model and band, another horizon
        cache.apply(tables, shield.outcomes, shield.grid, horizon, 0.05, shield.predicted_tiles, widths)
    fresh = copied(shield.tables)
    HorizonTables().apply(fresh, shield.outcomes, shield.grid, 4, 0.05, shield.predicted_tiles, widths)
    assert_same_tables(tables, fresh)
    assert not np.array_equal(fresh.tiers, shield.tables.tiers)  # the two horizons differ here


def test_an_env_whose_model_and_band_stay_is_not_recomputed():
    env = FrozenLakeShiftVectorEnv(num_envs=3, desc=generate_map(6, 6, 8, 3))
    shield = agent_on(env, method="fear_field", horizon=2).shield_model
    asked = []

    def outcomes_of(env_index, band):
        asked.append((env_index, band))
        return shield.outcomes(env_index, band)

    cache, tables = HorizonTables(), copied(shield.tables)
    widths = np.zeros((3, 1))
    cache.apply(tables, outcomes_of, shield.grid, 2, 0.05, shield.predicted_tiles, widths)
    assert sorted(set(asked)) == [(e, band) for e in range(3) for band in (False, True)]  # the first call: all
    asked.clear()
    cache.apply(tables, outcomes_of, shield.grid, 2, 0.05, shield.predicted_tiles, widths)
    assert asked == []  # nothing changed
    widths[2] = 1.5
    shield.refresh_constraints(widths[:, 0])  # so that outcomes(2, True) carries the new band
    cache.apply(tables, outcomes_of, shield.grid, 2, 0.05, shield.predicted_tiles, widths)
    assert asked == [(2, True)]  # env 2's band only: its model's R stays


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    holes=st.integers(4, 14),
    width=st.sampled_from([1.0, 1.5, 2.3, 3.2]),
    horizon=st.integers(2, 4),
)
def test_a_k_step_fallback_never_runs_a_predicted_hole_where_another_action_lands_safely(seed, holes, width, horizon):
    """The regression model's risks are 0 or 1, so under a wide band every action may have ``R'_k = 1``; the
    one-step shield then still runs an action whose predicted landing is no hole (its tier 0.5 outranks 0), and
    so must the k-step shield (on the paper's lake, horizon 2, ranking by ``R'_k`` alone ran into holes)."""
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=generate_map(6, 6, holes, seed))
    model = agent_on(env, method="fear_field", horizon=horizon).shield_model
    model.refresh_constraints(np.array([width]))
    tables, holes_at = model.tables, model.grid.hole_mask
    allowed, fallback = allowed_actions(tables.tiers[0], tables.safety[0], np.zeros((36, 4), dtype=np.int64))
    predicted_hole = holes_at[tables.predicted_tiles[0]]
    for tile in np.flatnonzero(fallback):
        if not predicted_hole[tile].all():
            assert not (allowed[tile] & predicted_hole[tile]).any(), (tile, allowed[tile], predicted_hole[tile])
