"""skrl agents with a shield: shielded Q-learning and shielded SARSA, sharing one implementation of the shield."""

from fearfield_skrl.agents.shield_cfg import AUTORESET_MODES, METHODS, ShieldCfg, map_from_env
from fearfield_skrl.agents.shielded_agent import COUNTERS, ShieldedTabularAgent
from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.agents.shielded_sarsa import SHIELDED_SARSA, SHIELDED_SARSA_CFG

AGENTS = {"q_learning": (SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG), "sarsa": (SHIELDED_SARSA, SHIELDED_SARSA_CFG)}
"""The shielded agents by the name of their update rule (``fearfield-reproduce --agent``)."""

__all__ = [
    "AGENTS",
    "AUTORESET_MODES",
    "COUNTERS",
    "METHODS",
    "SHIELDED_Q_LEARNING",
    "SHIELDED_Q_LEARNING_CFG",
    "SHIELDED_SARSA",
    "SHIELDED_SARSA_CFG",
    "ShieldCfg",
    "ShieldedTabularAgent",
    "map_from_env",
]
