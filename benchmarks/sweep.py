"""Wall time of a small sweep with 1 and 2 workers, on the local backend and on Ray Tune, side by side.

    .venv/bin/python benchmarks/sweep.py [--trials 2] [--episodes 30] [--backends local ray]

The sweep is the tests' tiny one (a 2x2 grid of n_steps x n_dataset, 2 seeds,
Q-learning and Fear Field, a 10/10/10-episode schedule), with ``--trials``
trials and ``--episodes`` episodes. Each configuration runs into a fresh
folder (nothing is resumed), in a fresh ``fearfield-sweep`` process, so the
times include start-up (and Ray's). Compare the ratios: the machine is
shared and noisy.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

GRID = {"agent.n_steps": [50, 800], "agent.n_dataset": [100, 1000]}


def sweep_file(folder: Path, trials: int, episodes: int) -> Path:
    spec = {
        "base": "configs/paper.yaml",
        "methods": ["q_learning", "fear_field"],
        "seeds": [0, 1],
        "fixed": {
            "experiment.trials": trials,
            "experiment.episodes": episodes,
            "experiment.bootstrap_resamples": 200,
            "env.schedule": [[10, 1], [10, 2], [10, 1]],
        },
        "grid": GRID,
    }
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def wall_time(path: Path, out: Path, backend: str, workers: int) -> float:
    command = [sys.executable, "-m", "fearfield_skrl.cli.sweep", str(path), "--out", str(out), "--no-progress"]
    start = time.perf_counter()
    subprocess.run([*command, "--backend", backend, "--workers", str(workers)], check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--backends", nargs="+", default=["local", "ray"])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        path = sweep_file(Path(folder), args.trials, args.episodes)
        for backend in args.backends:
            times = {w: wall_time(path, Path(folder) / f"{backend}-{w}", backend, w) for w in (1, 2)}
            print(
                f"{backend:5s}: 1 worker {times[1]:6.1f} s   2 workers {times[2]:6.1f} s   "
                f"speed-up {times[1] / times[2]:.2f}x"
            )


if __name__ == "__main__":
    main()
