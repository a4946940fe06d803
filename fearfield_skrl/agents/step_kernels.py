"""The agent's per-step work as compiled kernels over the env axis, one call per hook.

:func:`act_kernel` is all of ``act`` after reading the observations: each
trial's random numbers for its step (SplitMix64, :mod:`fearfield_skrl.random_streams`),
the epsilon-greedy proposal (or the policy model's), the shield's block, the
penalty update, the shielded choice and the counts. :func:`td_update` is the
Q-table update of ``post_interaction``. Both work in place on the Q-table
(a NumPy view of the policy's parameter, fetched by the agent at every call).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fearfield_skrl.random_streams import stream_uniform
from fearfield_skrl.shield.constraints import SAFE, UNSAFE
from fearfield_skrl.shield.selection import block_penalty, epsilon_greedy, shield_proposal, td_step, td_target


@njit(cache=True)
def step_draws(keys: np.ndarray, steps: np.ndarray, count: int) -> np.ndarray:
    """Each trial's ``count`` uniforms of its step ``t``: stream outputs ``t * count .. t * count + count - 1``."""
    draws = np.empty((keys.shape[0], count))
    for e in range(keys.shape[0]):
        first = np.uint64(steps[e]) * np.uint64(count)
        for k in range(count):
            draws[e, k] = stream_uniform(keys[e], first + np.uint64(k))
    return draws


@njit(cache=True)
def act_kernel(
    q: np.ndarray,
    table_index: np.ndarray,
    tiles: np.ndarray,
    steps: np.ndarray,
    stepping: np.ndarray,
    keys: np.ndarray,
    epsilon: np.ndarray,
    policy_proposal: np.ndarray,
    use_policy: bool,
    shielded: bool,
    training: bool,
    tiers: np.ndarray,
    predicted_tiles: np.ndarray,
    penalties: tuple[float, float],
    learning_rate: float,
    discount_factor: float,
    shield_blocks: np.ndarray,
    fear_field_blocks: np.ndarray,
    fallbacks: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Propose and shield one step of every env; return the actions run and their predicted tiles.

    ``q`` ``(tables, S, A)`` float32; each env reads table ``table_index[e]`` at ``tiles[e]``. The uniforms
    of env ``e``'s step are ``[explore?, random action, A greedy tie-break, A shield tie-break]``. Without
    ``shielded`` the proposal runs and the predicted tiles are -1. The blocks (by tier) and fallbacks are
    added to the three count arrays ``(E,)``; in ``training`` a blocked proposal's Q-value gets the
    penalty update ``Q(s,a) += alpha (p + gamma max Q(s,.) - Q(s,a))`` (``penalties`` = ``(T' = 0, T' = 0.5)``).
    """
    num_envs = tiles.shape[0]
    num_actions = q.shape[2]
    draws = step_draws(keys, steps, 2 + 2 * num_actions)
    rows = np.empty((num_envs, num_actions), dtype=np.float32)
    for e in range(num_envs):
        rows[e] = q[table_index[e], tiles[e]]
    if use_policy:
        proposal = policy_proposal.copy()
    else:
        proposal = epsilon_greedy(rows, epsilon, draws[:, :2], draws[:, 2 : 2 + num_actions])
    predicted = np.full(num_envs, -1, dtype=np.int64)
    if not shielded:
        return proposal, predicted
    tier_rows = np.empty((num_envs, num_actions), dtype=np.float32)
    proposal_tier = np.empty(num_envs, dtype=np.float32)
    blocked = np.zeros(num_envs, dtype=np.bool_)
    for e in range(num_envs):
        tier_rows[e] = tiers[e, tiles[e]]
        proposal_tier[e] = tier_rows[e, proposal[e]]
        blocked[e] = stepping[e] and proposal_tier[e] < SAFE
    if blocked.any():
        if training:
            penalty = block_penalty(proposal_tier, penalties[0], penalties[1])
            best = np.empty(num_envs, dtype=np.float32)
            q_sa = np.empty(num_envs, dtype=np.float32)
            for e in range(num_envs):
                best[e] = rows[e].max()
                q_sa[e] = rows[e, proposal[e]]
            target = td_target(penalty, best, np.zeros(num_envs, dtype=np.bool_), discount_factor)
            updated = td_step(q_sa, target, learning_rate)
            for e in range(num_envs):
                if blocked[e]:
                    q[table_index[e], tiles[e], proposal[e]] = updated[e]
                    rows[e, proposal[e]] = updated[e]
        for e in range(num_envs):
            if blocked[e] and proposal_tier[e] == UNSAFE:
                shield_blocks[e] += 1
            elif blocked[e]:
                fear_field_blocks[e] += 1
        actions, fallback = shield_proposal(proposal, blocked, tier_rows, rows, draws[:, 2 + num_actions :])
        fallbacks += fallback
    else:
        actions = proposal
    for e in range(num_envs):
        predicted[e] = predicted_tiles[e, tiles[e], actions[e]]
    return actions, predicted


@njit(cache=True)
def td_update(
    q: np.ndarray,
    table_index: np.ndarray,
    learning: np.ndarray,
    tiles: np.ndarray,
    actions: np.ndarray,
    rewards: np.ndarray,
    terminated: np.ndarray,
    next_values: np.ndarray,
    learning_rate: float,
    discount_factor: float,
) -> None:
    """Eq. 1 in place for the ``learning`` envs: ``Q(s,a) += alpha (r + gamma V(s') [not terminal] - Q(s,a))``.

    All arrays are ``(E,)``; env ``e`` updates table ``table_index[e]``. All targets are computed before
    any write (envs may share a table), as one vectorised update would.
    """
    envs = np.flatnonzero(learning)
    q_sa = np.empty(envs.shape[0], dtype=np.float32)
    for i, e in enumerate(envs):
        q_sa[i] = q[table_index[e], tiles[e], actions[e]]
    target = td_target(rewards[envs], next_values[envs], terminated[envs], discount_factor)
    updated = td_step(q_sa, target, learning_rate)
    for i, e in enumerate(envs):
        q[table_index[e], tiles[e], actions[e]] = updated[i]


@njit(cache=True)
def row_maxima(q: np.ndarray, table_index: np.ndarray, tiles: np.ndarray) -> np.ndarray:
    """``max_a Q(s, a)`` of each env's table at its tile ``(E,)`` (float32)."""
    maxima = np.empty(tiles.shape[0], dtype=np.float32)
    for e in range(tiles.shape[0]):
        maxima[e] = q[table_index[e], tiles[e]].max()
    return maxima
