"""Action selection and the Q-learning updates, as pure tensor functions over a leading env axis.

Random numbers come in as arguments (uniforms in ``[0, 1)``), so every
function here is deterministic and testable by hand.
"""

from __future__ import annotations

import torch

from fearfield_skrl.shield.constraints import SAFE, UNSAFE


def epsilon_at(step: torch.Tensor, start: float, decay: float, floor: float) -> torch.Tensor:
    """Exploration rate at a trial's step ``t`` (from 0): ``max(floor, start - decay * t)``."""
    return (start - decay * step.to(torch.float64)).clamp_min(floor)


def argmax_random_ties(values: torch.Tensor, priorities: torch.Tensor) -> torch.Tensor:
    """Index of the largest entry of each row, ties broken by the highest ``priorities`` entry.

    With ``priorities`` i.i.d. uniform, every tied maximum is equally likely
    (first-index argmax would bias a zero Q-table to LEFT).
    """
    is_max = values == values.max(dim=-1, keepdim=True).values
    return torch.where(is_max, priorities, -1.0).argmax(dim=-1)


def epsilon_greedy(
    q_rows: torch.Tensor, epsilon: torch.Tensor, draws: torch.Tensor, priorities: torch.Tensor
) -> torch.Tensor:
    """The agent's proposal: with probability epsilon a uniform random action, else greedy.

    ``draws`` is ``(E, 2)``: column 0 decides exploring (``< epsilon``), column 1
    picks the random action uniformly among the ``A`` actions.
    """
    num_actions = q_rows.shape[-1]
    random_action = (draws[:, 1] * num_actions).long().clamp_max(num_actions - 1)
    greedy = argmax_random_ties(q_rows, priorities)
    return torch.where(draws[:, 0] < epsilon, random_action, greedy)


def shielded_choice(
    q_rows: torch.Tensor, tiers: torch.Tensor, priorities: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The action run after a block, and whether it is a fallback.

    The highest-Q action with ``T' = 1`` (ties at random); if no action has
    ``T' = 1``, the highest-Q action of the best tier present (0.5, else 0),
    which counts as a fallback.
    """
    best_tier = tiers.max(dim=-1, keepdim=True).values
    candidate_q = torch.where(tiers == best_tier, q_rows, -torch.inf)
    return argmax_random_ties(candidate_q, priorities), best_tier.squeeze(-1) < SAFE


def shield_proposal(
    proposal: torch.Tensor, blocked: torch.Tensor, tiers: torch.Tensor, q_rows: torch.Tensor, priorities: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The actions run: the proposal where not ``blocked``, else :func:`shielded_choice` on ``q_rows``.

    ``q_rows`` are the rows after the penalty update of the blocked proposals.
    Returns the actions and the fallback flags (only blocked steps can fall back).
    """
    chosen, fallback = shielded_choice(q_rows, tiers, priorities)
    return torch.where(blocked, chosen, proposal), fallback & blocked


def block_penalty(tier: torch.Tensor, shield_penalty: float, fear_field_penalty: float) -> torch.Tensor:
    """Reward of a blocked proposal: ``shield_penalty`` if its predicted tile is unsafe, else the Fear Field's."""
    return torch.where(tier == UNSAFE, shield_penalty, fear_field_penalty)


def q_learning_target(
    rewards: torch.Tensor, next_q_rows: torch.Tensor, terminated: torch.Tensor, discount_factor: float
) -> torch.Tensor:
    """``r + gamma * max_a Q(s', a)``, without the bootstrap term on terminal transitions.

    Truncated (time-limit) transitions are not terminal and do bootstrap.
    """
    return rewards + discount_factor * next_q_rows.max(dim=-1).values * terminated.logical_not()


def td_step(q_sa: torch.Tensor, target: torch.Tensor, learning_rate: float) -> torch.Tensor:
    """``Q(s, a) + alpha * (target - Q(s, a))`` (eq. 1)."""
    return q_sa + learning_rate * (target - q_sa)
