"""The probabilistic models' outcomes: every relative move the env can produce, and where each lands.

A *move class* is a move relative to the action's own direction: ``stay``, or ``stride`` tiles
``forward``, to the ``left`` of it, ``backward`` or to the ``right``, for strides ``1 .. max_stride``
(``K = 1 + 4 * max_stride`` classes). The Frozen Lake moves are consecutive quarter turns
(``LEFT, DOWN, RIGHT, UP``), so the direction of class ``k`` under action ``a`` is ``(a + turn_k) % 4``:
turn 0 forward, 1 left (LEFT turned once is DOWN: the robot's left when it faces west), 2 backward, 3 right;
1 and 3 are where Gymnasium's ``is_slippery`` sends a move.
In the action's frame, one stride shift or one slip is one class for every action alike.

A class lands where its move, stopped at the border (:func:`~fearfield_skrl.envs.moves.clipped_move`),
leads; near a border several classes land on one tile, so an observed landing is *consistent* with a set
of classes (:func:`consistent_classes`), and its probability is their sum.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.envs.moves import NUM_MOVES, clipped_move

FORWARD_ONE = 1
"""The class of the intended move at stride 1 (what pretraining teaches)."""
MAX_CLASSES = 64
"""The most classes a landing's consistent set can hold: the models train on int64 bit sets of them
(:func:`~fearfield_skrl.shield.probabilistic_model.consistent_bits`), bit ``k`` for class ``k``."""
MAX_STRIDE = (MAX_CLASSES - 1) // NUM_MOVES
"""The longest stride with a class (15: ``1 + 4 * 15 = 61`` classes fit in :data:`MAX_CLASSES`); the bound of
``cfg.model_max_stride``."""


class MoveClasses(NamedTuple):
    """The ``K`` move classes: class 0 is ``stay``, class ``1 + 4 * (stride - 1) + turn`` the rest."""

    turns: np.ndarray
    """Each class's quarter turns from the action's direction (``-1`` for ``stay``), int64 ``(K,)``."""
    strides: np.ndarray
    """Each class's stride (0 for ``stay``), int64 ``(K,)``."""


def move_classes(max_stride: int) -> MoveClasses:
    """The ``1 + 4 * max_stride`` classes of strides ``1 .. max_stride`` (``1 <= max_stride <=``
    :data:`MAX_STRIDE`)."""
    if not 1 <= max_stride <= MAX_STRIDE:
        raise ValueError(f"max_stride must be at least 1 and at most {MAX_STRIDE}, got {max_stride}")
    turns = [-1] + [turn for _ in range(max_stride) for turn in range(NUM_MOVES)]
    strides = [0] + [stride for stride in range(1, max_stride + 1) for _ in range(NUM_MOVES)]
    return MoveClasses(np.array(turns, dtype=np.int64), np.array(strides, dtype=np.int64))


@kernel
def class_tiles(turns: np.ndarray, strides: np.ndarray, nrow: int, ncol: int) -> np.ndarray:
    """Where each class lands from every tile under every action, int64 ``(S, A, K)``."""
    num_tiles = nrow * ncol
    tiles = np.empty((num_tiles, NUM_MOVES, turns.shape[0]), dtype=np.int64)
    for tile in range(num_tiles):
        for action in range(NUM_MOVES):
            for k in range(turns.shape[0]):
                if strides[k] == 0:
                    tiles[tile, action, k] = tile
                else:
                    direction = (action + turns[k]) % NUM_MOVES
                    tiles[tile, action, k] = clipped_move(tile, direction, strides[k], nrow, ncol)
    return tiles


@kernel
def consistent_classes(landings: np.ndarray, landed: int) -> np.ndarray:
    """Which classes of one (tile, action) (their ``landings``, ``(K,)``) land on ``landed`` (bool ``(K,)``)."""
    return landings == landed


@kernel
def landing_probability(probabilities: np.ndarray, consistent: np.ndarray) -> float:
    """The probability of a landing: the sum of the ``probabilities`` of its ``consistent`` classes (bool
    ``(K,)``, :func:`consistent_classes`), in class order."""
    total = 0.0
    for k in range(consistent.shape[0]):
        if consistent[k]:
            total += probabilities[k]
    return total
