"""TorchRL's ``ActionMask`` on the shifting lake, the mask coming from the Fear Field wrapper.

``GymWrapper`` reads the wrapper's ``info["action_mask"]`` (and ``info["cost"]``) into the tensordict, and
``ActionMask`` restricts the action spec to it, so ``rand_action`` (and any policy sampling from the spec)
draws only allowed actions. Run it as

    python examples/torchrl_action_mask.py [--steps 20000] [--method fear_field]
"""

from __future__ import annotations

import argparse

import gymnasium
import torch
from torchrl.data import Binary, Composite, Unbounded
from torchrl.envs import ActionMask, GymWrapper, TransformedEnv
from torchrl.envs.gym_like import default_info_dict_reader
from torchrl.envs.utils import step_mdp

from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.wrappers import FearFieldShield


def masked_env(method: str, seed: int) -> tuple[TransformedEnv, FearFieldShield]:
    """The shifting lake behind the shield, as a TorchRL env whose action spec follows the mask."""
    shield = FearFieldShield(gymnasium.make(ENV_ID), method, seed=seed)
    base = GymWrapper(shield, categorical_action_encoding=True)
    spec = Composite(action_mask=Binary(4, dtype=torch.bool), cost=Unbounded((), dtype=torch.float64))
    base.set_info_dict_reader(default_info_dict_reader(["action_mask", "cost"], spec=spec))
    return TransformedEnv(base, ActionMask()), shield


def run(steps: int, method: str = "fear_field", seed: int = 0) -> tuple[float, dict]:
    """``steps`` random actions drawn from the masked spec; the summed cost and the shield's counters."""
    env, shield = masked_env(method, seed)
    torch.manual_seed(seed)
    tensordict = env.reset()
    costs = 0.0
    for _ in range(steps):
        tensordict = env.rand_action(tensordict)
        if not tensordict["action_mask"][tensordict["action"]]:
            raise AssertionError("ActionMask let a masked action through")
        tensordict = env.step(tensordict)
        costs += float(tensordict["next", "cost"])
        tensordict = step_mdp(tensordict)
        if tensordict["done"].item():
            tensordict = env.reset()
    return costs, {name: int(value[0]) for name, value in shield.counters.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--method", default="fear_field", choices=["shield", "fear_field", "q_learning"])
    args = parser.parse_args()
    costs, counters = run(args.steps, args.method)
    print(f"unsafe landings: {costs:.0f}; shield counters: {counters}")


if __name__ == "__main__":
    main()
