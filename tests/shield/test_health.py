"""The health monitor's three signals at their thresholds, by hand, and its warning, once per trial."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import poisson

from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE
from fearfield_skrl.shield.health import (
    ALLOWED,
    BAND,
    BAND_SHARE,
    CALIBRATION,
    CALIBRATION_LEVEL,
    CHECK_EVERY,
    FALLBACK,
    FALLBACK_CALIBRATION,
    FALLBACK_SHARE,
    HAZARD_MEMORY,
    IN_FALLBACK,
    NOTHING_LEFT,
    PROBABILISTIC_MODEL,
    RISK_FLOOR,
    HealthState,
    ShieldHealthWarning,
    band_share,
    check_health,
    first_retrain,
    observe_health,
    poisson_tail,
    warn_new_flags,
)

SAFE_TIERS = np.full((1, 10, 4), SAFE, dtype=np.float32)
"""A trial's tiers with no band (every pair open)."""


def window_of(steps: int, fallback_at=(), unsafe_at=(), risk: float = 0.0) -> tuple[HealthState, np.ndarray]:
    """One trial's monitor (window ``steps``) after ``steps`` steps: fallbacks at ``fallback_at``, unsafe
    outcomes at ``unsafe_at``, every other step allowed; every step with the model's ``risk``; and its step
    count."""
    health = HealthState.zeros(1, steps)
    fallbacks, count = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
    fallback_at, unsafe_at = set(fallback_at), set(unsafe_at)
    for t in range(steps):
        fallbacks[0] += t in fallback_at
        count[0] = t + 1
        tier = np.array([FEAR_FIELD if t in fallback_at else SAFE], dtype=np.float32)
        observe_health(health, fallbacks, np.array([True]), count, tier, np.array([risk], np.float32),
                       np.array([t in unsafe_at]))  # fmt: skip
    return health, count


def signals_after(health: HealthState, count: np.ndarray, tiers: np.ndarray = SAFE_TIERS) -> int:
    flagged = np.zeros(1, dtype=np.int64)
    check_health(health, count, np.array([True]), tiers, flagged)
    assert flagged[0] == (health.signals[0] != 0)
    return int(health.signals[0])


def test_the_fallback_signal_trips_above_its_share_of_the_window_with_an_unsafe_event_in_it():
    window = 200
    at_threshold = int(FALLBACK_SHARE * window)  # 180 of 200: not above
    last = [window - 1]  # one unsafe landing on an allowed step: too few for either calibration test to reject
    assert signals_after(*window_of(window, range(at_threshold), unsafe_at=last)) == 0
    assert signals_after(*window_of(window, range(at_threshold + 1), unsafe_at=last)) == FALLBACK
    assert signals_after(*window_of(window, range(window))) == 0  # every step a fallback, none unsafe: caution


def test_the_window_slides_old_fallbacks_out():
    window = 200
    health, count = window_of(window, range(at := int(FALLBACK_SHARE * window) + 1))
    assert health.steps_of[0, IN_FALLBACK] == at
    fallbacks = np.array([at], dtype=np.int64)
    for t in range(window, window + 10):  # ten allowed steps overwrite the ten oldest fallbacks
        count[0] = t + 1
        observe_health(health, fallbacks, np.array([True]), count, np.array([SAFE], np.float32),
                       np.zeros(1, np.float32), np.array([False]))  # fmt: skip
    assert health.steps_of[0, IN_FALLBACK] == at - 10 == (health.kind_ring[0] == IN_FALLBACK).sum()
    assert health.steps_of[0].sum() == window


def test_the_window_slides_old_unsafe_events_and_risks_out():
    window = 100
    health, count = window_of(window, unsafe_at=range(7), risk=0.01)
    assert health.unsafe_of[0, ALLOWED] == 7 and math.isclose(health.risk_of[0, ALLOWED], 1.0, rel_tol=1e-6)
    for t in range(window, window + 7):
        count[0] = t + 1
        observe_health(health, np.zeros(1, np.int64), np.array([True]), count, np.array([SAFE], np.float32),
                       np.array([0.03], np.float32), np.array([False]))  # fmt: skip
    assert health.unsafe_of[0, ALLOWED] == 0
    assert math.isclose(health.risk_of[0, ALLOWED], 93 * 0.01 + 7 * 0.03, rel_tol=1e-6)


