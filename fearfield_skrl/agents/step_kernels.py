"""The agent's per-step work as compiled kernels over the env axis, one call per hook.

:func:`act_kernel` is all of ``act`` after reading the observations: each
trial's random numbers for its step (SplitMix64, :mod:`fearfield_skrl.random_streams`),
the epsilon-greedy proposal (or the policy model's), the shield's block, the
penalty update, the shielded choice and the counts. :func:`record_kernel` is
all of ``record_transition`` after reading the env's arrays: the true
landing, one step of Algorithm 1, the counts and the step counters.
:func:`td_update` is the Q-table update of ``post_interaction``. They work in
place on the Q-table (a NumPy view of the policy's parameter, fetched by the
agent at every call) and on the agent's per-env arrays.
"""

from __future__ import annotations

import numpy as np

from fearfield_skrl.agents.env_protocol import landing_tiles
from fearfield_skrl.compiled import kernel
from fearfield_skrl.random_streams import stream_uniform
from fearfield_skrl.shield.adaptation import observe_kernel
from fearfield_skrl.shield.constraints import SAFE, UNSAFE
from fearfield_skrl.shield.geometry import tile_distance
from fearfield_skrl.shield.grid import on_border_ahead
from fearfield_skrl.shield.selection import (
    block_penalty,
    epsilon_at,
    epsilon_greedy,
    shield_proposal,
    td_step,
    td_target,
)


@kernel
def step_draws(keys: np.ndarray, steps: np.ndarray, count: int) -> np.ndarray:
    """Each trial's ``count`` uniforms of its step ``t``: stream outputs ``t * count .. t * count + count - 1``."""
    draws = np.empty((keys.shape[0], count))
    for e in range(keys.shape[0]):
        first = np.uint64(steps[e]) * np.uint64(count)
        for k in range(count):
            draws[e, k] = stream_uniform(keys[e], first + np.uint64(k))
    return draws


@kernel
def act_kernel(
    q: np.ndarray,
    table_index: np.ndarray,
    tiles: np.ndarray,
    steps: np.ndarray,
    stepping: np.ndarray,
    keys: np.ndarray,
    schedule: tuple[float, float, float, int],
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
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Propose and shield one step of every env; return the actions run, their predicted tiles, the
    proposals (before the shield), the proposals' predicted tiles, and the tiers (T') the shield gave the
    proposals and the actions run.

    ``q`` ``(tables, S, A)`` float32; each env reads table ``table_index[e]`` at ``tiles[e]``. Epsilon is
    :func:`~fearfield_skrl.shield.selection.epsilon_at` of ``steps`` with ``schedule`` = ``(start, decay,
    floor, random_steps)`` (0 outside ``training``). The uniforms
    of env ``e``'s step are ``[explore?, random action, A greedy tie-break, A shield tie-break]``. Without
    ``shielded`` the proposal runs, the predicted tiles are -1 and the tiers 1. The blocks (by tier) and fallbacks are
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
        epsilon = epsilon_at(steps, schedule[0], schedule[1], schedule[2], schedule[3], training)
        proposal = epsilon_greedy(rows, epsilon, draws[:, :2], draws[:, 2 : 2 + num_actions])
    predicted = np.full(num_envs, -1, dtype=np.int64)
    if not shielded:
        no_tiers = np.ones(num_envs, dtype=np.float32)
        return proposal, predicted, proposal, predicted, no_tiers, no_tiers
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
    proposal_predicted = np.empty(num_envs, dtype=np.int64)
    action_tier = np.empty(num_envs, dtype=np.float32)
    for e in range(num_envs):
        predicted[e] = predicted_tiles[e, tiles[e], actions[e]]
        proposal_predicted[e] = predicted_tiles[e, tiles[e], proposal[e]]
        action_tier[e] = tier_rows[e, actions[e]]
    return actions, predicted, proposal, proposal_predicted, proposal_tier, action_tier


