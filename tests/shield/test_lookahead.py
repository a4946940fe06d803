"""The k-step risk R_k: Storm's exact answer, the one-step rules it extends, and the worst case of the band."""

from __future__ import annotations

import itertools

import hypothesis
import hypothesis.strategies as st
import numpy as np
import pytest
import torch
from scipy.optimize import linprog

from fearfield_skrl.envs import generate_map
from fearfield_skrl.envs.maps import tile_mask, unsafe_mask, validate_map
from fearfield_skrl.envs.moves import NO_WALLS, NUM_MOVES, clipped_move
from fearfield_skrl.shield.constraints import distance_to_nearest_hole, fear_field_tiers
from fearfield_skrl.shield.lookahead import (
    NO_LANDING,
    class_outcomes,
    regression_outcomes,
    risks_of,
    robust_expectation,
)
from fearfield_skrl.shield.model_check import model_checked_risks
from fearfield_skrl.shield.move_classes import class_tiles, move_classes
from fearfield_skrl.shield.risk import Band, risk_tables

SETTINGS = hypothesis.settings(max_examples=100, deadline=None, derandomize=True)


def lake(nrow, ncol, holes, seed):
    desc = validate_map(generate_map(nrow, ncol, holes, seed))
    return unsafe_mask(desc), tile_mask(desc, "G")


