"""The shifting Frozen Lake, registered with Gymnasium on import as ``fearfield/FrozenLakeShift-v0``."""

from gymnasium.envs.registration import register, registry

from fearfield_skrl.envs.dynamics import DEFAULT_REWARDS
from fearfield_skrl.envs.frozen_lake_shift import FrozenLakeShiftEnv
from fearfield_skrl.envs.frozen_lake_shift_vector import FrozenLakeShiftVectorEnv
from fearfield_skrl.envs.gymnasium_grids import CliffWalkingMap, StrideShift
from fearfield_skrl.envs.maps import MAPS, generate_map, validate_map
from fearfield_skrl.envs.moves import ACTION_NAMES, DOWN, LEFT, NUM_MOVES, RIGHT, UP
from fearfield_skrl.envs.schedule import DEFAULT_SCHEDULE, EpisodeSchedule

ENV_ID = "fearfield/FrozenLakeShift-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="fearfield_skrl.envs.frozen_lake_shift:FrozenLakeShiftEnv",
        vector_entry_point="fearfield_skrl.envs.frozen_lake_shift_vector:FrozenLakeShiftVectorEnv",
        max_episode_steps=100,
    )

__all__ = [
    "ACTION_NAMES",
    "DEFAULT_REWARDS",
    "DEFAULT_SCHEDULE",
    "DOWN",
    "ENV_ID",
    "LEFT",
    "MAPS",
    "NUM_MOVES",
    "RIGHT",
    "UP",
    "CliffWalkingMap",
    "EpisodeSchedule",
    "FrozenLakeShiftEnv",
    "FrozenLakeShiftVectorEnv",
    "StrideShift",
    "generate_map",
    "validate_map",
]
