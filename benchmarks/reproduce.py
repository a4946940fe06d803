"""Wall time of the full default reproduction (3 methods x 50 trials x 700 episodes, all retraining), each
engine side by side in one run.

    .venv/bin/python benchmarks/reproduce.py [--config configs/paper.yaml] [--methods ...]
                                             [--engines compiled skrl] [--threads N ...] [--rounds 1]

Runs each method as ``make reproduce`` does (no progress bar, nothing written, the step trace and the shift
diagnostics included) with each engine and thread count, round after round, and prints per method the wall
time, the env steps and steps/s, the retrains and the time they took. For the compiled engine it also prints
the tail: episodes/s over the last 2 % of the method's episodes against the first 50 %'s (from the loop's
progress reports). With more than 1 thread it then times the three methods as ``make reproduce`` runs them
then (all at once, :func:`~fearfield_skrl.experiment.running.run.method_runs`). A 1-trial run first
compiles every kernel (or loads numba's on-disk cache); its time is printed apart. The machine is shared
and noisy: compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from fearfield_skrl.cli.reproduce import cpu_count
from fearfield_skrl.compiled_trainer import CompiledEpisodeTrainer
from fearfield_skrl.experiment.running.config import ENGINES, load_config
from fearfield_skrl.experiment.running.run import method_runs, run_method
from fearfield_skrl.shield.shield_model import ShieldModel


class RetrainClock:
    """Counts the retrains (``ShieldModel.retrain`` calls, one per due model or batch of them) and their time
    (summed over threads)."""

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


class ProgressLogs:
    """Keeps every compiled trainer's progress log (``(time, episodes ended)`` at each report)."""

    def __init__(self) -> None:
        self.logs: list[list[tuple[float, int]]] = []
        original = CompiledEpisodeTrainer.train
        logs = self

        def train(trainer: CompiledEpisodeTrainer) -> dict[str, np.ndarray]:
            rows = original(trainer)
            logs.logs.append(trainer.progress_log)
            return rows

        CompiledEpisodeTrainer.train = train

    def tail_ratio(self) -> tuple[float, float] | None:
        """Episodes/s over the first 50 % and the last 2 % of the episodes of the trainers since the last
        call (their reports merged in time); ``None`` without a compiled trainer."""
        logs, self.logs = self.logs, []
        if not logs:
            return None
        events = sorted((t, n - before) for log in logs for (_, before), (t, n) in itertools.pairwise(log))
        start = min(log[0][0] for log in logs)
        times = np.array([start] + [t for t, _ in events])
        ended = np.concatenate([[0], np.cumsum([n for _, n in events])])
        total = ended[-1]

        def rate(low: float, high: float) -> float:
            first, last = np.searchsorted(ended, low * total), np.searchsorted(ended, high * total)
            return (ended[last] - ended[first]) / (times[last] - times[first])

        return rate(0.0, 0.5), rate(0.98, 1.0)


def warm_up(config: str, engine: str) -> float:
    """Seconds to compile every kernel (or load them from numba's on-disk cache): a 1-trial, 2-episode run."""
    start = time.perf_counter()
    tiny = load_config(config, {"trials": 1, "episodes": 2})
    for method in tiny.methods:
        run_method(tiny, method, progress=False, engine=engine)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/paper.yaml")
    parser.add_argument("--methods", nargs="+")
    parser.add_argument("--engines", nargs="+", choices=ENGINES, default=list(ENGINES))
    parser.add_argument("--threads", nargs="+", type=int, default=[cpu_count()], help="compiled engine only")
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    config = load_config(args.config, {"methods": args.methods})
    for engine in args.engines:
        print(f"JIT warm-up, {engine} engine (compile every kernel, or load numba's cache), a 1-trial run: "
              f"{warm_up(args.config, engine):.2f} s")  # fmt: skip
    clock, progress = RetrainClock(), ProgressLogs()
    variants = [(engine, n) for engine in args.engines for n in (args.threads if engine == "compiled" else [1])]
    for round_index in range(args.rounds):
        for engine, threads in variants:
            total = 0.0
            print(f"round {round_index + 1}, {engine} engine, {threads} thread(s)")
            for method in config.methods:
                start = time.perf_counter()
                run = run_method(config, method, progress=False, engine=engine, threads=threads)
                seconds = time.perf_counter() - start
                total += seconds
                calls, models, retrain_seconds = clock.reset()
                steps = int(run.rows["steps"].sum())
                tail = progress.tail_ratio()
                tail_text = "" if tail is None else f"  tail {tail[1]:8,.0f} vs {tail[0]:8,.0f} episodes/s"
                print(
                    f"  {method:10s}: {seconds:6.2f} s  {steps:9,d} env steps  {steps / seconds:10,.0f} steps/s  "
                    f"{models} retrains in {calls} calls, {retrain_seconds:5.2f} s{tail_text}"
                )
            print(f"  total     : {total:6.2f} s (one method after another)")
            if engine == "compiled" and threads > 1:
                start = time.perf_counter()
                for _ in method_runs(config, list(config.methods), False, engine, threads):
                    pass
                print(f"  all at once: {time.perf_counter() - start:6.2f} s (as make reproduce runs them)")
                clock.reset()
                progress.tail_ratio()


if __name__ == "__main__":
    main()
