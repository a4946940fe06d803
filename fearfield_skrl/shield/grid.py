"""What the shield knows of the lake: its grid, holes and goal, and distances on ``(row, col)``."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from fearfield_skrl.envs.maps import tile_mask, unsafe_mask, validate_map, wall_mask
from fearfield_skrl.shield.constraints import distance_to_nearest_hole
from fearfield_skrl.shield.geometry import unsafe_moves


class Grid:
    """A validated map as the shield uses it: flat unsafe-tile ("hole"), goal and wall masks, and each tile's
    distance to its nearest unsafe tile (Euclidean, and in moves).

    Distances between tiles come from row/column arithmetic (:mod:`~fearfield_skrl.shield.geometry`), so
    nothing of size S x S is ever built.
    """

    def __init__(self, desc: Sequence[str], unsafe_tiles: str = "H") -> None:
        array = validate_map(desc, unsafe_tiles)
        self.nrow, self.ncol = array.shape
        self.num_tiles = self.nrow * self.ncol
        self.hole_mask = unsafe_mask(array, unsafe_tiles)
        """The unsafe tiles (:func:`~fearfield_skrl.envs.maps.unsafe_mask`: the letters of ``unsafe_tiles``, the
        holes by default), flat ``(S,)``."""
        self.hole_tiles = tile_mask(array, "H")
        """The tiles lettered ``H``, the paper's holes (what ``counters["holes"]`` counts), flat ``(S,)``."""
        self.goal_mask = tile_mask(array, "G")
        self.walls = wall_mask(array)
        """The inner walls (``W``), flat ``(S,)``: every predicted move stops before them, as the env's."""
        self.hole_distance = distance_to_nearest_hole(torch.from_numpy(self.hole_mask), self.ncol)
        """Each tile's Euclidean distance to its nearest hole (torch float64, ``(S,)``)."""
        self.hole_moves = unsafe_moves(self.hole_mask, self.nrow, self.ncol, self.walls)
        """Each tile's distance in moves to its nearest unsafe tile, walls respected (int64 ``(S,)``,
        :func:`~fearfield_skrl.shield.geometry.unsafe_moves`): what a fallback's distance key reads."""
