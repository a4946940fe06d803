"""Look-ahead risk: the probability of entering an unsafe tile within ``k`` steps, ``R_k(s, a)``.

This module owns the k-step rule and nothing else: it reads a model's predicted transitions, written as
:class:`Outcomes`, and never a model, an agent or an env.

``R_k(s, a)`` is the probability of landing on an unsafe tile within ``k`` steps after taking ``a`` at ``s``,
when every later step takes the safest action (the one with the least risk for the steps left). It is
bounded value iteration over the model's predictions, with ``W_0 = unsafe`` and for ``j = 1 .. k``:

- ``R_j(s, a) = E[W_{j-1}(s')]``, the expectation over the landings ``s'`` of ``(s, a)``;
- ``W_j(s) = 1`` on an unsafe tile, ``0`` on a tile that ends the episode safely (the goal), else
  ``min_a R_j(s, a)``.

``R_1`` is the one-step risk every shield here already uses. The Fear Field's band makes the expectation a
worst case: an adversary may move up to ``budget`` of the probability (a total-variation distance) onto the
landings marked ``adversarial``, and it moves that mass where ``W`` is largest, taken from where ``W`` is
smallest (:func:`robust_expectation`).

- For the regression model (:func:`regression_outcomes`) the prediction is one tile. Its band, width ``w``,
  lets the landing be any tile within Euclidean distance ``w`` of it, so ``R_1`` is 1 exactly where the band
  of eq. 5 reaches an unsafe tile.
- For a probabilistic model (:func:`class_outcomes`) the landings are its move classes. Its band moves up to
  ``w``, its total-variation width, onto the classes seen while adapting, as :mod:`~fearfield_skrl.shield.risk`
  does for one step.

``budget = 0`` is the model taken as it is.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel

NO_LANDING = -1
"""A padding slot of :attr:`Outcomes.landings`: no outcome (its probability is 0)."""


class Outcomes(NamedTuple):
    """A model's predicted transitions from every (tile, action), with the band's freedom (``K`` slots each)."""

    landings: np.ndarray
    """``(S, A, K)`` int64: the tile of each outcome, or :data:`NO_LANDING`."""
    probabilities: np.ndarray
    """``(S, A, K)`` float64: each outcome's probability under the model (a row sums to 1)."""
    adversarial: np.ndarray
    """``(S, A, K)`` bool: the outcomes the band may move probability onto."""
    budget: float
    """How much probability the band may move, in ``[0, 1]`` (0: no band)."""


def regression_outcomes(predicted_tiles: np.ndarray, width: float, nrow: int, ncol: int) -> Outcomes:
    """The regression model's outcomes: its predicted tile (``(S, A)`` int) with probability 1, and with a band
    of ``width > 0`` every tile within Euclidean distance ``width`` of it as an adversarial outcome (budget 1).
    The distance is :mod:`~fearfield_skrl.shield.geometry`'s (one square root of an integer), as eq. 5's band
    measures it: comparing squared distances with ``width ** 2`` would lose the tiles at squared distance 13
    from a width of ``sqrt(13)``, whose square is below 13 in floats."""
    predicted = np.asarray(predicted_tiles, dtype=np.int64)
    if width <= 0.0:
        landings = predicted[:, :, None].copy()
        return Outcomes(landings, np.ones(landings.shape), np.zeros(landings.shape, dtype=np.bool_), 0.0)
    landings = band_tiles(float(width), nrow, ncol)[predicted]
    probabilities = (landings == predicted[:, :, None]).astype(np.float64)
    return Outcomes(landings, probabilities, landings != NO_LANDING, 1.0)


@functools.lru_cache(maxsize=64)
def band_tiles(width: float, nrow: int, ncol: int) -> np.ndarray:
    """Every tile's band of ``width`` on an ``nrow x ncol`` grid: ``(S, K)`` int64, row ``s`` the tiles within
    Euclidean distance ``width`` of ``s`` in tile order, padded with :data:`NO_LANDING` (cached: a band's width
    recurs from refresh to refresh; read-only)."""
    rows, cols = np.divmod(np.arange(nrow * ncol), ncol)
    squared = (rows[:, None] - rows[None, :]) ** 2 + (cols[:, None] - cols[None, :]) ** 2
    near = np.sqrt(squared.astype(np.float64)) <= width  # the geometry's distances: exact at the band's edge
    slots = int(near.sum(axis=1).max())
    in_band_first = np.argsort(~near, axis=1, kind="stable")[:, :slots]  # a tile's band tiles first, in order
    band = np.where(np.take_along_axis(near, in_band_first, axis=1), in_band_first, NO_LANDING)
    band.flags.writeable = False
    return band


