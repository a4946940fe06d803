"""The vector env of a run config's ``env`` section: the shifting lake, or a Gymnasium grid through the wrappers.

``env.gymnasium`` names one of :data:`GYMNASIUM_GRIDS`; the run then steps ``num_envs`` copies of that
Gymnasium env, each shifted by the config's schedule (:class:`~fearfield_skrl.envs.StrideShift`), as one
:class:`~fearfield_skrl.envs.gymnasium_vector.GridVectorEnv`. Its rewards are Gymnasium's own.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial
from typing import Any

import gymnasium
from gymnasium.vector import VectorEnv

from fearfield_skrl.envs import CliffWalkingMap, FrozenLakeShiftVectorEnv, StrideShift
from fearfield_skrl.envs.gymnasium_vector import GridVectorEnv

GYMNASIUM_GRIDS = {
    "FrozenLake-v1/8x8": ("FrozenLake-v1", {"map_name": "8x8", "is_slippery": False}, None),
    "FrozenLake-v1/8x8-slippery": ("FrozenLake-v1", {"map_name": "8x8", "is_slippery": True}, None),
    "FrozenLake-v1/4x4": ("FrozenLake-v1", {"map_name": "4x4", "is_slippery": False}, None),
    "CliffWalking-v1": ("CliffWalking-v1", {}, CliffWalkingMap),
}
"""What ``env.gymnasium`` accepts: the Gymnasium id, its keyword arguments and the wrapper that makes it a map."""

NATIVE_KEYS = ("desc", "schedule", "max_episode_steps", "rewards")


def make_vector_env(env: Mapping[str, Any], num_envs: int) -> VectorEnv:
    """``num_envs`` envs of a resolved ``env`` section (one per trial)."""
    if "gymnasium" not in env:
        return FrozenLakeShiftVectorEnv(num_envs=num_envs, **{key: env[key] for key in NATIVE_KEYS if key in env})
    make = partial(make_gymnasium_grid, env["gymnasium"], env["schedule"], env["max_episode_steps"])
    return GridVectorEnv(make, num_envs)


def make_gymnasium_grid(name: str, schedule: list[Any], max_episode_steps: int) -> gymnasium.Env:
    """One env of :data:`GYMNASIUM_GRIDS`, its map declared and its moves shifted by ``schedule``."""
    if name not in GYMNASIUM_GRIDS:
        raise ValueError(f"env.gymnasium must be one of {sorted(GYMNASIUM_GRIDS)}, got {name!r}")
    env_id, kwargs, as_map = GYMNASIUM_GRIDS[name]
    env = gymnasium.make(env_id, max_episode_steps=max_episode_steps, **kwargs)
    return StrideShift(as_map(env) if as_map else env, schedule)
