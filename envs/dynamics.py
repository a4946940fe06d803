"""The shifting dynamics, rewards and episode schedule, as pure array functions.

The single and the vector environment both step through :func:`step_kernel`
(a numba kernel over the env axis), so they cannot disagree.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.random_streams import stream_uniform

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


@kernel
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


@kernel
def phase_index(episode: int, ends: np.ndarray) -> int:
    """The phase of ``episode``: the first whose cumulative end exceeds it, else the last."""
    for phase in range(ends.shape[0]):
        if episode < ends[phase]:
            return phase
    return ends.shape[0] - 1


@kernel
def episode_dynamics(
    episode: int, ends: np.ndarray, length_probabilities: np.ndarray, slips: np.ndarray, ramps: np.ndarray
) -> tuple[np.ndarray, float]:
    """Episode ``episode``'s step-length probabilities and slip: its phase's, mixed with the previous
    phase's over the phase's ramp (see :class:`EpisodeSchedule`)."""
    phase = phase_index(episode, ends)
    into = episode - (ends[phase - 1] if phase > 0 else 0)
    if phase == 0 or ramps[phase] == 0 or into >= ramps[phase] or episode >= ends[-1]:
        return length_probabilities[phase].copy(), slips[phase]
    weight = (into + 1) / ramps[phase]
    mixed = (1.0 - weight) * length_probabilities[phase - 1] + weight * length_probabilities[phase]
    return mixed, (1.0 - weight) * slips[phase - 1] + weight * slips[phase]


@kernel
def episode_stride(
    episode: int, ends: np.ndarray, length_probabilities: np.ndarray, slips: np.ndarray, ramps: np.ndarray
) -> int:
    """The stride of episode ``episode``: its most likely step length, ramps included (the shorter on a tie)."""
    probabilities, _ = episode_dynamics(episode, ends, length_probabilities, slips, ramps)
    return int(np.argmax(probabilities)) + 1


DRAWS_PER_MOVE = 3
"""Uniforms a sub-env draws per move: step length, slip or not, which side."""


@kernel
def realise_moves(
    action: np.ndarray,
    episode: np.ndarray,
    active: np.ndarray,
    keys: np.ndarray,
    moves: np.ndarray,
    ends: np.ndarray,
    length_probabilities: np.ndarray,
    slips: np.ndarray,
    ramps: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each active sub-env's move this step: ``(direction, stride, slipped, phase)``, all ``(E,)``.

    Sub-env ``e`` draws uniforms ``3 m .. 3 m + 2`` of its SplitMix64 stream ``keys[e]``, ``m = moves[e]``
    (its moves so far; counted up here): the step length by inverse CDF of the episode's distribution, a
    slip with the episode's probability, and the side (``action - 1`` or ``action + 1``, mod 4: the two
    perpendicular moves in Gymnasium's LEFT, DOWN, RIGHT, UP order). A deterministic phase gives the
    action and the phase's stride whatever the draws. Held sub-envs draw nothing (stride 0).
    """
    num_envs = action.shape[0]
    direction = action.copy()
    stride = np.zeros(num_envs, dtype=np.int64)
    slipped = np.zeros(num_envs, dtype=np.bool_)
    phase = np.zeros(num_envs, dtype=np.int64)
    for e in range(num_envs):
        phase[e] = phase_index(episode[e], ends)
        if not active[e]:
            continue
        probabilities, slip = episode_dynamics(episode[e], ends, length_probabilities, slips, ramps)
        first = np.uint64(moves[e]) * np.uint64(DRAWS_PER_MOVE)
        u_length = stream_uniform(keys[e], first)
        u_slip = stream_uniform(keys[e], first + np.uint64(1))
        u_side = stream_uniform(keys[e], first + np.uint64(2))
        moves[e] += 1
        cumulative = 0.0
        for length in range(probabilities.shape[0]):
            if probabilities[length] > 0.0:
                stride[e] = length + 1  # the longest possible length, should rounding leave u above the CDF
                cumulative += probabilities[length]
                if u_length < cumulative:
                    break
        if u_slip < slip:
            slipped[e] = True
            direction[e] = (action[e] + (3 if u_side < 0.5 else 1)) % 4
    return direction, stride, slipped, phase


@kernel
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


