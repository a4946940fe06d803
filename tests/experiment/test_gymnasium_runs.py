"""A run of the experiment on Gymnasium's CliffWalking through the wrappers (``env.gymnasium``): every cliff
landing is one unsafe event in the trace, the episode rows and the hole rows, at its true landing."""

from __future__ import annotations

import numpy as np
import pytest

from fearfield_skrl.experiment.results.summary import summarise_method
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.run import run_method

CONFIG = {
    "experiment": {"trials": 3, "seed": 0},
    "env": {"gymnasium": "CliffWalking-v1", "schedule": [[4, 1], [4, 2]], "max_episode_steps": 60},
    "agent": {"epsilon_start": 0.9, "epsilon_decay": 0.0},
}
CLIFF = np.zeros(48, dtype=bool)
CLIFF[37:47] = True


@pytest.fixture(scope="module")
def runs():
    config = parse_config(CONFIG)
    return {method: run_method(config, method, progress=False) for method in ("q_learning", "fear_field")}


def test_every_cliff_landing_is_one_unsafe_event_at_its_true_landing(runs):
    trace, rows = runs["q_learning"].trace, runs["q_learning"].rows
    on_cliff = CLIFF[trace["landed_tile"]]
    assert on_cliff.sum() > 5  # a mostly random walk falls off now and then
    assert np.array_equal(trace["unsafe"], on_cliff)
    assert np.array_equal(trace["hole"], on_cliff)  # the env's hole flag is its landing's, not where it restarts
    assert int(rows["unsafe"].sum()) == int(on_cliff.sum())
    # the cliff does not end an episode: ``hole`` (the last landing's flag) misses most of them, ``unsafe`` none
    assert int(rows["hole"].sum()) < int(rows["unsafe"].sum()) // 2
    assert set(trace["tile"][1:][on_cliff[:-1] & (trace["trial"][1:] == trace["trial"][:-1])]) <= {36}  # restarted


def test_the_shielded_run_reports_its_cliff_landings_as_hole_rows(runs):
    run = runs["fear_field"]
    trace, holes = run.trace, run.diagnostics.holes
    assert int(run.rows["unsafe"].sum()) == int(trace["unsafe"].sum()) == len(holes["tile"])
    assert all(CLIFF[tile] for tile in holes["landed_tile"])
    assert int(run.rows["unsafe"].sum()) < int(runs["q_learning"].rows["unsafe"].sum())
    events = run.diagnostics.events
    assert sum(events["unsafe_in_window"]) <= int(trace["unsafe"].sum()) and len(events["trial"]) == 3


def test_the_summary_counts_every_cliff_landing_not_only_the_last_of_an_episode(runs):
    rows = runs["q_learning"].rows
    summary = summarise_method(rows, [0, 1, 2], [(0, 4), (4, 8)], 8, 50, 0)
    assert summary["unsafe"] == int(rows["unsafe"].sum()) > summary["holes"]
    assert summary["unsafe_rate_pooled"] == pytest.approx(100 * rows["unsafe"].sum() / rows["steps"].sum())
