"""What the shield knows of the lake: its grid, holes and goal, and distances on ``(row, col)``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from numba import njit

from fearfield_skrl.envs.maps import validate_map
from fearfield_skrl.shield.constraints import distance_to_nearest_hole

NUM_MOVES = 4
"""The shield's action set: Gymnasium's Frozen Lake moves ``0 LEFT, 1 DOWN, 2 RIGHT, 3 UP``."""


class Grid:
    """A validated map as the shield uses it: flat hole/goal masks and each tile's distance to its nearest hole.

    Distances between tiles come from row/column arithmetic (:meth:`distance`), so nothing of size S x S
    is ever built.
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
        self.stride_one_deltas = np.array([-1, self.ncol, 1, -self.ncol], dtype=np.int64)
        """The flat move of each action at stride 1 (LEFT, DOWN, RIGHT, UP)."""

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Euclidean distance between flat tiles ``a`` and ``b`` ``(E,)`` on ``(row, col)`` (float32)."""
        return tile_distance(np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64), self.ncol)

    def at_wall(self, tiles: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Whether each tile lies on the border that its action moves towards (LEFT: column 0, ...).

        A move that hits a wall always ends on such a tile (it stops at the last tile inside the grid).
        """
        row, col = tiles // self.ncol, tiles % self.ncol
        on_border = np.stack((col == 0, row == self.nrow - 1, col == self.ncol - 1, row == 0), axis=-1)
        return np.take_along_axis(on_border, actions.reshape(-1, 1), axis=-1)[:, 0]


@njit(cache=True)
def tile_distance(a: np.ndarray, b: np.ndarray, ncol: int) -> np.ndarray:
    """Euclidean distance between flat tiles ``a[e]`` and ``b[e]`` on ``(row, col)``, float32 ``(E,)``."""
    distance = np.empty(a.shape[0], dtype=np.float32)
    for e in range(a.shape[0]):
        drow = np.float32(a[e] // ncol - b[e] // ncol)
        dcol = np.float32(a[e] % ncol - b[e] % ncol)
        distance[e] = np.hypot(drow, dcol)
    return distance
