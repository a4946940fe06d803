"""The cost of hazard memory: a step with it beside one without, in one run (target: at most 1.2x).

    flock /tmp/heavy.lock nice -n 10 .venv/bin/python benchmarks/hazard_step.py [--envs 50] [--repeats 3]

Two loops, each timed for the Fear Field with ``hazard_memory`` off and on, interleaved (so load on the machine
hits both alike), best of ``--repeats``:

- skrl's ``SequentialTrainer`` on the native vector env at stride 1 (``--timesteps`` steps; the agent's
  hooks, as ``benchmarks/agent_step.py`` times them), models pretrained before the clock starts;
- the compiled engine on the paper's lake with the paper's schedule (``--episodes`` episodes) and no retrain
  (``n_dataset`` 10**9: the time of a step, not of training): after the shift the stale model walks into holes,
  hazards are remembered and blocked, and the memory is never emptied.

Prints env steps per second and the ratio of the time per step with hazard memory to the time without.
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import gymnasium
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import SequentialTrainer

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.experiment.running.config import parse_config, read_yaml
from fearfield_skrl.experiment.running.run import run_method
from fearfield_skrl.models import IndependentQTables

CONFIGS = Path(__file__).parents[1] / "configs"


def skrl_steps_per_second(hazard_memory: bool, num_envs: int, timesteps: int) -> float:
    """Env steps per second of the Fear Field agent in skrl's trainer."""
    env = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=num_envs, schedule=((10_000, 1),)), wrapper="gymnasium")
    spaces = {"observation_space": env.observation_space, "action_space": env.action_space}
    cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, method="fear_field", seed=0, hazard_memory=hazard_memory)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = SHIELDED_Q_LEARNING(models={"policy": IndependentQTables(**spaces, num_envs=num_envs)}, cfg=cfg, **spaces)
    agent.prepare(num_envs)
    trainer_cfg = {"timesteps": timesteps, "headless": True, "disable_progressbar": True,
                   "close_environment_at_exit": False}  # fmt: skip
    trainer = SequentialTrainer(env=env, agents=agent, cfg=trainer_cfg)
    start = time.perf_counter()
    trainer.train()
    return timesteps * num_envs / (time.perf_counter() - start)


def compiled_steps_per_second(hazard_memory: bool, num_envs: int, episodes: int) -> float:
    """Env steps per second of the Fear Field on the paper's lake in the compiled engine."""
    raw = copy.deepcopy(read_yaml(CONFIGS / "paper.yaml"))
    raw["agent"]["hazard_memory"] = hazard_memory
    raw["agent"]["n_dataset"] = 10**9
    raw["experiment"]["episodes"] = episodes
    config = parse_config(raw, overrides={"trials": num_envs, "methods": ["fear_field"]})
    run = run_method(config, "fear_field", progress=False, diagnose=False, engine="compiled")
    return run.timing["env_steps_per_second"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=50)
    parser.add_argument("--timesteps", type=int, default=3000)
    parser.add_argument("--episodes", type=int, default=700)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    loops = {
        "skrl loop": lambda on: skrl_steps_per_second(on, args.envs, args.timesteps),
        "compiled engine": lambda on: compiled_steps_per_second(on, args.envs, args.episodes),
    }
    for loop in loops.values():  # compile and pretrain (cached) before any clock
        loop(True)
    best: dict[tuple[str, bool], float] = {}
    for _ in range(args.repeats):
        for name, loop in loops.items():
            for on in (False, True):
                best[name, on] = max(best.get((name, on), 0.0), loop(on))
    for name in loops:
        off, on = best[name, False], best[name, True]
        print(f"{name:16s}: off {off:10,.0f} env steps/s, on {on:10,.0f}; time per step on/off {off / on:.3f}x")


if __name__ == "__main__":
    main()
