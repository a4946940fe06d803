"""A stock skrl Q-learning script on the shifting Frozen Lake, with skrl's agent swapped for ours.

Written as skrl's own Frozen Lake example is: a tabular epsilon-greedy policy
model, ``wrap_env``, ``SequentialTrainer``. The only changes from using skrl's
``Q_LEARNING``: the two imports below, and ``Q_LEARNING_CFG.for_env`` (the map the
shield knows, filled in by ``for_env`` with the env's autoreset mode). Run it as

    python examples/skrl_frozen_lake_shift.py [--num-envs 1] [--timesteps 6000] [--method fear_field]
"""

from __future__ import annotations

import argparse

import gymnasium
import torch
from skrl.envs.wrappers.torch import wrap_env
from skrl.models.torch import Model, TabularMixin
from skrl.trainers.torch import SequentialTrainer

import fearfield_skrl  # noqa: F401  (registers fearfield/FrozenLakeShift-v0)
from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING as Q_LEARNING
from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING_CFG as Q_LEARNING_CFG


class EpsilonGreedyPolicy(TabularMixin, Model):
    """skrl's usual tabular policy: one ``(S, A)`` Q-table shared by all envs."""

    def __init__(self, observation_space, action_space, device=None, epsilon=0.1):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        TabularMixin.__init__(self)
        self.epsilon = epsilon
        self.q_table = torch.nn.Parameter(
            torch.zeros((self.num_observations, self.num_actions), device=self.device), requires_grad=False
        )

    def compute(self, inputs, role=""):
        states = inputs["observations"].view(-1).long()
        actions = torch.argmax(self.q_table[states], dim=-1, keepdim=True)
        explore = torch.rand(actions.shape[0], device=self.device) < self.epsilon
        actions[explore] = torch.randint(self.num_actions, (int(explore.sum()), 1), device=self.device)
        return actions, {}


def main(argv: list[str] | None = None) -> Q_LEARNING:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=1)
    parser.add_argument("--timesteps", type=int, default=6000)
    parser.add_argument("--method", default="fear_field", choices=("q_learning", "shield", "fear_field"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    if args.num_envs == 1:
        env = gymnasium.make("fearfield/FrozenLakeShift-v0")
    else:
        env = gymnasium.make_vec("fearfield/FrozenLakeShift-v0", num_envs=args.num_envs)
    env = wrap_env(env, wrapper="gymnasium")

    models = {"policy": EpsilonGreedyPolicy(env.observation_space, env.action_space, env.device)}

    cfg = Q_LEARNING_CFG.for_env(env, method=args.method, seed=args.seed)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0

    agent = Q_LEARNING(
        models=models,
        memory=None,
        cfg=cfg,
        observation_space=env.observation_space,
        action_space=env.action_space,
        device=env.device,
    )
    trainer_cfg = {"timesteps": args.timesteps, "headless": True}
    trainer_cfg["close_environment_at_exit"] = False  # closed below
    trainer = SequentialTrainer(cfg=trainer_cfg, env=env, agents=[agent])
    trainer.train()
    env.close()
    print({name: int(value.sum()) for name, value in agent.counters.items()})
    return agent


if __name__ == "__main__":
    main()
