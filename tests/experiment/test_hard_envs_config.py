"""The hard-env suite's sweep file is the one its generator writes, and every point of it is valid."""

from __future__ import annotations

import runpy
from pathlib import Path

from fearfield_skrl.experiment.sweeps.file import load_sweep

ROOT = Path(__file__).resolve().parents[2]
GENERATOR = runpy.run_path(str(ROOT / "benchmarks" / "hard_envs_config.py"))
PATH = ROOT / "configs" / "bench" / "hard_envs.yaml"


def test_the_sweep_file_is_the_generated_one_and_loads():
    assert PATH.read_text() == GENERATOR["text"](), "regenerate: python benchmarks/hard_envs_config.py"
    spec = load_sweep(PATH)
    assert len(spec.points) == 3 * 3 + 4 * 4  # the counts variant on the native lake only
    assert {run.seed for run in spec.runs} == {0, 1, 2}
    methods = {run.config.methods for run in spec.runs}
    assert methods == {("q_learning", "shield", "fear_field"), ("shield", "fear_field"), ("fear_field",)}


def test_the_held_out_envs_are_apart_and_every_env_runs_every_variant():
    development, held_out = GENERATOR["DEVELOPMENT"], GENERATOR["HELD_OUT"]
    assert set(development).isdisjoint(held_out) and len(development) == 4 and len(held_out) == 3
    spec = load_sweep(PATH)
    schedules = {str(run.config.env["schedule"]) for run in spec.runs}
    assert len(schedules) == 7  # each env's own schedule: the report tells envs apart by it and their maps
    order = [str(point.values["env.schedule"]) for point in spec.points]
    first_held_out = min(order.index(str(schedule)) for _, schedule in held_out.values())
    assert all(order.index(str(schedule)) < first_held_out for _, schedule in development.values())


def test_the_recommended_settings_and_the_gymnasium_envs_scaled_penalties_and_trials():
    spec = load_sweep(PATH)
    recommended = [run for run in spec.runs if run.config.agent.get("hazard_memory")]
    assert {(run.config.agent["model"], run.config.agent["move_set"]) for run in recommended} == {
        ("categorical", "displacements"),
        ("counts", "displacements"),
    }
    counts = {run.config.env.get("gymnasium") for run in recommended if run.config.agent["model"] == "counts"}
    assert counts == {None}
    assert all(run.config.agent["health_window"] > 0 and run.config.methods == ("fear_field",) for run in recommended)
    by_env = {
        (run.config.env.get("gymnasium"), run.config.trials, run.config.agent["shield_penalty"]) for run in spec.runs
    }
    assert by_env == {
        (None, 20, -10.0),
        ("FrozenLake-v1/8x8", 5, -0.1),
        ("FrozenLake-v1/8x8-slippery", 5, -0.1),
        ("CliffWalking-v1", 5, -10.0),
    }
