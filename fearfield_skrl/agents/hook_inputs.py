"""What the agent's hooks read each step besides the env: the config as settings, the Q-table as NumPy.

Both are kept between steps and made again only when their source changed: :class:`SettingsCache` when a
config field was set (``ShieldCfg.changes``) or the mode switched between training and evaluation;
:class:`QTableView` when the policy's parameter is another tensor or its memory moved. So a hook pays
for neither on a step where nothing changed, and neither is ever stale.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.agents.step_kernels import ActSettings, RecordSettings
from fearfield_skrl.shield.hazard_memory import HazardForgetting


class HookSettings(NamedTuple):
    """The config as the hooks read it."""

    act: ActSettings
    act_plain: tuple
    """``act`` as a plain tuple (the kernel entry's argument)."""
    record_plain: tuple[tuple, tuple]
    """The :class:`RecordSettings` as plain tuples, outside and in ``next_step`` mode."""


def hook_settings(cfg: ShieldCfg, training: bool, shielded: bool) -> HookSettings:
    """The settings the hooks read from ``cfg`` in this mode."""
    act = ActSettings(
        training=training,
        shielded=shielded,
        use_policy=cfg.exploration == "policy",
        epsilon_start=float(cfg.epsilon_start),
        epsilon_decay=float(cfg.epsilon_decay),
        epsilon_floor=float(cfg.epsilon_floor),
        random_timesteps=int(cfg.random_timesteps),
        shield_penalty=float(cfg.shield_penalty),
        fear_field_penalty=float(cfg.fear_field_penalty),
        learning_rate=float(cfg.learning_rate),  # type: ignore[attr-defined]
        discount_factor=float(cfg.discount_factor),  # type: ignore[attr-defined]
    )
    adapt = shielded and cfg.model != "oracle" and (training or cfg.adapt_in_eval)  # the oracle never adapts
    forget = HazardForgetting.of(cfg).at_alarm
    record = tuple(tuple(RecordSettings(adapt, mode, int(cfg.learning_starts), forget)) for mode in (False, True))
    return HookSettings(act, tuple(act), record)  # type: ignore[arg-type]


class SettingsCache:
    """:func:`hook_settings`, made again when a field of the config was set or the mode changed; then
    ``on_change`` runs first (the agent checks that no field it read once has changed)."""

    def __init__(self) -> None:
        self._key: tuple = ()
        self._settings: HookSettings | None = None

    def get(self, cfg: ShieldCfg, training: bool, shielded: bool, on_change: Any) -> HookSettings:
        key = (cfg, cfg.changes, training)
        if key != self._key or self._settings is None:
            on_change(cfg)
            self._settings = hook_settings(cfg, training, shielded)
            self._key = key
        return self._settings


class QTableView:
    """The policy's Q-table(s) ``(tables, S, A)`` as a NumPy view, made again whenever the parameter is
    another tensor or its memory moved (skrl's ``share_memory()``, a ``.data`` assignment, a load).

    Pickled (into a ParallelTrainer worker, a deepcopy) it is empty: a view would arrive as a copy."""

    def __init__(self) -> None:
        self._of: tuple | None = None
        self._view: np.ndarray | None = None

    def of(self, table: torch.Tensor) -> np.ndarray:
        made_of = self._of
        if made_of is None or table is not made_of[0] or table.data_ptr() != made_of[1] or table.shape != made_of[2]:
            array = (table.detach() if table.requires_grad else table).numpy()
            self._view = array if array.ndim == 3 else array[np.newaxis]
            self._of = (table, table.data_ptr(), table.shape)
        assert self._view is not None
        return self._view

    def __getstate__(self) -> dict[str, Any]:
        return {"_of": None, "_view": None}
