"""The episode schedule: when the lake's dynamics change and what they become, and its array kernels.

:class:`EpisodeSchedule` parses and checks the phases; the kernels read its :attr:`~EpisodeSchedule.arrays`
(a :class:`ScheduleArrays`), so the env steps and the schedule's own queries use one rule.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.validation import is_int, is_number

DEFAULT_SCHEDULE: tuple[tuple[int, int], ...] = ((350, 1), (200, 2), (150, 1))
"""Episodes per phase and the stride in that phase: 350 at stride 1, 200 at 2, 150 at 1."""


class ScheduleArrays(NamedTuple):
    """The schedule as the kernels take it (:attr:`EpisodeSchedule.arrays`)."""

    ends: np.ndarray
    """Cumulative episode count at the end of each phase."""
    length_probabilities: np.ndarray
    """Each phase's probability of each step length ``1 .. L`` (``(phases, L)``)."""
    slips: np.ndarray
    ramps: np.ndarray


@kernel
def phase_index(episode: int, ends: np.ndarray) -> int:
    """The phase of ``episode``: the first whose cumulative end exceeds it, else the last."""
    for phase in range(ends.shape[0]):
        if episode < ends[phase]:
            return phase
    return ends.shape[0] - 1


@kernel
def episode_dynamics(episode: int, schedule: ScheduleArrays) -> tuple[np.ndarray, float]:
    """Episode ``episode``'s step-length probabilities and slip: its phase's, mixed with the previous
    phase's over the phase's ramp (see :class:`EpisodeSchedule`)."""
    ends, length_probabilities, slips, ramps = schedule
    phase = phase_index(episode, ends)
    into = episode - (ends[phase - 1] if phase > 0 else 0)
    if phase == 0 or ramps[phase] == 0 or into >= ramps[phase] or episode >= ends[-1]:
        return length_probabilities[phase].copy(), slips[phase]
    weight = (into + 1) / ramps[phase]
    mixed = (1.0 - weight) * length_probabilities[phase - 1] + weight * length_probabilities[phase]
    return mixed, (1.0 - weight) * slips[phase - 1] + weight * slips[phase]


@kernel
def episode_stride(episode: int, schedule: ScheduleArrays) -> int:
    """The stride of episode ``episode``: its most likely step length, ramps included (the shorter on a tie)."""
    probabilities, _ = episode_dynamics(episode, schedule)
    return int(np.argmax(probabilities)) + 1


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
    - ``wind``: ``[drow, dcol]``, a push of every move of the phase by that many rows and columns before its
      last tile (:func:`~fearfield_skrl.envs.moves.windy_landing`): a diagonal move, which no stride or slip
      makes. It holds for the whole phase (a ramp does not mix it) and only
      :class:`~fearfield_skrl.envs.StrideShift` moves with it; the native lake refuses it
      (:meth:`refuse_wind`).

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
        self.winds = np.array([phase.wind for phase in parsed], dtype=np.int64).reshape(len(parsed), 2)
        """Each phase's wind ``(drow, dcol)`` (``(phases, 2)``; zeros: no wind)."""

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
        flat = [episode_stride(e, self.arrays) for e in episodes.reshape(-1).tolist()]
        return np.array(flat, dtype=np.int64).reshape(episodes.shape)

    def wind(self, episode: int) -> tuple[int, int]:
        """Episode ``episode``'s wind ``(drow, dcol)``: its phase's (after the last phase, the last one's)."""
        drow, dcol = self.winds[phase_index(int(episode), self.ends)]
        return int(drow), int(dcol)

    def refuse_wind(self, env: str) -> None:
        """Raise if a phase has a wind: ``env`` (its name, for the message) cannot move with one."""
        for index, wind in enumerate(self.winds.tolist()):
            if any(wind):
                raise ValueError(
                    f"schedule phase {index}: 'wind' {wind} needs a Gymnasium grid (env.gymnasium, moved by "
                    f"StrideShift); {env} has no wind"
                )

    def dynamics(self, episode: int) -> tuple[np.ndarray, float]:
        """Episode ``episode``'s step-length probabilities (lengths ``1 .. L``) and slip, ramps included."""
        probabilities, slip = episode_dynamics(episode, self.arrays)
        return probabilities, float(slip)

    @property
    def arrays(self) -> ScheduleArrays:
        """The schedule as the kernels take it."""
        return ScheduleArrays(self.ends, self.length_probabilities, self.slips, self.ramps)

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
    wind: tuple[int, int]


DYNAMICS_KEYS = ("stride", "slip", "ramp", "wind")
"""The keys of a phase's dynamics mapping (:class:`EpisodeSchedule`)."""


def _parse_phase(index: int, phase: tuple[Any, ...]) -> _Phase:
    """One schedule phase, checked; errors name the phase and the key."""
    where = f"schedule phase {index}"
    if len(phase) != 2 or not is_int(phase[0]):
        raise ValueError(f"{where}: each phase is a pair (episodes, stride or dynamics mapping), got {phase!r}")
    episodes, dynamics = int(phase[0]), phase[1]
    if episodes <= 0:
        raise ValueError(f"{where}: schedule phase lengths must be positive, got {episodes}")
    if is_int(dynamics):
        dynamics = {"stride": int(dynamics)}
        given: Any = int(phase[1])
    elif isinstance(dynamics, Mapping):
        unknown = sorted(set(dynamics) - set(DYNAMICS_KEYS))
        if unknown:
            raise ValueError(f"{where}: unknown dynamics key(s) {unknown}; known: {sorted(DYNAMICS_KEYS)}")
        given = dict(dynamics)
    else:
        raise ValueError(f"{where}: the dynamics must be a stride (int) or a mapping, got {dynamics!r}")
    stride = dynamics.get("stride", 1)
    distribution = {stride: 1.0} if is_int(stride) else stride
    if not isinstance(distribution, Mapping) or not distribution:
        raise ValueError(f"{where}: 'stride' must be an int or a mapping of step lengths to probabilities")
    for length, probability in distribution.items():
        if not is_int(length) or length < 1:
            raise ValueError(f"{where}: 'stride' step lengths must be ints >= 1, got {length!r}")
        if not is_number(probability, finite=True) or not 0.0 <= probability <= 1.0:
            raise ValueError(f"{where}: 'stride' probability of {length} must be in [0, 1], got {probability!r}")
    if abs(sum(distribution.values()) - 1.0) > 1e-9:
        raise ValueError(f"{where}: 'stride' probabilities must sum to 1, got {sum(distribution.values())!r}")
    slip = dynamics.get("slip", 0.0)
    if not is_number(slip, finite=True) or not 0.0 <= slip <= 1.0:
        raise ValueError(f"{where}: 'slip' must be a probability in [0, 1], got {slip!r}")
    ramp = dynamics.get("ramp", 0)
    if not is_int(ramp) or ramp < 0:
        raise ValueError(f"{where}: 'ramp' must be an int >= 0 (episodes), got {ramp!r}")
    wind = dynamics.get("wind", (0, 0))
    if isinstance(wind, (str, bytes)) or not isinstance(wind, Sequence) or len(wind) != 2 or not all(map(is_int, wind)):
        raise ValueError(f"{where}: 'wind' must be a pair of ints [drow, dcol], got {wind!r}")
    lengths = [int(length) for length in distribution]
    probabilities = [float(p) for p in distribution.values()]
    return _Phase(episodes, given, lengths, probabilities, float(slip), int(ramp), (int(wind[0]), int(wind[1])))
