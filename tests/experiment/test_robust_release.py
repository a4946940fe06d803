"""The user's 12x12 lake, where the paper's rule releases a model that was never corrected: wall hits match
whatever the stride, the band releases before any retrain, and the Fear Field enters holes the Shield
avoids. With ``release_evidence="informative"`` no release comes before a retrain."""

from __future__ import annotations

import numpy as np
import pytest

from fearfield_skrl.envs.schedule import EpisodeSchedule
from fearfield_skrl.experiment.diagnostics.events import ShiftDiagnostics
from fearfield_skrl.experiment.running.config import find_config, parse_config, read_yaml
from fearfield_skrl.experiment.running.run import run_method


def user_lake(evidence: str):
    raw = read_yaml(find_config("configs/paper.yaml"))
    raw["env"] = {
        "generate": {"nrow": 12, "ncol": 12, "n_holes": 20, "seed": 3},
        "schedule": [[200, 1], [150, 2], [100, 1]],
    }
    raw["experiment"]["trials"] = 8
    raw["agent"]["release_evidence"] = evidence
    return parse_config(raw)


def releases(trace, config):
    """Every release of the run (a row after which adapting stopped) and whether it came without a retrain."""
    diagnostics = ShiftDiagnostics(
        trace, "fear_field", EpisodeSchedule(config.env["schedule"]), config.episodes,
        np.asarray([list(row) for row in config.env["desc"]], dtype="c"),
    )  # fmt: skip
    adapting, trials = trace["adapting"], trace["trial"]
    stops = np.flatnonzero(adapting[:-1] & ~adapting[1:] & (trials[:-1] == trials[1:])) + 1
    return [diagnostics.released_without_retrain(int(trials[row]), int(row)) for row in stops]


@pytest.fixture(scope="module")
def runs():
    return {
        evidence: run_method(user_lake(evidence), "fear_field", progress=False) for evidence in ("all", "informative")
    }


def test_the_papers_rule_releases_before_any_retrain_and_falls_in(runs):
    config = user_lake("all")
    without = releases(runs["all"].trace, config)
    assert without and all(without)  # every release came before any retrain
    assert int(runs["all"].rows["retrains"].sum()) == 0
    assert int(runs["all"].rows["unsafe"].sum()) > 20


def test_informative_evidence_releases_only_after_a_retrain(runs):
    config = user_lake("informative")
    assert not any(releases(runs["informative"].trace, config))
    assert runs["informative"].trace["adapting"].any()  # the shift was seen: the band is held, not released
    assert int(runs["informative"].rows["unsafe"].sum()) < int(runs["all"].rows["unsafe"].sum())
