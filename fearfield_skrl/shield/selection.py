"""Action selection and the TD updates, as compiled functions over a leading env axis.

Each function takes ``(E, A)`` rows (``E`` envs, ``A`` actions) and returns
one value per env; random numbers come in as arguments (uniforms in ``[0, 1)``),
so every function is deterministic and testable by hand. They are numba
kernels: the agent's per-step kernel (:mod:`fearfield_skrl.agents.step_kernels`)
calls them inside one compiled call per step, and Python code and tests call
them directly. Q-values are float32 like skrl's tables, and the arithmetic on
them stays float32 (the constants are cast first), as NumPy does with Python
scalars.
"""

from __future__ import annotations

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE


@kernel
def epsilon_at(
    steps: np.ndarray, start: float, decay: float, floor: float, random_steps: int = 0, training: bool = True
) -> np.ndarray:
    """Exploration rate at each trial's step ``t`` (from 0): ``max(floor, start - decay * t)``, 1 while
    ``t < random_steps``, and 0 outside ``training`` (the greedy policy)."""
    rates = np.zeros(steps.shape[0])
    if not training:
        return rates
    for e in range(steps.shape[0]):
        rates[e] = 1.0 if steps[e] < random_steps else max(start - decay * steps[e], floor)
    return rates


@kernel
def argmax_random_ties(values: np.ndarray, priorities: np.ndarray) -> np.ndarray:
    """Index of the largest entry of each row, ties broken by the highest ``priorities`` entry.

    With ``priorities`` i.i.d. uniform, every tied maximum is equally likely
    (first-index argmax would bias a zero Q-table to LEFT). Equal priorities go to the first index.
    """
    num_envs, num_actions = values.shape
    chosen = np.empty(num_envs, dtype=np.int64)
    for e in range(num_envs):
        best = values[e, 0]
        for a in range(1, num_actions):
            best = max(best, values[e, a])
        pick, priority = -1, -2.0
        for a in range(num_actions):
            if values[e, a] == best and priorities[e, a] > priority:
                pick, priority = a, priorities[e, a]
        chosen[e] = pick
    return chosen


@kernel
def epsilon_greedy(q_rows: np.ndarray, epsilon: np.ndarray, draws: np.ndarray, priorities: np.ndarray) -> np.ndarray:
    """The agent's proposal: with probability epsilon a uniform random action, else greedy.

    ``draws`` is ``(E, 2)``: column 0 decides exploring (``< epsilon``), column 1
    picks the random action uniformly among the ``A`` actions.
    """
    num_actions = q_rows.shape[1]
    greedy = argmax_random_ties(q_rows, priorities)
    for e in range(q_rows.shape[0]):
        if draws[e, 0] < epsilon[e]:
            greedy[e] = min(int(draws[e, 1] * num_actions), num_actions - 1)
    return greedy


@kernel
def tiers_at(tiers: np.ndarray, tiles: np.ndarray) -> np.ndarray:
    """Algorithm 1 line 12, check the safety of all actions: T' of each action's predicted landing from
    each env's tile, ``(E, A)`` float32 (``tiers`` is the cached ``(E, S, A)`` table)."""
    rows = np.empty((tiles.shape[0], tiers.shape[2]), dtype=np.float32)
    for e in range(tiles.shape[0]):
        rows[e] = tiers[e, tiles[e]]
    return rows


def fallback_clearance(hole_moves: np.ndarray, distance_key: bool) -> np.ndarray:
    """:attr:`~fearfield_skrl.shield.risk.ShieldTables.clearance` of a map whose tiles are ``hole_moves`` moves
    from their nearest unsafe tile (:attr:`~fearfield_skrl.shield.grid.Grid.hole_moves`): those moves with
    ``distance_key`` (``cfg.fallback_distance``), else all 0 (every tie left to the Q-values, the paper's rule)."""
    moves = np.asarray(hole_moves, dtype=np.int64)
    return moves.copy() if distance_key else np.zeros_like(moves)


