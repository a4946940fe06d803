"""Hazard memory's rule by hand: the Beta posterior, k failures blocked, one failure under a learnt slip not."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fearfield_skrl.agents import SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.agents.shield_runtime import ShieldRuntime
from fearfield_skrl.envs.maps import MAPS
from fearfield_skrl.envs.moves import NO_WALLS, clipped_move
from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.hazard_memory import (
    HAZARD,
    PRIOR_CEILING,
    PRIOR_FLOOR,
    HazardMemory,
    HazardSettings,
    apply_hazards,
    beta_survival,
    forget,
    forget_started,
    is_hazard,
    prior_mean,
    remember,
)
from fearfield_skrl.shield.selection import block_penalty

DEFAULTS = HazardSettings(strength=10.0, confidence=0.95, risk=0.05)
"""The config's defaults (``hazard_prior_strength``, ``hazard_confidence``, ``risk``)."""


def binomial_cdf(k: int, n: int, p: float) -> float:
    return sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(k + 1))


def beta_survival_by_quadrature(x: float, a: float, b: float, points: int = 400_000) -> float:
    """``P(X > x)`` for ``X ~ Beta(a, b)`` by the midpoint rule on ``(x, 1)`` (a slow, independent oracle)."""
    log_norm = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
    grid = x + (np.arange(points) + 0.5) * (1 - x) / points
    density = np.exp(log_norm + (a - 1) * np.log(grid) + (b - 1) * np.log1p(-grid))
    return float(density.sum() * (1 - x) / points)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.floats(0.001, 0.999))
def test_beta_survival_is_the_binomial_tail_for_integer_parameters(a, b, x):
    """``P(Beta(a, b) > x) = P(Binomial(a + b - 1, x) <= a - 1)``."""
    assert math.isclose(beta_survival(x, float(a), float(b)), binomial_cdf(a - 1, a + b - 1, x), abs_tol=1e-10)


def test_beta_survival_matches_quadrature_for_fractional_parameters():
    for x, a, b in [(0.05, 0.1, 9.9), (0.05, 2.1, 9.9), (0.05, 3.1, 9.9), (0.3, 0.5, 0.7), (0.9, 7.3, 1.2)]:
        assert math.isclose(beta_survival(x, a, b), beta_survival_by_quadrature(x, a, b), abs_tol=2e-5)


def test_an_action_the_model_calls_safe_is_blocked_after_three_failures_not_two():
    """The regression model's risk 0 is a prior mean of 0.01 (the floor): after f failures in f visits the
    posterior is Beta(0.1 + f, 9.9), and the action is a hazard where P(theta > 0.05) > 0.95."""
    posteriors = {f: beta_survival_by_quadrature(0.05, 0.1 + f, 9.9) for f in (1, 2, 3)}
    assert posteriors[2] < 0.95 < posteriors[3]  # by hand: k = 3
    assert [is_hazard(0.0, f, f, DEFAULTS) for f in (0, 1, 2, 3, 4)] == [False, False, False, True, True]


def test_one_failure_under_a_learnt_slip_of_one_in_ten_is_not_blocked_three_are():
    """A learnt risk of 0.1 is a prior Beta(1, 9), tested against max(delta, 0.1) = 0.1: one failure in one
    visit gives Beta(2, 9), P(theta > 0.1) = P(Bin(10, 0.1) <= 1) = 0.736; three in three give Beta(4, 9),
    P = P(Bin(12, 0.1) <= 3) = 0.974."""
    assert math.isclose(binomial_cdf(1, 10, 0.1), 0.9**10 + 10 * 0.1 * 0.9**9)
    assert binomial_cdf(1, 10, 0.1) < 0.95 < binomial_cdf(3, 12, 0.1)
    assert not is_hazard(0.1, 1, 1, DEFAULTS)
    assert not is_hazard(0.1, 2, 2, DEFAULTS)  # P(Bin(11, 0.1) <= 2) = 0.910
    assert is_hazard(0.1, 3, 3, DEFAULTS)


def test_visits_without_failure_weigh_against_a_hazard():
    """Three failures in 100 visits of a safe-called action: Beta(3.1, 106.9), P(theta > 0.05) well below 0.95."""
    assert beta_survival(0.05, 3.1, 106.9) < 0.5
    assert not is_hazard(0.0, 100, 3, DEFAULTS)
    assert is_hazard(0.0, 3, 3, DEFAULTS)


