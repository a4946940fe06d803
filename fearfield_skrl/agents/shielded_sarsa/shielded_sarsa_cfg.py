"""Configuration of the shielded SARSA agent: skrl's SARSA config plus the shield's fields (Table 1)."""

from __future__ import annotations

import dataclasses

from skrl.agents.torch.sarsa import SARSA_CFG

from fearfield_skrl.agents.shield_cfg import ShieldCfg


@dataclasses.dataclass(kw_only=True)
class SHIELDED_SARSA_CFG(ShieldCfg, SARSA_CFG):
    """Configuration of :class:`SHIELDED_SARSA`: skrl's ``SARSA_CFG`` and :class:`ShieldCfg` (Table 1 defaults).

    Same fields, checks and helpers (:meth:`for_env`, :meth:`from_dict`) as ``SHIELDED_Q_LEARNING_CFG``.
    """