def test_the_band_signal_trips_when_the_band_covers_more_than_its_share_at_every_check_of_a_window():
    """40 open pairs: 36 in the band is 0.9 (not above), 37 is above; the signal needs window / CHECK_EVERY
    checks in a row above, and an unsafe event in the window."""
    tiers = np.full((1, 11, 4), SAFE, dtype=np.float32)
    tiers[0, 10] = UNSAFE  # 4 pairs the model calls unsafe: not counted
    below, above = tiers.copy(), tiers.copy()
    below.reshape(1, -1)[0, :36] = FEAR_FIELD
    above.reshape(1, -1)[0, :37] = FEAR_FIELD
    assert band_share(below[0]) == BAND_SHARE and band_share(above[0]) > BAND_SHARE
    window = 2 * CHECK_EVERY
    health, count = window_of(window, unsafe_at=[5])
    assert signals_after(health, count, below) == 0
    count[0] += CHECK_EVERY
    assert signals_after(health, count, below) == 0
    health, count = window_of(window, unsafe_at=[5])
    assert signals_after(health, count, above) == 0  # one check above: half a window
    count[0] += CHECK_EVERY
    assert signals_after(health, count, above) == BAND
    health, count = window_of(window)  # a band over everything that keeps the trial safe
    assert signals_after(health, count, above) == 0
    count[0] += CHECK_EVERY
    assert signals_after(health, count, above) == 0


def test_the_calibration_signal_is_a_poisson_test_of_unsafe_events_on_allowed_steps():
    """1000 allowed steps predicted safe (risk 0, floored at 0.001) expect 1 unsafe event: P(N >= 6) =
    5.9e-4 is above the level 1e-4, P(N >= 7) = 8.3e-5 below."""
    tail = {u: 1 - math.exp(-1) * sum(1 / math.factorial(k) for k in range(u)) for u in (6, 7)}
    assert tail[7] < CALIBRATION_LEVEL < tail[6]
    window = 1000
    assert signals_after(*window_of(window, unsafe_at=range(6))) == 0
    assert signals_after(*window_of(window, unsafe_at=range(7))) == CALIBRATION
    health, _ = window_of(window, unsafe_at=range(7))
    assert math.isclose(health.risk_of[0, ALLOWED], window * RISK_FLOOR)


def test_the_fallbacks_are_tested_apart_from_the_allowed_steps():
    """100 fallbacks predicted safe expect 0.1 unsafe events: P(N >= 3) = 1.5e-4 is above the level, P(N >= 4)
    = 3.8e-6 below; the allowed steps' test does not see them."""
    tail = {u: 1 - math.exp(-0.1) * sum(0.1**k / math.factorial(k) for k in range(u)) for u in (3, 4)}
    assert tail[4] < CALIBRATION_LEVEL < tail[3]
    window = 1000
    assert signals_after(*window_of(window, fallback_at=range(100), unsafe_at=range(3))) == 0
    assert signals_after(*window_of(window, fallback_at=range(100), unsafe_at=range(4))) == FALLBACK_CALIBRATION
    assert signals_after(*window_of(window, fallback_at=range(50), unsafe_at=range(50))) == FALLBACK_CALIBRATION


def test_a_predicted_risk_raises_the_expected_count():
    window = 1000
    assert signals_after(*window_of(window, unsafe_at=range(0, 1000, 50), risk=0.02)) == 0  # 20 of 20 expected
    assert signals_after(*window_of(window, unsafe_at=range(0, 1000, 20), risk=0.02)) == CALIBRATION  # 50 of 20


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 3000), st.floats(0.001, 2000))
def test_poisson_tail_is_scipys(count, mean):
    expected = poisson.sf(count - 1, mean)
    assert math.isclose(poisson_tail(count, mean), expected, rel_tol=1e-9, abs_tol=1e-13)


def test_checks_come_every_check_every_steps_once_the_window_is_full_and_stop_once_flagged():
    window = 200
    health, count = window_of(window, range(window), unsafe_at=[0])
    count[0] = window - CHECK_EVERY
    assert signals_after(health, count) == 0  # before the window is full
    count[0] = window + 1
    assert signals_after(health, count) == 0  # not a check step
    count[0] = window
    flagged = np.zeros(1, dtype=np.int64)
    check_health(health, count, np.array([False]), SAFE_TIERS, flagged)
    assert flagged[0] == 0  # not stepping
    assert signals_after(health, count) == FALLBACK and health.first_step[0] == window
    count[0] = window + CHECK_EVERY
    check_health(health, count, np.array([True]), SAFE_TIERS, flagged)
    assert flagged[0] == 0 and health.first_step[0] == window  # flagged once


