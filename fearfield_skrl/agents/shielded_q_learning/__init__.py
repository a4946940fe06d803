"""Shielded Q-learning with model adaptation and the Fear Field (SPEC §2-§4)."""

from fearfield_skrl.agents.shielded_q_learning.shielded_q_learning import COUNTERS, SHIELDED_Q_LEARNING
from fearfield_skrl.agents.shielded_q_learning.shielded_q_learning_cfg import (
    METHODS,
    SHIELDED_Q_LEARNING_CFG,
    map_from_env,
)

__all__ = ["COUNTERS", "METHODS", "SHIELDED_Q_LEARNING", "SHIELDED_Q_LEARNING_CFG", "map_from_env"]
