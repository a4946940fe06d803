"""Configuration of the shielded Q-learning agent: skrl's Q-learning config plus the shield's fields (Table 1)."""

from __future__ import annotations

import dataclasses

from skrl.agents.torch.q_learning import Q_LEARNING_CFG

from fearfield_skrl.agents.shield_cfg import ShieldCfg


@dataclasses.dataclass(kw_only=True)
class SHIELDED_Q_LEARNING_CFG(ShieldCfg, Q_LEARNING_CFG):
    """Configuration of :class:`SHIELDED_Q_LEARNING`: skrl's ``Q_LEARNING_CFG`` and :class:`ShieldCfg`.

    The defaults are the paper's Table 1. Unknown field names are refused, as
    keywords, as attributes (``cfg.alpha = 0.4`` raises instead of being
    silently ignored) and from YAML (:meth:`from_dict`); every value is
    range-checked when set. ``SHIELDED_Q_LEARNING_CFG.for_env(env, method=...)``
    fills the map and the autoreset mode from the env.
    """
