"""skrl agents with a shield: shielded Q-learning and SARSA, sharing one implementation of the shield; and skrl's
DQN, DDQN and PPO under the shield's action mask (``SHIELDED_DQN``, ``SHIELDED_DDQN``, ``SHIELDED_PPO``: the
shield runs in :mod:`fearfield_skrl.wrappers`).

The config fields (:class:`ShieldCfg`) load without torch or skrl; the agents, their configs and
``AGENTS`` (the shielded agents and configs by the name of their update rule, :data:`ALGORITHMS`, as
``--agent`` names them) are imported when first used, so a CLI checks its arguments and config before
importing torch.
"""

from __future__ import annotations

import importlib
from typing import Any

from fearfield_skrl.agents.shield_cfg import ALGORITHMS, AUTORESET_MODES, METHODS, ShieldCfg, map_from_env

_LAZY = {
    "COUNTERS": "fearfield_skrl.agents.shielded_agent",
    "ShieldedTabularAgent": "fearfield_skrl.agents.shielded_agent",
    "SHIELDED_Q_LEARNING": "fearfield_skrl.agents.shielded_q_learning",
    "SHIELDED_Q_LEARNING_CFG": "fearfield_skrl.agents.shielded_q_learning",
    "SHIELDED_SARSA": "fearfield_skrl.agents.shielded_sarsa",
    "SHIELDED_SARSA_CFG": "fearfield_skrl.agents.shielded_sarsa",
    "SHIELDED_DQN": "fearfield_skrl.agents.masked_deep",
    "SHIELDED_DDQN": "fearfield_skrl.agents.masked_deep",
    "SHIELDED_PPO": "fearfield_skrl.agents.masked_deep",
}


def __getattr__(name: str) -> Any:
    if name == "AGENTS":
        value: Any = {
            "q_learning": (__getattr__("SHIELDED_Q_LEARNING"), __getattr__("SHIELDED_Q_LEARNING_CFG")),
            "sarsa": (__getattr__("SHIELDED_SARSA"), __getattr__("SHIELDED_SARSA_CFG")),
        }
    elif name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


__all__ = [
    "AGENTS",
    "ALGORITHMS",
    "AUTORESET_MODES",
    "COUNTERS",
    "METHODS",
    "SHIELDED_DDQN",
    "SHIELDED_DQN",
    "SHIELDED_PPO",
    "SHIELDED_Q_LEARNING",
    "SHIELDED_Q_LEARNING_CFG",
    "SHIELDED_SARSA",
    "SHIELDED_SARSA_CFG",
    "ShieldCfg",
    "ShieldedTabularAgent",
    "map_from_env",
]
