"""The robustness benchmark's sweep file is the one its generator writes, and every point of it is valid."""

from __future__ import annotations

import runpy
from pathlib import Path

from fearfield_skrl.experiment.sweeps.file import load_sweep

ROOT = Path(__file__).resolve().parents[2]


def test_the_sweep_file_is_the_generated_one_and_loads():
    generator = runpy.run_path(str(ROOT / "benchmarks" / "robustness_config.py"))
    path = ROOT / "configs" / "bench" / "robustness.yaml"
    assert path.read_text() == generator["text"](), "regenerate: python benchmarks/robustness_config.py"
    spec = load_sweep(path)
    assert len(spec.points) == 23 * 3 * 3 and {run.config.trials for run in spec.runs} == {60, 20}
    methods = {run.config.methods for run in spec.runs}
    assert methods == {("q_learning", "shield", "fear_field"), ("fear_field",)}
    gymnasium = {(run.config.env.get("gymnasium"), run.config.trials) for run in spec.runs}
    assert gymnasium == {(None, 60), ("FrozenLake-v1/8x8", 20), ("CliffWalking-v1", 20)}
