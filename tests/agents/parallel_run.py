"""Run by the tests in a subprocess: two shielded agents under skrl's ParallelTrainer (spawned workers).

``learn``: prints how many Q-table entries each agent learned, as seen from the main process.
``fail``: agents whose rewards shaper raises in the workers, to show that the run fails instead of hanging.
"""

import sys

import gymnasium
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import ParallelTrainer
from stock import EpsilonGreedyPolicy

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import ENV_ID


def failing_shaper(rewards, timestep, timesteps):
    """A rewards shaper that fails (in the ParallelTrainer's worker that calls it)."""
    raise ValueError("the rewards shaper fails on purpose")


def main(mode: str) -> None:
    env = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=4, desc=["SFF", "FHF", "FFG"], vectorization_mode="sync"))
    agents = []
    for first_trial in (0, 2):
        cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0, first_trial=first_trial)
        if mode == "fail":
            cfg.rewards_shaper = failing_shaper
        cfg.experiment.write_interval = 0
        cfg.experiment.checkpoint_interval = 0
        policy = EpsilonGreedyPolicy(env.observation_space, env.action_space, initial=0.0)
        agents.append(
            SHIELDED_Q_LEARNING(
                models={"policy": policy},
                cfg=cfg,
                observation_space=env.observation_space,
                action_space=env.action_space,
            )
        )
    trainer_cfg = {"timesteps": 300, "headless": True, "disable_progressbar": True, "close_environment_at_exit": False}
    ParallelTrainer(env=env, agents=agents, scopes=[2, 2], cfg=trainer_cfg).train()
    print(*[int((agent.policy.q_table != 0).sum()) for agent in agents])


if __name__ == "__main__":
    main(sys.argv[1])
