"""skrl's ParallelTrainer with two simultaneous agents: skrl's Q_LEARNING beside ours, in one run.

    .venv/bin/python benchmarks/parallel_trainer.py [--timesteps 800] [--repeats 2]

The shape of a user's script: 4 envs of the native vector env, ``scopes=[2, 2]``, two agents, skrl's
default trainer cfg but ``timesteps`` and headless. The whole ``train()`` is timed: starting the two
worker processes (each imports torch and skrl, and ours loads its compiled kernels and pretrains its
models), then the steps. The phases of one of our runs are timed apart in a worker-free run of the same
agents. Best of ``--repeats``, interleaved; compare the ratios.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import gymnasium
from skrl.agents.torch.q_learning import Q_LEARNING, Q_LEARNING_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import ParallelTrainer, SequentialTrainer

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import ENV_ID

sys.path.insert(0, str(pathlib.Path(__file__).parents[1] / "examples"))  # the workers inherit the path
from skrl_frozen_lake_shift import EpsilonGreedyPolicy

TRAINER = {"headless": True, "disable_progressbar": True, "close_environment_at_exit": False}


def agents(method: str | None, env) -> list:
    spaces = {"observation_space": env.observation_space, "action_space": env.action_space}
    made = []
    for first_trial in (0, 2):
        policy = EpsilonGreedyPolicy(**spaces)  # skrl's usual shared (S, A) table, for both agents
        if method is None:
            cfg = Q_LEARNING_CFG(learning_rate=0.4, discount_factor=0.999)
            agent_class = Q_LEARNING
        else:
            cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, method=method, seed=0, first_trial=first_trial)
            agent_class = SHIELDED_Q_LEARNING
        cfg.experiment.write_interval = 0
        cfg.experiment.checkpoint_interval = 0
        made.append(agent_class(models={"policy": policy}, cfg=cfg, **spaces))
    return made


def seconds(method: str | None, timesteps: int, trainer_class=ParallelTrainer) -> float:
    env = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=4))
    trainer = trainer_class(env=env, agents=agents(method, env), scopes=[2, 2], cfg={"timesteps": timesteps, **TRAINER})
    start = time.perf_counter()
    trainer.train()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=800)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    runs = {"skrl Q_LEARNING": None, "ours q_learning": "q_learning", "ours fear_field": "fear_field"}
    best: dict[str, float] = {}
    for _ in range(args.repeats):
        for name, method in runs.items():
            best[name] = min(best.get(name, float("inf")), seconds(method, args.timesteps))
    baseline = best["skrl Q_LEARNING"]
    for name, value in best.items():
        print(f"ParallelTrainer, {name:16s}: {value:6.2f} s  ({value / baseline:.2f}x skrl Q_LEARNING)")
    for name, method in runs.items():  # the same agents without worker processes: the steps alone
        print(f"SequentialTrainer, {name:16s}: {seconds(method, args.timesteps, SequentialTrainer):6.2f} s")


if __name__ == "__main__":
    main()
