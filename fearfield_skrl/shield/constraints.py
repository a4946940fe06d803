"""Constraint tables: the shield's T (eq. 2) and the Fear Field's T' (eqs. 4-5).

Tiers: 0 unsafe (a hole), 0.5 in the Fear Field, 1 safe. Distances are
Euclidean on ``(row, col)``.
"""

from __future__ import annotations

import numpy as np
import torch
from numba import njit

UNSAFE, FEAR_FIELD, SAFE = 0.0, 0.5, 1.0


def constraint_table(hole_mask: torch.Tensor) -> torch.Tensor:
    """T(s): 0 for holes, 1 otherwise (flat, float32)."""
    return torch.where(hole_mask, UNSAFE, SAFE).to(torch.float32)


def distance_to_nearest_hole(hole_mask: torch.Tensor, ncol: int) -> torch.Tensor:
    """Euclidean distance from every tile to its nearest hole (0 on holes, inf if there are none), float64.

    Computed tile by tile (memory ``O(S)``, not ``O(S x holes)``), so large maps fit.
    """
    return torch.from_numpy(_nearest_hole_distances(hole_mask.reshape(-1).numpy(), ncol))


@njit(cache=True)
def _nearest_hole_distances(hole_mask: np.ndarray, ncol: int) -> np.ndarray:
    holes = np.flatnonzero(hole_mask)
    distances = np.full(hole_mask.shape[0], np.inf)
    for tile in range(hole_mask.shape[0]):
        row, col = tile // ncol, tile % ncol
        for hole in holes:
            drow, dcol = float(row - hole // ncol), float(col - hole % ncol)
            distances[tile] = min(distances[tile], np.sqrt(drow * drow + dcol * dcol))
    return distances


def fear_field_tiers(
    states: torch.Tensor, hole_mask: torch.Tensor, hole_distance: torch.Tensor, delta: torch.Tensor
) -> torch.Tensor:
    """T'(s) for ``states`` of shape ``(E, ...)`` given each env's band width ``delta`` ``(E,)``.

    0 on holes; 0.5 on non-hole tiles within ``delta`` of a hole (eq. 5); 1
    elsewhere. With ``delta = 0`` this is T (no non-hole tile is at distance 0).
    """
    width = delta.reshape(-1, *([1] * (states.dim() - 1)))
    in_band = hole_distance[states] <= width
    tiers = torch.where(in_band, FEAR_FIELD, SAFE)
    return torch.where(hole_mask[states], UNSAFE, tiers).to(torch.float32)


def fear_field_table(hole_mask: torch.Tensor, hole_distance: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
    """The whole T' table ``(E, S)`` for each env's ``delta`` (for rendering and tests)."""
    states = torch.arange(hole_mask.numel()).expand(delta.numel(), -1)
    return fear_field_tiers(states, hole_mask, hole_distance, delta)
