"""An exact check of the look-ahead risk: a model's predictions as an MDP, solved by the Storm model checker.

This module owns the export to Storm (through ``stormpy``, the ``verify`` extra) and reads only
:class:`~fearfield_skrl.shield.lookahead.Outcomes`, so a user can verify any shield's tables themselves:

    mdp = shield_mdp(outcomes, unsafe, ends_safely)
    risks = model_checked_risks(outcomes, unsafe, ends_safely, horizon=3)   # R_k from Storm

The MDP has one state per tile and one per (tile, action). A tile's choices are its actions, each leading to
its predicted landings with their probabilities; an unsafe tile (label ``"unsafe"``) and a tile that ends the
episode safely (label ``"ends_safely"``) loop on themselves. The state of (tile, action) has one choice, that
action's landings, so that ``Pmin=? [F<=k "unsafe"]`` from it is the chance of an unsafe landing within ``k``
steps after taking the action when the later steps are chosen to avoid it, i.e.
:func:`~fearfield_skrl.shield.lookahead.k_step_risks` computed independently. The band's worst case is not
in this export: the model is taken as it is (``budget`` must be 0).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fearfield_skrl.shield.lookahead import NO_LANDING, Outcomes


def _stormpy() -> Any:
    try:
        import stormpy
    except ImportError as error:  # pragma: no cover - the extra is part of the test install
        raise ImportError("the exact check needs stormpy: pip install 'fearfield-skrl[verify]'") from error
    return stormpy


def committed_state(tile: int, action: int, num_tiles: int, num_actions: int) -> int:
    """The MDP state of having taken ``action`` at ``tile`` (the states after the ``num_tiles`` tiles)."""
    return num_tiles + tile * num_actions + action


def shield_mdp(outcomes: Outcomes, unsafe: np.ndarray, ends_safely: np.ndarray) -> Any:
    """The model's predictions as a ``stormpy`` sparse MDP (the module docstring's layout)."""
    _stormpy()
    from stormpy.datastructures import SparseMatrixBuilder
    from stormpy.models import SparseMdp, SparseModelComponents, StateLabeling

    landings, probabilities, _, budget = outcomes
    if budget > 0.0:
        raise ValueError("shield_mdp exports the model as it is: its outcomes must have budget 0 (no band)")
    num_tiles, num_actions, _ = landings.shape
    builder = SparseMatrixBuilder(0, 0, 0, False, True, 0)
    row = 0
    for tile in range(num_tiles):  # the tiles' choices
        builder.new_row_group(row)
        if unsafe[tile] or ends_safely[tile]:
            builder.add_next_value(row, tile, 1.0)
            row += 1
            continue
        for action in range(num_actions):
            _add_distribution(builder, row, landings[tile, action], probabilities[tile, action])
            row += 1
    for tile in range(num_tiles):  # each (tile, action) taken: one choice, its landings
        for action in range(num_actions):
            builder.new_row_group(row)
            _add_distribution(builder, row, landings[tile, action], probabilities[tile, action])
            row += 1
    states = num_tiles * (1 + num_actions)
    labeling = StateLabeling(states)
    for label, mask in (("unsafe", unsafe), ("ends_safely", ends_safely)):
        labeling.add_label(label)
        for tile in np.flatnonzero(mask):
            labeling.add_label_to_state(label, int(tile))
    matrix = builder.build(row, states)
    return SparseMdp(SparseModelComponents(transition_matrix=matrix, state_labeling=labeling))


def _add_distribution(builder: Any, row: int, landings: np.ndarray, probabilities: np.ndarray) -> None:
    """One choice's row: the probability of each landing tile, merged and in column order (Storm's format)."""
    merged: dict[int, float] = {}
    for landing, probability in zip(landings.tolist(), probabilities.tolist(), strict=True):
        if landing != NO_LANDING and probability > 0.0:
            merged[landing] = merged.get(landing, 0.0) + probability
    for landing in sorted(merged):
        builder.add_next_value(row, landing, merged[landing])


def model_checked_risks(outcomes: Outcomes, unsafe: np.ndarray, ends_safely: np.ndarray, horizon: int) -> np.ndarray:
    """``R_k(s, a)`` for ``k = horizon`` of every (tile, action), float64 ``(S, A)``, from Storm's
    ``Pmin=? [F<=k "unsafe"]`` at each (tile, action)'s state of :func:`shield_mdp`."""
    stormpy = _stormpy()
    mdp = shield_mdp(outcomes, np.asarray(unsafe, dtype=np.bool_), np.asarray(ends_safely, dtype=np.bool_))
    formula = stormpy.parse_properties(f'Pmin=? [F<={int(horizon)} "unsafe"]')[0]
    values = np.asarray(stormpy.model_checking(mdp, formula, only_initial_states=False).get_value_vector())
    num_tiles, num_actions, _ = outcomes.landings.shape
    return values[num_tiles:].reshape(num_tiles, num_actions)
