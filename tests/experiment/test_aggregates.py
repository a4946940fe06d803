"""The rliable-style aggregates against values worked out by hand on a 3-env fixture."""

from __future__ import annotations

import numpy as np
import pytest

from fearfield_skrl.experiment.results.aggregates import (
    interquartile_mean,
    normalised,
    normalised_iqm_interval,
    performance_profile,
    pooled_iqm,
    probability_of_improvement,
    probability_of_improvement_interval,
    verdict,
)

A = {"e1": np.array([0.0, 1.0]), "e2": np.array([2.0]), "e3": np.array([1.0, 1.0])}
B = {"e1": np.array([1.0]), "e2": np.array([1.0, 3.0]), "e3": np.array([1.0, 0.0])}
Q = {"e1": np.array([2.0, 2.0]), "e2": np.array([4.0]), "e3": np.array([0.0, 0.0])}


def test_probability_of_improvement_by_hand():
    # e1: 0 < 1 (1), 1 = 1 (1/2): 0.75; e2: 2 > 1 (0), 2 < 3 (1): 0.5; e3: 1 = 1, 1 > 0, twice: 0.25
    assert probability_of_improvement(A, B) == pytest.approx((0.75 + 0.5 + 0.25) / 3)
    assert probability_of_improvement(B, A) == pytest.approx(1 - (0.75 + 0.5 + 0.25) / 3)  # the pairs' complement


def test_interquartile_mean_by_hand():
    assert interquartile_mean(np.array([100.0, 0, 1, 2, 3, 4, 5, 50])) == pytest.approx((2 + 3 + 4 + 5) / 4)
    assert pooled_iqm(A) == pytest.approx(1.0)  # [0, 1, 1, 1, 2] without one at each end


def test_normalised_by_the_references_mean_per_env():
    scaled = normalised(A, Q)
    assert scaled["e1"].tolist() == [0.0, 0.5] and scaled["e2"].tolist() == [0.5]
    assert scaled["e3"].tolist() == [1.0, 1.0]  # Q-learning's mean is 0 there: absolute


def test_performance_profile_by_hand():
    # pooled A: 0, 1, 2, 1, 1
    assert performance_profile(A, np.array([0.0, 0.5, 1.0, 2.0])).tolist() == [0.2, 0.2, 0.8, 1.0]


def test_the_intervals_resample_within_each_env():
    # within each env every trial of a side scores alike, so every stratified resample gives the point value;
    # a bootstrap pooling the envs would move trials between them and spread
    a, b = {"e1": np.array([0.0]), "e2": np.array([5.0, 5.0])}, {"e1": np.ones(3), "e2": np.array([0.0])}
    assert probability_of_improvement(a, b) == 0.5
    assert probability_of_improvement_interval(a, b, 200) == (0.5, 0.5)
    reference = {"e1": np.array([2.0, 2.0]), "e2": np.array([10.0])}
    assert pooled_iqm(normalised(a, reference)) == pytest.approx(1 / 3)  # [0, 0.5, 0.5]: 3 values, none cut
    assert normalised_iqm_interval(a, reference, 200) == pytest.approx((1 / 3, 1 / 3))


def test_the_iqm_interval_trims_the_pooled_values():
    one_trial_each = {f"e{i}": np.array([value]) for i, value in enumerate([0.0, 1.0, 2.0, 10.0])}
    ones = {env: np.ones(2) for env in one_trial_each}
    assert normalised_iqm_interval(one_trial_each, ones, 100) == (1.5, 1.5)  # [1, 2] of [0, 1, 2, 10]


def test_the_intervals_hold_the_point_value_and_stay_in_range():
    low, high = probability_of_improvement_interval(A, B, 2000)
    assert 0.0 <= low < probability_of_improvement(A, B) < high <= 1.0
    low, high = normalised_iqm_interval(A, Q, 2000)
    assert low <= pooled_iqm(normalised(A, Q)) <= high and low < high


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        ([0, 0, 0, 0, 1], [5, 6, 5, 7, 6], "holds"),
        ([5, 6, 5, 7, 6], [0, 0, 0, 0, 1], "fails"),
        ([0, 3, 1, 2, 0], [1, 2, 0, 3, 1], "within noise"),
        ([0, 0, 0, 1, 0, 0], [0, 1, 0, 0, 0, 0], "within noise"),  # an interval around 0 that ends below 1
        ([0, 0, 0], [0, 0, 0], "equal"),
    ],
)
def test_verdicts(a, b, expected):
    assert verdict(np.array(a), np.array(b), resamples=500) == expected


def test_the_normalised_iqm_interval_resamples_its_reference():
    # every trial scores 1, so only the reference's resampling can move the interval: its resampled mean is
    # 1, 2 or 3 (each extreme with probability 1/4), which scales the IQM to 1, 1/2 or 1/3
    scores, reference = {"e1": np.ones(4)}, {"e1": np.array([1.0, 3.0])}
    assert pooled_iqm(normalised(scores, reference)) == pytest.approx(0.5)
    assert normalised_iqm_interval(scores, reference, 2000) == pytest.approx((1 / 3, 1.0))


ONE_HOLE = np.r_[1.0, np.zeros(19)]


@pytest.mark.parametrize(("a", "b"), [(np.zeros(20), ONE_HOLE), (ONE_HOLE, np.zeros(20))])
def test_a_verdict_whose_interval_touches_zero_is_within_noise(a, b):
    # a resample of the side with one hole draws no hole with probability (19/20)^20 = 0.36, so one end of the
    # difference's interval is exactly 0: not evidence either way
    assert verdict(a, b, resamples=2000) == "within noise"
