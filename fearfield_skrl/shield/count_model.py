"""The tabular baseline: per (tile, action), a Dirichlet posterior over the move classes.

The prior is what pretraining knows (the intended move at stride 1): ``count_prior`` pseudo-counts, of
which :data:`PRIOR_SLACK` are spread evenly over the other classes, so that no class is impossible. Fitting
(line 6) starts again from the prior and adds each buffer sample, split evenly over the classes consistent
with its landing (they land on the same tile from that tile, so the split does not change where the
posterior predicts landings). The prediction is the posterior mean.
"""

from __future__ import annotations

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.move_classes import FORWARD_ONE

PRIOR_SLACK = 0.01
"""The share of the prior's pseudo-counts on the classes other than the intended stride-1 move."""


def prior_counts(count_prior: float, classes: int) -> np.ndarray:
    """The Dirichlet prior's pseudo-counts of one (tile, action), ``(K,)``."""
    prior = np.full(classes, count_prior * PRIOR_SLACK / (classes - 1))
    prior[FORWARD_ONE] = count_prior * (1.0 - PRIOR_SLACK)
    return prior


@kernel
def fit_counts(
    counts: np.ndarray,
    envs: np.ndarray,
    prior: np.ndarray,
    tiles: np.ndarray,
    actions: np.ndarray,
    consistent: np.ndarray,
    filled: np.ndarray,
) -> None:
    """Rows ``envs`` of ``counts`` ``(E, S, A, K)``: the prior plus row ``i``'s first ``filled[i]`` samples
    (``tiles``, ``actions``, ``consistent`` bit sets, ``(len(envs), N)``), in place."""
    classes = prior.shape[0]
    for i in range(envs.shape[0]):
        e = envs[i]
        counts[e, :, :, :] = prior
        for n in range(filled[i]):
            bits = consistent[i, n]
            hits = 0
            for k in range(classes):
                hits += (bits >> k) & 1
            for k in range(classes):
                if (bits >> k) & 1:
                    counts[e, tiles[i, n], actions[i, n], k] += 1.0 / hits


@kernel
def count_probabilities(counts: np.ndarray) -> np.ndarray:
    """The posterior mean ``(E, S, A, K)`` of the counts."""
    probabilities = np.empty_like(counts)
    for e in range(counts.shape[0]):
        for tile in range(counts.shape[1]):
            for action in range(counts.shape[2]):
                total = counts[e, tile, action].sum()
                probabilities[e, tile, action] = counts[e, tile, action] / total
    return probabilities
