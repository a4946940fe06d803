"""Shielded Q-learning with model adaptation and the Fear Field (docs/METHOD.md §2-§4)."""

from fearfield_skrl.agents.shield_cfg import METHODS, map_from_env
from fearfield_skrl.agents.shielded_agent import COUNTERS
from fearfield_skrl.agents.shielded_q_learning.shielded_q_learning import SHIELDED_Q_LEARNING
from fearfield_skrl.agents.shielded_q_learning.shielded_q_learning_cfg import SHIELDED_Q_LEARNING_CFG

__all__ = ["COUNTERS", "METHODS", "SHIELDED_Q_LEARNING", "SHIELDED_Q_LEARNING_CFG", "map_from_env"]
