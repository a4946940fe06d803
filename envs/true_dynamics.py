"""The env's true dynamics, episode by episode: where each move may land and how likely it is.

This module owns one question, asked by the oracle shield (``model="oracle"``): *in episode ``e``, from tile
``s`` under action ``a``, which tiles may the move land on, with which probabilities?* The env's own step
answers it one draw at a time; :func:`schedule_dynamics` answers it for every (tile, action) at once, for
every distinct dynamics of an :class:`~fearfield_skrl.envs.schedule.EpisodeSchedule` (each phase, and each
episode of a ramp). It reads the same move rules the env steps with
(:func:`~fearfield_skrl.envs.moves.before_last_step` and the env's last step), so the two cannot disagree
(``tests/envs/test_true_dynamics.py`` checks the probabilities against the env's own frequencies).

A move of episode ``e`` draws its step length ``L`` from the episode's distribution, slips to each
perpendicular side with half the episode's slip, slides over ``L - 1`` tiles, is pushed by the phase's wind,
and takes its last step with the env's own rule (``last_step``). It knows nothing else: it does not model a
change the env makes that the schedule does not say.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from fearfield_skrl.envs.moves import NO_WALLS, NUM_MOVES, before_last_step, clipped_move
from fearfield_skrl.envs.schedule import EpisodeSchedule

LastStep = Callable[[int, int], Sequence[tuple[float, int]]]
"""The env's last one-tile step: from a tile under a direction, its outcomes as ``(probability, landing)``."""


class TrueDynamics:
    """Every distinct dynamics of an env's schedule, and which one each episode has.

    ``D`` dynamics, ``S`` tiles, ``A`` actions, ``K`` outcomes per (tile, action) (padded with probability-0
    outcomes on the tile itself). Each (dynamics, tile, action)'s probabilities sum to 1. Two are equal when
    their arrays are.
    """

    def __init__(
        self, landings: np.ndarray, probabilities: np.ndarray, segment_starts: np.ndarray, segment_dynamics: np.ndarray
    ) -> None:
        self.landings = landings
        """``(D, S, A, K)`` int64: the tile each outcome lands on."""
        self.probabilities = probabilities
        """``(D, S, A, K)`` float64: each outcome's probability."""
        self.segment_starts = segment_starts
        """``(M,)`` int64, increasing from 0: the first episode of each run of episodes with one dynamics (the
        last run holds for ever)."""
        self.segment_dynamics = segment_dynamics
        """``(M,)`` int64: the dynamics of each run."""

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TrueDynamics):
            return NotImplemented
        return all(np.array_equal(a, b) for a, b in zip(self._arrays(), other._arrays(), strict=True))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        dynamics, tiles, actions, outcomes = self.landings.shape
        return (
            f"TrueDynamics({dynamics} dynamics, {tiles} tiles, {actions} actions, {outcomes} outcomes, "
            f"{self.segment_starts.shape[0]} runs of episodes)"
        )

    def _arrays(self) -> tuple[np.ndarray, ...]:
        return self.landings, self.probabilities, self.segment_starts, self.segment_dynamics

    def of_episodes(self, episodes: np.ndarray) -> np.ndarray:
        """The dynamics index of each episode index in ``episodes`` (any int array of indices >= 0)."""
        runs = np.searchsorted(self.segment_starts, np.asarray(episodes, dtype=np.int64), side="right") - 1
        return self.segment_dynamics[runs]

    def risks(self, unsafe: np.ndarray) -> np.ndarray:
        """``(D, S, A)``: each (dynamics, tile, action)'s probability of landing on an ``unsafe`` tile (a flat
        boolean mask of the tiles)."""
        return (self.probabilities * unsafe[self.landings]).sum(axis=-1)

    def most_likely_landings(self) -> np.ndarray:
        """``(D, S, A)``: each (dynamics, tile, action)'s most likely landing (the first such outcome on a tie)."""
        best = self.probabilities.argmax(axis=-1)[..., None]
        return np.take_along_axis(self.landings, best, axis=-1)[..., 0]