@st.composite
def lakes_and_models(draw, max_side=6):
    nrow, ncol = draw(st.integers(2, max_side)), draw(st.integers(2, max_side))
    holes = draw(st.integers(1, max(1, nrow * ncol // 4)))
    unsafe, goal = lake(nrow, ncol, holes, draw(st.integers(0, 10_000)))
    classes = move_classes(draw(st.integers(1, 2)))
    landings = class_tiles(classes.forward, classes.left, nrow, ncol, NO_WALLS)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    concentration = draw(st.sampled_from([0.1, 0.5, 2.0]))  # from nearly deterministic to spread out
    probabilities = rng.dirichlet(np.full(landings.shape[2], concentration), size=landings.shape[:2])
    return unsafe, goal, landings, probabilities, (nrow, ncol)


@SETTINGS
@hypothesis.given(case=lakes_and_models(), horizon=st.integers(1, 4))
def test_r_k_equals_storms_exact_bounded_reachability(case, horizon):
    unsafe, goal, landings, probabilities, _ = case
    outcomes = class_outcomes(probabilities, landings, np.zeros(landings.shape[2], dtype=bool), 0.0)
    ours = risks_of(outcomes, unsafe, goal, horizon)
    assert ours == pytest.approx(model_checked_risks(outcomes, unsafe, goal, horizon), abs=1e-9)


def test_the_storm_comparison_can_fail_one_step_is_not_four():
    unsafe, goal = lake(6, 6, 8, 3)
    classes = move_classes(2)
    landings = class_tiles(classes.forward, classes.left, 6, 6, NO_WALLS)
    probabilities = np.random.default_rng(0).dirichlet(np.full(landings.shape[2], 0.5), size=landings.shape[:2])
    outcomes = class_outcomes(probabilities, landings, np.zeros(landings.shape[2], dtype=bool), 0.0)
    assert np.abs(risks_of(outcomes, unsafe, goal, 1) - model_checked_risks(outcomes, unsafe, goal, 4)).max() > 0.1


@SETTINGS
@hypothesis.given(case=lakes_and_models(), horizon=st.integers(1, 3))
def test_more_steps_never_lower_the_risk(case, horizon):
    unsafe, goal, landings, probabilities, _ = case
    outcomes = class_outcomes(probabilities, landings, np.zeros(landings.shape[2], dtype=bool), 0.0)
    shorter, longer = risks_of(outcomes, unsafe, goal, horizon), risks_of(outcomes, unsafe, goal, horizon + 1)
    assert np.all(longer >= shorter - 1e-12)


@hypothesis.settings(max_examples=40, deadline=None, derandomize=True)
@hypothesis.given(case=lakes_and_models(), width=st.floats(0.0, 0.5), seen=st.integers(0, 2**9 - 1))
def test_one_step_is_the_probabilistic_shields_risk_and_band_bound(case, width, seen):
    unsafe, _, landings, probabilities, _ = case
    classes = landings.shape[2]
    seen_classes = (seen >> np.arange(classes)) & 1 == 1
    frequencies = seen_classes / max(1, seen_classes.sum())
    out = tuple(np.zeros((1, *landings.shape[:2]), dtype=dtype) for dtype in (np.int64, np.float32, np.float32))
    out += (np.zeros((1, *landings.shape[:2]), dtype=np.float32),)
    band = Band(np.array([width]), frequencies[None, :].astype(np.float64))
    risk_tables(probabilities[None], landings, unsafe, band, 0.05, np.array([0]), out)
    _, _, safety, risks = out
    nominal = class_outcomes(probabilities, landings, seen_classes, 0.0)
    banded = class_outcomes(probabilities, landings, seen_classes, width)
    no_end = np.zeros_like(unsafe)
    assert risks_of(nominal, unsafe, no_end, 1) == pytest.approx(risks[0], abs=1e-6)
    assert 1.0 - risks_of(banded, unsafe, no_end, 1) == pytest.approx(safety[0], abs=1e-6)


@hypothesis.settings(max_examples=40, deadline=None, derandomize=True)
@hypothesis.given(
    nrow=st.integers(2, 7), ncol=st.integers(2, 7), seed=st.integers(0, 1000), width=st.sampled_from([0, 1, 1.5, 2])
)
def test_one_step_of_the_regression_band_is_eq_5s_tiers(nrow, ncol, seed, width):
    unsafe, _ = lake(nrow, ncol, max(1, nrow * ncol // 5), seed)
    predicted = np.array(
        [[clipped_move(t, a, 1, nrow, ncol, NO_WALLS) for a in range(NUM_MOVES)] for t in range(nrow * ncol)]
    )
    risk = risks_of(regression_outcomes(predicted, width, nrow, ncol), unsafe, np.zeros_like(unsafe), 1)
    hole = torch.from_numpy(unsafe)
    tiers = fear_field_tiers(
        torch.from_numpy(predicted)[None], hole, distance_to_nearest_hole(hole, ncol), torch.tensor([float(width)])
    )[0].numpy()
    assert np.array_equal(risk == 1.0, tiers < 1.0) and np.isin(risk, (0.0, 1.0)).all()


def safe_path_exists(start, steps, unsafe, goal, nrow, ncol):
    """Some sequence of ``steps`` stride-1 moves from ``start`` (or fewer, ending on the goal) enters no unsafe
    tile (a search over every sequence: the independent reference)."""
    if unsafe[start]:
        return False
    if goal[start] or steps == 0:
        return True
    return any(
        safe_path_exists(clipped_move(start, a, 1, nrow, ncol, NO_WALLS), steps - 1, unsafe, goal, nrow, ncol)
        for a in range(NUM_MOVES)
    )


@hypothesis.settings(max_examples=60, deadline=None, derandomize=True)
@hypothesis.given(nrow=st.integers(2, 5), ncol=st.integers(2, 5), seed=st.integers(0, 1000), horizon=st.integers(1, 4))
def test_an_exact_model_has_zero_k_step_risk_exactly_where_a_safe_k_step_path_exists(nrow, ncol, seed, horizon):
    unsafe, goal = lake(nrow, ncol, max(1, nrow * ncol // 3), seed)
    predicted = np.array(
        [[clipped_move(t, a, 1, nrow, ncol, NO_WALLS) for a in range(NUM_MOVES)] for t in range(nrow * ncol)]
    )
    risks = risks_of(regression_outcomes(predicted, 0.0, nrow, ncol), unsafe, goal, horizon)
    for tile, action in itertools.product(range(nrow * ncol), range(NUM_MOVES)):
        if unsafe[tile] or goal[tile]:
            continue
        landing = predicted[tile, action]
        safe = safe_path_exists(landing, horizon - 1, unsafe, goal, nrow, ncol)
        assert (risks[tile, action] == 0.0) == safe, (tile, action)


def linear_program_worst_case(values, probabilities, adversarial, budget):
    """The band's worst case as a linear program (scipy): maximise sum q v over q = p - r + d, 0 <= r <= p,
    d >= 0 only on adversarial outcomes, sum r = sum d <= budget."""
    k = values.size
    cost = np.concatenate([values, -values])  # maximise v.(d - r): minimise -v.d + v.r
    bounds = [(0, None) if adversarial[i] else (0, 0) for i in range(k)] + [(0, p) for p in probabilities]
    equal = np.concatenate([np.ones(k), -np.ones(k)])[None, :]
    upper = np.concatenate([np.ones(k), np.zeros(k)])[None, :]
    tight = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}  # HiGHS's 1e-7 default
    result = linprog(
        -cost, A_ub=upper, b_ub=[budget], A_eq=equal, b_eq=[0.0], bounds=bounds, method="highs", options=tight
    )
    assert result.success
    return float(probabilities @ values - result.fun)


@hypothesis.settings(max_examples=200, deadline=None, derandomize=True)
@hypothesis.given(
    k=st.integers(1, 8), seed=st.integers(0, 2**32 - 1), budget=st.floats(0.0, 1.0), adversarial=st.integers(0, 255)
)
def test_the_band_moves_probability_as_the_worst_case_linear_program_does(k, seed, budget, adversarial):
    rng = np.random.default_rng(seed)
    values = rng.choice([0.0, 0.25, 0.5, 1.0], size=k) if seed % 2 else rng.random(k)
    probabilities = rng.dirichlet(np.full(k, 0.7))
    marked = (adversarial >> np.arange(k)) & 1 == 1
    landings = np.arange(k, dtype=np.int64)
    ours = robust_expectation(values, landings, probabilities, marked, budget, np.zeros(landings.size, dtype=bool))
    assert ours == pytest.approx(linear_program_worst_case(values, probabilities, marked, budget), abs=1e-9)


def test_padding_slots_count_for_nothing():
    values = np.array([0.0, 1.0])
    landings = np.array([0, NO_LANDING, 1])
    probabilities = np.array([0.5, 0.0, 0.5])
    adversarial = np.array([False, True, True])
    taken = np.zeros(landings.size, dtype=bool)
    assert robust_expectation(values, landings, probabilities, adversarial, 0.2, taken) == pytest.approx(0.7)
    assert robust_expectation(values, landings, probabilities, adversarial, 0.0, taken) == pytest.approx(0.5)


def test_a_horizon_below_one_is_refused():
    outcomes = regression_outcomes(np.zeros((1, 4), dtype=np.int64), 0.0, 1, 1)
    with pytest.raises(ValueError, match="horizon must be at least 1"):
        risks_of(outcomes, np.zeros(1, dtype=bool), np.zeros(1, dtype=bool), 0)