def test_a_stronger_prior_or_a_higher_confidence_needs_more_failures():
    assert not is_hazard(0.0, 3, 3, DEFAULTS._replace(strength=40.0))
    assert not is_hazard(0.0, 3, 3, DEFAULTS._replace(confidence=0.999))
    assert is_hazard(0.0, 3, 3, DEFAULTS._replace(risk=0.04))


def test_the_prior_mean_is_the_models_risk_between_the_floor_and_the_ceiling():
    assert [prior_mean(r) for r in (0.0, 0.005, 0.3, 0.995, 1.0)] == [PRIOR_FLOOR, PRIOR_FLOOR, 0.3, PRIOR_CEILING,
                                                                       PRIOR_CEILING]  # fmt: skip
    assert (PRIOR_FLOOR, PRIOR_CEILING) == (0.01, 0.99)


def test_without_a_failure_nothing_is_a_hazard():
    assert not any(is_hazard(risk, visits, 0, DEFAULTS) for risk in (0.0, 0.04, 0.5, 1.0) for visits in (0, 1, 50))


def test_apply_hazards_lowers_tier_and_safety_and_leaves_the_models_blocks():
    memory = HazardMemory.zeros(2, 3, 4)
    memory.visits[0, 1] = [3, 3, 3, 3]
    memory.failures[0, 1] = [3, 0, 3, 3]
    tiles = np.array([1, 1])
    tier_rows = np.array([[SAFE, SAFE, FEAR_FIELD, UNSAFE], [SAFE] * 4], dtype=np.float32)
    safety_rows = tier_rows.copy()
    risks = np.zeros((2, 3, 4), dtype=np.float32)
    apply_hazards(memory, DEFAULTS, tiles, tier_rows, safety_rows, risks)
    assert tier_rows.tolist() == [[HAZARD, SAFE, HAZARD, UNSAFE], [SAFE] * 4]
    assert safety_rows.tolist() == [[HAZARD, SAFE, HAZARD, UNSAFE], [SAFE] * 4]


def test_apply_hazards_caps_a_probabilistic_safety_at_the_hazard_tier():
    memory = HazardMemory.zeros(1, 1, 4)
    memory.visits[0, 0, 0] = memory.failures[0, 0, 0] = 5
    tier_rows = np.full((1, 4), SAFE, dtype=np.float32)
    safety_rows = np.array([[0.97, 0.97, 0.2, 0.97]], dtype=np.float32)
    apply_hazards(memory, DEFAULTS, np.array([0]), tier_rows, safety_rows, np.full((1, 1, 4), 0.03, np.float32))
    assert tier_rows[0].tolist() == [HAZARD, SAFE, SAFE, SAFE]
    assert np.allclose(safety_rows[0], [HAZARD, 0.97, 0.2, 0.97])


def test_an_action_the_model_blocks_keeps_its_tier_and_safety_whatever_it_did():
    """A probabilistic model's tier-0 action (risk 0.1 above delta) ranks by its own safety in a fallback."""
    memory = HazardMemory.zeros(1, 1, 4)
    memory.visits[0, 0, 2] = memory.failures[0, 0, 2] = 5
    tier_rows = np.array([[SAFE, SAFE, UNSAFE, SAFE]], dtype=np.float32)
    safety_rows = np.array([[0.97, 0.97, 0.9, 0.97]], dtype=np.float32)
    risks = np.array([[[0.03, 0.03, 0.1, 0.03]]], dtype=np.float32)
    apply_hazards(memory, DEFAULTS, np.array([0]), tier_rows, safety_rows, risks)
    assert is_hazard(0.1, 5, 5, DEFAULTS)
    assert tier_rows[0, 2] == UNSAFE and np.isclose(safety_rows[0, 2], 0.9)


def test_off_memory_changes_nothing():
    tier_rows = np.full((1, 4), SAFE, dtype=np.float32)
    apply_hazards(HazardMemory.zeros(1, 0, 4), DEFAULTS, np.array([0]), tier_rows, tier_rows.copy(),
                  np.zeros((1, 1, 4), np.float32))  # fmt: skip
    assert (tier_rows == SAFE).all()