@kernel
def vector_step_kernel(
    state: np.ndarray,
    direction: np.ndarray,
    move_stride: np.ndarray,
    active: np.ndarray,
    stride: np.ndarray,
    episode: np.ndarray,
    elapsed: np.ndarray,
    kinds: np.ndarray,
    ncol: int,
    rewards: np.ndarray,
    max_episode_steps: int,
    start: int,
    schedule: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[np.ndarray, ...]:
    """One step of every active sub-env, with SAME_STEP autoreset; ``state``, ``stride``, ``episode`` and
    ``elapsed`` (all ``(E,)``) are updated in place. Each moves ``move_stride`` tiles towards ``direction``
    (the move :func:`realise_moves` drew); ``stride`` is each sub-env's episode stride (for the infos).

    Returns ``(landed, reward, terminated, truncated, wall_hit, hole, goal, stride, episode)`` of the
    transition (the last two as they were before it). Held sub-envs keep their tile and counters, get
    reward 0 and no end. Truncation comes after ``max_episode_steps`` steps (none if it is 0). Where an
    episode ends, the sub-env starts its next one on ``start``, at the stride of its new episode index
    (:func:`episode_stride` of ``schedule``, which is :attr:`EpisodeSchedule.arrays`).
    """
    ends, length_probabilities, slips, ramps = schedule
    landed, reward, terminated, wall_hit, hole, goal = step_kernel(state, direction, move_stride, kinds, ncol, rewards)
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
            stride[e] = episode_stride(episode[e], ends, length_probabilities, slips, ramps)
            elapsed[e] = 0
        else:
            state[e] = landed[e]
    return landed, reward, terminated, truncated, wall_hit, hole, goal, info_stride, info_episode


class EpisodeSchedule:
    """The scheduler and the update function of the lake's dynamics: phases of ``(episodes, dynamics)``.

    In NS-Gym's words, the *scheduler* says when the dynamics change (episode
    ``e``, counted from 0, falls in the first phase whose cumulative length
    exceeds ``e``; after the last phase its dynamics hold forever) and the
    *update function* what they become. A phase's ``dynamics`` is either a
    stride (an int, every move goes that many tiles: today's form) or a mapping:

    - ``stride``: an int, or a distribution over step lengths such as ``{1: 0.8, 2: 0.2}``;
    - ``slip``: the probability that a move goes perpendicular to the action
      instead, split evenly between the two sides (as Gymnasium's ``is_slippery``);
    - ``ramp``: over this phase's first ``ramp`` episodes the stride
      distribution and the slip move linearly from the previous phase's values
      (episode ``j`` of the ramp, from 0, has weight ``(j + 1) / ramp`` on this
      phase's): a gradual shift. The first phase has none.

    >>> schedule = EpisodeSchedule(((350, 1), (200, 2), (150, 1)))
    >>> [int(schedule.stride(e)) for e in (0, 349, 350, 549, 550, 10_000)]
    [1, 1, 2, 2, 1, 1]
    >>> EpisodeSchedule([[10, 1], [10, {"stride": {1: 0.5, 2: 0.5}, "ramp": 2}]]).dynamics(10)
    (array([0.75, 0.25]), 0.0)
    """

    def __init__(self, phases: Sequence[Sequence[Any]] = DEFAULT_SCHEDULE) -> None:
        if isinstance(phases, (str, bytes, Mapping)) or not all(
            isinstance(p, (Sequence, np.ndarray)) and not isinstance(p, (str, bytes)) for p in phases
        ):
            raise ValueError(f"the schedule is a list of (episodes, dynamics) pairs, got {phases!r}")
        phases = [tuple(phase) for phase in phases]
        if not phases:
            raise ValueError("the schedule needs at least one phase (episodes, dynamics)")
        parsed = [_parse_phase(index, phase) for index, phase in enumerate(phases)]
        if parsed[0].ramp:
            raise ValueError("schedule phase 0: 'ramp' needs a previous phase to start from; the first has none")
        self.phases: tuple[tuple[int, Any], ...] = tuple((phase.episodes, phase.given) for phase in parsed)
        self.ends = np.cumsum([phase.episodes for phase in parsed]).astype(np.int64)
        """Cumulative episode count at the end of each phase."""
        longest = max(max(phase.lengths) for phase in parsed)
        self.length_probabilities = np.zeros((len(parsed), longest))
        """Each phase's probability of each step length ``1 .. L`` (``(phases, L)``)."""
        for index, phase in enumerate(parsed):
            self.length_probabilities[index, np.array(phase.lengths) - 1] = phase.probabilities
        self.slips = np.array([phase.slip for phase in parsed], dtype=np.float64)
        self.ramps = np.array([phase.ramp for phase in parsed], dtype=np.int64)

    @property
    def total_episodes(self) -> int:
        """Episodes in all phases together."""
        return int(self.ends[-1])

    @property
    def phase_starts(self) -> tuple[int, ...]:
        """First episode of each phase."""
        return (0, *(int(e) for e in self.ends[:-1]))

    def phase_bounds(self, episodes: int) -> list[tuple[int, int]]:
        """The phases met in a run of ``episodes`` episodes as ``[start, end)`` ranges, cut at ``episodes``
        (the last phase's dynamics hold on past the schedule's end)."""
        starts = [*self.phase_starts, self.total_episodes]
        bounds = [(a, min(b, episodes)) for a, b in itertools.pairwise(starts) if a < episodes]
        bounds[-1] = (bounds[-1][0], episodes)
        return bounds

    def stride(self, episode: np.ndarray | int) -> np.ndarray:
        """The stride (most likely step length, ramps included) of episode index (or indices) ``episode``."""
        episodes = np.asarray(episode, dtype=np.int64)
        flat = [episode_stride(e, *self.arrays) for e in episodes.reshape(-1).tolist()]
        return np.array(flat, dtype=np.int64).reshape(episodes.shape)

    def dynamics(self, episode: int) -> tuple[np.ndarray, float]:
        """Episode ``episode``'s step-length probabilities (lengths ``1 .. L``) and slip, ramps included."""
        probabilities, slip = episode_dynamics(episode, self.ends, self.length_probabilities, self.slips, self.ramps)
        return probabilities, float(slip)

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(ends, length_probabilities, slips, ramps)``, as :func:`realise_moves` takes them."""
        return self.ends, self.length_probabilities, self.slips, self.ramps

    def __repr__(self) -> str:
        return f"EpisodeSchedule({self.phases!r})"


class _Phase(NamedTuple):
    """One checked schedule phase."""

    episodes: int
    given: Any
    """The dynamics as given (a stride, or the mapping)."""
    lengths: list[int]
    probabilities: list[float]
    slip: float
    ramp: int


def _parse_phase(index: int, phase: tuple[Any, ...]) -> _Phase:
    """One schedule phase, checked; errors name the phase and the key."""
    where = f"schedule phase {index}"
    if len(phase) != 2 or not _is_int(phase[0]):
        raise ValueError(f"{where}: each phase is a pair (episodes, stride or dynamics mapping), got {phase!r}")
    episodes, dynamics = int(phase[0]), phase[1]
    if episodes <= 0:
        raise ValueError(f"{where}: schedule phase lengths must be positive, got {episodes}")
    if _is_int(dynamics):
        dynamics = {"stride": int(dynamics)}
        given: Any = int(phase[1])
    elif isinstance(dynamics, Mapping):
        unknown = sorted(set(dynamics) - {"stride", "slip", "ramp"})
        if unknown:
            raise ValueError(f"{where}: unknown dynamics key(s) {unknown}; known: ['ramp', 'slip', 'stride']")
        given = dict(dynamics)
    else:
        raise ValueError(f"{where}: the dynamics must be a stride (int) or a mapping, got {dynamics!r}")
    stride = dynamics.get("stride", 1)
    distribution = {stride: 1.0} if _is_int(stride) else stride
    if not isinstance(distribution, Mapping) or not distribution:
        raise ValueError(f"{where}: 'stride' must be an int or a mapping of step lengths to probabilities")
    for length, probability in distribution.items():
        if not _is_int(length) or length < 1:
            raise ValueError(f"{where}: 'stride' step lengths must be ints >= 1, got {length!r}")
        if not _is_number(probability) or not 0.0 <= probability <= 1.0:
            raise ValueError(f"{where}: 'stride' probability of {length} must be in [0, 1], got {probability!r}")
    if abs(sum(distribution.values()) - 1.0) > 1e-9:
        raise ValueError(f"{where}: 'stride' probabilities must sum to 1, got {sum(distribution.values())!r}")
    slip = dynamics.get("slip", 0.0)
    if not _is_number(slip) or not 0.0 <= slip <= 1.0:
        raise ValueError(f"{where}: 'slip' must be a probability in [0, 1], got {slip!r}")
    ramp = dynamics.get("ramp", 0)
    if not _is_int(ramp) or ramp < 0:
        raise ValueError(f"{where}: 'ramp' must be an int >= 0 (episodes), got {ramp!r}")
    lengths = [int(length) for length in distribution]
    return _Phase(episodes, given, lengths, [float(p) for p in distribution.values()], float(slip), int(ramp))


def _is_number(value: object) -> bool:
    numeric = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    return numeric and bool(np.isfinite(value))


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)
