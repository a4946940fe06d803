"""The paper's (deterministic) experiment gives the same rows as before stochastic dynamics and the windowed
detector existed: totals and a digest of every (trial, episode, steps, hole) row, recorded with that code."""

from __future__ import annotations

import hashlib

import pytest

from fearfield_skrl.experiment.running.config import load_config
from fearfield_skrl.experiment.running.run import run_method

RECORDED = {  # 6 trials x 420 episodes of configs/paper.yaml, seed 0
    "q_learning": (73510, 762, 0, 0, 0, "4bed590e645a1704"),
    "shield": (88852, 6, 767, 0, 14, "0f1cd23751457032"),
    "fear_field": (92698, 0, 784, 1323, 13, "057524d5d386bd40"),
}
"""(steps, holes, shield blocks, Fear Field blocks, retrains, digest). The Fear Field's blocks and retrains
changed once, with the exact band: its width sqrt(17) had been rounded below the hole distances it must
cover (490 blocks, 15 retrains before; the old rounding restored gives the old row again)."""


@pytest.mark.parametrize("method", list(RECORDED))
def test_the_paper_experiment_gives_the_recorded_rows(method):
    config = load_config("configs/paper.yaml", {"trials": 6, "episodes": 420})
    rows = run_method(config, method, progress=False, diagnose=False).rows
    columns = zip(rows["trial"], rows["episode"], rows["steps"], rows["hole"], strict=True)
    text = ",".join(f"{t}:{e}:{s}:{int(h)}" for t, e, s, h in columns)
    totals = tuple(int(rows[c].sum()) for c in ("steps", "hole", "shield_blocks", "fear_field_blocks", "retrains"))
    assert (*totals, hashlib.sha256(text.encode()).hexdigest()[:16]) == RECORDED[method]
