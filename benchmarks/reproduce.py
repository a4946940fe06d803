"""Wall time of the full default reproduction (3 methods x 50 trials x 700 episodes, all retraining).

    .venv/bin/python benchmarks/reproduce.py [--config configs/paper.yaml] [--methods ...]

Runs each method as ``make reproduce`` does (no progress bar, nothing written)
and prints the wall time per method, the env steps and steps/s, the retrains
and the time they took (each retrain runs when it falls due). A 1-trial run
first compiles every kernel (or loads numba's on-disk cache); its time is
printed apart.
The machine is shared and noisy: compare runs made side by side.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fearfield_skrl.experiment.running.config import load_config
from fearfield_skrl.experiment.running.run import run_method
from fearfield_skrl.shield.shield_model import ShieldModel


class RetrainClock:
    """Counts the retrains (``ShieldModel.retrain`` calls, one per due model or batch of them) and their time."""

    def __init__(self) -> None:
        self.calls, self.models, self.seconds = 0, 0, 0.0
        original = ShieldModel.retrain
        clock = self

        def timed(model: ShieldModel, envs: np.ndarray, *args, **kwargs) -> None:
            start = time.perf_counter()
            original(model, envs, *args, **kwargs)
            clock.calls, clock.models = clock.calls + 1, clock.models + len(envs)
            clock.seconds += time.perf_counter() - start

        ShieldModel.retrain = timed

    def reset(self) -> tuple[int, int, float]:
        result = (self.calls, self.models, self.seconds)
        self.calls, self.models, self.seconds = 0, 0, 0.0
        return result


def warm_up(config) -> float:
    """Seconds to compile every kernel (or load them from numba's on-disk cache): a 1-trial, 2-episode run."""
    start = time.perf_counter()
    tiny = load_config(config, {"trials": 1, "episodes": 2})
    for method in tiny.methods:
        run_method(tiny, method, progress=False)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/paper.yaml")
    parser.add_argument("--methods", nargs="+")
    args = parser.parse_args()
    config = load_config(args.config, {"methods": args.methods})
    print(f"JIT warm-up (compile every kernel, or load numba's cache), a 1-trial run: {warm_up(args.config):.2f} s")
    clock = RetrainClock()
    total = 0.0
    for method in config.methods:
        start = time.perf_counter()
        rows, timing, *_ = run_method(config, method, progress=False)
        seconds = time.perf_counter() - start
        total += seconds
        calls, models, retrain_seconds = clock.reset()
        steps = int(rows["steps"].sum())
        print(
            f"{method:10s}: {seconds:6.1f} s  {steps:9,d} env steps  {steps / seconds:9,.0f} steps/s  "
            f"{timing['batched_steps']:7,d} batched steps  {models} retrains in {calls} calls, {retrain_seconds:5.2f} s"
        )
    print(f"total     : {total:6.1f} s")


if __name__ == "__main__":
    main()
