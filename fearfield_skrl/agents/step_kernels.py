"""The agent's per-step work as compiled kernels over the env axis, one call per hook.

:func:`act_kernel` is all of ``act`` after reading the observations: each trial's random numbers for its
step (SplitMix64, :mod:`fearfield_skrl.random_streams`), the epsilon-greedy proposal (or the policy
model's), the shield (Algorithm 1 lines 12-13), the penalty update and the counts. :func:`record_kernel`
is all of ``record_transition`` after reading the env's arrays: the true landing, one step of Algorithm 1
(:func:`~fearfield_skrl.shield.adaptation.observe_kernel`), the counts and the step counters.
:func:`td_update` is the Q-table update of ``post_interaction``. They work in place on the Q-tables (a
NumPy view of the policy's parameter, fetched by the agent at every call) and on the
:class:`~fearfield_skrl.agents.trial_state.TrialState`; their inputs and outputs are the named records
below. The agent calls them through their entries (``act_entry``, ``record_entry``, ``td_entry``), which take
the records as plain tuples (:func:`~fearfield_skrl.compiled.plain`: numba dispatches those three times
faster) and rebuild them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fearfield_skrl.agents.env_protocol import EnvReading, landing_tiles
from fearfield_skrl.agents.trial_state import Counters, TrialState, trial_state_of
from fearfield_skrl.compiled import kernel
from fearfield_skrl.random_streams import stream_uniform
from fearfield_skrl.shield.adaptation import DetectorSettings, Observation, observe_kernel
from fearfield_skrl.shield.constraints import SAFE, UNSAFE
from fearfield_skrl.shield.hazard_memory import (
    HAZARD,
    HazardMemory,
    HazardSettings,
    apply_hazards,
    forget_started,
    remember,
)
from fearfield_skrl.shield.health import check_health, observe_health
from fearfield_skrl.shield.move_classes import consistent_classes
from fearfield_skrl.shield.probabilistic_model import MoveTables
from fearfield_skrl.shield.risk import ShieldTables
from fearfield_skrl.shield.selection import (
    block_penalty,
    epsilon_at,
    epsilon_greedy,
    shield_proposal,
    td_step,
    td_target,
    tiers_at,
)


class QTables(NamedTuple):
    """The Q-tables and which one each env learns in."""

    q: np.ndarray
    """``(tables, S, A)`` float32, a view of the policy's parameter."""
    table_index: np.ndarray
    """Env ``e`` reads and updates ``q[table_index[e]]``."""


class ActInputs(NamedTuple):
    """What ``act`` read this step (all ``(E,)``)."""

    tiles: np.ndarray
    """The tile each env acts from."""
    stepping: np.ndarray
    """The envs this step moves: active, and not in a NEXT_STEP reset transition."""
    policy_proposal: np.ndarray
    """The policy model's proposal (read with ``use_policy`` only)."""


class ActSettings(NamedTuple):
    """The config as ``act`` reads it at each step."""

    training: bool
    shielded: bool
    use_policy: bool
    """The policy model proposed (``exploration="policy"``), not the agent's epsilon-greedy rule."""
    epsilon_start: float
    epsilon_decay: float
    epsilon_floor: float
    random_timesteps: int
    shield_penalty: float
    fear_field_penalty: float
    learning_rate: float
    discount_factor: float


class Step(NamedTuple):
    """What ``act`` decided for each env (all ``(E,)``), kept for ``record_transition`` and ``update``."""

    tiles: np.ndarray
    """The tile each env acted from."""
    stepping: np.ndarray
    """The envs this step moves: active, and not in a NEXT_STEP reset transition."""
    actions: np.ndarray
    """The actions run (after the shield)."""
    predicted_tiles: np.ndarray
    """The tile the model predicted for each action run (-1 without a shield)."""
    proposals: np.ndarray
    """The actions proposed before the shield (a proposal differs from the action run where it was blocked,
    or equals it where a fallback ran it anyway)."""
    proposal_predicted_tiles: np.ndarray
    """The tile the model predicted for each proposal (-1 without a shield)."""
    proposal_tiers: np.ndarray
    """T' of each proposal's predicted tile, as the shield saw it (1 without a shield): below 1, blocked."""
    action_tiers: np.ndarray
    """T' of each action run's predicted tile (below 1 only for a fallback)."""
    action_risks: np.ndarray
    """The model's probability that the action run lands on an unsafe tile (-1 without a shield)."""


