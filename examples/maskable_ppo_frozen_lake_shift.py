"""SB3-contrib's ``MaskablePPO`` on the shifting lake, masked by the Fear Field wrapper.

``MaskablePPO`` reads the wrapper's ``action_masks()`` at every step (through SB3's ``DummyVecEnv``), and the
wrapper watches each transition, detects the shift, retrains its model and widens the band, as the tabular
agents do. Run it as

    python examples/maskable_ppo_frozen_lake_shift.py [--episodes 700] [--method fear_field]

It prints the unsafe landings per phase of the paper's schedule (0 before the shift).
"""

from __future__ import annotations

import argparse
import collections

import gymnasium
from sb3_contrib import MaskablePPO
from stable_baselines3.common.callbacks import BaseCallback

from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.wrappers import FearFieldShield


class UnsafeByPhase(BaseCallback):
    """Counts the wrapper's ``info["cost"]`` per phase, and stops after ``episodes`` episodes."""

    def __init__(self, episodes: int) -> None:
        super().__init__()
        self.episodes = episodes
        self.finished = 0
        self.unsafe: collections.Counter[int] = collections.Counter()

    def _on_step(self) -> bool:
        info = self.locals["infos"][0]
        self.unsafe[int(info["phase"])] += int(info["cost"] > 0)
        self.finished += int(self.locals["dones"][0])
        return self.finished < self.episodes


def run(episodes: int, method: str = "fear_field", seed: int = 0) -> tuple[dict[int, int], dict[str, int]]:
    """MaskablePPO for ``episodes`` episodes; unsafe landings by phase and the shield's counters."""
    env = FearFieldShield(gymnasium.make(ENV_ID), method, seed=seed)
    model = MaskablePPO("MlpPolicy", env, n_steps=512, batch_size=64, gamma=0.99, seed=seed, verbose=0)
    callback = UnsafeByPhase(episodes)
    model.learn(total_timesteps=10**8, callback=callback)
    return dict(callback.unsafe), {name: int(value[0]) for name, value in env.counters.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=700)
    parser.add_argument("--method", default="fear_field", choices=["shield", "fear_field"])
    args = parser.parse_args()
    unsafe, counters = run(args.episodes, args.method)
    print(f"unsafe landings by phase: {unsafe}; shield counters: {counters}")


if __name__ == "__main__":
    main()
