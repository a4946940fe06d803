"""Where the native env leads a move: the oracle the shield's move classes and the model tests check against."""

from __future__ import annotations

import numpy as np

from fearfield_skrl.envs.dynamics import step_tiles


def open_map(nrow: int, ncol: int) -> np.ndarray:
    """A map of frozen tiles only, as the env reads it (bytes ``(nrow, ncol)``)."""
    return np.full((nrow, ncol), b"F", dtype="S1")


def native_path(tile: int, parts: list[tuple[int, int]], desc: np.ndarray) -> int:
    """Where the native env's moves ``parts`` (``(direction, stride)``, one after the other) lead from
    ``tile`` on the map ``desc``."""
    for direction, stride in parts:
        if stride:
            tile = int(step_tiles(tile, direction, stride, desc)[0])
    return tile


def native_landing(tile: int, action: int, forward: int, left: int, desc: np.ndarray) -> int:
    """Where the native env leads the offset ``(forward, left)`` in ``action``'s frame from ``tile``: its
    forward part, then its sideways part, each a native move. The env clips the row and the column apart
    and each part moves only one of them, so the two steps land where the whole offset does."""
    along = ((action if forward >= 0 else action + 2) % 4, abs(forward))
    sideways = ((action + 1 if left >= 0 else action + 3) % 4, abs(left))
    return native_path(tile, [along, sideways], desc)
