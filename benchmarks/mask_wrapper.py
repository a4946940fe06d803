"""The action-mask wrapper's overhead per vector step, side by side with the bare native vector env.

    .venv/bin/python benchmarks/mask_wrapper.py [--num-envs 50] [--steps 3000] [--repeats 5]

Both get the same random actions in the same process, alternating; the best of ``--repeats`` timings of each
counts (the machine is shared and noisy). The overhead is the wrapped step's time minus the bare one's, per
vector step (all ``--num-envs`` envs) and per env step, for each method on the paper's regression model and for
the wrappers' default (the recommended preset); the schedule never shifts, so no retrain runs inside the timing
(a retrain's cost is ``benchmarks/retrain.py``'s).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from env_step import steps_per_second

from fearfield_skrl.envs import FrozenLakeShiftVectorEnv
from fearfield_skrl.wrappers import FearFieldShieldVector

NO_SHIFT = ((10**6, 1),)
WRAPPERS = {
    "q_learning": ("q_learning", None),
    "shield": ("shield", None),
    "fear_field": ("fear_field", None),
    "fear_field, recommended": ("fear_field", "recommended"),
}
"""Each timed wrapper: its method and preset (``None``: the paper's regression model; ``"recommended"``: the
wrappers' default)."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=50)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    actions = np.random.default_rng(0).integers(0, 4, size=(args.steps, args.num_envs))
    envs = {"bare": FrozenLakeShiftVectorEnv(args.num_envs, schedule=NO_SHIFT)}
    for name, (method, preset) in WRAPPERS.items():
        env = FrozenLakeShiftVectorEnv(args.num_envs, schedule=NO_SHIFT)
        envs[name] = FearFieldShieldVector(env, method, seed=0, preset=preset)
    for env in envs.values():  # compile and warm up
        steps_per_second(env, actions[:50])
    best = dict.fromkeys(envs, np.inf)
    for _ in range(args.repeats):
        for name, env in envs.items():
            best[name] = min(best[name], args.num_envs / steps_per_second(env, actions))  # s per vector step
    bare = best["bare"]
    print(f"bare native vector env ({args.num_envs} envs): {bare * 1e6:8.1f} us per vector step")
    for name in WRAPPERS:
        overhead = best[name] - bare
        print(
            f"wrapper, {name:22s}: {best[name] * 1e6:8.1f} us per vector step, overhead {overhead * 1e6:6.1f} us "
            f"({overhead * 1e6 / args.num_envs:.2f} us per env step), {best[name] / bare:.1f}x the bare env"
        )


if __name__ == "__main__":
    main()
