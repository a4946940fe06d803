"""One method's run with a given trainer, and the check that two runs are the same (rows, trace, agent state)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fearfield_skrl.agents import AGENTS
from fearfield_skrl.experiment.diagnostics.step_trace import StepTrace
from fearfield_skrl.experiment.running.envs import make_vector_env
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.trainer import EpisodeTrainerCfg

CONFIGS = Path(__file__).parents[2] / "configs"
TRIALS = 4


def run(config, method, trainer_class, trace_capacity=1 << 16, trials=TRIALS):
    env = make_vector_env(config.env, trials)
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    policy = IndependentQTables(**spaces, num_envs=trials)
    cfg = config.agent_cfg(method, first_trial=0, env=env)
    agent = AGENTS[config.algorithm][0](models={"policy": policy}, cfg=cfg, **spaces)
    trace = StepTrace(agent, capacity=trace_capacity)
    trainer_cfg = EpisodeTrainerCfg(episodes=config.episodes, disable_progressbar=True)
    trainer = trainer_class(env=env, agents=agent, cfg=trainer_cfg, trace=trace)
    rows = trainer.train()
    return rows, trace.columns(), agent, trainer.batched_steps


def assert_same_run(skrl, compiled):
    (rows, trace, agent, batched), (rows_c, trace_c, agent_c, batched_c) = skrl, compiled
    assert batched == batched_c
    assert rows.keys() == rows_c.keys() and trace.keys() == trace_c.keys()
    for name in rows:
        assert rows[name].dtype == rows_c[name].dtype and np.array_equal(rows[name], rows_c[name]), name
    for name in trace:
        assert np.array_equal(trace[name], trace_c[name]), name
    assert np.array_equal(agent.q_tables.numpy(), agent_c.q_tables.numpy())
    for name, array in agent.trial_state.arrays().items():
        assert np.array_equal(array, agent_c.trial_state.arrays()[name]), name
    if agent.shielded:
        assert np.array_equal(agent.shield_model.model.params, agent_c.shield_model.model.params)
