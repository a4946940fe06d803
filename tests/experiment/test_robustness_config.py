"""The robustness benchmark's sweep file is the one its generator writes, and every point of it is valid."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

from fearfield_skrl.experiment.sweeps.file import load_sweep

ROOT = Path(__file__).resolve().parents[2]


def test_the_sweep_file_is_the_generated_one_and_loads():
    generator = runpy.run_path(str(ROOT / "benchmarks" / "robustness_config.py"))
    path = ROOT / "configs" / "bench" / "robustness.yaml"
    assert path.read_text() == generator["text"](), "regenerate: python benchmarks/robustness_config.py"
    spec = load_sweep(path)
    assert len(spec.points) == 23 * 3 * 11 and {run.config.trials for run in spec.runs} == {60, 20}
    assert {run.seed for run in spec.runs} == {1}  # the confirmation seed: seed 0 chose the defaults
    methods = {run.config.methods for run in spec.runs}
    variants = {("q_learning", "shield", "fear_field"), ("fear_field",), ("q_learning",), ("shield", "fear_field")}
    variants.add(("shield",))  # the oracle
    assert methods == variants


def test_block_penalties_are_scaled_to_each_gymnasium_env_and_zero_in_the_no_penalty_variant():
    spec = load_sweep(ROOT / "configs" / "bench" / "robustness.yaml")
    penalties = {}
    for run in spec.runs:
        cfg = run.config.agent
        key = (run.config.env.get("gymnasium"), cfg.get("fear_field_width", "max") == "static")
        penalties.setdefault(key, set()).add((cfg["shield_penalty"], cfg["fear_field_penalty"]))
    assert penalties[("FrozenLake-v1/8x8", False)] == {(-0.1, -0.02), (0.0, 0.0)}
    assert penalties[("CliffWalking-v1", False)] == {(-10.0, -2.0), (0.0, 0.0)}
    assert penalties[(None, False)] == {(-10.0, -2.0), (0.0, 0.0)}
    assert penalties[(None, True)] == {(-10.0, -2.0)}  # the static band keeps Table 1's penalties
    gymnasium = {(run.config.env.get("gymnasium"), run.config.trials) for run in spec.runs}
    assert gymnasium == {(None, 60), ("FrozenLake-v1/8x8", 20), ("CliffWalking-v1", 20)}


def test_the_oracle_native_sweep_is_the_sweep_files_oracle_points_on_the_native_envs():
    generator = runpy.run_path(str(ROOT / "benchmarks" / "robustness_config.py"))
    listed = generator["oracle_native_sweep"]()["points"]
    assert len(listed) == 21 * 3
    assert all(p["agent.model"] == "oracle" and "env.gymnasium" not in p for p in listed)
    assert all(p in generator["points"]() for p in listed)


def test_a_variants_sweep_is_its_points_of_the_sweep_file_and_an_unknown_variant_is_refused():
    generator = runpy.run_path(str(ROOT / "benchmarks" / "robustness_config.py"))
    listed = generator["variant_sweep"]("recommended")["points"]
    assert len(listed) == 23 * 3 and all(p in generator["points"]() for p in listed)
    assert all(p["agent.move_set"] == "displacements" and p["agent.hazard_memory"] for p in listed)
    assert {tuple(p["experiment.methods"]) for p in listed} == {("fear_field",)}
    with pytest.raises(ValueError, match="unknown variant 'robust'"):
        generator["variant_sweep"]("robust")
