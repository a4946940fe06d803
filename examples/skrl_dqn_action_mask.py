"""skrl's DQN on the shifting lake under the Fear Field's action mask, in the shape of skrl's DQN examples.

The env is wrapped in :class:`~fearfield_skrl.wrappers.FearFieldShieldVector` (the shield: Algorithm 1, the
band, the mask in the infos); the agent is ``SHIELDED_DQN``, skrl's ``DQN`` choosing only allowed actions,
given the wrapper as ``shield=`` for the masks the infos cannot carry (the first step). The Q-network reads
the tile as a one-hot vector. Run it as

    python examples/skrl_dqn_action_mask.py [--num-envs 4] [--timesteps 20000] [--method fear_field]
"""

from __future__ import annotations

import argparse

import gymnasium
from skrl.agents.torch.dqn import DQN_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.trainers.torch import SequentialTrainer
from skrl.utils import set_seed

from fearfield_skrl.agents import SHIELDED_DQN
from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.models import OneHotQNetwork
from fearfield_skrl.wrappers import FearFieldShieldVector


def run(num_envs: int, timesteps: int, method: str = "fear_field", seed: int = 0) -> dict[str, int]:
    """Train for ``timesteps`` steps of ``num_envs`` envs; the shield's counters summed over the envs."""
    set_seed(seed)
    shield = FearFieldShieldVector(gymnasium.make_vec(ENV_ID, num_envs), method, seed=seed)
    env = wrap_env(shield)
    models = {
        name: OneHotQNetwork(env.observation_space, env.action_space, env.device)
        for name in ("q_network", "target_q_network")
    }
    cfg = DQN_CFG()
    cfg.exploration_scheduler = lambda timestep, _: max(0.05, 1.0 - timestep / (timesteps / 2))
    cfg.learning_starts, cfg.update_interval, cfg.target_update_interval = 100, 4, 250
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = SHIELDED_DQN(
        models=models,
        memory=RandomMemory(memory_size=50_000, num_envs=num_envs),
        cfg=cfg,
        observation_space=env.observation_space,
        action_space=env.action_space,
        device=env.device,
        shield=shield,
    )
    trainer_cfg = {"timesteps": timesteps, "headless": True, "close_environment_at_exit": False}
    SequentialTrainer(env=env, agents=agent, cfg=trainer_cfg).train()
    return {name: int(value.sum()) for name, value in shield.counters.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=4)
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--method", default="fear_field", choices=["shield", "fear_field"])
    args = parser.parse_args()
    print(run(args.num_envs, args.timesteps, args.method))


if __name__ == "__main__":
    main()