@kernel
def record_kernel(
    step: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    next_tiles: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    env_infos: tuple[bool, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    grid: tuple[np.ndarray, np.ndarray, int, int],
    adapt: bool,
    adaptation_state: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    adaptation_settings: tuple[float, int, int, bool],
    active: np.ndarray,
    next_step_mode: bool,
    learning_starts: int,
    steps: np.ndarray,
    after_reset: np.ndarray,
    holes: np.ndarray,
    goals: np.ndarray,
    adapting_steps: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Read one env step for every env, run one step of Algorithm 1, count; return the tiles to bootstrap
    from, the envs the transition teaches (stepping, at a step count ``>= learning_starts``) and the envs
    that must retrain now (both as indices), and whether any Fear Field width changed.

    - ``step`` = ``(tiles, actions, predicted_tiles, stepping)`` as ``act`` decided them;
    - ``env_infos`` = ``(same_step, final_obs, has_final, wall_hit, hole, goal)``: the autoreset mode and
      the env's info arrays, each size 0 where the env does not provide it
      (:func:`~fearfield_skrl.agents.env_protocol.landing_tiles` reads the first three);
    - ``grid`` = ``(hole_mask, goal_mask, nrow, ncol)``, masks of size 0 without a map.

    The true landing is the next tile, or ``final_obs`` where an episode ended in ``same_step`` mode
    (``-1``, unknown, without it); the bootstrap tile is the landing, or the next tile where unknown. With
    ``adapt``, the stepping envs whose landing is known observe it
    (:func:`~fearfield_skrl.shield.adaptation.observe_kernel` on ``adaptation_state``, with the
    prediction error ``|landed - predicted|`` and the move ``landed - tile``); a wall hit not given is
    inferred (:func:`~fearfield_skrl.shield.grid.on_border_ahead` of the landing). A hole or goal not given
    is read from the map at a known landing. Stepping envs count their hole, goal, step, and the step in
    ``adapting_steps`` if their model is being adapted after it (the first of ``adaptation_state``); active envs
    are left flagged ``after_reset`` when ``next_step_mode`` and their episode ended.
    """
    tiles, actions, predicted_tiles, stepping = step
    same_step, final_obs, has_final, wall_hit, hole, goal = env_infos
    hole_mask, goal_mask, nrow, ncol = grid
    num_envs = next_tiles.shape[0]
    ended = np.empty(num_envs, dtype=np.bool_)
    for e in range(num_envs):
        ended[e] = terminated[e] or truncated[e]
    landed = landing_tiles(next_tiles, ended, same_step, final_obs, has_final)
    known = landed >= 0
    due = np.zeros(num_envs, dtype=np.bool_)
    widths_changed = False
    if adapt:
        if wall_hit.shape[0] == 0:
            wall_hit = on_border_ahead(np.where(known, landed, tiles), actions, nrow, ncol)
        error = tile_distance(landed, predicted_tiles, ncol)
        widths_changed = observe_kernel(
            *adaptation_state,
            steps,
            error,
            actions,
            landed - tiles,
            wall_hit,
            stepping & known,
            *adaptation_settings,
            due,
        )
    learning = np.zeros(num_envs, dtype=np.bool_)
    for e in range(num_envs):
        learning[e] = stepping[e] and steps[e] >= learning_starts
        if stepping[e]:
            holes[e] += _flag_at(hole, hole_mask, landed[e], e)
            goals[e] += _flag_at(goal, goal_mask, landed[e], e)
            adapting_steps[e] += adaptation_state[0][e]
            steps[e] += 1
        if active[e]:
            after_reset[e] = next_step_mode and ended[e] and stepping[e]
    return np.where(known, landed, next_tiles), np.flatnonzero(learning), np.flatnonzero(due), widths_changed


@kernel
def _flag_at(given: np.ndarray, tile_mask: np.ndarray, landed: int, e: int) -> bool:
    """Env ``e``'s flag as the env gives it, else the map's at a known landing (False without either)."""
    if given.shape[0]:
        return given[e]
    return tile_mask.shape[0] > 0 and landed >= 0 and tile_mask[landed]


@kernel
def td_update(
    q: np.ndarray,
    table_index: np.ndarray,
    envs: np.ndarray,
    tiles: np.ndarray,
    actions: np.ndarray,
    rewards: np.ndarray,
    terminated: np.ndarray,
    next_values: np.ndarray,
    learning_rate: float,
    discount_factor: float,
) -> None:
    """Eq. 1 in place for the envs ``envs``: ``Q(s,a) += alpha (r + gamma V(s') [not terminal] - Q(s,a))``.

    ``tiles``, ``actions``, ``rewards``, ``terminated`` are ``(E,)``; ``next_values[i]`` is ``V(s')`` of env
    ``envs[i]``, which updates table ``table_index[envs[i]]``. All targets are computed before any write
    (envs may share a table), as one vectorised update would.
    """
    q_sa = np.empty(envs.shape[0], dtype=np.float32)
    for i, e in enumerate(envs):
        q_sa[i] = q[table_index[e], tiles[e], actions[e]]
    target = td_target(rewards[envs], next_values, terminated[envs], discount_factor)
    updated = td_step(q_sa, target, learning_rate)
    for i, e in enumerate(envs):
        q[table_index[e], tiles[e], actions[e]] = updated[i]


@kernel
def row_maxima(q: np.ndarray, table_index: np.ndarray, tiles: np.ndarray) -> np.ndarray:
    """``max_a Q(s, a)`` of each env's table at its tile ``(E,)`` (float32)."""
    maxima = np.empty(tiles.shape[0], dtype=np.float32)
    for e in range(tiles.shape[0]):
        maxima[e] = q[table_index[e], tiles[e]].max()
    return maxima