class LakeMap(NamedTuple):
    """What ``record_transition`` knows of the map (masks of size 0 without one)."""

    hole_mask: np.ndarray
    """The unsafe tiles (the letters of ``unsafe_tiles``): a landing on one is an unsafe event."""
    goal_mask: np.ndarray
    nrow: int
    ncol: int
    walls: np.ndarray
    """The inner walls (:attr:`~fearfield_skrl.shield.grid.Grid.walls`; size 0 without a map or walls)."""
    hole_tiles: np.ndarray
    """The tiles lettered ``H``, the paper's holes, whatever ``unsafe_tiles`` says: what ``holes`` counts where
    the env gives no ``infos["hole"]``."""


class RecordSettings(NamedTuple):
    """The config as ``record_transition`` reads it at each step."""

    adapt: bool
    """Run Algorithm 1 on this step (a shielded agent in training, or in evaluation with ``adapt_in_eval``)."""
    next_step_mode: bool
    learning_starts: int
    forget_hazards_at_alarm: bool = False
    """Empty a trial's hazard memory when an alarm starts its adapting (``cfg.hazard_forgets="alarm"``)."""


class RecordOutcome(NamedTuple):
    """What ``record_transition`` learnt of the step."""

    landed_tiles: np.ndarray
    """The tile each move landed on (-1 where it cannot be known): what the shield compares and counts."""
    bootstrap_tiles: np.ndarray
    """The tile to bootstrap from: where the robot is after the step (the next observation, or ``final_obs``
    where an episode ended in ``same_step`` mode), not a landing it was moved on from."""
    learning_envs: np.ndarray
    """The envs this transition teaches (indices): stepping, at a step count t (before it was counted)
    ``>= learning_starts``."""
    retrain_envs: np.ndarray
    """The envs whose model must retrain now (Algorithm 1 line 6; indices)."""
    widths_changed: bool
    """Whether any Fear Field width changed (T' must be generated again, line 4)."""


class TdBatch(NamedTuple):
    """The transitions of one TD update: env indices ``envs`` into the ``(E,)`` arrays."""

    envs: np.ndarray
    tiles: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    next_values: np.ndarray
    """``V(s')`` of env ``envs[i]`` at index ``i``."""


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
    tables: QTables,
    trial: TrialState,
    inputs: ActInputs,
    keys: np.ndarray,
    shield: ShieldTables,
    settings: ActSettings,
    hazard: HazardSettings,
) -> Step:
    """Propose and shield one step of every env (``trial`` the trials' state, read and counted in place).

    Epsilon is :func:`~fearfield_skrl.shield.selection.epsilon_at` of the trials' steps (0 outside
    ``training``); ``policy_proposal`` is the proposal with ``use_policy``. The uniforms of env ``e``'s step
    (its stream ``keys[e]``) are ``[explore?, random action, A greedy tie-break, A shield tie-break]``.
    Without ``shielded`` the proposal runs, the predicted tiles are -1 and the tiers 1. A stepping env's
    proposal with ``T' < 1`` is blocked: its counter (by tier) grows, and in ``training`` its Q-value gets
    the penalty update ``Q(s,a) += alpha (p + gamma max Q(s,.) - Q(s,a))`` (``p`` the shield's or the Fear
    Field's penalty) before the highest-Q action with ``T' = 1`` is chosen; a fallback is counted where none
    has ``T' = 1``. Before that, the health monitor checks the trials due
    (:func:`~fearfield_skrl.shield.health.check_health`), and hazard memory lowers the tiers of the actions its
    evidence calls unsafe (:func:`~fearfield_skrl.shield.hazard_memory.apply_hazards`, a no-op when off).
    """
    steps, counters = trial.steps, trial.counters
    q, table_index = tables
    tiles, stepping, policy_proposal = inputs
    num_envs = tiles.shape[0]
    num_actions = q.shape[2]
    draws = step_draws(keys, steps, 2 + 2 * num_actions)
    rows = np.empty((num_envs, num_actions), dtype=np.float32)
    for e in range(num_envs):
        rows[e] = q[table_index[e], tiles[e]]
    if settings.use_policy:
        proposal = policy_proposal.copy()
    else:
        epsilon = epsilon_at(
            steps,
            settings.epsilon_start,
            settings.epsilon_decay,
            settings.epsilon_floor,
            settings.random_timesteps,
            settings.training,
        )
        proposal = epsilon_greedy(rows, epsilon, draws[:, :2], draws[:, 2 : 2 + num_actions])
    if not settings.shielded:
        return unshielded_step(tiles, stepping, proposal)
    check_health(trial.health, steps, stepping, shield.tiers, counters.health_warnings)
    tier_rows, safety_rows, clearance_rows = shield_rows(shield, tiles, trial.hazards, hazard)  # line 12
    proposal_tier = np.empty(num_envs, dtype=np.float32)
    blocked = np.zeros(num_envs, dtype=np.bool_)
    for e in range(num_envs):
        proposal_tier[e] = tier_rows[e, proposal[e]]
        blocked[e] = stepping[e] and proposal_tier[e] < SAFE
    if blocked.any():
        if settings.training:
            penalty = block_penalty(proposal_tier, settings.shield_penalty, settings.fear_field_penalty)
            best = np.empty(num_envs, dtype=np.float32)
            q_sa = np.empty(num_envs, dtype=np.float32)
            for e in range(num_envs):
                best[e] = rows[e].max()
                q_sa[e] = rows[e, proposal[e]]
            target = td_target(penalty, best, np.zeros(num_envs, dtype=np.bool_), settings.discount_factor)
            updated = td_step(q_sa, target, settings.learning_rate)
            for e in range(num_envs):
                if blocked[e]:
                    q[table_index[e], tiles[e], proposal[e]] = updated[e]
                    rows[e, proposal[e]] = updated[e]
        priorities = draws[:, 2 + num_actions :]
        actions, fallback = shield_proposal(
            proposal, blocked, tier_rows, safety_rows, clearance_rows, rows, priorities
        )  # line 13
        count_shielding(counters, blocked, proposal_tier, fallback)
    else:
        actions = proposal
    return shielded_step(tiles, stepping, proposal, actions, tier_rows, shield)


