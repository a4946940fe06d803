"""Shielded tabular Q-learning with model adaptation and the Fear Field, as a skrl agent.

The shield, Algorithm 1 and the env protocol are
:class:`~fearfield_skrl.agents.shielded_agent.ShieldedTabularAgent` (its
module docstring says where each line of the method lives); this class adds
Q-learning's bootstrap, ``max_a Q(s', a)``.
"""

from __future__ import annotations

import numpy as np
from skrl.agents.torch.q_learning import Q_LEARNING

from fearfield_skrl.agents.shielded_agent import ShieldedTabularAgent
from fearfield_skrl.agents.shielded_q_learning.shielded_q_learning_cfg import SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.agents.step_kernels import row_maxima


class SHIELDED_Q_LEARNING(ShieldedTabularAgent, Q_LEARNING):
    """skrl's tabular Q-learning with a shield, model adaptation and the Fear Field (a drop-in for ``Q_LEARNING``).

    A stock skrl script keeps working when ``Q_LEARNING``/``Q_LEARNING_CFG`` are
    swapped for ``SHIELDED_Q_LEARNING``/``SHIELDED_Q_LEARNING_CFG``: same
    constructor, same ``policy`` model and checkpoint wiring, same trainer
    hooks, every skrl trainer (Sequential, Step, Parallel; ``train`` and
    ``eval``; simultaneous agents). The config may also be skrl's own
    ``Q_LEARNING_CFG`` or a dict. The update is eq. 1,
    ``Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') * (1 - terminated) - Q(s, a))``;
    everything else is :class:`ShieldedTabularAgent`.

    >>> import gymnasium, fearfield_skrl
    >>> from skrl.utils.model_instantiators.torch import tabular_model
    >>> env = gymnasium.make("fearfield/FrozenLakeShift-v0")
    >>> policy = tabular_model(observation_space=env.observation_space, action_space=env.action_space)
    >>> agent = SHIELDED_Q_LEARNING(models={"policy": policy}, cfg=SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0),
    ...                             observation_space=env.observation_space, action_space=env.action_space)
    >>> agent.cfg.method, agent.cfg.autoreset_mode
    ('fear_field', 'disabled')
    """

    CFG = SHIELDED_Q_LEARNING_CFG

    def bootstrap_values(self, q: np.ndarray, envs: np.ndarray, next_tiles: np.ndarray) -> np.ndarray:
        """``max_a Q(s', a)`` of each env's table."""
        return row_maxima(q, self._table_index[envs], next_tiles)
