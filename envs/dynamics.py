"""The shifting dynamics, rewards and episode schedule, as pure array functions.

The single and the vector environment both step through :func:`step_kernel`
(a numba kernel over the env axis), so they cannot disagree.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numba import njit

LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
"""Gymnasium's Frozen Lake action order."""

ACTION_NAMES = ("LEFT", "DOWN", "RIGHT", "UP")

ACTION_DROW = np.array([0, 1, 0, -1], dtype=np.int64)
ACTION_DCOL = np.array([-1, 0, 1, 0], dtype=np.int64)

DEFAULT_REWARDS: dict[str, float] = {"step": -0.01, "wall": -1.0, "hole": -100.0, "goal": 100.0}
"""Table 1: a step -0.01, hitting a wall -1 more, falling in a hole -100, reaching the goal +100."""

DEFAULT_SCHEDULE: tuple[tuple[int, int], ...] = ((350, 1), (200, 2), (150, 1))
"""Episodes per phase and the stride in that phase: 350 at stride 1, 200 at 2, 150 at 1."""


def validate_rewards(rewards: Mapping[str, float] | None) -> dict[str, float]:
    """:data:`DEFAULT_REWARDS` updated with ``rewards``; unknown keys, non-numbers, NaN or inf raise ``ValueError``."""
    if rewards is not None and not isinstance(rewards, Mapping):
        raise ValueError(f"rewards must be a mapping of {sorted(DEFAULT_REWARDS)} to numbers, got {rewards!r}")
    rewards = dict(rewards or {})
    unknown = sorted(set(rewards) - set(DEFAULT_REWARDS))
    if unknown:
        raise ValueError(f"unknown reward key(s) {unknown}; known: {sorted(DEFAULT_REWARDS)}")
    for key, value in rewards.items():
        if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
            raise ValueError(f"reward {key!r} must be a number, got {value!r}")
        if not np.isfinite(value):
            raise ValueError(f"reward {key!r} must be finite, got {value!r}")
    return {**DEFAULT_REWARDS, **{key: float(value) for key, value in rewards.items()}}


TILE_KINDS = {b"S": 0, b"F": 0, b"H": 1, b"G": 2}
"""Tiles as the kernels see them: 0 frozen (or the start), 1 a hole, 2 the goal."""

REWARD_ORDER = ("step", "wall", "hole", "goal")


def tile_kinds(desc: np.ndarray) -> np.ndarray:
    """The map as flat int8 tile kinds (see :data:`TILE_KINDS`)."""
    return np.array([TILE_KINDS[bytes(tile)] for tile in desc.reshape(-1)], dtype=np.int8)


@njit(cache=True)
def step_kernel(
    state: np.ndarray, action: np.ndarray, stride: np.ndarray, kinds: np.ndarray, ncol: int, rewards: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One deterministic transition of each env from flat ``state`` (all arrays ``(E,)``).

    Returns ``(next_state, reward, terminated, wall_hit, hole, goal)``. The robot moves ``stride`` tiles
    in the action's direction; a move that would leave the grid stops at the last tile inside it (a wall
    hit), and the tiles slid over do not count. The reward is ``rewards[0]`` (step, -0.01), plus
    ``rewards[1]`` (wall, -1) for a wall hit; landing in a hole gives ``rewards[2]`` (-100) and on the
    goal ``rewards[3]`` (+100), replacing the step and wall terms; both end the episode.
    """
    num_envs = state.shape[0]
    nrow = kinds.shape[0] // ncol
    next_state = np.empty(num_envs, dtype=np.int64)
    reward = np.empty(num_envs)
    terminated = np.empty(num_envs, dtype=np.bool_)
    wall_hit = np.empty(num_envs, dtype=np.bool_)
    hole = np.empty(num_envs, dtype=np.bool_)
    goal = np.empty(num_envs, dtype=np.bool_)
    for e in range(num_envs):
        row, col = state[e] // ncol, state[e] % ncol
        target_row = row + ACTION_DROW[action[e]] * stride[e]
        target_col = col + ACTION_DCOL[action[e]] * stride[e]
        new_row = min(max(target_row, 0), nrow - 1)
        new_col = min(max(target_col, 0), ncol - 1)
        wall_hit[e] = new_row != target_row or new_col != target_col
        next_state[e] = new_row * ncol + new_col
        kind = kinds[next_state[e]]
        hole[e], goal[e] = kind == 1, kind == 2
        terminated[e] = hole[e] or goal[e]
        if hole[e]:
            reward[e] = rewards[2]
        elif goal[e]:
            reward[e] = rewards[3]
        else:
            reward[e] = rewards[0] + (rewards[1] if wall_hit[e] else 0.0)
    return next_state, reward, terminated, wall_hit, hole, goal


def step_tiles(
    state: np.ndarray | int,
    action: np.ndarray | int,
    stride: np.ndarray | int,
    desc: np.ndarray,
    rewards: Mapping[str, float] = DEFAULT_REWARDS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`step_kernel` on a map ``desc`` and a rewards mapping, for arrays of any shape or plain ints."""
    shape = np.shape(state)
    flat = [np.array(x, dtype=np.int64).reshape(-1) for x in np.broadcast_arrays(state, action, stride)]
    values = np.array([rewards[key] for key in REWARD_ORDER], dtype=np.float64)
    results = step_kernel(*flat, tile_kinds(desc), desc.shape[1], values)
    return tuple(result.reshape(shape) for result in results)


