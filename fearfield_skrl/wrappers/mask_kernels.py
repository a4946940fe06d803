"""The shield as an action mask, compiled over the env axis: the mask of each env's tile, and one step of an
agent that was shown it.

Both read the same :class:`~fearfield_skrl.shield.risk.ShieldTables` and choice set
(:func:`~fearfield_skrl.shield.selection.allowed_actions`) as the tabular agents, so a mask is exactly the set
of actions a shielded agent may run from that tile.
"""

from __future__ import annotations

import numpy as np

from fearfield_skrl.agents.step_kernels import Step, count_shielding, shield_rows, shielded_step, step_draws
from fearfield_skrl.agents.trial_state import TrialState, trial_state_of
from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.hazard_memory import HazardMemory, HazardSettings
from fearfield_skrl.shield.health import check_health
from fearfield_skrl.shield.risk import ShieldTables
from fearfield_skrl.shield.selection import allowed_actions, shield_proposal


@kernel
def action_masks(shield: ShieldTables, tiles: np.ndarray, hazards: HazardMemory, hazard: HazardSettings) -> np.ndarray:
    """Each env's allowed actions from its tile, ``(E, A)`` bool (never all False), hazard memory's evidence
    included (:func:`~fearfield_skrl.agents.step_kernels.shield_rows`)."""
    return allowed_actions(*shield_rows(shield, tiles, hazards, hazard))[0]


@kernel
def masked_step(
    shield: ShieldTables,
    tiles: np.ndarray,
    stepping: np.ndarray,
    proposal: np.ndarray,
    replace: bool,
    keys: np.ndarray,
    trial: TrialState,
    hazard: HazardSettings,
) -> Step:
    """One step of the agent's ``proposal`` from ``tiles`` under the mask, counted (``trial``'s counters in
    place; the health monitor checks the trials due first, as the agents' ``act_kernel`` does).

    With ``replace``, a stepping env's proposal outside its mask is blocked and replaced by an allowed action
    (:func:`~fearfield_skrl.shield.selection.shield_proposal` with every Q-value equal, so ties are broken
    by the trial's stream ``keys`` at its step ``steps``, as the agents break them); without, the proposal
    runs as given. A blocked proposal counts by its tier, and a stepping env whose mask is a fallback (no
    action with ``T' = 1``) counts a fallback, as in the agents.
    """
    num_envs, num_actions = tiles.shape[0], shield.tiers.shape[2]
    steps, counters = trial.steps, trial.counters
    check_health(trial.health, steps, stepping, shield.tiers, counters.health_warnings)
    tier_rows, safety_rows, clearance_rows = shield_rows(shield, tiles, trial.hazards, hazard)
    allowed, fallback = allowed_actions(tier_rows, safety_rows, clearance_rows)
    blocked = np.zeros(num_envs, dtype=np.bool_)
    proposal_tier = np.empty(num_envs, dtype=np.float32)
    for e in range(num_envs):
        proposal_tier[e] = tier_rows[e, proposal[e]]
        blocked[e] = replace and stepping[e] and not allowed[e, proposal[e]]
        fallback[e] = fallback[e] and stepping[e]
    actions = proposal
    if blocked.any():
        priorities = step_draws(keys, steps, 2 + 2 * num_actions)[:, 2 + num_actions :]
        equal = np.zeros((num_envs, num_actions), dtype=np.float32)
        actions = shield_proposal(proposal, blocked, tier_rows, safety_rows, clearance_rows, equal, priorities)[0]
    count_shielding(counters, blocked, proposal_tier, fallback)
    return shielded_step(tiles, stepping, proposal, actions, tier_rows, shield)


@kernel
def masked_step_entry(
    shield: tuple,
    tiles: np.ndarray,
    stepping: np.ndarray,
    proposal: np.ndarray,
    replace: bool,
    keys: np.ndarray,
    trial: tuple,
    hazard: tuple,
) -> Step:
    """:func:`masked_step` on its records as plain tuples (``trial`` is :meth:`TrialState.plain`)."""
    return masked_step(
        ShieldTables(*shield), tiles, stepping, proposal, replace, keys, trial_state_of(trial), HazardSettings(*hazard)
    )


@kernel
def action_masks_entry(shield: tuple, tiles: np.ndarray, hazards: tuple, hazard: tuple) -> np.ndarray:
    """:func:`action_masks` on its records as plain tuples."""
    return action_masks(ShieldTables(*shield), tiles, HazardMemory(*hazards), HazardSettings(*hazard))
