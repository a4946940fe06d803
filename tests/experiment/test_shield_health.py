"""Hazard memory in the wrappers, and the health monitor in whole runs: silent on the paper's lake, once per
failing trial elsewhere, recorded in the run folder."""

from __future__ import annotations

import copy
import json
import re
import warnings

import gymnasium
import numpy as np
import pytest
import yaml
from cli_runner import run_reproduce
from engine_runs import CONFIGS

from fearfield_skrl.envs import ENV_ID, RIGHT
from fearfield_skrl.experiment.running.config import parse_config, read_yaml
from fearfield_skrl.experiment.running.run import run_method
from fearfield_skrl.shield.hazard_memory import HAZARD
from fearfield_skrl.shield.health import CALIBRATION, HAZARD_MEMORY, PROBABILISTIC_MODEL, ShieldHealthWarning
from fearfield_skrl.wrappers import FearFieldShield

JUMP_INTO_A_HOLE = ["SFHF", "FFFF", "FFFF", "FFFG"]
"""From S, RIGHT at stride 2 lands in the hole two tiles on, where a stride-1 model predicts a safe tile."""


def fidelity_2007(**agent) -> dict:
    """The paper's config on the fidelity study's lake 2007 (``configs/sweeps/fidelity.yaml``)."""
    raw = copy.deepcopy(read_yaml(CONFIGS / "paper.yaml"))
    raw["env"].pop("map_name")
    raw["env"]["generate"] = {"nrow": 10, "ncol": 10, "n_holes": 16, "seed": 2007}
    raw["agent"].update(agent)
    return raw


@pytest.mark.parametrize("model", ["regression", "counts"])
def test_the_wrapper_blocks_an_action_after_its_third_unsafe_landing(model):
    env = gymnasium.make(ENV_ID, desc=JUMP_INTO_A_HOLE, schedule=((1000, 2),))
    wrapper = FearFieldShield(env, "shield", mode="replace", hazard_memory=True, model=model, seed=0)
    for failures in range(3):
        _, info = wrapper.reset()
        assert info["action_mask"][RIGHT], failures  # the model calls it safe, and the evidence is not enough
        _, _, terminated, _, info = wrapper.step(RIGHT)
        assert terminated and info["cost"] == 1.0 and not info["shield_replaced"]
    _, info = wrapper.reset()
    assert not info["action_mask"][RIGHT]
    _, _, _, _, info = wrapper.step(RIGHT)
    assert info["shield_replaced"] and wrapper.last_step.proposal_tiers[0] == HAZARD
    assert wrapper.counters["hazard_blocks"][0] == 1 and wrapper.counters["shield_blocks"][0] == 0
    assert wrapper.trial_state.hazards.failures[0, 0, RIGHT] == 3
    assert info["shield_health"] == 0


def test_without_hazard_memory_the_wrapper_keeps_allowing_it():
    env = gymnasium.make(ENV_ID, desc=JUMP_INTO_A_HOLE, schedule=((1000, 2),))
    wrapper = FearFieldShield(env, "shield", mode="replace", seed=0, preset=None)  # the paper's shield
    for _ in range(4):
        _, info = wrapper.reset()
        assert info["action_mask"][RIGHT]
        wrapper.step(RIGHT)
    assert wrapper.counters["hazard_blocks"][0] == 0 and wrapper.trial_state.hazards.visits.size == 0


def shielded_warnings(raw: dict, trials: int, methods=("shield", "fear_field")) -> dict:
    """Each method's health warnings and flagged trials over a compiled run of ``raw``."""
    config = parse_config(raw, overrides={"trials": trials, "methods": list(methods)})
    found = {}
    for method in methods:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ShieldHealthWarning)
            result = run_method(config, method, progress=False, diagnose=True, engine="compiled")
        messages = [str(w.message) for w in caught if issubclass(w.category, ShieldHealthWarning)]
        found[method] = (messages, result.diagnostics.arrays)
    return found


def test_the_monitor_never_warns_on_the_papers_lake():
    """configs/paper.yaml as it is: 50 trials of the paper's schedule, the Shield and the Fear Field."""
    for method, (messages, arrays) in shielded_warnings(read_yaml(CONFIGS / "paper.yaml"), 50).items():
        assert messages == [] and arrays["health_trial"].size == 0, method


def test_the_monitor_never_warns_on_a_stationary_lake():
    raw = copy.deepcopy(read_yaml(CONFIGS / "paper.yaml"))
    raw["env"]["schedule"] = [[300, 1]]
    for method, (messages, _) in shielded_warnings(raw, 20).items():
        assert messages == [], method


