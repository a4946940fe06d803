"""Shielded SARSA with model adaptation and the Fear Field: the shield of docs/METHOD.md §3-§4 on skrl's SARSA."""

from fearfield_skrl.agents.shielded_sarsa.shielded_sarsa import SHIELDED_SARSA
from fearfield_skrl.agents.shielded_sarsa.shielded_sarsa_cfg import SHIELDED_SARSA_CFG

__all__ = ["SHIELDED_SARSA", "SHIELDED_SARSA_CFG"]
