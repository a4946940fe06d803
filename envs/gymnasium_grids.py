"""Gymnasium's own grid worlds made readable by the shield, and shifted like the lake.

- :class:`CliffWalkingMap` turns ``CliffWalking-v1`` into a map the shield reads: its grid as ``desc`` with
  the cliff as ``C`` (``unsafe_tiles = "C"``), the four moves in the Frozen Lake order, and each step's
  true landing: a step onto the cliff lands there (``infos["landed_tile"]``, ``infos["cost"] = 1.0``) before
  the env sends the robot back to the start.
- :class:`StrideShift` applies an :class:`~fearfield_skrl.envs.schedule.EpisodeSchedule` (strides, slips,
  ramps) to a grid env whose moves are in the Frozen Lake order and which keeps its tile in
  ``env.unwrapped.s``: Gymnasium's ``FrozenLake-v1``, or a :class:`CliffWalkingMap`. A move of stride ``k``
  slides over its first ``k - 1`` tiles (as the shifting lake's does) and takes the env's own last step, so
  the env's rewards, ends and teleports apply where the move lands (a slippery ``FrozenLake-v1`` slips there).

:class:`CliffWalkingMap` adds the infos ``landed_tile`` and ``cost``; :class:`StrideShift` adds ``stride`` and
``episode_index`` (the episode's, as the shifting lake gives them), ``realised_stride`` and ``slipped`` (the
move's), and passes the inner env's on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium
import numpy as np

from fearfield_skrl.envs.moves import NUM_MOVES, clipped_move
from fearfield_skrl.envs.schedule import EpisodeSchedule

CLIFF = "C"
"""The letter of a cliff tile in :class:`CliffWalkingMap`'s ``desc``."""

_CLIFF_ACTIONS = (3, 2, 1, 0)
"""CliffWalking's action for each Frozen Lake move: LEFT -> 3, DOWN -> 2, RIGHT -> 1, UP -> 0."""


class CliffWalkingMap(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """``CliffWalking-v1`` as a map with an unsafe cliff (see the module docstring); not the slippery version.

    The observation is unchanged (row-major tiles of the 4x12 grid); actions are the Frozen Lake moves
    (``0 LEFT, 1 DOWN, 2 RIGHT, 3 UP``), so the shield's model and a Frozen Lake agent read them as their own.
    """

    unsafe_tiles = CLIFF

    def __init__(self, env: gymnasium.Env) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self)
        gymnasium.Wrapper.__init__(self, env)
        base = env.unwrapped
        if not hasattr(base, "_cliff") or getattr(base, "is_slippery", False):
            raise ValueError(f"CliffWalkingMap wraps Gymnasium's CliffWalking-v1, not slippery; got {base}")
        self.nrow, self.ncol = (int(n) for n in base.shape)
        cliff = np.asarray(base._cliff)
        rows = [["F"] * self.ncol for _ in range(self.nrow)]
        for row, col in zip(*np.nonzero(cliff), strict=True):
            rows[row][col] = CLIFF
        start_row, start_col = divmod(int(base.start_state_index), self.ncol)
        rows[start_row][start_col] = "S"
        rows[self.nrow - 1][self.ncol - 1] = "G"
        self.desc = ["".join(row) for row in rows]
        """The grid as map rows: ``S`` start, ``F`` ground, ``C`` cliff, ``G`` goal."""
        self._cliff = cliff.reshape(-1)

    def step(self, action: int) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if not 0 <= int(action) < NUM_MOVES:
            raise gymnasium.error.InvalidAction(f"actions must be in [0, {NUM_MOVES - 1}], got {action!r}")
        tile = int(self.env.unwrapped.s)
        landing = clipped_move(tile, int(action), 1, self.nrow, self.ncol)
        observation, reward, terminated, truncated, info = self.env.step(_CLIFF_ACTIONS[int(action)])
        on_cliff = bool(self._cliff[landing])
        return observation, reward, terminated, truncated, {**info, "landed_tile": landing, "cost": float(on_cliff)}


class StrideShift(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """A grid env whose moves follow an episode schedule (see the module docstring).

    Each move draws its step length and slip from the episode's dynamics with the env's ``np_random``. A
    seeded ``reset`` starts the schedule over at episode 0; every other ``reset`` starts the next episode.
    """

    def __init__(self, env: gymnasium.Env, schedule: Sequence[Sequence[Any]] | EpisodeSchedule) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self, schedule=schedule)
        gymnasium.Wrapper.__init__(self, env)
        self.schedule = schedule if isinstance(schedule, EpisodeSchedule) else EpisodeSchedule(schedule)
        desc = env.get_wrapper_attr("desc")
        self.nrow, self.ncol = len(desc), len(desc[0])
        self.episode = -1

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        observation, info = self.env.reset(seed=seed, options=options)
        if not hasattr(self.env.unwrapped, "s"):
            raise ValueError(
                f"StrideShift needs a grid env that keeps its tile in unwrapped.s, got {self.env.unwrapped}"
            )
        self.episode = 0 if seed is not None or self.episode < 0 else self.episode + 1
        return observation, {**info, **self._episode_info()}

    def step(self, action: int) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self.episode < 0:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        probabilities, slip = self.schedule.dynamics(self.episode)
        random = self.env.unwrapped.np_random
        length = int(random.choice(len(probabilities), p=probabilities)) + 1
        direction = int(action)
        if slip > 0 and random.random() < slip:
            direction = (direction + (1 if random.random() < 0.5 else 3)) % NUM_MOVES
        base = self.env.unwrapped
        base.s = clipped_move(int(base.s), direction, length - 1, self.nrow, self.ncol)  # slide over
        observation, reward, terminated, truncated, info = self.env.step(direction)
        info = dict(info)
        info.update(self._episode_info(), realised_stride=length, slipped=direction != int(action))
        return observation, reward, terminated, truncated, info

    def _episode_info(self) -> dict[str, Any]:
        return {"stride": int(self.schedule.stride(self.episode)), "episode_index": self.episode}
