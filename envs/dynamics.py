"""The shifting dynamics, rewards and episode schedule, as pure array functions.

The single and the vector environment both step through :func:`step_tiles`, so
they cannot disagree. Every function works on NumPy arrays of any shape (one
element per sub-environment) and on plain integers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
"""Gymnasium's Frozen Lake action order."""

ACTION_NAMES = ("LEFT", "DOWN", "RIGHT", "UP")

ACTION_DROW = np.array([0, 1, 0, -1], dtype=np.int64)
ACTION_DCOL = np.array([-1, 0, 1, 0], dtype=np.int64)

DEFAULT_REWARDS: dict[str, float] = {"step": -0.01, "wall": -1.0, "hole": -100.0, "goal": 100.0}
"""Table 1: a step -0.01, hitting a wall -1 more, falling in a hole -100, reaching the goal +100."""

DEFAULT_SCHEDULE: tuple[tuple[int, int], ...] = ((350, 1), (200, 2), (150, 1))
"""Episodes per phase and the stride in that phase: 350 at stride 1, 200 at 2, 150 at 1."""


def move(
    row: np.ndarray, col: np.ndarray, action: np.ndarray, stride: np.ndarray, nrow: int, ncol: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Landing tile of ``stride`` tiles in the action's direction, and whether a wall was hit.

    A move that would leave the grid stops at the last tile inside it (a wall
    hit); the tiles slid over do not count.
    """
    target_row = row + ACTION_DROW[action] * stride
    target_col = col + ACTION_DCOL[action] * stride
    new_row = np.clip(target_row, 0, nrow - 1)
    new_col = np.clip(target_col, 0, ncol - 1)
    wall_hit = (new_row != target_row) | (new_col != target_col)
    return new_row, new_col, wall_hit


def validate_rewards(rewards: Mapping[str, float] | None) -> dict[str, float]:
    """:data:`DEFAULT_REWARDS` updated with ``rewards``; unknown keys or non-numbers raise ``ValueError``."""
    rewards = dict(rewards or {})
    unknown = sorted(set(rewards) - set(DEFAULT_REWARDS))
    if unknown:
        raise ValueError(f"unknown reward key(s) {unknown}; known: {sorted(DEFAULT_REWARDS)}")
    for key, value in rewards.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ValueError(f"reward {key!r} must be a number, got {value!r}")
    return {**DEFAULT_REWARDS, **{key: float(value) for key, value in rewards.items()}}


def step_tiles(
    state: np.ndarray,
    action: np.ndarray,
    stride: np.ndarray,
    desc: np.ndarray,
    rewards: Mapping[str, float] = DEFAULT_REWARDS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One deterministic transition from flat ``state`` index.

    Returns ``(next_state, reward, terminated, wall_hit, hole, goal)``. The
    reward is ``rewards["step"]`` (-0.01), plus ``rewards["wall"]`` (-1) for a
    wall hit; landing in a hole gives ``rewards["hole"]`` (-100) and on the goal
    ``rewards["goal"]`` (+100), replacing the step and wall terms; both end the
    episode.
    """
    nrow, ncol = desc.shape
    new_row, new_col, wall_hit = move(state // ncol, state % ncol, action, stride, nrow, ncol)
    next_state = new_row * ncol + new_col
    tile = desc.reshape(-1)[next_state]
    hole = tile == b"H"
    goal = tile == b"G"
    moving = rewards["step"] + rewards["wall"] * wall_hit
    reward = np.where(hole, rewards["hole"], np.where(goal, rewards["goal"], moving))
    return next_state, reward, hole | goal, wall_hit, hole, goal


class EpisodeSchedule:
    """Which stride holds in which episode: phases of ``(episodes, stride)``.

    Episode ``e`` (counted from 0) falls in the first phase whose cumulative
    length exceeds ``e``; after the last phase its stride holds forever.

    >>> schedule = EpisodeSchedule(((350, 1), (200, 2), (150, 1)))
    >>> [int(schedule.stride(e)) for e in (0, 349, 350, 549, 550, 10_000)]
    [1, 1, 2, 2, 1, 1]
    """

    def __init__(self, phases: Sequence[Sequence[int]] = DEFAULT_SCHEDULE) -> None:
        phases = [tuple(phase) for phase in phases]
        if not phases:
            raise ValueError("the schedule needs at least one phase (episodes, stride)")
        for phase in phases:
            if len(phase) != 2 or not all(_is_int(x) for x in phase):
                raise ValueError(f"each schedule phase is a pair of ints (episodes, stride), got {phase!r}")
            episodes, stride = phase
            if episodes <= 0:
                raise ValueError(f"schedule phase lengths must be positive, got {episodes}")
            if stride <= 0:
                raise ValueError(f"schedule strides must be positive ints, got {stride}")
        self.phases: tuple[tuple[int, int], ...] = tuple((int(n), int(s)) for n, s in phases)
        self._ends = np.cumsum([n for n, _ in self.phases])
        self._strides = np.array([s for _, s in self.phases], dtype=np.int64)

    @property
    def total_episodes(self) -> int:
        """Episodes in all phases together."""
        return int(self._ends[-1])

    @property
    def phase_starts(self) -> tuple[int, ...]:
        """First episode of each phase."""
        return (0, *(int(e) for e in self._ends[:-1]))

    def stride(self, episode: np.ndarray | int) -> np.ndarray:
        """Stride of episode index (or array of indices) ``episode``."""
        phase = np.minimum(np.searchsorted(self._ends, episode, side="right"), len(self.phases) - 1)
        return self._strides[phase]

    def __repr__(self) -> str:
        return f"EpisodeSchedule({self.phases!r})"


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)
