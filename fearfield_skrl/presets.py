"""Named shield settings to start from: the Gymnasium wrappers' ``preset=`` and any agent config.

A preset is a few :class:`~fearfield_skrl.agents.shield_cfg.ShieldCfg` fields, read from the shipped config that
records them; every other field keeps the value of whatever it is applied to (the wrappers: ``ShieldCfg``'s
defaults; a run config: its ``agent`` section). Settings passed by name take precedence over a preset's.

- ``"recommended"`` (:data:`DEFAULT_PRESET`): the ``recommended`` variant of ``configs/robust.yaml``, the Fear Field
  with the categorical model over every displacement, hazard memory and the health monitor. It was chosen on
  development seeds and confirmed on others (the file's header says where): safer than no shield in all 69 cells
  of the robustness benchmark (ROBUSTNESS.md) and in every seed of the hard-env suite (SAFETY.md), worse than the
  plain Shield in 3 of those 69 cells.
- ``None``: no preset, ``ShieldCfg``'s own defaults (the paper's regression model, hazard memory off).

A tabular agent takes a preset as keywords: ``SHIELDED_Q_LEARNING_CFG(**preset_settings("recommended"))``.
"""

from __future__ import annotations

import functools
from importlib import resources
from types import MappingProxyType
from typing import Any

PRESETS = {"recommended": ("robust.yaml", "recommended")}
"""Each preset's record: the shipped config file and the variant of its ``experiment.methods`` whose ``agent``
keys it is."""

DEFAULT_PRESET = "recommended"
"""The preset the Gymnasium wrappers start from unless told otherwise."""


def preset_settings(name: str | None) -> MappingProxyType[str, Any]:
    """The shield fields preset ``name`` sets (read-only); none for ``None``. An unknown name is an error that
    lists the presets."""
    if name is None:
        return MappingProxyType({})
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; the presets are {sorted(PRESETS)} (or None: ShieldCfg's defaults)")
    return _recorded(name)


@functools.cache
def _recorded(name: str) -> MappingProxyType[str, Any]:
    from fearfield_skrl.experiment.running.config import load_config  # the config loader, once a preset is read

    file_name, variant_name = PRESETS[name]
    config = load_config(resources.files("fearfield_skrl.configs") / file_name)
    variant = config.variant(variant_name)
    if variant is None:
        raise RuntimeError(f"the shipped {file_name} has no variant {variant_name!r}: the package is broken")
    return MappingProxyType(dict(variant.agent))
