"""Env steps per second: the native vector env beside a SyncVectorEnv of single envs, in one run.

    .venv/bin/python benchmarks/env_step.py [--num-envs 50] [--steps 2000] [--repeats 3]

Both get the same random actions; the best of ``--repeats`` timings counts (the
machine is shared and noisy); the ratio is what to compare across machines.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

import fearfield_skrl  # noqa: F401
from fearfield_skrl.envs import ENV_ID


def steps_per_second(env: gymnasium.vector.VectorEnv, actions: np.ndarray) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for row in actions:
        env.step(row)
    return actions.size / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=50)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    actions = np.random.default_rng(0).integers(0, 4, size=(args.steps, args.num_envs))
    native = gymnasium.make_vec(ENV_ID, num_envs=args.num_envs, vectorization_mode="vector_entry_point")
    sync = gymnasium.make_vec(
        ENV_ID,
        num_envs=args.num_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP},
    )
    best_native = max(steps_per_second(native, actions) for _ in range(args.repeats))
    best_sync = max(steps_per_second(sync, actions) for _ in range(args.repeats))
    print(f"native vector env ({args.num_envs} envs): {best_native:12,.0f} env steps/s")
    print(f"SyncVectorEnv     ({args.num_envs} envs): {best_sync:12,.0f} env steps/s")
    print(f"ratio native / sync: {best_native / best_sync:.1f}x")


if __name__ == "__main__":
    main()
