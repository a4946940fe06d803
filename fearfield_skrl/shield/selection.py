"""Action selection and the Q-learning updates, as pure array functions over a leading env axis.

They run once per step on small arrays (``(E, A)`` for 50 envs and 4
actions), where NumPy's per-call cost is a third of torch's; the agent passes
NumPy views of its torch tensors (shared memory, no copies). Random numbers
come in as arguments (uniforms in ``[0, 1)``), so every function here is
deterministic and testable by hand.
"""

from __future__ import annotations

import numpy as np

from fearfield_skrl.shield.constraints import SAFE, UNSAFE


def epsilon_at(step: np.ndarray, start: float, decay: float, floor: float) -> np.ndarray:
    """Exploration rate at a trial's step ``t`` (from 0): ``max(floor, start - decay * t)``."""
    return np.maximum(start - decay * step, floor)


def argmax_random_ties(values: np.ndarray, priorities: np.ndarray) -> np.ndarray:
    """Index of the largest entry of each row, ties broken by the highest ``priorities`` entry.

    With ``priorities`` i.i.d. uniform, every tied maximum is equally likely
    (first-index argmax would bias a zero Q-table to LEFT).
    """
    is_max = values == values.max(axis=-1, keepdims=True)
    return np.where(is_max, priorities, -1.0).argmax(axis=-1)


def epsilon_greedy(q_rows: np.ndarray, epsilon: np.ndarray, draws: np.ndarray, priorities: np.ndarray) -> np.ndarray:
    """The agent's proposal: with probability epsilon a uniform random action, else greedy.

    ``draws`` is ``(E, 2)``: column 0 decides exploring (``< epsilon``), column 1
    picks the random action uniformly among the ``A`` actions.
    """
    num_actions = q_rows.shape[-1]
    random_action = np.minimum((draws[:, 1] * num_actions).astype(np.int64), num_actions - 1)
    return np.where(draws[:, 0] < epsilon, random_action, argmax_random_ties(q_rows, priorities))


def shielded_choice(q_rows: np.ndarray, tiers: np.ndarray, priorities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The action run after a block, and whether it is a fallback.

    The highest-Q action with ``T' = 1`` (ties at random); if no action has
    ``T' = 1``, the highest-Q action of the best tier present (0.5, else 0),
    which counts as a fallback.
    """
    best_tier = tiers.max(axis=-1, keepdims=True)
    candidate_q = np.where(tiers == best_tier, q_rows, -np.inf)
    return argmax_random_ties(candidate_q, priorities), best_tier[:, 0] < SAFE


def shield_proposal(
    proposal: np.ndarray, blocked: np.ndarray, tiers: np.ndarray, q_rows: np.ndarray, priorities: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The actions run: the proposal where not ``blocked``, else :func:`shielded_choice` on ``q_rows``.

    ``q_rows`` are the rows after the penalty update of the blocked proposals.
    Returns the actions and the fallback flags (only blocked steps can fall back).
    """
    chosen, fallback = shielded_choice(q_rows, tiers, priorities)
    return np.where(blocked, chosen, proposal), fallback & blocked


def block_penalty(tier: np.ndarray, shield_penalty: float, fear_field_penalty: float) -> np.ndarray:
    """Reward of a blocked proposal: ``shield_penalty`` if its predicted tile is unsafe, else the Fear Field's."""
    return np.where(tier == UNSAFE, shield_penalty, fear_field_penalty).astype(tier.dtype)


def td_target(
    rewards: np.ndarray, next_values: np.ndarray, terminated: np.ndarray, discount_factor: float
) -> np.ndarray:
    """``r + gamma * V(s')``, without the bootstrap term on terminal transitions.

    ``V(s')`` is ``max_a Q(s', a)`` for Q-learning and ``Q(s', a')`` for SARSA. Truncated (time-limit)
    transitions are not terminal and do bootstrap.
    """
    return np.where(terminated, rewards, rewards + discount_factor * next_values)


def td_step(q_sa: np.ndarray, target: np.ndarray, learning_rate: float) -> np.ndarray:
    """``Q(s, a) + alpha * (target - Q(s, a))`` (eq. 1)."""
    return q_sa + learning_rate * (target - q_sa)
