"""Constraint tables: the shield's T (eq. 2) and the Fear Field's T' (eqs. 4-5).

Tiers: 0 unsafe (a hole), 0.5 in the Fear Field, 1 safe. Distances are
Euclidean on ``(row, col)``.
"""

from __future__ import annotations

import numpy as np
import torch

from fearfield_skrl.shield.geometry import WIDTH_DTYPE, nearest_hole_distances

UNSAFE, FEAR_FIELD, SAFE = 0.0, 0.5, 1.0
WIDTH_TORCH_DTYPE = torch.from_numpy(np.zeros(0, dtype=WIDTH_DTYPE)).dtype
"""The torch dtype of the geometry's widths and distances (:data:`~fearfield_skrl.shield.geometry.WIDTH_DTYPE`)."""


def distance_to_nearest_hole(hole_mask: torch.Tensor, ncol: int) -> torch.Tensor:
    """Euclidean distance from every tile to its nearest hole (0 on holes, inf if there are none), float64
    (:func:`~fearfield_skrl.shield.geometry.nearest_hole_distances`)."""
    return torch.from_numpy(nearest_hole_distances(hole_mask.reshape(-1).numpy(), ncol))


def fear_field_tiers(
    states: torch.Tensor, hole_mask: torch.Tensor, hole_distance: torch.Tensor, widths: torch.Tensor
) -> torch.Tensor:
    """T'(s) for ``states`` of shape ``(E, ...)`` given each env's band width ``widths`` ``(E,)``.

    0 on holes; 0.5 on non-hole tiles within the width of a hole (eq. 5); 1
    elsewhere. With width 0 this is T (no non-hole tile is at distance 0). The comparison is in
    float64 against :mod:`~fearfield_skrl.shield.geometry`'s distances, exact for the widths it produces.
    """
    width = widths.to(WIDTH_TORCH_DTYPE).reshape(-1, *([1] * (states.dim() - 1)))
    in_band = hole_distance[states] <= width
    tiers = torch.where(in_band, FEAR_FIELD, SAFE)
    return torch.where(hole_mask[states], UNSAFE, tiers).to(torch.float32)


def fear_field_table(hole_mask: torch.Tensor, hole_distance: torch.Tensor, widths: torch.Tensor) -> torch.Tensor:
    """The whole T' table ``(E, S)`` for each env's width (for rendering and tests)."""
    states = torch.arange(hole_mask.numel()).expand(widths.numel(), -1)
    return fear_field_tiers(states, hole_mask, hole_distance, widths)