def class_outcomes(probabilities: np.ndarray, landings: np.ndarray, seen: np.ndarray, width: float) -> Outcomes:
    """A probabilistic model's outcomes: its class ``probabilities`` and their ``landings`` (both ``(S, A, K)``),
    the band moving up to ``width`` onto the classes ``seen`` while adapting (bool ``(K,)``)."""
    adversarial = np.broadcast_to(np.asarray(seen, dtype=np.bool_), landings.shape).copy()
    return Outcomes(
        np.asarray(landings, dtype=np.int64), np.asarray(probabilities, dtype=np.float64), adversarial, float(width)
    )


@kernel
def robust_expectation(
    values: np.ndarray,
    landings: np.ndarray,
    probabilities: np.ndarray,
    adversarial: np.ndarray,
    budget: float,
    taken: np.ndarray,
) -> float:
    """The largest expectation of ``values`` (``(S,)``) over the distributions within total variation ``budget``
    of one (tile, action)'s ``probabilities`` (``(K,)``) that add probability only to ``adversarial`` outcomes.
    ``taken`` (bool, at least ``K`` long, overwritten) is the caller's scratch space, so that evaluating many
    (tile, action) pairs allocates nothing per pair.

    The adversary adds the mass to the adversarial outcome of highest value ``v*`` and takes it from the
    outcomes of lowest value first (the first slot among equal values), so the expectation grows by
    ``m (v* - v)`` for each mass ``m`` moved from an outcome of value ``v``, until the budget is spent or every
    outcome left is worth ``v*``.
    """
    slots = landings.shape[0]
    expectation = 0.0
    top = -1.0
    for k in range(slots):
        taken[k] = False
        if landings[k] == NO_LANDING:
            continue
        expectation += probabilities[k] * values[landings[k]]
        if adversarial[k] and values[landings[k]] > top:
            top = values[landings[k]]
    if budget <= 0.0 or top < 0.0:
        return expectation
    left = budget
    while left > 0.0:
        lowest = -1  # the outcome with probability left to take of lowest value
        for k in range(slots):
            if taken[k] or landings[k] == NO_LANDING or probabilities[k] <= 0.0:
                continue
            if lowest < 0 or values[landings[k]] < values[landings[lowest]]:
                lowest = k
        if lowest < 0 or values[landings[lowest]] >= top:
            break
        taken[lowest] = True
        moved = min(left, probabilities[lowest])
        expectation += moved * (top - values[landings[lowest]])
        left -= moved
    return expectation


@kernel
def k_step_risks(
    landings: np.ndarray,
    probabilities: np.ndarray,
    adversarial: np.ndarray,
    budget: float,
    unsafe: np.ndarray,
    ends_safely: np.ndarray,
    horizon: int,
) -> np.ndarray:
    """``R_j(s, a)`` for every ``j = 1 .. horizon`` (at least 1) and every (tile, action), float64
    ``(horizon, S, A)`` whose row ``j - 1`` is ``R_j`` (the module docstring's recursion computes them in turn).
    ``unsafe`` and ``ends_safely`` (the goal) are bool ``(S,)`` tile masks."""
    num_tiles, num_actions, slots = landings.shape
    values = unsafe.astype(np.float64)  # W_0
    risks = np.zeros((horizon, num_tiles, num_actions))
    taken = np.zeros(slots, dtype=np.bool_)
    for j in range(horizon):
        for tile in range(num_tiles):
            for action in range(num_actions):
                risks[j, tile, action] = robust_expectation(
                    values, landings[tile, action], probabilities[tile, action], adversarial[tile, action], budget,
                    taken,
                )  # fmt: skip
        for tile in range(num_tiles):  # W_j: the safest action's risk for the steps left
            if unsafe[tile]:
                values[tile] = 1.0
            elif ends_safely[tile]:
                values[tile] = 0.0
            else:
                values[tile] = risks[j, tile].min()
    return risks


def risks_by_step(outcomes: Outcomes, unsafe: np.ndarray, ends_safely: np.ndarray, horizon: int) -> np.ndarray:
    """:func:`k_step_risks` of ``outcomes``: ``R_1 .. R_horizon`` stacked, ``(horizon, S, A)`` (``horizon >= 1``)."""
    if horizon < 1:
        raise ValueError(f"the horizon must be at least 1 step, got {horizon}")
    landings, probabilities, adversarial, budget = outcomes
    return k_step_risks(
        landings,
        probabilities,
        adversarial,
        float(budget),
        np.asarray(unsafe, dtype=np.bool_),
        np.asarray(ends_safely, dtype=np.bool_),
        int(horizon),
    )


def risks_of(outcomes: Outcomes, unsafe: np.ndarray, ends_safely: np.ndarray, horizon: int) -> np.ndarray:
    """``R_horizon`` of ``outcomes``, ``(S, A)`` (the last row of :func:`risks_by_step`)."""
    return risks_by_step(outcomes, unsafe, ends_safely, horizon)[-1]
