"""What the agent reads from an env step: its own envs' infos, the true landing tiles, and reset transitions.

Three conventions meet here:

- **Scopes.** skrl's trainers give each simultaneous agent its slice of the
  observations (``next_observations[start:stop]``, a view of the full batch)
  but the *full* ``infos``. :func:`scope_of` finds the slice from the view's
  storage offset, and :class:`InfoReader` reads each info array over it.
- **Autoreset modes** (Gymnasium's ``AutoresetMode``): ``"next_step"`` ends an
  episode and makes the *next* transition the reset (its action ignored);
  ``"same_step"`` returns the next episode's first observation with the end,
  and the true landing in ``infos["final_obs"]`` (``infos["_final_obs"]`` marks
  which envs ended); ``"disabled"`` (and a single env that skrl's trainer
  resets itself) makes every transition real.
- **Vector infos**: Gymnasium's vector envs give every info key ``k`` a
  boolean companion ``_k``, which is how :func:`resolve_autoreset_mode` tells a
  vector env's infos from a single env's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from fearfield_skrl.agents.shield_cfg import AUTORESET_MODES


@dataclasses.dataclass(frozen=True)
class Scope:
    """The agent's envs within the trainer's batch: ``start .. start + count`` of ``total``."""

    start: int
    count: int
    total: int


def scope_of(observations: torch.Tensor) -> Scope:
    """The slice of the trainer's batch that ``observations`` (the agent's, ``(count, ...)``) views.

    skrl's trainers slice the full batch with ``[start:stop]``, which gives a view whose storage offset is
    ``start`` rows; a tensor that owns its storage is the whole batch.
    """
    count = observations.shape[0]
    row = observations.stride(0) if observations.dim() and observations.stride(0) else 1
    start = observations.storage_offset() // row
    total = observations.untyped_storage().nbytes() // observations.element_size() // row
    return Scope(start, count, max(total, start + count))


class InfoReader:
    """Reads the agent's own entries of a (possibly full-batch) ``infos`` mapping."""

    def __init__(self, infos: Any, scope: Scope) -> None:
        self.infos = infos if isinstance(infos, Mapping) else {}
        self.scope = scope

    def array(self, key: str) -> np.ndarray | None:
        """``infos[key]`` for the agent's envs as a flat array (``None`` if absent); a scalar is broadcast."""
        if key not in self.infos:
            return None
        value = self.infos[key]
        value = value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)
        scope = self.scope
        if value.ndim == 0:
            return np.full(scope.count, value.item(), dtype=value.dtype)
        value = value.reshape(value.shape[0], -1)[:, 0] if value.dtype != object else value.reshape(-1)
        if value.shape[0] == scope.count:
            return value
        if value.shape[0] == scope.total:
            return value[scope.start : scope.start + scope.count]
        raise ValueError(
            f"infos[{key!r}] has {value.shape[0]} entries, but the agent steps {scope.count} envs "
            f"(envs {scope.start}..{scope.start + scope.count - 1} of {scope.total})"
        )

    def flags(self, key: str) -> np.ndarray | None:
        """A boolean info entry for the agent's envs (``None`` if the env does not provide it)."""
        value = self.array(key)
        return None if value is None else value.astype(bool)

    def looks_vectorised(self) -> bool:
        """Whether the infos are a Gymnasium vector env's: some key ``k`` has its companion ``_k``."""
        return any(isinstance(key, str) and f"_{key}" in self.infos for key in self.infos)


def resolve_autoreset_mode(mode: str | None, infos: InfoReader) -> str:
    """The autoreset mode to follow: the configured one, or ``"disabled"`` for a single env's plain infos.

    With no mode configured, more than one env, or infos shaped as a vector env's, cannot be read safely
    (a reset transition would be learned, or a real one dropped): that raises, saying what to set.
    """
    if mode is not None:
        return mode
    if infos.scope.count == 1 and not infos.looks_vectorised():
        return "disabled"
    raise ValueError(
        f"cannot tell how this vector env ({infos.scope.count} envs) autoresets: set cfg.autoreset_mode to one of "
        f"{AUTORESET_MODES}, or build the cfg with .for_env(env), which reads env.metadata['autoreset_mode']"
    )


def landing_states(next_observations: np.ndarray, ended: np.ndarray, infos: InfoReader, mode: str) -> np.ndarray:
    """The tile each env's move landed on, and ``-1`` where it cannot be known.

    Where no episode ended it is the next observation. Where one ended in ``"same_step"`` mode it is
    ``infos["final_obs"]`` (the next observation is already the new episode's start); without it the
    landing is unknown. In the other modes the next observation is the landing.
    """
    if mode != "same_step" or not ended.any():
        return next_observations
    landed = next_observations.copy()
    final = infos.array("final_obs")
    if final is None:
        landed[ended] = -1
        return landed
    has_final = infos.flags("_final_obs")
    has_final = ended if has_final is None else has_final & ended
    landed[ended & ~has_final] = -1
    landed[has_final] = final[has_final].astype(np.int64)
    return landed
