"""Q updates, epsilon and tie-breaking against hand-computed values."""

import numpy as np
import pytest

from fearfield_skrl.random_streams import stream_keys, uniforms
from fearfield_skrl.shield.selection import (
    argmax_random_ties,
    block_penalty,
    epsilon_at,
    epsilon_greedy,
    shield_proposal,
    td_step,
    td_target,
)


def test_terminal_transition_does_not_bootstrap():
    target = td_target(np.array([-100.0]), np.array([5.0]), np.array([True]), 0.999)
    assert target[0] == pytest.approx(-100.0)
    # Q(s,a) = 2: 2 + 0.4 * (-100 - 2) = -38.8
    assert td_step(np.array([2.0]), target, 0.4).item() == pytest.approx(-38.8)


def test_truncated_transition_bootstraps():
    target = td_target(np.array([-0.01]), np.array([5.0]), np.array([False]), 0.999)
    assert target[0] == pytest.approx(-0.01 + 0.999 * 5.0)  # 4.985
    assert td_step(np.array([1.0]), target, 0.4).item() == pytest.approx(1.0 + 0.4 * 3.985)  # 2.594


def test_block_penalties():
    tiers = np.array([0.0, 0.5])
    assert block_penalty(tiers, -10.0, -2.0).tolist() == [-10.0, -2.0]


@pytest.mark.parametrize(("step", "expected"), [(0, 0.4), (1000, 0.35), (7999, 0.00005), (8000, 0.0), (20000, 0.0)])
def test_epsilon_schedule(step, expected):
    assert epsilon_at(np.array([step]), 0.4, 5e-5, 0.0).item() == pytest.approx(expected, abs=1e-12)


def test_epsilon_is_one_for_the_random_steps_and_zero_outside_training():
    steps = np.array([0, 4, 5, 6])
    assert epsilon_at(steps, 0.4, 0.01, 0.0, 5).tolist() == pytest.approx([1.0, 1.0, 0.35, 0.34])
    assert epsilon_at(steps, 0.4, 0.01, 0.0, 5, False).tolist() == [0.0] * 4


def test_ties_are_broken_uniformly():
    draws = uniforms(stream_keys(0, np.arange(1), "explore"), 0, 4 * 8000).reshape(8000, 4)
    picks = argmax_random_ties(np.zeros((8000, 4)), draws)
    counts = np.bincount(picks, minlength=4).tolist()
    assert all(1800 < c < 2200 for c in counts), counts  # 2000 +- ~4.5 sigma
    # only tied maxima can be picked
    rows = np.broadcast_to(np.array([[0.0, 1.0, 1.0, -1.0]]), (8000, 4))
    assert set(argmax_random_ties(rows, draws).tolist()) == {1, 2}


def test_epsilon_greedy_explores_with_probability_epsilon():
    draws = np.array([[0.1, 0.9], [0.5, 0.1]])
    q = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    actions = epsilon_greedy(q, np.array([0.3, 0.3]), draws, np.zeros((2, 4)))
    assert actions.tolist() == [3, 1]  # env 0 explores (0.1 < 0.3): floor(0.9 * 4) = 3; env 1 greedy


EVEN = np.zeros((3, 4), np.int64)
"""Every action equally clear of unsafe tiles: no fallback tie broken by distance (the paper's rule)."""


def test_shield_keeps_safe_proposals_and_replaces_blocked_ones():
    tiers = np.array([[1.0, 0.0, 1.0, 0.5], [0.0, 0.5, 0.5, 0.0], [0.0, 0.0, 0.0, 0.0]])
    q = np.array([[0.0, 9.0, 1.0, 5.0], [3.0, 1.0, 2.0, 0.0], [0.0, 0.0, 2.0, 0.0]])
    proposal = np.array([1, 0, 0])
    blocked = np.array([True, True, True])
    action, fallback = shield_proposal(proposal, blocked, tiers, tiers, EVEN, q, np.zeros((3, 4)))
    # env 0: best T'=1 action is 2; env 1: no T'=1, best of tier 0.5 is 2; env 2: all unsafe, highest Q is 2
    assert action.tolist() == [2, 2, 2]
    assert fallback.tolist() == [False, True, True]
    action, fallback = shield_proposal(proposal, np.zeros(3, dtype=bool), tiers, tiers, EVEN, q, np.zeros((3, 4)))
    assert action.tolist() == [1, 0, 0] and not fallback.any()


def test_epsilon_is_a_strict_probability():
    q = np.array([[0.0, 1.0, 0.0, 0.0]] * 3)
    draws = np.array([[0.0, 0.9], [0.3, 0.9], [0.29999, 0.9]])
    # epsilon 0 never explores, not even on a draw of 0; a draw equal to epsilon does not explore
    actions = epsilon_greedy(q, np.array([0.0, 0.3, 0.3]), draws, np.zeros((3, 4)))
    assert actions.tolist() == [1, 1, 3]


def test_equal_priorities_go_to_the_first_tied_index():
    assert argmax_random_ties(np.zeros((1, 4), dtype=np.float32), np.full((1, 4), 0.5)).tolist() == [0]
    values = np.array([[1.0, 3.0, 3.0, 0.0]], dtype=np.float32)
    assert argmax_random_ties(values, np.array([[0.9, 0.7, 0.7, 0.9]])).tolist() == [1]  # of the tied maxima
