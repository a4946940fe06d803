"""The lake's four moves, the one owner of their order and their offsets (the env, the shield and the model).

Gymnasium's Frozen Lake order: ``0 LEFT, 1 DOWN, 2 RIGHT, 3 UP``. A move of stride ``k`` changes the
``(row, col)`` by ``k * (ACTION_DROW[a], ACTION_DCOL[a])``; on the flat tile index of a grid with ``ncol``
columns that is :func:`flat_moves`; where it would leave the grid, :func:`clipped_move`.
"""

from __future__ import annotations

import numpy as np

from fearfield_skrl.compiled import kernel

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
"""Gymnasium's Frozen Lake action order."""

NUM_MOVES = 4
"""How many moves there are (the shield's action set)."""

ACTION_NAMES = ("LEFT", "DOWN", "RIGHT", "UP")

ACTION_DROW = np.array([0, 1, 0, -1], dtype=np.int64)
"""Each action's row offset at stride 1."""
ACTION_DCOL = np.array([-1, 0, 1, 0], dtype=np.int64)
"""Each action's column offset at stride 1."""


def flat_moves(ncol: int, stride: int = 1) -> np.ndarray:
    """Each action's move on the flat tile index at ``stride``, away from walls: ``stride * (-1, ncol, 1, -ncol)``."""
    return stride * (ACTION_DROW * ncol + ACTION_DCOL)


@kernel
def clipped_move(tile: int, action: int, stride: int, nrow: int, ncol: int) -> int:
    """The tile ``stride`` moves of ``action`` from flat ``tile`` lead to, stopped at the border (the tiles slid
    over do not count)."""
    row = min(max(tile // ncol + ACTION_DROW[action] * stride, 0), nrow - 1)
    col = min(max(tile % ncol + ACTION_DCOL[action] * stride, 0), ncol - 1)
    return row * ncol + col
