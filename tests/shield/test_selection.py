"""Q updates, epsilon and tie-breaking against hand-computed values."""

import numpy as np
import pytest
import torch

from fearfield_skrl.random_streams import stream_keys, uniforms
from fearfield_skrl.shield.selection import (
    argmax_random_ties,
    block_penalty,
    epsilon_at,
    epsilon_greedy,
    q_learning_target,
    shield_proposal,
    td_step,
)


def test_terminal_transition_does_not_bootstrap():
    target = q_learning_target(
        torch.tensor([-100.0]), torch.tensor([[1.0, 5.0, 2.0, 0.0]]), torch.tensor([True]), 0.999
    )
    assert target.item() == pytest.approx(-100.0)
    # Q(s,a) = 2: 2 + 0.4 * (-100 - 2) = -38.8
    assert td_step(torch.tensor([2.0]), target, 0.4).item() == pytest.approx(-38.8)


def test_truncated_transition_bootstraps():
    target = q_learning_target(
        torch.tensor([-0.01]), torch.tensor([[1.0, 5.0, 2.0, 0.0]]), torch.tensor([False]), 0.999
    )
    assert target.item() == pytest.approx(-0.01 + 0.999 * 5.0)  # 4.985
    assert td_step(torch.tensor([1.0]), target, 0.4).item() == pytest.approx(1.0 + 0.4 * 3.985)  # 2.594


def test_block_penalties():
    tiers = torch.tensor([0.0, 0.5])
    assert block_penalty(tiers, -10.0, -2.0).tolist() == [-10.0, -2.0]


@pytest.mark.parametrize(("step", "expected"), [(0, 0.4), (1000, 0.35), (7999, 0.00005), (8000, 0.0), (20000, 0.0)])
def test_epsilon_schedule(step, expected):
    assert epsilon_at(torch.tensor([step]), 0.4, 5e-5, 0.0).item() == pytest.approx(expected, abs=1e-12)


def test_ties_are_broken_uniformly():
    draws = torch.from_numpy(uniforms(stream_keys(0, np.arange(1), "explore"), 0, 4 * 8000).reshape(8000, 4))
    picks = argmax_random_ties(torch.zeros(8000, 4), draws)
    counts = torch.bincount(picks, minlength=4).tolist()
    assert all(1800 < c < 2200 for c in counts), counts  # 2000 +- ~4.5 sigma
    # only tied maxima can be picked
    rows = torch.tensor([[0.0, 1.0, 1.0, -1.0]]).expand(8000, -1)
    assert set(argmax_random_ties(rows, draws).tolist()) == {1, 2}


def test_epsilon_greedy_explores_with_probability_epsilon():
    draws = torch.tensor([[0.1, 0.9], [0.5, 0.1]])
    q = torch.tensor([[0.0, 1.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    actions = epsilon_greedy(q, torch.tensor([0.3, 0.3]), draws, torch.zeros(2, 4))
    assert actions.tolist() == [3, 1]  # env 0 explores (0.1 < 0.3): floor(0.9 * 4) = 3; env 1 greedy


def test_shield_keeps_safe_proposals_and_replaces_blocked_ones():
    tiers = torch.tensor([[1.0, 0.0, 1.0, 0.5], [0.0, 0.5, 0.5, 0.0], [0.0, 0.0, 0.0, 0.0]])
    q = torch.tensor([[0.0, 9.0, 1.0, 5.0], [3.0, 1.0, 2.0, 0.0], [0.0, 0.0, 2.0, 0.0]])
    proposal = torch.tensor([1, 0, 0])
    blocked = torch.tensor([True, True, True])
    action, fallback = shield_proposal(proposal, blocked, tiers, q, torch.zeros(3, 4))
    # env 0: best T'=1 action is 2; env 1: no T'=1, best of tier 0.5 is 2; env 2: all unsafe, highest Q is 2
    assert action.tolist() == [2, 2, 2]
    assert fallback.tolist() == [False, True, True]
    action, fallback = shield_proposal(proposal, torch.zeros(3, dtype=torch.bool), tiers, q, torch.zeros(3, 4))
    assert action.tolist() == [1, 0, 0] and not fallback.any()
