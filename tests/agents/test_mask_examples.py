"""The action-mask examples run, briefly, and keep the robot out of the holes before the shift."""

from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).parents[2] / "examples"


def example(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_torchrl_action_mask_example():
    costs, counters = example("torchrl_action_mask").run(3000)
    assert costs == 0 and counters["holes"] == 0


def test_maskable_ppo_example():
    unsafe, counters = example("maskable_ppo_frozen_lake_shift").run(episodes=15)
    assert unsafe.get(0, 0) == 0 and counters["holes"] == 0 and counters["goals"] >= 0


def test_skrl_dqn_example():
    counters = example("skrl_dqn_action_mask").run(num_envs=2, timesteps=300)
    assert counters["holes"] == 0
