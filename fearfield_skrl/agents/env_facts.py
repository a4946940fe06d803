"""What an agent's config reads from an env: its map and its autoreset mode (no torch, no skrl at import).

Works on raw Gymnasium envs, Gymnasium vector envs (native, Sync, Async) and skrl-wrapped ones.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from fearfield_skrl.envs.maps import map_rows, validate_map

AUTORESET_MODES = ("next_step", "same_step", "disabled")
"""How a vector env starts its next episode (Gymnasium's ``AutoresetMode``, in snake case)."""

_GYMNASIUM_MODES = {"NextStep": "next_step", "SameStep": "same_step", "Disabled": "disabled"}


def check_same_grid(desc: list[str], env: Any) -> None:
    """A map given for ``env`` must have the env's rows and columns (the same tile count is not enough)."""
    try:
        env_desc = map_from_env(env)
    except ValueError:
        return
    given, actual = validate_map(desc).shape, validate_map(env_desc).shape
    if given != actual:
        raise ValueError(f"desc is {given[0]}x{given[1]} but the env's map is {actual[0]}x{actual[1]}")


def _gymnasium_env(env: Any) -> Any:
    """The Gymnasium env under skrl's wrapper (``env._env``), or ``env`` itself."""
    from skrl.envs.wrappers.torch import Wrapper

    return env._env if isinstance(env, Wrapper) else env


def autoreset_mode_of(env: Any) -> str:
    """The autoreset mode of ``env`` as one of :data:`AUTORESET_MODES` (``"disabled"`` for a single env)."""
    env = _gymnasium_env(env)
    if not isinstance(env, gymnasium.vector.VectorEnv):
        return "disabled"
    mode = env.metadata.get("autoreset_mode")
    name = getattr(mode, "value", mode)
    if name not in _GYMNASIUM_MODES:
        raise ValueError(
            f"{type(env).__name__} declares no metadata['autoreset_mode'] (got {mode!r}): "
            f"pass autoreset_mode= one of {AUTORESET_MODES}"
        )
    return _GYMNASIUM_MODES[name]


def map_from_env(env: Any) -> list[str]:
    """The map of a FrozenLakeShift env or any Gymnasium Frozen Lake (``env.unwrapped.desc``), as strings.

    Works through skrl's wrapper, on the native vector env and on Gymnasium's Sync/Async vector envs.
    """
    target = env
    for attribute in ("_unwrapped", "unwrapped"):
        target = getattr(target, attribute, target)
    desc = getattr(target, "desc", None)
    if desc is None and hasattr(target, "get_attr"):  # Gymnasium's Sync/Async vector envs of single envs
        try:
            desc = target.get_attr("desc")[0]
        except AttributeError:
            desc = None
    if desc is None:
        raise ValueError(f"{type(target).__name__} has no 'desc' map to read the holes from")
    return map_rows(desc)