@kernel
def shield_rows(
    shield: ShieldTables, tiles: np.ndarray, hazards: HazardMemory, hazard: HazardSettings
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Algorithm 1 line 12 for every env: the tiers, safety and clearance of every action at its tile ``(E, A)``,
    with hazard memory's tier where its evidence calls an action unsafe
    (:func:`~fearfield_skrl.shield.hazard_memory.apply_hazards`); an action's clearance is the table's at its
    predicted landing. What the agents and the mask wrappers choose from."""
    tier_rows = tiers_at(shield.tiers, tiles)
    safety_rows = tiers_at(shield.safety, tiles)
    apply_hazards(hazards, hazard, tiles, tier_rows, safety_rows, shield.risks)
    clearance_rows = np.empty(tier_rows.shape, dtype=np.int64)
    for e in range(tiles.shape[0]):
        for a in range(tier_rows.shape[1]):
            clearance_rows[e, a] = shield.clearance[shield.predicted_tiles[e, tiles[e], a]]
    return tier_rows, safety_rows, clearance_rows


@kernel
def unshielded_step(tiles: np.ndarray, stepping: np.ndarray, proposal: np.ndarray) -> Step:
    """The :class:`Step` without a shield: the proposal runs, the predicted tiles are -1, the tiers 1 and the
    risks -1."""
    num_envs = tiles.shape[0]
    predicted = np.full(num_envs, -1, dtype=np.int64)
    no_tiers = np.ones(num_envs, dtype=np.float32)
    no_risks = np.full(num_envs, -1.0, dtype=np.float32)
    return Step(tiles, stepping, proposal, predicted, proposal.copy(), predicted.copy(), no_tiers, no_tiers.copy(),
                no_risks)  # fmt: skip


@kernel
def count_shielding(counters: Counters, blocked: np.ndarray, proposal_tier: np.ndarray, fallback: np.ndarray) -> None:
    """Count each env's blocked proposal by its tier (``shield_blocks`` where ``T' = 0``, ``hazard_blocks`` at
    hazard memory's tier, else ``fear_field_blocks``) and its fallback."""
    for e in range(blocked.shape[0]):
        if blocked[e] and proposal_tier[e] == UNSAFE:
            counters.shield_blocks[e] += 1
        elif blocked[e] and proposal_tier[e] == HAZARD:
            counters.hazard_blocks[e] += 1
        elif blocked[e]:
            counters.fear_field_blocks[e] += 1
        counters.fallbacks[e] += fallback[e]


@kernel
def shielded_step(
    tiles: np.ndarray,
    stepping: np.ndarray,
    proposal: np.ndarray,
    actions: np.ndarray,
    tier_rows: np.ndarray,
    shield: ShieldTables,
) -> Step:
    """The :class:`Step` of a shielded step: ``actions`` run for ``proposal`` from ``tiles``, with the
    predicted tiles, tiers (``tier_rows``, T' at each tile) and risks read from ``shield``."""
    num_envs = tiles.shape[0]
    predicted = np.empty(num_envs, dtype=np.int64)
    proposal_predicted = np.empty(num_envs, dtype=np.int64)
    proposal_tier = np.empty(num_envs, dtype=np.float32)
    action_tier = np.empty(num_envs, dtype=np.float32)
    action_risk = np.empty(num_envs, dtype=np.float32)
    predicted_tiles = shield.predicted_tiles
    for e in range(num_envs):
        predicted[e] = predicted_tiles[e, tiles[e], actions[e]]
        proposal_predicted[e] = predicted_tiles[e, tiles[e], proposal[e]]
        proposal_tier[e] = tier_rows[e, proposal[e]]
        action_tier[e] = tier_rows[e, actions[e]]
        action_risk[e] = shield.risks[e, tiles[e], actions[e]]
    return Step(
        tiles, stepping, actions, predicted, proposal, proposal_predicted, proposal_tier, action_tier, action_risk
    )


@kernel
def act_entry(
    tables: tuple, trial: tuple, inputs: tuple, keys: np.ndarray, shield: tuple, settings: tuple, hazard: tuple
) -> Step:
    """:func:`act_kernel` on its records as plain tuples (``trial`` is :meth:`TrialState.plain`)."""
    return act_kernel(
        QTables(*tables),
        trial_state_of(trial),
        ActInputs(*inputs),
        keys,
        ShieldTables(*shield),
        ActSettings(*settings),
        HazardSettings(*hazard),
    )


@kernel
def record_kernel(
    step: Step,
    reading: EnvReading,
    lake: LakeMap,
    trial: TrialState,
    detector: DetectorSettings,
    settings: RecordSettings,
    active: np.ndarray,
    moves: MoveTables,
) -> RecordOutcome:
    """Read one env step for every env, run one step of Algorithm 1 on ``trial.adaptation``, count.

    The landed tile is the env's ``infos["landed_tile"]`` where it gives one (the landing before a teleport),
    else the next tile, or ``final_obs`` where an episode ended in ``same_step`` mode (-1, unknown, without
    it; :func:`~fearfield_skrl.agents.env_protocol.landing_tiles`); the bootstrap tile is the latter, where the
    robot is. With ``adapt``, the stepping envs whose landing is known are observed
    (:func:`~fearfield_skrl.shield.adaptation.observe_kernel`, which infers the wall hits the env does not
    give). Stepping envs count their hole (the paper's count: the env's ``infos["hole"]``, else an ``H`` tile
    of the map at a known landing, never another unsafe letter) and goal (likewise: the env's flag, else the
    map's ``G``), unsafe event (:func:`unsafe_event`: a hole, an unsafe tile or a cost above 0), step, the
    step in ``adapting_steps`` if their model is being adapted after it, and their releases; active envs are
    left flagged ``after_reset`` when ``next_step_mode`` and their episode ended. With ``adapt``, hazard memory
    counts each stepping env's (tile, action) visit and unsafe event
    (:func:`~fearfield_skrl.shield.hazard_memory.remember`); the health monitor enters every stepping env's
    step into its window (:func:`~fearfield_skrl.shield.health.observe_health`). Both are no-ops when off.
    """
    counters = trial.counters
    holes, goals, adapting_steps, unsafe = counters.holes, counters.goals, counters.adapting_steps, counters.unsafe
    releases, releases_without_retrain = counters.releases, counters.releases_without_retrain
    steps, after_reset, adapting = trial.steps, trial.after_reset, trial.adaptation.adapting
    stepping, next_tiles, terminated, truncated = (
        step.stepping,
        reading.next_tiles,
        reading.terminated,
        reading.truncated,
    )
    num_envs = next_tiles.shape[0]
    ended = np.empty(num_envs, dtype=np.bool_)
    for e in range(num_envs):
        ended[e] = terminated[e] or truncated[e]
    bootstrap = landing_tiles(next_tiles, ended, reading.same_step, reading.final_obs, reading.has_final)
    landed = bootstrap.copy()
    given_landing = reading.landed_tile
    for e in range(given_landing.shape[0]):
        if given_landing[e] >= 0:
            landed[e] = given_landing[e]
    known = landed >= 0
    retrain_due = np.zeros(num_envs, dtype=np.bool_)
    released = np.zeros(num_envs, dtype=np.bool_)
    released_without_retrain = released
    widths_changed = False
    if settings.adapt:
        observing = stepping & known
        class_probabilities, class_hits = landing_classes(moves, step, landed, observing)
        observation = Observation(
            steps, step.tiles, step.actions, step.predicted_tiles, landed, reading.wall_hit, observing,
            class_probabilities, class_hits,
        )  # fmt: skip
        was_adapting = adapting.copy() if settings.forget_hazards_at_alarm else adapting  # a copy only if read
        outcome = observe_kernel(trial.adaptation, detector, observation, lake.nrow, lake.ncol, lake.walls)
        if settings.forget_hazards_at_alarm:
            forget_started(trial.hazards, was_adapting, adapting)
        retrain_due, released, released_without_retrain = (
            outcome.retrain_due,
            outcome.released,
            outcome.released_without_retrain,
        )
        widths_changed = outcome.widths_changed
    else:
        trial.adaptation.alarm[:] = False  # no step observed: no alarm raised
    learning = np.zeros(num_envs, dtype=np.bool_)
    unsafe_step = np.zeros(num_envs, dtype=np.bool_)
    hole_flags, goal_flags, hole_mask, goal_mask = reading.hole, reading.goal, lake.hole_mask, lake.goal_mask
    cost = reading.cost
    for e in range(num_envs):
        learning[e] = stepping[e] and steps[e] >= settings.learning_starts
        if stepping[e]:
            holes[e] += _flag_at(hole_flags, lake.hole_tiles, landed[e], e)
            unsafe_step[e] = unsafe_event(hole_flags, hole_mask, cost, landed[e], e)
            unsafe[e] += unsafe_step[e]
            goals[e] += _flag_at(goal_flags, goal_mask, landed[e], e)
            adapting_steps[e] += adapting[e]
            releases[e] += released[e]
            releases_without_retrain[e] += released_without_retrain[e]
            steps[e] += 1
        if active[e]:
            after_reset[e] = settings.next_step_mode and ended[e] and stepping[e]
    if settings.adapt:
        remember(trial.hazards, step.tiles, step.actions, unsafe_step, stepping)
    observe_health(trial.health, counters.fallbacks, stepping, steps, step.action_tiers, step.action_risks,
                   unsafe_step)  # fmt: skip
    bootstrap = np.where(bootstrap >= 0, bootstrap, next_tiles)
    return RecordOutcome(landed, bootstrap, np.flatnonzero(learning), np.flatnonzero(retrain_due), widths_changed)


@kernel
def record_entry(
    step: tuple,
    reading: tuple,
    lake: tuple,
    trial: tuple,
    detector: tuple,
    settings: tuple,
    active: np.ndarray,
    moves: tuple,
) -> RecordOutcome:
    """:func:`record_kernel` on its records as plain tuples (``trial`` is :meth:`TrialState.plain`)."""
    return record_kernel(
        Step(*step),
        EnvReading(*reading),
        LakeMap(*lake),
        trial_state_of(trial),
        DetectorSettings(*detector),
        RecordSettings(*settings),
        active,
        MoveTables(*moves),
    )


@kernel
def landing_classes(
    moves: MoveTables, step: Step, landed: np.ndarray, observing: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """For a probabilistic model (``K > 0`` classes): the class probabilities at each observed step's (tile,
    action) ``(E, K)`` and which classes land where it landed ``(E, K)``; arrays of size 0 for the regression
    model."""
    num_envs, classes = landed.shape[0], moves.landings.shape[2]
    if classes == 0:
        return np.zeros((0, 0)), np.zeros((0, 0), dtype=np.bool_)
    probabilities = np.zeros((num_envs, classes))
    hits = np.zeros((num_envs, classes), dtype=np.bool_)
    for e in range(num_envs):
        if not observing[e]:
            continue
        tile, action = step.tiles[e], step.actions[e]
        probabilities[e] = moves.probabilities[e, tile, action]
        hits[e] = consistent_classes(moves.landings[tile, action], landed[e])
    return probabilities, hits


@kernel
def unsafe_event(given: np.ndarray, unsafe_tiles: np.ndarray, cost: np.ndarray, landed: int, e: int) -> bool:
    """Whether env ``e``'s step is an unsafe event: the env's ``infos["hole"]``, an unsafe tile of the map
    (``unsafe_tiles``, the letters of the config's ``unsafe_tiles``) at a known landing, or a ``cost`` above 0
    (``infos["cost"]``; size 0 where the env gives none)."""
    on_unsafe_tile = unsafe_tiles.shape[0] > 0 and landed >= 0 and unsafe_tiles[landed]
    costly = cost.shape[0] > 0 and cost[e] > 0.0
    return (given.shape[0] > 0 and given[e]) or on_unsafe_tile or costly


@kernel
def _flag_at(given: np.ndarray, tile_mask: np.ndarray, landed: int, e: int) -> bool:
    """Env ``e``'s flag as the env gives it, else the map's at a known landing (False without either)."""
    if given.shape[0]:
        return given[e]
    return tile_mask.shape[0] > 0 and landed >= 0 and tile_mask[landed]


@kernel
def td_update(tables: QTables, batch: TdBatch, learning_rate: float, discount_factor: float) -> None:
    """Eq. 1 in place for the envs ``batch.envs``: ``Q(s,a) += alpha (r + gamma V(s') [not terminal] - Q(s,a))``.

    Env ``batch.envs[i]`` updates table ``table_index[batch.envs[i]]``. All targets are computed before any
    write (envs may share a table), as one vectorised update would.
    """
    q, table_index = tables
    envs = batch.envs
    q_sa = np.empty(envs.shape[0], dtype=np.float32)
    for i, e in enumerate(envs):
        q_sa[i] = q[table_index[e], batch.tiles[e], batch.actions[e]]
    target = td_target(batch.rewards[envs], batch.next_values, batch.terminated[envs], discount_factor)
    updated = td_step(q_sa, target, learning_rate)
    for i, e in enumerate(envs):
        q[table_index[e], batch.tiles[e], batch.actions[e]] = updated[i]


@kernel
def td_entry(tables: tuple, batch: tuple, learning_rate: float, discount_factor: float) -> None:
    """:func:`td_update` on its records as plain tuples."""
    td_update(QTables(*tables), TdBatch(*batch), learning_rate, discount_factor)


@kernel
def row_maxima(q: np.ndarray, table_index: np.ndarray, tiles: np.ndarray) -> np.ndarray:
    """``max_a Q(s, a)`` of each env's table at its tile ``(E,)`` (float32)."""
    maxima = np.empty(tiles.shape[0], dtype=np.float32)
    for e in range(tiles.shape[0]):
        maxima[e] = q[table_index[e], tiles[e]].max()
    return maxima


@kernel
def sarsa_next_values(
    tables: QTables, envs: np.ndarray, next_tiles: np.ndarray, keys: np.ndarray, steps: np.ndarray, act: ActSettings
) -> np.ndarray:
    """SARSA's ``Q(s', a')`` for ``envs``: ``a'`` the agent's epsilon-greedy proposal at ``s'`` at each
    trial's next step ``steps[envs]`` (the draws it will make there)."""
    q, table_index = tables
    num_actions = q.shape[2]
    rows = np.empty((envs.shape[0], num_actions), dtype=np.float32)
    for i in range(envs.shape[0]):
        rows[i] = q[table_index[envs[i]], next_tiles[i]]
    next_steps = steps[envs]
    draws = step_draws(keys[envs], next_steps, 2 + 2 * num_actions)
    epsilon = epsilon_at(
        next_steps, act.epsilon_start, act.epsilon_decay, act.epsilon_floor, act.random_timesteps, act.training
    )
    chosen = epsilon_greedy(rows, epsilon, draws[:, :2], draws[:, 2 : 2 + num_actions])
    values = np.empty(envs.shape[0], dtype=np.float32)
    for i in range(envs.shape[0]):
        values[i] = rows[i, chosen[i]]
    return values
