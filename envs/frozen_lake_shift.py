"""A deterministic Frozen Lake whose stride shifts with the episode count."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from fearfield_skrl.envs.dynamics import ACTION_NAMES, DEFAULT_SCHEDULE, step_tiles
from fearfield_skrl.envs.lake import ShiftingLake
from fearfield_skrl.envs.maps import MapLike
from fearfield_skrl.envs.rendering import render_ansi, render_rgb


class FrozenLakeShiftEnv(ShiftingLake, gymnasium.Env):
    """
    ## Description
    The robot crosses a frozen lake from the start (S) to the goal (G) without
    falling into a hole (H). Moves are deterministic, but the lake's dynamics
    shift with the episode count: in *slippery* episodes every move goes two
    tiles (stride 2) instead of one. This is the modified Frozen Lake of the
    Fear Field paper; the default map is its 10x10 map with 16 holes.

    ## Action Space
    `Discrete(4)`: 0 LEFT, 1 DOWN, 2 RIGHT, 3 UP (Gymnasium's Frozen Lake order).

    ## Observation Space
    `Discrete(nrow * ncol)`: the flat index `row * ncol + col` of the robot's tile.

    ## Starting State
    The S tile.

    ## Rewards
    -0.01 per step; a wall hit (a move that would leave the grid stops at the
    last tile inside it) adds -1. Landing in a hole gives -100 and on the goal
    +100; these replace the step reward and the wall penalty.

    ## Episode End
    Terminated on landing in a hole or on the goal. Truncated after 100 steps
    when made with `gymnasium.make` (the registered `max_episode_steps`).

    ## Information
    Every `step` and `reset` returns `info` with `stride` (of this episode),
    `episode_index` (counted from 0 by resets), `wall_hit`, `hole` and `goal`
    (of the transition; all False at reset). The key `episode` is left free for
    episode statistics (Gymnasium's `RecordEpisodeStatistics` writes it there,
    and skrl's trainers read `infos["episode"]` as such a dict).

    ## Arguments
    - `desc`: a map as a list of strings; overrides `map_name`.
    - `map_name`: a key of `MAPS` (default `"paper10x10"`).
    - `schedule`: phases `((episodes, stride), ...)`, default
      `((350, 1), (200, 2), (150, 1))`; after the last phase its stride holds.
    - `rewards`: overrides of `{"step": -0.01, "wall": -1, "hole": -100, "goal": 100}`.
    - `render_mode`: `"ansi"` or `"rgb_array"`.
    - `reset(seed=...)` starts the schedule over at episode 0 (a seeded reset
      starts a reproducible run); a reset without seed starts the next episode;
      `reset(options={"episode_index": k})` jumps the episode counter to `k`.

    ## Version History
    - v0: first version (the episode index is `info["episode_index"]`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        desc: MapLike | None = None,
        map_name: str | None = None,
        schedule: Sequence[Sequence[int]] = DEFAULT_SCHEDULE,
        rewards: Mapping[str, float] | None = None,
    ) -> None:
        self._set_up_lake(render_mode, desc, map_name, schedule, rewards)
        self.observation_space = spaces.Discrete(self.nrow * self.ncol)
        self.action_space = spaces.Discrete(4)
        self.state = self.start_state
        self.episode = -1
        self.stride = int(self.schedule.stride(0))
        self.last_action: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        if options and "episode_index" in options:
            if int(options["episode_index"]) < 0:
                raise ValueError(f"options['episode_index'] must be >= 0, got {options['episode_index']!r}")
            self.episode = int(options["episode_index"])
        elif seed is not None:
            self.episode = 0
        else:
            self.episode += 1
        self.stride = int(self.schedule.stride(self.episode))
        self.state = self.start_state
        self.last_action = None
        return self.state, self._info(False, False, False)

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise gymnasium.error.InvalidAction(f"action {action!r} is not in {self.action_space}")
        if self.episode < 0:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        next_state, reward, terminated, wall_hit, hole, goal = step_tiles(
            np.int64(self.state), np.int64(action), np.int64(self.stride), self.desc, self.rewards
        )
        self.state = int(next_state)
        self.last_action = int(action)
        info = self._info(bool(wall_hit), bool(hole), bool(goal))
        return self.state, float(reward), bool(terminated), False, info

    def render(self) -> str | np.ndarray | None:
        if self.render_mode == "ansi":
            name = None if self.last_action is None else ACTION_NAMES[self.last_action]
            return render_ansi(self.desc, self.state, name)
        if self.render_mode == "rgb_array":
            return render_rgb(self.desc, self.state, self.overlay)
        return None

    def _info(self, wall_hit: bool, hole: bool, goal: bool) -> dict[str, Any]:
        return {
            "stride": self.stride,
            "episode_index": self.episode,
            "wall_hit": wall_hit,
            "hole": hole,
            "goal": goal,
        }
