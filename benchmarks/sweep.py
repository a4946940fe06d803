"""Wall time of a small sweep with 1, 2 and 4 workers, on the local backend and on Ray Tune, with each
engine, side by side.

    .venv/bin/python benchmarks/sweep.py [--trials 10] [--episodes 700] [--backends local ray]
                                         [--workers 1 2 4] [--engines compiled skrl]

The sweep is the tests' tiny one (a 2x2 grid of n_steps x n_dataset, 2 seeds,
Q-learning and Fear Field) on the paper's schedule, with ``--trials`` trials
and ``--episodes`` episodes. Each configuration runs into a fresh folder
(nothing is resumed), in a fresh ``fearfield-sweep`` process, so the times
include start-up (and Ray's). Each worker runs one run at a time on one
thread. Compare the ratios: the machine is shared and noisy (and has 2 cores:
4 workers show the limit).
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
        },
        "grid": GRID,
    }
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def wall_time(path: Path, out: Path, backend: str, workers: int, engine: str) -> float:
    command = [sys.executable, "-m", "fearfield_skrl.cli.sweep", str(path), "--out", str(out), "--no-progress"]
    options = ["--backend", backend, "--workers", str(workers), "--engine", engine]
    start = time.perf_counter()
    subprocess.run([*command, *options], check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=700)
    parser.add_argument("--backends", nargs="+", default=["local", "ray"])
    parser.add_argument("--workers", nargs="+", type=int, default=[1, 2, 4])
    parser.add_argument("--engines", nargs="+", default=["compiled", "skrl"])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        path = sweep_file(Path(folder), args.trials, args.episodes)
        for engine in args.engines:
            for backend in args.backends:
                times = {w: wall_time(path, Path(folder) / f"{engine}-{backend}-{w}", backend, w, engine)
                         for w in args.workers}  # fmt: skip
                first = times[args.workers[0]]
                cells = "   ".join(f"{w} worker(s) {t:6.1f} s ({first / t:.2f}x)" for w, t in times.items())
                print(f"{engine:8s} {backend:5s}: {cells}")


if __name__ == "__main__":
    main()
