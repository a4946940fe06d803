"""The lake's four moves, the one owner of their order and their offsets (the env, the shield and the model).

Gymnasium's Frozen Lake order: ``0 LEFT, 1 DOWN, 2 RIGHT, 3 UP``. A move of stride ``k`` changes the
``(row, col)`` by ``k * (ACTION_DROW[a], ACTION_DCOL[a])``; on the flat tile index of a grid with ``ncol``
columns that is :func:`flat_moves`; where it would leave the grid, :func:`clipped_move` (any offset:
:func:`clipped_offset`). A move under a wind (:func:`windy_landing`) slides, is pushed, then takes its last
step.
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
    return clipped_offset(tile, ACTION_DROW[action] * stride, ACTION_DCOL[action] * stride, nrow, ncol)


@kernel
def clipped_offset(tile: int, drow: int, dcol: int, nrow: int, ncol: int) -> int:
    """The tile the offset ``(drow, dcol)`` from flat ``tile`` leads to, its row and column each stopped at the
    border on its own (as the env's step clips a move)."""
    row = min(max(tile // ncol + drow, 0), nrow - 1)
    col = min(max(tile % ncol + dcol, 0), ncol - 1)
    return row * ncol + col


@kernel
def windy_landing(tile: int, action: int, stride: int, wind_drow: int, wind_dcol: int, nrow: int, ncol: int) -> int:
    """Where a move of ``stride`` tiles of ``action`` from ``tile`` lands under a wind ``(wind_drow, wind_dcol)``:
    it slides over ``stride - 1`` tiles, the wind pushes it by its offset, and it takes its last tile, each part
    stopped at the border. Without a wind it is :func:`clipped_move`; the tiles before the last step do not
    count (:class:`~fearfield_skrl.envs.StrideShift` steps the env itself from :func:`before_last_step`)."""
    return clipped_move(before_last_step(tile, action, stride, wind_drow, wind_dcol, nrow, ncol), action, 1, nrow, ncol)


@kernel
def before_last_step(tile: int, action: int, stride: int, wind_drow: int, wind_dcol: int, nrow: int, ncol: int) -> int:
    """The tile a move of :func:`windy_landing` reaches before its last step: ``stride - 1`` tiles of
    ``action``, then the wind's push, each stopped at the border."""
    slid = clipped_move(tile, action, stride - 1, nrow, ncol)
    return clipped_offset(slid, wind_drow, wind_dcol, nrow, ncol)


@kernel
def windy_landings(
    tiles: np.ndarray, actions: np.ndarray, stride: int, wind_drow: int, wind_dcol: int, nrow: int, ncol: int
) -> np.ndarray:
    """:func:`windy_landing` of each (tile, action) pair (int64 arrays of one length)."""
    landings = np.empty(tiles.shape[0], dtype=np.int64)
    for i in range(tiles.shape[0]):
        landings[i] = windy_landing(tiles[i], actions[i], stride, wind_drow, wind_dcol, nrow, ncol)
    return landings
