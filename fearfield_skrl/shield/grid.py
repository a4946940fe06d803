"""What the shield knows of the lake: its grid, holes and goal, and distances on ``(row, col)``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from fearfield_skrl.compiled import kernel
from fearfield_skrl.envs.maps import validate_map
from fearfield_skrl.shield.constraints import distance_to_nearest_hole

NUM_MOVES = 4
"""The shield's action set: Gymnasium's Frozen Lake moves ``0 LEFT, 1 DOWN, 2 RIGHT, 3 UP``."""


class Grid:
    """A validated map as the shield uses it: flat hole/goal masks and each tile's distance to its nearest hole.

    Distances between tiles come from row/column arithmetic (:mod:`~fearfield_skrl.shield.geometry`), so
    nothing of size S x S is ever built.
    """

    def __init__(self, desc: Sequence[str]) -> None:
        array = validate_map(desc)
        self.nrow, self.ncol = array.shape
        self.num_tiles = self.nrow * self.ncol
        flat = array.reshape(-1)
        self.hole_mask = flat == b"H"
        self.goal_mask = flat == b"G"
        self.hole_distance = distance_to_nearest_hole(torch.from_numpy(self.hole_mask), self.ncol)
        """Each tile's Euclidean distance to its nearest hole (torch float64, ``(S,)``)."""


@kernel
def on_border_ahead(tiles: np.ndarray, actions: np.ndarray, nrow: int, ncol: int) -> np.ndarray:
    """Whether each tile lies on the border its action moves towards (LEFT: column 0, DOWN: the last row,
    RIGHT: the last column, UP: row 0), ``(E,)`` bool.

    A move that hits a wall always ends on such a tile (it stops at the last tile inside the grid).
    """
    ahead = np.empty(tiles.shape[0], dtype=np.bool_)
    for e in range(tiles.shape[0]):
        row, col, action = tiles[e] // ncol, tiles[e] % ncol, actions[e]
        ahead[e] = (
            (action == 0 and col == 0)
            or (action == 1 and row == nrow - 1)
            or (action == 2 and col == ncol - 1)
            or (action == 3 and row == 0)
        )
    return ahead