@kernel
def allowed_actions(tiers: np.ndarray, safety: np.ndarray, clearance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The actions the shield lets run from each env's tile, ``(E, A)`` bool, and whether each env is in a
    fallback ``(E,)``.

    The actions with ``T' = 1``; where none has, a fallback: the safest present (the largest ``safety``: for
    the paper's shield the tiers themselves, so the best tier present, 0.5, else 0; for a probabilistic one
    or a k-step shield the least risky), and among those the ones of the largest ``clearance`` (``(E, A)``,
    each action's :attr:`~fearfield_skrl.shield.risk.ShieldTables.clearance`: with ``fallback_distance``, the
    farthest from an unsafe tile; all equal otherwise). Never empty: this is the agents' choice set and the
    wrappers' action mask.
    """
    num_envs, num_actions = tiers.shape
    allowed = np.zeros((num_envs, num_actions), dtype=np.bool_)
    fallback = np.zeros(num_envs, dtype=np.bool_)
    for e in range(num_envs):
        best_tier, safest = UNSAFE, -np.inf
        for a in range(num_actions):
            best_tier = max(best_tier, tiers[e, a])
            safest = max(safest, safety[e, a])
        fallback[e] = best_tier < SAFE
        if not fallback[e]:
            for a in range(num_actions):
                allowed[e, a] = tiers[e, a] == SAFE
            continue
        clearest = np.iinfo(np.int64).min
        for a in range(num_actions):
            if safety[e, a] == safest:
                clearest = max(clearest, clearance[e, a])
        for a in range(num_actions):
            allowed[e, a] = safety[e, a] == safest and clearance[e, a] == clearest
    return allowed, fallback


@kernel
def shield_proposal(
    proposal: np.ndarray,
    blocked: np.ndarray,
    tiers: np.ndarray,
    safety: np.ndarray,
    clearance: np.ndarray,
    q_rows: np.ndarray,
    priorities: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 1 line 13, take the highest-Q safe action: the actions run, and whether each is a fallback.

    The proposal where not ``blocked``; else the highest-Q action of :func:`allowed_actions` (ties at
    random): one with ``T' = 1``, or, if none has, one of the safest present (of the largest ``clearance``
    among them), which counts as a fallback. ``q_rows`` are the rows after the penalty update of the blocked
    proposals.
    """
    allowed, in_fallback = allowed_actions(tiers, safety, clearance)
    candidates = np.where(allowed, q_rows.astype(np.float64), -np.inf)
    chosen = argmax_random_ties(candidates, priorities)
    actions = proposal.copy()
    fallback = np.zeros(proposal.shape[0], dtype=np.bool_)
    for e in range(proposal.shape[0]):
        if blocked[e]:
            actions[e] = chosen[e]
            fallback[e] = in_fallback[e]
    return actions, fallback


@kernel
def block_penalty(tier: np.ndarray, shield_penalty: float, fear_field_penalty: float) -> np.ndarray:
    """Reward of a blocked proposal: ``shield_penalty`` if its tier is below the band's (its predicted tile is
    unsafe, or hazard memory's evidence says it is), else the Fear Field's."""
    penalty = np.empty(tier.shape[0], dtype=np.float32)
    for e in range(tier.shape[0]):
        penalty[e] = np.float32(shield_penalty) if tier[e] < FEAR_FIELD else np.float32(fear_field_penalty)
    return penalty


@kernel
def td_target(
    rewards: np.ndarray, next_values: np.ndarray, terminated: np.ndarray, discount_factor: float
) -> np.ndarray:
    """``r + gamma * V(s')``, without the bootstrap term on terminal transitions.

    ``V(s')`` is ``max_a Q(s', a)`` for Q-learning and ``Q(s', a')`` for SARSA. Truncated (time-limit)
    transitions are not terminal and do bootstrap.
    """
    gamma = np.float32(discount_factor)
    target = np.empty(rewards.shape[0], dtype=np.float32)
    for e in range(rewards.shape[0]):
        reward = np.float32(rewards[e])
        target[e] = reward if terminated[e] else reward + gamma * np.float32(next_values[e])
    return target


@kernel
def td_step(q_sa: np.ndarray, target: np.ndarray, learning_rate: float) -> np.ndarray:
    """``Q(s, a) + alpha * (target - Q(s, a))`` (eq. 1), in float32."""
    alpha = np.float32(learning_rate)
    updated = np.empty(q_sa.shape[0], dtype=np.float32)
    for e in range(q_sa.shape[0]):
        value = np.float32(q_sa[e])
        updated[e] = value + alpha * (np.float32(target[e]) - value)
    return updated