def test_remember_counts_observed_visits_and_failures_and_forget_empties_a_trial():
    memory = HazardMemory.zeros(2, 3, 4)
    for _ in range(2):
        remember(memory, np.array([2, 2]), np.array([1, 1]), np.array([True, False]), np.array([True, True]))
    remember(memory, np.array([2, 2]), np.array([1, 1]), np.array([True, True]), np.array([False, True]))
    assert memory.visits[:, 2, 1].tolist() == [2, 3] and memory.failures[:, 2, 1].tolist() == [2, 1]
    forget(memory, np.array([0]))
    assert memory.visits[0].sum() == memory.failures[0].sum() == 0 and memory.visits[1].sum() == 3


def test_a_blocked_hazard_takes_the_shields_penalty():
    penalty = block_penalty(np.array([UNSAFE, HAZARD, FEAR_FIELD], dtype=np.float32), -10.0, -2.0)
    assert penalty.tolist() == [-10.0, -10.0, -2.0]


def test_forget_with_a_mask_empties_only_the_changed_entries_of_the_given_trials():
    memory = HazardMemory.zeros(2, 3, 4)
    memory.visits[:] = 2
    memory.failures[:] = 1
    changed = np.zeros((1, 3, 4), dtype=bool)
    changed[0, 2, 1] = changed[0, 0, 3] = True
    forget(memory, np.array([1]), changed)
    assert memory.visits[0].sum() == 24 and memory.failures[0].sum() == 12  # trial 0 not retrained
    assert memory.visits[1, 2, 1] == memory.failures[1, 0, 3] == 0
    assert memory.visits[1].sum() == 20 and memory.failures[1].sum() == 10  # the 10 unchanged entries kept
    forget(HazardMemory.zeros(2, 0, 0), np.array([1]), changed)  # memory off: nothing to empty


@pytest.mark.parametrize("forgets", ["retrain", "changed"])
def test_a_retrain_keeps_the_failures_of_the_moves_whose_prediction_it_left_alone_only_if_asked(forgets):
    cfg = SHIELDED_Q_LEARNING_CFG(method="fear_field", hazard_memory=True, hazard_forgets=forgets)
    runtime = ShieldRuntime(cfg, Grid(MAPS["paper10x10"]), seed=0, trials=np.arange(1), pretrain=True)
    adaptation, hazards = runtime.trial_state.adaptation, runtime.trial_state.hazards
    rng = np.random.default_rng(0)
    for slot in range(adaptation.buffer_actions.shape[1]):  # a buffer of stride-2 moves from random tiles
        tile, action = int(rng.integers(100)), int(rng.integers(4))
        adaptation.buffer_tiles[0, slot], adaptation.buffer_actions[0, slot] = tile, action
        adaptation.buffer_moves[0, slot] = clipped_move(tile, action, 2, 10, 10, NO_WALLS) - tile
    adaptation.buffer_written[0] = adaptation.buffer_actions.shape[1]
    hazards.visits[:] = 3
    hazards.failures[:] = 2
    before = runtime.tables.predicted_tiles[0].copy()
    runtime.retrain(np.array([0]))
    changed = runtime.tables.predicted_tiles[0] != before
    assert changed.any() and not changed.all()  # the retrain moved some predictions, not all
    assert (hazards.failures[0][changed] == 0).all() and (hazards.visits[0][changed] == 0).all()
    kept = hazards.failures[0][~changed]
    assert (kept == (2 if forgets == "changed" else 0)).all()


def test_forget_started_empties_the_trials_whose_adapting_began_on_this_step():
    memory = HazardMemory.zeros(3, 2, 4)
    memory.visits[:] = 5
    memory.failures[:] = 1
    forget_started(memory, np.array([False, True, False]), np.array([True, True, False]))
    assert memory.visits[0].sum() == memory.failures[0].sum() == 0  # started adapting: emptied
    assert memory.visits[1].sum() == 40 and memory.visits[2].sum() == 40  # already adapting, or not at all
    forget_started(HazardMemory.zeros(3, 0, 0), np.array([False] * 3), np.array([True] * 3))  # off: a no-op
