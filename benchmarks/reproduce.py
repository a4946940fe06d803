"""Wall time of the full default reproduction (3 methods x 50 trials x 700 episodes, all retraining).

    .venv/bin/python benchmarks/reproduce.py [--config configs/paper.yaml] [--methods ...]

Runs each method as ``make reproduce`` does (no progress bar, nothing written)
and prints the wall time per method, the env steps and steps/s, the number of
batched retrain calls and the time they took. The machine is shared and noisy:
compare runs made side by side.
"""

from __future__ import annotations

import argparse
import time

from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING
from fearfield_skrl.experiment.config import load_config
from fearfield_skrl.experiment.runner import run_method


class RetrainClock:
    """Counts the agent's batched retrain calls and their time (wraps ``run_pending_retrains``)."""

    def __init__(self) -> None:
        self.calls, self.seconds, self.models = 0, 0.0, 0
        self._original = SHIELDED_Q_LEARNING.run_pending_retrains
        clock = self

        def timed(agent: SHIELDED_Q_LEARNING) -> None:
            pending = int(agent.retrain_pending.sum())
            start = time.perf_counter()
            clock._original(agent)
            if pending:
                clock.calls, clock.models = clock.calls + 1, clock.models + pending
                clock.seconds += time.perf_counter() - start

        SHIELDED_Q_LEARNING.run_pending_retrains = timed

    def reset(self) -> tuple[int, int, float]:
        result = (self.calls, self.models, self.seconds)
        self.calls, self.seconds, self.models = 0, 0.0, 0
        return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/paper.yaml")
    parser.add_argument("--methods", nargs="+")
    args = parser.parse_args()
    config = load_config(args.config, {"methods": args.methods})
    clock = RetrainClock()
    total = 0.0
    for method in config.methods:
        start = time.perf_counter()
        rows, timing = run_method(config, method, progress=False)
        seconds = time.perf_counter() - start
        total += seconds
        calls, models, retrain_seconds = clock.reset()
        steps = int(rows["steps"].sum())
        print(
            f"{method:10s}: {seconds:6.1f} s  {steps:9,d} env steps  {steps / seconds:9,.0f} steps/s  "
            f"{timing['batched_steps']:7,d} batched steps  {models} retrains in {calls} calls, {retrain_seconds:5.1f} s"
        )
    print(f"total     : {total:6.1f} s")


if __name__ == "__main__":
    main()
