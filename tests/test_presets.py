"""The presets: ``configs/robust.yaml`` records the recommended shield, the wrappers start from it, settings by name
win, and ``preset=None`` is ``ShieldCfg``'s defaults."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium
import pytest

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.envs import ENV_ID, FrozenLakeShiftVectorEnv
from fearfield_skrl.experiment.running.config import load_config
from fearfield_skrl.presets import DEFAULT_PRESET, preset_settings
from fearfield_skrl.wrappers import FearFieldShield, FearFieldShieldVector

CONFIGS = Path(__file__).parents[1] / "configs"


def test_robust_yaml_is_the_papers_experiment_with_the_recommended_fear_field_beside_it():
    robust, paper = load_config(CONFIGS / "robust.yaml"), load_config(CONFIGS / "paper.yaml")
    assert robust.methods == (*paper.methods, "recommended")
    assert (robust.env, robust.agent, robust.trials, robust.seed, robust.episodes) == (
        paper.env, paper.agent, paper.trials, paper.seed, paper.episodes
    )  # fmt: skip
    variant = robust.variant("recommended")
    assert variant.method == "fear_field" and dict(variant.agent) == dict(preset_settings("recommended"))


def test_the_recommended_preset_switches_on_the_additions_that_keep_a_shield_no_less_safe_than_none():
    assert dict(preset_settings("recommended")) == {
        "model": "categorical", "move_set": "displacements", "hazard_memory": True, "health_window": 3000
    }  # fmt: skip
    assert preset_settings(None) == {}


@pytest.mark.parametrize("vector", [False, True], ids=["single", "vector"])
def test_the_wrappers_start_from_the_recommended_preset_and_none_is_shieldcfgs_defaults(vector):
    def wrapped(**cfg):
        if vector:
            return FearFieldShieldVector(FrozenLakeShiftVectorEnv(2), "fear_field", seed=0, **cfg)
        return FearFieldShield(gymnasium.make(ENV_ID), "fear_field", seed=0, **cfg)

    default, none = wrapped().cfg, wrapped(preset=None).cfg
    assert DEFAULT_PRESET == "recommended"
    assert default == dataclasses.replace(none, **preset_settings("recommended"))
    assert (default.model, default.hazard_memory) == ("categorical", True)
    assert (none.model, none.hazard_memory, none.move_set) == ("regression", False, "axes")
    assert none == ShieldCfg.for_env(
        wrapped(preset=None).env, method="fear_field", seed=0, autoreset_mode=none.autoreset_mode
    )


def test_settings_by_name_win_over_the_preset():
    cfg = FearFieldShield(gymnasium.make(ENV_ID), "shield", seed=0, model="regression", hazard_memory=False).cfg
    assert (cfg.model, cfg.hazard_memory, cfg.move_set) == ("regression", False, "displacements")


def test_an_unknown_preset_names_the_presets():
    with pytest.raises(ValueError, match=r"unknown preset 'robust'; the presets are \['recommended'\]"):
        FearFieldShield(gymnasium.make(ENV_ID), preset="robust")


def test_the_slippery_lookahead_bench_runs_the_recommended_shield_over_the_slippery_lakes_agent():
    bench = load_config(CONFIGS / "slippery_lookahead.yaml")
    slippery = load_config(CONFIGS / "slippery_lake.yaml")
    assert bench.agent == {**slippery.agent, **preset_settings("recommended")} and bench.env == slippery.env
    assert bench.methods == ("fear_field", "horizon_2") and dict(bench.variant("horizon_2").agent) == {"horizon": 2}
