"""The displacement model in the agent: the paper's stride shift grows its radius at a retrain, and the compiled
engine gives the skrl engine's run with it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from engine_runs import CONFIGS, TRIALS, assert_same_run, run

from fearfield_skrl.compiled_trainer import CompiledEpisodeTrainer
from fearfield_skrl.experiment.running.config import load_config
from fearfield_skrl.shield.move_classes import classes_within
from fearfield_skrl.trainer import EpisodeTrainer


@pytest.mark.parametrize("model", ["categorical", "counts"])
def test_the_paper_lake_grows_the_displacement_radius_to_the_stride_and_both_engines_agree(model):
    config = load_config(CONFIGS / "paper.yaml")
    agent = {**config.agent, "model": model, "move_set": "displacements"}
    config = dataclasses.replace(config, trials=TRIALS, episodes=500, agent=agent)  # 150 episodes of stride 2
    skrl = run(config, "fear_field", EpisodeTrainer)
    assert_same_run(skrl, run(config, "fear_field", CompiledEpisodeTrainer, trace_capacity=64))
    rows, _trace, shielded, _batched = skrl
    retrained = np.bincount(rows["trial"], weights=rows["retrains"], minlength=TRIALS) > 0
    used = shielded.shield_model.model.classes_used()
    assert retrained.any() and (used[retrained] == classes_within(2)).all()  # stride 2: radius 2
    assert (used[~retrained] == classes_within(1)).all()
