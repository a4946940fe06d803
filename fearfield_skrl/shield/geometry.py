"""Distances between tiles, the one owner of the Fear Field's geometry.

Every distance the shield uses (the prediction error that sets the band's
width, and each tile's distance to its nearest hole that the band is tested
against) is ``sqrt(drow**2 + dcol**2)`` of integer row and column offsets,
computed here in one way: the squared distance in integers, then one
correctly rounded float64 square root. So a width set from an error of
squared length ``k`` is the very float that a hole at squared distance ``k``
gets, and ``distance <= width`` holds exactly when ``k_tile <= k``: the square
root is monotone, so the band never loses a ring to rounding.

The fallback's distance key is a distance of another kind, in moves: :func:`unsafe_moves`.
"""

from __future__ import annotations

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.envs.moves import NUM_MOVES, clipped_move

WIDTH_DTYPE = np.float64
"""The dtype of every width and distance (float64: exact for squared distances below 2**53)."""


@kernel
def squared_distance(a: int, b: int, ncol: int) -> int:
    """``drow**2 + dcol**2`` between flat tiles ``a`` and ``b`` of a grid with ``ncol`` columns (an integer)."""
    drow = a // ncol - b // ncol
    dcol = a % ncol - b % ncol
    return drow * drow + dcol * dcol


@kernel
def tile_distance(a: np.ndarray, b: np.ndarray, ncol: int) -> np.ndarray:
    """Euclidean distance between flat tiles ``a[e]`` and ``b[e]`` on ``(row, col)``, float64 ``(E,)``."""
    distance = np.empty(a.shape[0], dtype=np.float64)
    for e in range(a.shape[0]):
        distance[e] = np.sqrt(np.float64(squared_distance(a[e], b[e], ncol)))
    return distance


@kernel
def nearest_hole_distances(hole_mask: np.ndarray, ncol: int) -> np.ndarray:
    """Each tile's distance to its nearest hole (0 on holes, inf without holes), float64 ``(S,)``.

    Exact in integers, in ``O(S * ncol)``: first each tile's row distance to the nearest hole of its own
    column (two passes per column), then for each tile the least ``dcol**2 + drow**2`` over the columns.
    """
    nrow = hole_mask.shape[0] // ncol
    far = nrow + ncol  # farther than any hole can be
    vertical = np.full((nrow, ncol), far, dtype=np.int64)
    for col in range(ncol):
        last = -far
        for row in range(nrow):
            if hole_mask[row * ncol + col]:
                last = row
            vertical[row, col] = row - last
        last = nrow + far
        for row in range(nrow - 1, -1, -1):
            if hole_mask[row * ncol + col]:
                last = row
            vertical[row, col] = min(vertical[row, col], last - row)
    distances = np.full(hole_mask.shape[0], np.inf)
    for row in range(nrow):
        for col in range(ncol):
            nearest = -1
            for other in range(ncol):
                if vertical[row, other] < far:
                    squared = (col - other) * (col - other) + vertical[row, other] * vertical[row, other]
                    if nearest < 0 or squared < nearest:
                        nearest = squared
            if nearest >= 0:
                distances[row * ncol + col] = np.sqrt(np.float64(nearest))
    return distances


@kernel
def unsafe_moves(unsafe: np.ndarray, nrow: int, ncol: int, walls: np.ndarray) -> np.ndarray:
    """Each tile's distance in moves to its nearest unsafe tile, int64 ``(S,)``: 0 on an unsafe tile, else the
    fewest one-tile moves of a path to one, each move stopped before the border or a wall of ``walls`` as the
    env's (:func:`~fearfield_skrl.envs.moves.clipped_move`); ``S`` where no path reaches one (no unsafe tile,
    or one walled off). Without walls that is the Manhattan distance to the nearest unsafe tile.

    A breadth-first search from every unsafe tile at once: a one-tile move joins two open tiles both ways, so
    the moves leading out of an unsafe tile's neighbourhood are the moves leading into it.
    """
    num_tiles = nrow * ncol
    moves = np.full(num_tiles, num_tiles, dtype=np.int64)
    frontier = np.flatnonzero(unsafe)
    moves[frontier] = 0
    queue = np.empty(num_tiles, dtype=np.int64)
    queue[: frontier.shape[0]] = frontier
    head, tail = 0, frontier.shape[0]
    while head < tail:
        tile = queue[head]
        head += 1
        for action in range(NUM_MOVES):
            step = clipped_move(tile, action, 1, nrow, ncol, walls)
            if moves[step] > moves[tile] + 1:
                moves[step] = moves[tile] + 1
                queue[tail] = step
                tail += 1
    return moves
