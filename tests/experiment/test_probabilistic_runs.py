"""The probabilistic shield in the experiment, on Gymnasium's slippery FrozenLake-v1 (an env that is not ours):
each step's risk is in the trace, the calibration report reads it, and the risk shield is safer than the
paper's model there; and the calibration error by hand."""

from __future__ import annotations

import numpy as np
import pytest

from fearfield_skrl.experiment.diagnostics.calibration import (
    SETTLED_AFTER,
    calibration_bins,
    calibration_summary,
    expected_calibration_error,
)
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.run import run_method

CONFIG = {
    "experiment": {"trials": 3, "seed": 0},
    "env": {"gymnasium": "FrozenLake-v1/8x8-slippery", "schedule": [[120, 1]], "max_episode_steps": 100},
    "agent": {"n_dataset": 200, "n_steps": 200},
}


@pytest.fixture(scope="module")
def runs():
    runs = {}
    for model in ("regression", "categorical"):
        config = parse_config({**CONFIG, "agent": {**CONFIG["agent"], "model": model}})
        runs[model] = run_method(config, "fear_field", progress=False)
    return runs


def test_each_step_carries_the_models_risk_of_the_action_run(runs):
    regression, categorical = runs["regression"].trace, runs["categorical"].trace
    assert set(np.unique(regression["action_risk"])) <= {0.0, 1.0}  # one predicted tile: a hole or not
    assert np.array_equal(regression["action_risk"] == 1.0, regression["action_tier"] == 0.0)  # into a hole
    risks = categorical["action_risk"]
    assert ((risks >= 0) & (risks <= 1)).all() and len(np.unique(risks)) > 10
    assert (risks[categorical["fallback"] == 0] <= 0.05 + 1e-6).mean() > 0.9  # the shield keeps most steps under delta


def test_the_categorical_fear_field_learns_the_slip_and_enters_fewer_holes_than_the_paper_model(runs):
    regression, categorical = runs["regression"].rows, runs["categorical"].rows
    assert int(categorical["retrains"].sum()) > 0
    assert categorical["unsafe"].sum() < regression["unsafe"].sum()


def test_the_calibration_summary_of_a_run(runs):
    arrays = {model: run.diagnostics.arrays for model, run in runs.items()}
    summary = calibration_summary(arrays)
    assert set(summary) == {"regression", "categorical"}
    for model, values in summary.items():
        trace = runs[model].trace
        assert values["steps"] == int((trace["action_risk"] >= 0).sum())
        assert values["ece"] == pytest.approx(expected_calibration_error(calibration_bins(trace)))
        settled = calibration_bins(trace, SETTLED_AFTER)
        assert 0 < values["steps_settled"] == settled["count"].sum() < values["steps"]
        assert values["ece_settled"] == pytest.approx(expected_calibration_error(settled))
        assert values["ece_settled"] != values["ece"]
    assert summary["categorical"]["ece"] < summary["regression"]["ece"]  # the regression model ignores the slip


def test_the_calibration_error_by_hand():
    trace = {
        "action_risk": np.array([0.0, 0.0, 0.02, 0.55, 0.55, 0.95, -1.0]),
        "unsafe": np.array([False, False, True, True, False, True, True]),
        "t": np.array([0, 1, 2, 3, 4, 5, 6]),
    }
    bins = calibration_bins(trace)
    assert bins["count"].tolist() == [3, 0, 0, 0, 0, 2, 0, 0, 0, 1]  # the row without a shield is left out
    assert bins["predicted"][0] == pytest.approx(0.02 / 3) and bins["observed"][0] == pytest.approx(1 / 3)
    expected = 3 / 6 * abs(0.02 / 3 - 1 / 3) + 2 / 6 * abs(0.55 - 0.5) + 1 / 6 * abs(0.95 - 1.0)
    assert expected_calibration_error(bins) == pytest.approx(expected)
    settled = calibration_bins(trace, first_step=3)
    assert settled["count"].sum() == 3
    assert expected_calibration_error(calibration_bins({**trace, "action_risk": -np.ones(7)})) is None
