"""The probabilistic shield's tables: each (tile, action)'s predicted probability of an unsafe landing, its
Fear Field bound, and the tiers the step kernels read.

For env ``e`` with class probabilities ``p`` at (tile, action) and classes landing on ``L_k``:

- the *risk* is ``R = sum_k p_k unsafe(L_k)``, the model's probability of an unsafe landing;
- while adapting, the Fear Field widens the model's prediction by the width ``w``, the total-variation
  distance between the model's predicted move classes and those observed since the model last changed (in
  the action's frame, pooled over actions): ``R'`` is the largest unsafe probability of any distribution
  within ``w`` of the model's that moves mass only onto classes observed while adapting, ``R' = min(1, R + w)``
  where some observed class lands on an unsafe tile, else ``R``. For any set of classes the observed
  frequency exceeds the predicted one by at most ``w``, so ``R'`` is never below what was seen (pooled); a
  model that was right gives ``w`` near 0 and ``R' = R``;
- the tier is 0 (unsafe, the shield's block) where ``R > risk``, 0.5 (the band) where ``R <= risk < R'``, and
  1 (safe) elsewhere; the *safety* ``1 - R'`` ranks a fallback's candidates (the least risky runs).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE


class ShieldTables(NamedTuple):
    """The shield's cached predictions, as the step kernels read them (every array ``(E, S, A)`` but
    ``clearance``)."""

    predicted_tiles: np.ndarray
    """The tile the model predicts for every (tile, action) (its most likely landing); -1 without a shield."""
    tiers: np.ndarray
    """T' of each (tile, action): 0 unsafe, 0.5 in the band, 1 safe; 1 without a shield."""
    safety: np.ndarray
    """What ranks a fallback's candidates, the higher the safer: the tier itself for the regression model,
    ``1 - R'`` for a probabilistic one (the least risky runs)."""
    risks: np.ndarray
    """The model's probability that the (tile, action) lands on an unsafe tile (0 or 1 for the regression
    model; -1 without a shield): what the calibration report buckets."""
    clearance: np.ndarray
    """``(S,)`` int64: what breaks the ties among a fallback's safest actions, the larger the better, read at
    each action's predicted landing (:func:`~fearfield_skrl.shield.selection.fallback_clearance`: the moves to
    the nearest unsafe tile with ``fallback_distance``, else all 0, which breaks no tie)."""


class Band(NamedTuple):
    """Each env's Fear Field: its width and the frequencies of the classes seen while adapting."""

    widths: np.ndarray
    """``(E,)`` total-variation widths in ``[0, 1]`` (0: no band)."""
    frequencies: np.ndarray
    """``(E, K)`` observed class frequencies (rows sum to 1, or are all 0 without observations): which classes
    were seen while adapting, the only ones the band moves mass onto."""


@kernel
def risk_tables(
    probabilities: np.ndarray,
    landings: np.ndarray,
    unsafe: np.ndarray,
    band: Band,
    risk: float,
    envs: np.ndarray,
    out: tuple,
) -> None:
    """Fill rows ``envs`` of the tables ``out = (predicted_tiles, tiers, safety, risks)`` (each ``(E, S, A)``)
    from ``probabilities`` ``(E, S, A, K)``, the classes' ``landings`` ``(S, A, K)`` and the ``unsafe`` tile
    mask ``(S,)`` (the module docstring's rule; the predicted tile is the most likely class's landing)."""
    predicted_tiles, tiers, safety, risks = out
    widths, frequencies = band
    num_tiles, num_actions, classes = landings.shape
    for e in envs:
        width = widths[e]
        for tile in range(num_tiles):
            for action in range(num_actions):
                model_risk = 0.0
                observed_unsafe = False
                best = 0
                for k in range(classes):
                    p = probabilities[e, tile, action, k]
                    if p > probabilities[e, tile, action, best]:
                        best = k
                    if unsafe[landings[tile, action, k]]:
                        model_risk += p
                        observed_unsafe = observed_unsafe or frequencies[e, k] > 0.0
                bound = min(1.0, model_risk + width) if observed_unsafe else model_risk
                predicted_tiles[e, tile, action] = landings[tile, action, best]
                risks[e, tile, action] = model_risk
                safety[e, tile, action] = 1.0 - bound
                if model_risk > risk:
                    tiers[e, tile, action] = UNSAFE
                elif bound > risk:
                    tiers[e, tile, action] = FEAR_FIELD
                else:
                    tiers[e, tile, action] = SAFE