def test_an_off_monitor_does_nothing():
    health = HealthState.zeros(1, 0)
    flagged = np.zeros(1, dtype=np.int64)
    observe_health(health, np.ones(1, np.int64), np.array([True]), np.ones(1, np.int64),
                   np.zeros(1, np.float32), np.zeros(1, np.float32), np.array([True]))  # fmt: skip
    check_health(health, np.array([CHECK_EVERY]), np.array([True]), SAFE_TIERS, flagged)
    assert flagged[0] == 0 and health.signals[0] == 0


def test_a_flagged_trial_is_warned_for_once_naming_it_its_signals_and_what_to_try():
    health = HealthState.zeros(3, 10)
    health.signals[[0, 2]] = [FALLBACK | CALIBRATION, BAND]
    health.first_step[[0, 2]] = [3000, 4200]
    trials = np.array([7, 8, 9])
    with pytest.warns(ShieldHealthWarning) as caught:
        assert warn_new_flags(health, trials, "fear_field") == 2
    messages = [str(w.message) for w in caught]
    assert "fear_field trial 7" in messages[0] and "step 3000" in messages[0]
    assert "fallback, calibration" in messages[0] and "hazard_memory=True" in messages[0]
    assert "trial 9" in messages[1] and "(band)" in messages[1]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert warn_new_flags(health, trials, "fear_field") == 0


def test_a_warning_suggests_only_the_settings_not_on_already():
    health = HealthState.zeros(2, 10)
    health.signals[:] = [CALIBRATION, BAND]
    health.first_step[:] = 3000
    with pytest.warns(ShieldHealthWarning) as caught:
        warn_new_flags(health, np.array([0, 1]), "fear_field", frozenset({PROBABILISTIC_MODEL}))
    calibration, band = (str(w.message) for w in caught)
    assert f"try {HAZARD_MEMORY}" in calibration and PROBABILISTIC_MODEL not in calibration
    assert NOTHING_LEFT in band and "try" not in band  # the band's one suggestion is on already


def test_a_step_run_outside_the_mask_without_a_fallback_is_in_neither_test():
    """A wrapper's agent may run an action with T' < 1 where a safe one existed: not allowed, not a fallback."""
    health = HealthState.zeros(1, 10)
    observe_health(health, np.zeros(1, np.int64), np.array([True]), np.ones(1, np.int64),
                   np.array([FEAR_FIELD], np.float32), np.zeros(1, np.float32), np.array([True]))  # fmt: skip
    assert health.steps_of[0].tolist() == [1, 0, 0] and health.unsafe_of[0].tolist() == [1, 0, 0]


def steps_to(health: HealthState, count: np.ndarray, until: int, unsafe_at=()) -> None:
    """Allowed steps of risk 0 for the one trial until its step count is ``until``, unsafe at ``unsafe_at``."""
    fallbacks = np.array([health.last_fallbacks[0]], dtype=np.int64)
    while count[0] < until:
        count[0] += 1
        observe_health(health, fallbacks, np.array([True]), count, np.array([SAFE], np.float32),
                       np.zeros(1, np.float32), np.array([count[0] - 1 in unsafe_at]))  # fmt: skip


def test_a_first_retrain_before_the_window_filled_restarts_it():
    window = 200
    health, count = HealthState.zeros(1, window), np.zeros(1, dtype=np.int64)
    steps_to(health, count, window - 1, unsafe_at=range(100, 199, 20))  # 5 unsafe landings predicted safe
    assert health.unsafe_of[0, ALLOWED] == 5
    first_retrain(health, np.array([0]), count.copy())
    assert health.started[0] == window - 1
    assert health.unsafe_of[0].sum() == health.steps_of[0].sum() == 0 and health.risk_of[0].sum() == 0.0
    steps_to(health, count, window)
    assert health.steps_of[0, ALLOWED] == 1 and health.kind_ring[0, 0] == ALLOWED  # the new window's first slot
    steps_to(health, count, 300, unsafe_at=range(210, 300, 20))  # 5 more, in the new window
    assert signals_after(health, count) == 0  # 101 steps in: not checked yet (either 5 would trip a check)
    steps_to(health, count, 400)
    assert health.unsafe_of[0, ALLOWED] == health.unsafe_of[0].sum() == 5  # the new window's, and no more given back
    assert math.isclose(health.risk_of[0].sum(), window * RISK_FLOOR)  # its 200 steps' predicted risks, no fewer
    assert signals_after(health, count) == CALIBRATION  # a full window


def test_a_first_retrain_after_the_window_filled_keeps_what_led_to_it():
    health, count = window_of(200, unsafe_at=range(100, 199, 20))
    first_retrain(health, np.array([0]), count.copy())
    assert health.started[0] == 0 and health.unsafe_of[0, ALLOWED] == 5
    assert signals_after(health, count) == CALIBRATION
