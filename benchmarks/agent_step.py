"""Env steps per second inside skrl's SequentialTrainer: skrl's Q_LEARNING beside ours, in one run.

    .venv/bin/python benchmarks/agent_step.py [--envs 50] [--timesteps 3000] [--repeats 2]

All four run on the native vector env (50 envs, writing and checkpoints off,
no progress bar) for the same number of timesteps at stride 1, so no retrain
falls due: this is the per-step cost (retraining is measured by
``benchmarks/retrain.py``). Models are pretrained before the clock starts.
skrl's agent uses skrl's usual shared-table epsilon-greedy policy; ours one
Q-table per env. Best of ``--repeats``; compare the ratios.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import time

import gymnasium
from skrl.agents.torch.q_learning import Q_LEARNING, Q_LEARNING_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import SequentialTrainer

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.models import IndependentQTables


def stock_policy_class() -> type:
    """The example script's skrl-style shared-table epsilon-greedy policy (what a user's script builds)."""
    path = pathlib.Path(__file__).parents[1] / "examples" / "skrl_frozen_lake_shift.py"
    spec = importlib.util.spec_from_file_location("skrl_frozen_lake_shift", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.EpsilonGreedyPolicy


def build(method: str | None, num_envs: int):
    env = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=num_envs, schedule=((10_000, 1),)), wrapper="gymnasium")
    spaces = {"observation_space": env.observation_space, "action_space": env.action_space}
    if method is None:
        cfg = Q_LEARNING_CFG(learning_rate=0.4, discount_factor=0.999)
        agent_class, policy = Q_LEARNING, stock_policy_class()(**spaces)
    else:
        cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, method=method, seed=0)
        agent_class, policy = SHIELDED_Q_LEARNING, IndependentQTables(**spaces, num_envs=num_envs)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = agent_class(models={"policy": policy}, cfg=cfg, **spaces)
    if method is not None:
        agent.prepare(num_envs)  # pretraining happens before the clock starts
    return env, agent


def steps_per_second(method: str | None, num_envs: int, timesteps: int) -> float:
    env, agent = build(method, num_envs)
    trainer_cfg = {
        "timesteps": timesteps,
        "headless": True,
        "disable_progressbar": True,
        "close_environment_at_exit": False,
    }
    trainer = SequentialTrainer(env=env, agents=agent, cfg=trainer_cfg)
    start = time.perf_counter()
    trainer.train()
    return timesteps * num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=50)
    parser.add_argument("--timesteps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    runs = {"skrl Q_LEARNING": None, "ours q_learning": "q_learning", "ours shield": "shield"}
    runs["ours fear_field"] = "fear_field"
    results = {}
    for _ in range(args.repeats):  # interleaved, so that load on the machine hits all alike
        for name, method in runs.items():
            results[name] = max(results.get(name, 0.0), steps_per_second(method, args.envs, args.timesteps))
    baseline = results["skrl Q_LEARNING"]
    for name, value in results.items():
        print(f"{name:16s}: {value:10,.0f} env steps/s  ({value / baseline:.2f}x skrl Q_LEARNING)")


if __name__ == "__main__":
    main()