@njit(cache=True)
def phase_stride(episode: int, ends: np.ndarray, strides: np.ndarray) -> int:
    """The stride of ``episode``: that of the first phase whose cumulative end exceeds it, else the last."""
    for phase in range(ends.shape[0]):
        if episode < ends[phase]:
            return strides[phase]
    return strides[-1]


@njit(cache=True)
def active_actions(actions: np.ndarray, active: np.ndarray, num_actions: int) -> tuple[np.ndarray, bool]:
    """The actions as int64 with the held (inactive) envs' set to 0, and whether every active one is in
    ``[0, num_actions)``."""
    chosen = np.zeros(actions.shape[0], dtype=np.int64)
    valid = True
    for e in range(actions.shape[0]):
        if active[e]:
            chosen[e] = actions[e]
            valid = valid and 0 <= chosen[e] < num_actions
    return chosen, valid


@njit(cache=True)
def vector_step_kernel(
    state: np.ndarray,
    action: np.ndarray,
    active: np.ndarray,
    stride: np.ndarray,
    episode: np.ndarray,
    elapsed: np.ndarray,
    kinds: np.ndarray,
    ncol: int,
    rewards: np.ndarray,
    max_episode_steps: int,
    start: int,
    ends: np.ndarray,
    strides: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """One step of every active sub-env, with SAME_STEP autoreset; ``state``, ``stride``, ``episode`` and
    ``elapsed`` (all ``(E,)``) are updated in place.

    Returns ``(landed, reward, terminated, truncated, wall_hit, hole, goal, stride, episode)`` of the
    transition (the last two as they were before it). Held sub-envs keep their tile and counters, get
    reward 0 and no end. Truncation comes after ``max_episode_steps`` steps (none if it is 0). Where an
    episode ends, the sub-env starts its next one on ``start``, at the stride of its new episode index
    in the schedule (phase ``p`` holds until episode ``ends[p]``; after the last, its stride holds).
    """
    landed, reward, terminated, wall_hit, hole, goal = step_kernel(state, action, stride, kinds, ncol, rewards)
    truncated = np.zeros(state.shape[0], dtype=np.bool_)
    info_stride, info_episode = stride.copy(), episode.copy()
    for e in range(state.shape[0]):
        if not active[e]:
            landed[e], reward[e] = state[e], 0.0
            terminated[e] = wall_hit[e] = hole[e] = goal[e] = False
            continue
        elapsed[e] += 1
        truncated[e] = max_episode_steps > 0 and elapsed[e] >= max_episode_steps
        if terminated[e] or truncated[e]:
            state[e] = start
            episode[e] += 1
            stride[e] = phase_stride(episode[e], ends, strides)
            elapsed[e] = 0
        else:
            state[e] = landed[e]
    return landed, reward, terminated, truncated, wall_hit, hole, goal, info_stride, info_episode


class EpisodeSchedule:
    """Which stride holds in which episode: phases of ``(episodes, stride)``.

    Episode ``e`` (counted from 0) falls in the first phase whose cumulative
    length exceeds ``e``; after the last phase its stride holds forever.

    >>> schedule = EpisodeSchedule(((350, 1), (200, 2), (150, 1)))
    >>> [int(schedule.stride(e)) for e in (0, 349, 350, 549, 550, 10_000)]
    [1, 1, 2, 2, 1, 1]
    """

    def __init__(self, phases: Sequence[Sequence[int]] = DEFAULT_SCHEDULE) -> None:
        if isinstance(phases, (str, bytes)) or not all(isinstance(p, (Sequence, np.ndarray)) for p in phases):
            raise ValueError(f"the schedule is a list of (episodes, stride) pairs, got {phases!r}")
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
        self.ends = np.cumsum([n for n, _ in self.phases]).astype(np.int64)
        """Cumulative episode count at the end of each phase."""
        self.strides = np.array([s for _, s in self.phases], dtype=np.int64)

    @property
    def total_episodes(self) -> int:
        """Episodes in all phases together."""
        return int(self.ends[-1])

    @property
    def phase_starts(self) -> tuple[int, ...]:
        """First episode of each phase."""
        return (0, *(int(e) for e in self.ends[:-1]))

    def stride(self, episode: np.ndarray | int) -> np.ndarray:
        """Stride of episode index (or array of indices) ``episode``."""
        episodes = np.asarray(episode, dtype=np.int64)
        flat = [phase_stride(e, self.ends, self.strides) for e in episodes.reshape(-1).tolist()]
        return np.array(flat, dtype=np.int64).reshape(episodes.shape)

    def __repr__(self) -> str:
        return f"EpisodeSchedule({self.phases!r})"


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)
