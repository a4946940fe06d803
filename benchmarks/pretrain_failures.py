"""How often pretraining fails, with the paper's rule alone (one start) and with fresh starts.

    .venv/bin/python benchmarks/pretrain_failures.py [--seeds 10000] [--workers 2]

Seeds are drawn as ``cfg.seed=None`` draws them (uniform in ``[0, 2**62)``), from a fixed generator, and
trial 0 of each is pretrained on a 10x10 and a 4x4 map with Table 1's settings. A seed that fails with one
start is then pretrained with the default ``pretrain_max_starts``; the counts are printed per map.
"""

from __future__ import annotations

import argparse
import concurrent.futures

import numpy as np

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.shield.shield_model import pretrained_model

CFG = ShieldCfg()


def pretrains(seed: int, ncol: int, max_starts: int) -> bool:
    settings = (CFG.hidden_units, CFG.pretrain_samples, CFG.pretrain_max_rounds, max_starts)
    training = (CFG.epochs, CFG.batch_size, CFG.model_learning_rate)
    return pretrained_model(seed, 0, ncol, *settings, *training) is not None


def failures(seeds: list[int], ncol: int) -> tuple[list[int], list[int]]:
    """The seeds that fail with one start, and those of them that still fail with the default starts."""
    before = [seed for seed in seeds if not pretrains(seed, ncol, 1)]
    after = [seed for seed in before if not pretrains(seed, ncol, CFG.pretrain_max_starts)]
    return before, after


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10_000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    seeds = np.random.default_rng(20261218).integers(0, 2**62, size=args.seeds).tolist()
    chunks = [seeds[k :: args.workers] for k in range(args.workers)]
    for ncol, name in ((10, "10x10"), (4, "4x4")):
        with concurrent.futures.ProcessPoolExecutor(args.workers) as pool:
            results = list(pool.map(failures, chunks, [ncol] * len(chunks)))
        before = sorted(seed for failed, _ in results for seed in failed)
        after = sorted(seed for _, failed in results for seed in failed)
        print(
            f"{name}: {len(before)} of {len(seeds)} seeds fail with 1 start ({100 * len(before) / len(seeds):.2f} %),"
            f" {len(after)} with {CFG.pretrain_max_starts} starts; failing seeds: {before}"
        )


if __name__ == "__main__":
    main()
