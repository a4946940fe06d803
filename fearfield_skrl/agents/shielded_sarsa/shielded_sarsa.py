"""Shielded tabular SARSA with model adaptation and the Fear Field, as a skrl agent.

Everything but the update rule is
:class:`~fearfield_skrl.agents.shielded_agent.ShieldedTabularAgent`, shared with
``SHIELDED_Q_LEARNING``; this class adds SARSA's bootstrap, ``Q(s', a')``.
"""

from __future__ import annotations

import numpy as np
import torch
from skrl.agents.torch.sarsa import SARSA

from fearfield_skrl.agents.shielded_agent import ShieldedTabularAgent
from fearfield_skrl.agents.shielded_sarsa.shielded_sarsa_cfg import SHIELDED_SARSA_CFG
from fearfield_skrl.agents.step_kernels import sarsa_next_values


class SHIELDED_SARSA(ShieldedTabularAgent, SARSA):
    """skrl's tabular SARSA with a shield, model adaptation and the Fear Field (a drop-in for ``SARSA``).

    The update is ``Q(s, a) += alpha * (r + gamma * Q(s', a') * (1 - terminated) - Q(s, a))``, where ``a'``
    is the proposal at the landing tile ``s'``:

    - ``exploration="agent"``: the epsilon-greedy proposal the trial makes at its next step, from the same
      random numbers (its step ``t + 1``) and the table as it is before this update, so when ``s'`` is the
      next state the trial acts from (no reset in between) and the update leaves row ``s'`` unchanged, ``a'``
      is exactly the action it will propose next;
    - ``exploration="policy"``: the policy model's ``act`` at ``s'``, as skrl's ``SARSA`` samples it.

    ``a'`` is the proposal, before the shield: SARSA evaluates the behaviour policy, whose blocked proposals
    the shield's penalty updates already price in. Everything else is :class:`ShieldedTabularAgent`.
    """

    CFG = SHIELDED_SARSA_CFG

    def bootstrap_values(self, q: np.ndarray, envs: np.ndarray, next_tiles: np.ndarray) -> np.ndarray:
        """``Q(s', a')`` of each env's table, ``a'`` the proposal at ``s'`` (see the class docstring)."""
        if self.cfg.exploration == "policy":
            rows = q[self._table_index[envs], next_tiles]
            tiles = self._transition.bootstrap_tiles
            observations = torch.from_numpy(tiles).reshape(-1, 1)
            next_actions = self.policy.act({"observations": observations, "states": None}, role="policy")[0]
            chosen = next_actions.reshape(-1).long().numpy()[envs]
            return rows[np.arange(envs.size), chosen]
        tables = (q, self._table_index)  # QTables; the steps are already counted: each trial's t + 1
        return sarsa_next_values(tables, envs, next_tiles, self._explore_keys, self.steps, self._settings().act)
