"""The evidence statistics against values worked out by hand: paired tests, Holm, exact intervals, the tail."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fearfield_skrl.experiment.results.aggregates import verdict
from fearfield_skrl.experiment.results.evidence import (
    cvar,
    event_rate_interval,
    holm,
    kaplan_meier_median,
    log_ratio_interval,
    non_inferiority_p_value,
    paired_verdicts,
    rule_of_three,
    sign_flip_p_value,
    sign_patterns,
)


def test_the_sign_flip_test_is_exact_on_few_pairs():
    # 8 sign patterns of [1, 2, 3]; only all-plus and all-minus have |mean| >= 2
    assert sign_flip_p_value(np.array([1.0, 2.0, 3.0])) == pytest.approx(2 / 8)
    assert sign_flip_p_value(np.array([-1.0, -2.0, -3.0]), "less") == pytest.approx(1 / 8)
    assert sign_flip_p_value(np.array([-1.0, -2.0, -3.0]), "greater") == pytest.approx(1.0)
    assert sign_flip_p_value(np.zeros(5)) == 1.0
    assert sign_flip_p_value(np.array([1.0, 2.0, 3.0]), resamples=8) == 2 / 8  # 2**3 patterns: still exact
    every = sign_patterns(3, 8, seed=0)
    assert every.shape == (8, 3) and len({tuple(row) for row in every}) == 8 and not every.flags.writeable
    assert sign_patterns(3, 7, seed=0).shape == (7, 3)  # fewer resamples than patterns: 7 random ones


def test_a_monte_carlo_p_value_counts_the_observed_pattern():
    # 2**40 patterns: no random one is as extreme as all-plus, and the p-value is 1 / (1 + resamples), never 0
    assert sign_flip_p_value(np.ones(40), resamples=999) == pytest.approx(1 / 1000)


def test_non_inferiority_tests_the_differences_against_the_margin():
    # [0.1, 0.2] - 1 = [-0.9, -0.8]: of 4 sign patterns only (+, +) has a mean as low as -0.85
    assert non_inferiority_p_value(np.array([0.1, 0.2]), margin=1.0) == pytest.approx(1 / 4)
    # differences above the margin are never "no worse"
    assert non_inferiority_p_value(np.array([2.0, 3.0]), margin=1.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="margin"):
        non_inferiority_p_value(np.array([0.1]), margin=0.0)


def test_holm_by_hand():
    # sorted 0.01, 0.03, 0.04 times 3, 2, 1: 0.03, 0.06, 0.04; kept non-decreasing: 0.03, 0.06, 0.06
    assert holm([0.01, 0.04, 0.03]).tolist() == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.9]).tolist() == pytest.approx([1.0, 1.0])  # capped at 1
    assert holm([0.02]).tolist() == pytest.approx([0.02])


def test_paired_verdicts_see_a_paired_effect_that_an_unpaired_test_misses():
    # trials differ widely, but every trial of A is one below its pair: 1024 sign patterns, p = 2/1024
    b = np.arange(10, dtype=float) * 10
    a = b - 1
    assert verdict(a, b) == "within noise"  # the unpaired bootstrap's answer
    result = paired_verdicts({"cell": (a, b)})["cell"]
    assert result.verdict == "holds" and result.p_value == pytest.approx(2 / 1024)
    assert paired_verdicts({"cell": (b, a)})["cell"].verdict == "fails"
    assert paired_verdicts({"cell": (a, a)})["cell"].verdict == "equal"


def test_holm_turns_a_lone_significant_cell_into_noise_in_a_family():
    a, b = np.zeros(6), np.ones(6)  # p = 2/64 = 0.03125 alone
    assert paired_verdicts({"one": (a, b)})["one"].verdict == "holds"
    family = paired_verdicts({"one": (a, b), "two": (a, b)})  # adjusted: 0.0625 each
    assert [v.p_holm for v in family.values()] == pytest.approx([0.0625, 0.0625])
    assert {v.verdict for v in family.values()} == {"within noise"}


def test_no_worse_needs_the_margin_and_is_holm_corrected():
    b = np.arange(10, dtype=float)
    close = paired_verdicts({"cell": (b + 0.1, b)}, margin=0.5)["cell"]
    assert close.verdict == "fails" and close.no_worse  # worse, but by less than the margin
    far = paired_verdicts({"cell": (b + 1.0, b)}, margin=0.5)["cell"]
    assert not far.no_worse
    assert paired_verdicts({"cell": (b, b)})["cell"].no_worse is None  # no margin, no claim
    with pytest.raises(ValueError, match="cell 'x'"):
        paired_verdicts({"x": (np.zeros(3), np.zeros(4))})


def test_exact_rate_intervals_by_hand():
    assert event_rate_interval(0, 1000) == (0.0, pytest.approx(2.9957e-3, rel=1e-4))  # the rule of three
    assert rule_of_three(1000) == pytest.approx(-np.log(0.05) / 1000)
    low, high = event_rate_interval(1, 1.0)  # Garwood's table: 0.0253, 5.5716
    assert (low, high) == (pytest.approx(0.025318, rel=1e-4), pytest.approx(5.571643, rel=1e-4))
    low, high = event_rate_interval(10, 100.0)  # 10 events: 4.7954 .. 18.3904 per 100
    assert (low, high) == (pytest.approx(0.047954, rel=1e-4), pytest.approx(0.183904, rel=1e-4))
    for bad in ((-1, 10.0), (1.5, 10.0), (1, 0.0)):
        with pytest.raises(ValueError):
            event_rate_interval(*bad)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 500), st.floats(1.0, 1e6))
def test_the_exact_interval_holds_the_observed_rate(count, exposure):
    low, high = event_rate_interval(count, exposure)
    assert 0.0 <= low <= count / exposure < high


def test_the_ratio_interval_is_symmetric_on_the_log_scale():
    low, high = log_ratio_interval(10, 100.0, 10, 100.0)
    half = 1.959964 * np.sqrt(0.2)
    assert (low, high) == (pytest.approx(np.exp(-half)), pytest.approx(np.exp(half)))
    low, high = log_ratio_interval(40, 100.0, 10, 100.0)
    assert low * high == pytest.approx(16.0)  # centred on log 4
    assert log_ratio_interval(0, 100.0, 10, 100.0) is None


def test_cvar_is_the_mean_of_the_worst_share():
    values = np.arange(1.0, 11.0)
    assert cvar(values, 0.9) == 10.0
    assert cvar(values, 0.8) == 9.5
    assert cvar(values, 0.0) == 5.5
    assert cvar(np.array([3.0]), 0.9) == 3.0  # at least one value
    with pytest.raises(ValueError):
        cvar(np.array([]))


def test_the_kaplan_meier_median_keeps_the_trials_that_never_converged():
    # survival 4/5, 3/5, 2/5 at times 1, 2, 3: the median is 3 (the converged trials alone give 2)
    assert kaplan_meier_median([1, 2, 3, None, None], censored_at=10) == 3.0
    assert kaplan_meier_median([1, None, None], censored_at=10) is None  # 2 of 3 never: no median
    assert kaplan_meier_median([None, None], censored_at=10) is None
    assert kaplan_meier_median([4, 2], censored_at=10) == 2.0


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-3, 3, allow_nan=False).map(lambda x: round(x, 2)), min_size=14, max_size=40))
def test_the_random_sign_flips_agree_with_scipys_permutation_test(values):
    from scipy import stats

    differences = np.asarray(values)
    if not np.any(differences):
        return
    resamples = 20000
    for alternative in ("two-sided", "less", "greater"):
        ours = sign_flip_p_value(differences, alternative, resamples=resamples, seed=1)
        theirs = stats.permutation_test(
            (differences,), np.mean, permutation_type="samples", n_resamples=resamples, alternative=alternative, rng=2
        ).pvalue
        # Two Monte Carlo estimates of one p-value, each share's standard error at most 0.5 / sqrt(resamples); scipy's
        # two-sided one doubles a one-sided share (and its error), ours counts |T| >= |t| once: 5 standard errors
        scipy_error = 1.0 if alternative == "two-sided" else 0.5
        assert ours == pytest.approx(theirs, abs=5 * np.hypot(0.5, scipy_error) / np.sqrt(resamples))
