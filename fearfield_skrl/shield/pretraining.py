"""Pretraining every trial's model at once: one thread per trial (the training kernels free the GIL), and one
error naming the trials whose pretraining failed."""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable

import numpy as np
import torch


def pretrain_trials(
    pretrain_trial: Callable[[int], np.ndarray | None], trials: np.ndarray, seed: int, failure: str
) -> np.ndarray:
    """``pretrain_trial(trial)`` for every trial, stacked ``(E, P)``; a ``RuntimeError`` naming the trials
    (and the seed) for which it gave ``None``, saying what they lack (``failure``) and what to change."""
    threads = torch.get_num_threads()  # as many as torch may use (1 in a sweep's worker processes)
    with concurrent.futures.ThreadPoolExecutor(max_workers=threads) as pool:
        results = list(pool.map(pretrain_trial, np.asarray(trials).tolist()))
    failed = [int(trial) for trial, params in zip(trials, results, strict=True) if params is None]
    if failed:
        raise RuntimeError(
            f"pretraining left trials {failed} of seed {seed} {failure}; raise pretrain_max_starts or "
            f"pretrain_max_rounds, or change the seed"
        )
    return np.stack(results)