def schedule_dynamics(
    schedule: EpisodeSchedule, nrow: int, ncol: int, last_step: LastStep, walls: np.ndarray = NO_WALLS
) -> TrueDynamics:
    """The true dynamics of an ``nrow x ncol`` grid with the inner ``walls`` (a flat mask, or
    :data:`~fearfield_skrl.envs.moves.NO_WALLS`) whose moves follow ``schedule`` (module docstring),
    ``last_step`` being the env's own last one-tile step. Each episode of a ramp has its own dynamics; the
    rest of a phase shares one."""
    keys: dict[tuple, int] = {}
    tables: list[dict[tuple[int, int], dict[int, float]]] = []
    starts: list[int] = []
    indices: list[int] = []
    for phase, start in enumerate(schedule.phase_starts):
        end = int(schedule.ends[phase])
        for episode in range(start, min(start + int(schedule.ramps[phase]), end - 1) + 1):
            lengths, slip = schedule.dynamics(episode)
            key = (tuple(lengths.tolist()), slip, schedule.wind(episode))
            if key not in keys:
                keys[key] = len(tables)
                tables.append(_outcomes(lengths, slip, key[2], nrow, ncol, last_step, walls))
            if not indices or indices[-1] != keys[key]:
                starts.append(episode)
                indices.append(keys[key])
    return _as_arrays(tables, nrow * ncol, np.array(starts, dtype=np.int64), np.array(indices, dtype=np.int64))


def _outcomes(
    lengths: np.ndarray,
    slip: float,
    wind: tuple[int, int],
    nrow: int,
    ncol: int,
    last_step: LastStep,
    walls: np.ndarray,
) -> dict[tuple[int, int], dict[int, float]]:
    """Each (tile, action)'s landings and their probabilities under one episode's dynamics."""
    table: dict[tuple[int, int], dict[int, float]] = {}
    for tile in range(nrow * ncol):
        for action in range(NUM_MOVES):
            landings: dict[int, float] = {}
            for direction, p_direction in _directions(action, slip):
                for length, p_length in enumerate(lengths.tolist(), start=1):
                    if p_length == 0.0:
                        continue
                    slid = before_last_step(tile, direction, length, wind[0], wind[1], nrow, ncol, walls)
                    for p_last, landing in last_step(slid, direction):
                        landings[landing] = landings.get(landing, 0.0) + p_direction * p_length * p_last
            table[tile, action] = landings
    return table


def _directions(action: int, slip: float) -> list[tuple[int, float]]:
    """The directions a move of ``action`` goes and their probabilities: the action itself with ``1 - slip``,
    each perpendicular one with ``slip / 2`` (the envs' order: ``action - 1`` and ``action + 1``, mod 4)."""
    if slip == 0.0:
        return [(action, 1.0)]
    sides = [((action + NUM_MOVES - 1) % NUM_MOVES, slip / 2), ((action + 1) % NUM_MOVES, slip / 2)]
    return [(action, 1.0 - slip), *sides]


def _as_arrays(
    tables: list[dict[tuple[int, int], dict[int, float]]], num_tiles: int, starts: np.ndarray, indices: np.ndarray
) -> TrueDynamics:
    width = max(len(landings) for table in tables for landings in table.values())
    shape = (len(tables), num_tiles, NUM_MOVES, width)
    landings = np.broadcast_to(np.arange(num_tiles)[None, :, None, None], shape).copy()
    probabilities = np.zeros(shape)
    for d, table in enumerate(tables):
        for (tile, action), outcomes in table.items():
            for k, (landing, probability) in enumerate(sorted(outcomes.items())):
                landings[d, tile, action, k] = landing
                probabilities[d, tile, action, k] = probability
    return TrueDynamics(landings, probabilities, starts, indices)


def border_step(nrow: int, ncol: int, walls: np.ndarray = NO_WALLS) -> LastStep:
    """The last step of a grid whose moves stop at the border and before its ``walls`` (the native lake's,
    CliffWalking's landing)."""

    def step(tile: int, direction: int) -> list[tuple[float, int]]:
        return [(1.0, int(clipped_move(tile, direction, 1, nrow, ncol, walls)))]

    return step
