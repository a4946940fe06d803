"""Hazard memory in whole runs: the agents and the compiled engine alike, and every model blocking hazards."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from engine_runs import assert_same_run, run
from test_shield_health import fidelity_2007

from fearfield_skrl.compiled_trainer import CompiledEpisodeTrainer
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.shield.health import ShieldHealthWarning
from fearfield_skrl.trainer import EpisodeTrainer


def quiet_run(raw: dict, method: str, trainer: type, trials: int = 2) -> tuple:
    """:func:`engine_runs.run` of ``raw`` without the health warnings."""
    config = parse_config(raw, overrides={"trials": trials, "methods": [method]})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShieldHealthWarning)
        return run(config, method, trainer, trials=trials)


@pytest.mark.parametrize(
    ("method", "forgets"), [("shield", "retrain"), ("fear_field", "retrain"), ("fear_field", "alarm")]
)
def test_hazard_memory_runs_the_same_in_the_agents_and_the_compiled_engine(method, forgets):
    raw = fidelity_2007(hazard_memory=True, hazard_forgets=forgets)
    skrl = quiet_run(raw, method, EpisodeTrainer)
    compiled = quiet_run(raw, method, CompiledEpisodeTrainer)
    assert_same_run(skrl, compiled)
    assert skrl[2].counters["hazard_blocks"].sum() > 0  # the rule acted, so the two runs could differ
    if forgets == "alarm":  # and the alarm's emptying acted: the run is not the default one
        default = quiet_run(fidelity_2007(hazard_memory=True), method, CompiledEpisodeTrainer)
        assert not np.array_equal(default[2].trial_state.hazards.visits, skrl[2].trial_state.hazards.visits)


@pytest.mark.parametrize("model", ["regression", "categorical", "counts"])
def test_every_model_blocks_hazards_on_a_lake_where_its_shield_fails(model):
    extra = {} if model == "regression" else {"model": model}
    runs = {on: quiet_run(fidelity_2007(hazard_memory=on, **extra), "shield", CompiledEpisodeTrainer, 4)
            for on in (False, True)}  # fmt: skip
    blocks = {on: int(agent.counters["hazard_blocks"].sum()) for on, (_, _, agent, _) in runs.items()}
    assert blocks[False] == 0 < blocks[True]
    assert not np.array_equal(runs[False][0]["unsafe"], runs[True][0]["unsafe"])