def test_the_monitor_warns_once_for_each_trial_whose_shield_fails():
    """On lake 2007 the Shield's stride-1 model walks into holes after the shift on allowed actions."""
    messages, arrays = shielded_warnings(fidelity_2007(), 6, ("shield",))["shield"]
    named = sorted(int(re.search(r"trial (\d+)", m).group(1)) for m in messages)
    assert named == arrays["health_trial"].tolist() == list(range(6))  # every trial, once
    assert all(bits & CALIBRATION for bits in arrays["health_signals"])
    assert all("hazard_memory=True" in m and "calibration" in m for m in messages)


def test_a_run_folder_records_health_in_its_summary(tmp_path):
    raw = fidelity_2007()
    raw["experiment"].update({"trials": 2, "methods": ["q_learning", "shield"]})
    (tmp_path / "lake2007.yaml").write_text(yaml.safe_dump(raw))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShieldHealthWarning)
        result = run_reproduce("--config", "lake2007.yaml", "--out", "out", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    health = json.loads((tmp_path / "out" / "summary.json").read_text())["health"]
    assert set(health) == {"shield"}  # Q-learning has no shield to monitor
    assert health["shield"]["trials_flagged"] == 2 and health["shield"]["trials"] == [0, 1]
    assert health["shield"]["signals"]["calibration"] == 2 and health["shield"]["first_step"] > 0
    assert (tmp_path / "out" / "shift_timeline.png").exists()


def test_a_retrain_empties_the_trials_memory():
    env = gymnasium.make(ENV_ID, desc=JUMP_INTO_A_HOLE, schedule=((1000, 2),))
    wrapper = FearFieldShield(env, "shield", hazard_memory=True, seed=0)
    for _ in range(3):
        wrapper.reset()
        wrapper.step(RIGHT)
    assert not wrapper.reset()[1]["action_mask"][RIGHT]
    wrapper.shield.runtime.retrain(np.array([0]))
    assert wrapper.trial_state.hazards.failures.sum() == wrapper.trial_state.hazards.visits.sum() == 0
    tiers = wrapper.shield.runtime.tables.tiers[0, 0]  # the retrained model's own tiers at S, no hazard left
    assert (wrapper.reset()[1]["action_mask"] == (tiers == 1)).all() and (tiers == 1).any()


@pytest.mark.parametrize(("forgets", "blocked_after_three"), [("retrain", False), ("alarm", True)])
def test_an_alarm_empties_the_memory_of_the_old_dynamics_only_with_hazard_forgets_alarm(forgets, blocked_after_three):
    env = gymnasium.make(ENV_ID, desc=JUMP_INTO_A_HOLE, schedule=((20, 1), (1000, 2)))
    wrapper = FearFieldShield(env, "shield", mode="replace", hazard_memory=True, hazard_forgets=forgets, seed=0)
    for _ in range(20):  # stride 1: RIGHT from S lands safely, 20 visits without a failure
        wrapper.reset()
        _, _, terminated, _, info = wrapper.step(RIGHT)
        assert not terminated and info["cost"] == 0.0
    for _ in range(3):  # stride 2: RIGHT jumps into the hole; the first failure is the alarm
        _, info = wrapper.reset()
        assert info["action_mask"][RIGHT]
        _, _, terminated, _, info = wrapper.step(RIGHT)
        assert terminated and info["cost"] == 1.0
    assert wrapper.trial_state.hazards.failures[0, 0, RIGHT] == 3
    assert wrapper.trial_state.hazards.visits[0, 0, RIGHT] == (3 if forgets == "alarm" else 23)
    _, info = wrapper.reset()
    assert info["action_mask"][RIGHT] == (not blocked_after_three)


def test_only_a_trials_first_retrain_can_restart_its_window():
    runtime = FearFieldShield(gymnasium.make(ENV_ID), "shield", seed=0, preset=None).shield.runtime
    runtime.trial_state.steps[:] = 5
    runtime.retrain(np.array([0]))
    assert runtime.trial_state.health.started[0] == 5
    runtime.trial_state.steps[:] = 50
    runtime.retrain(np.array([0]))
    assert runtime.counters["retrains"][0] == 2 and runtime.trial_state.health.started[0] == 5


def test_a_warning_does_not_suggest_what_the_shield_runs_with():
    def in_use(**cfg):
        return FearFieldShield(gymnasium.make(ENV_ID), "shield", seed=0, **cfg).shield.runtime.advice_in_use

    assert in_use() == {PROBABILISTIC_MODEL, HAZARD_MEMORY}  # the recommended preset
    assert in_use(preset=None) == frozenset() and in_use(preset=None, model="counts") == {PROBABILISTIC_MODEL}
