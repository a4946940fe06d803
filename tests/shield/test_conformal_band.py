"""The conformal band (``fear_field_width="conformal"``): adaptive conformal inference's width and level, by hand,
its long-run miscoverage on a stationary slip, and an agent's run on one."""

import math

import numpy as np
import pytest
from algorithm1_driver import Algorithm1
from hypothesis import given, settings
from hypothesis import strategies as st

from fearfield_skrl.agents import AGENTS
from fearfield_skrl.envs import generate_map
from fearfield_skrl.envs.moves import LEFT, NO_WALLS, RIGHT
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.run import run_method
from fearfield_skrl.shield.adaptation import (
    AdaptationState,
    DetectorSettings,
    Observation,
    conformal_level_step,
    conformal_width,
    observe_kernel,
)

SLIP_ERRORS = (0.0, 1.0, math.sqrt(2.0))
"""The errors of a one-tile prediction under a slip: the landing predicted, one tile off along the move, or one
tile to its side."""


def test_the_width_is_the_empirical_quantile_at_one_minus_the_level_by_hand():
    errors = np.array([2.0, 0.0, 1.0, 0.0, math.sqrt(2.0)])  # sorted: 0, 0, 1, 1.414, 2
    assert conformal_width(errors, 0.1, 9.0) == 2.0  # the ceil(0.9 * 5) = 5th smallest
    assert conformal_width(errors, 0.3, 9.0) == math.sqrt(2.0)  # ceil(3.5) = 4th
    assert conformal_width(errors, 0.5, 9.0) == 1.0  # ceil(2.5) = 3rd
    assert conformal_width(errors, 1.0, 9.0) == 0.0  # the smallest: no band beyond the prediction
    assert conformal_width(errors, -0.001, 9.0) == 9.0  # below 0: every landing inside
    assert conformal_width(np.array([3.0]), 0.1, 9.0) == 3.0  # one error: itself


def test_the_level_moves_by_gamma_times_alpha_minus_the_miss_capped_at_1_by_hand():
    assert conformal_level_step(0.1, 0.1, 0.005, True) == pytest.approx(0.1 - 0.005 * 0.9)
    assert conformal_level_step(0.1, 0.1, 0.005, False) == pytest.approx(0.1 + 0.005 * 0.1)
    assert conformal_level_step(0.999, 0.5, 0.01, False) == 1.0


def conformal_feed(alpha=0.25, gamma=0.1, n_steps=10**9):
    return Algorithm1(n_steps=n_steps, n_dataset=10**9, conformal_miscoverage=alpha, conformal_step=gamma)


def test_the_widths_of_a_short_sequence_by_hand():
    """alpha 0.25, gamma 0.1. Errors 1 (the alarm: the level starts at 0.25, the width is that error), 0, 0,
    sqrt 2 (outside the width 1: a miss), 0. Levels 0.25, 0.275, 0.3, 0.225, 0.25; widths: the ceil((1 - level)
    n)-th smallest of the n errors held: 1, 1 (2nd of 2), 1 (3rd of 3), sqrt 2 (4th of 4), 1 (4th of 5). The max
    band keeps sqrt 2 at the last step."""
    feed, widest = conformal_feed(), Algorithm1(n_steps=10**9, n_dataset=10**9)
    widths, levels, maxima = [], [], []
    for error in (1.0, 0.0, 0.0, math.sqrt(2.0), 0.0):
        feed.step(error)
        widest.step(error)
        widths.append(feed.width)
        levels.append(float(feed.state.conformal_levels[0]))
        maxima.append(widest.width)
    assert widths == [1.0, 1.0, 1.0, math.sqrt(2.0), 1.0]
    np.testing.assert_allclose(levels, [0.25, 0.275, 0.3, 0.225, 0.25])
    assert maxima == [1.0, 1.0, 1.0, math.sqrt(2.0), math.sqrt(2.0)]


def test_below_level_0_the_width_is_the_grids_diagonal():
    """gamma 0.5: one miss takes the level from 0.25 to -0.125, and the band holds every landing (the driver's
    101 x 101 grid: a diagonal of 100 sqrt 2); the next match brings it to 0, the largest error held."""
    feed = conformal_feed(gamma=0.5)
    feed.step(1.0)
    feed.step(2.0)
    assert feed.state.conformal_levels[0] == pytest.approx(-0.125) and feed.width == math.sqrt(2 * 100**2)
    feed.step(0.0)
    assert feed.state.conformal_levels[0] == pytest.approx(0.0) and feed.width == 2.0


def test_a_step_that_could_not_have_mismatched_leaves_the_band_alone():
    """With ``release_evidence="informative"`` a match that no stride could have broken (RIGHT from the right
    border of a 3x3 grid) is not counted: the level and the errors held stay; a counted match moves them."""
    settings = DetectorSettings(0.0, 10**9, 10**9, True, 1, 0, -1.0, True, False, False, False, 0.0,
                                conformal_miscoverage=0.25, conformal_step=0.1)  # fmt: skip
    state = AdaptationState.zeros(1, 16, 1)

    def step(t, tile, action, predicted, landed):
        one = lambda value: np.array([value])  # noqa: E731
        observation = Observation(one(t), one(tile), one(action), one(predicted), one(landed), one(False), one(True))
        observe_kernel(state, settings, observation, 3, 3, NO_WALLS)
        return float(state.conformal_levels[0]), int(state.errors_written[0]), float(state.widths[0])

    assert step(0, 4, RIGHT, 5, 8) == (0.25, 1, 1.0)  # the alarm: one row off
    assert step(1, 5, RIGHT, 5, 5) == (0.25, 1, 1.0)  # at the border: every stride lands here
    assert step(2, 5, LEFT, 4, 4) == (pytest.approx(0.275), 2, 1.0)  # two strides would have landed elsewhere


def test_a_release_loads_t_and_the_next_alarm_starts_the_level_again():
    feed = conformal_feed(n_steps=3)
    feed.step(1.0)
    feed.step(2.0)  # a miss: the level drops below alpha
    assert feed.state.conformal_levels[0] < 0.25
    feed.run(3, error=0.0)  # three matches in a row: released
    assert not feed.adapting and feed.width == 0.0
    feed.step(math.sqrt(2.0))
    assert feed.adapting and feed.state.conformal_levels[0] == 0.25 and feed.width == math.sqrt(2.0)


def miscoverage(errors, alpha, gamma):
    """The share of steps after the alarm whose error exceeded the width in force (the driver's own kernel)."""
    feed = conformal_feed(alpha, gamma)
    misses = []
    for index, error in enumerate(errors):
        width, adapting = feed.width, feed.adapting
        feed.step(error)
        if adapting and index:
            misses.append(error > width)
    return float(np.mean(misses))


def test_the_long_run_miscoverage_on_a_stationary_slip_is_its_level_within_001_over_20k_steps():
    """A slip of 0.2 (0.1 one tile along the move, 0.1 to its side), 20,000 steps, alpha 0.1 and gamma 0.005:
    Gibbs & Candes' bound is (0.9 + 0.005) / (0.005 * 20,000) = 0.00905. The max band, on the same errors,
    covers all but its first landings: the two differ."""
    rng = np.random.default_rng(0)
    errors = np.array(SLIP_ERRORS)[rng.choice(3, size=20_000, p=[0.8, 0.1, 0.1])]
    errors[0] = 1.0  # the alarm adapting starts at
    assert abs(miscoverage(errors, 0.1, 0.005) - 0.1) <= 0.01
    widest = Algorithm1(n_steps=10**9, n_dataset=10**9)
    before = []
    for error in errors:
        before.append(widest.width)
        widest.step(error)
    assert np.mean(errors[1:] > np.array(before[1:])) < 0.001


@settings(max_examples=10, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    shares=st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0)).filter(lambda p: sum(p) > 0),
    alpha=st.sampled_from([0.05, 0.1, 0.3]),
)
def test_the_share_of_misses_never_exceeds_alpha_beyond_the_bound(seed, shares, alpha):
    """Any i.i.d. mix of the slip's errors, 2,000 steps, gamma 0.05: the misses never exceed alpha by more than
    ``(alpha + gamma) / (gamma T)`` (the cap at 1 only ever lowers them)."""
    gamma, steps = 0.05, 2_000
    p = np.array(shares) / sum(shares)
    errors = np.array(SLIP_ERRORS)[np.random.default_rng(seed).choice(3, size=steps, p=p)]
    errors[0] = 1.0
    assert miscoverage(errors, alpha, gamma) <= alpha + (alpha + gamma) / (gamma * (steps - 1)) + 1e-12


def test_the_config_fields_reach_the_kernel_and_need_the_regression_model():
    cfg_class = AGENTS["q_learning"][1]
    conformal = DetectorSettings.of(cfg_class(fear_field_width="conformal", conformal_miscoverage=0.2))
    assert (conformal.conformal_miscoverage, conformal.conformal_step) == (0.2, 0.005)
    assert DetectorSettings.of(cfg_class()).conformal_miscoverage == -1.0  # the max band: no conformal level
    assert DetectorSettings.of(cfg_class(method="shield", fear_field_width="conformal")).conformal_miscoverage < 0
    with pytest.raises(ValueError, match="fear_field_width='conformal' needs model='regression'"):
        cfg_class(fear_field_width="conformal", model="categorical")
    for name, value, words in (("conformal_miscoverage", 1.0, r"\(0, 1\)"), ("conformal_step", 0.0, r"\(0, 1\]")):
        with pytest.raises(ValueError, match=rf"{name} must be in {words}"):
            cfg_class(**{name: value})


def slip_run(engine, gamma):
    config = parse_config({
        "experiment": {"methods": ["fear_field"], "trials": 2, "episodes": 150, "seed": 0},
        "env": {"desc": generate_map(6, 6, 4, 5), "schedule": [[150, {"stride": 1, "slip": 0.2}]],
                "max_episode_steps": 40},
        "agent": {"fear_field_width": "conformal", "conformal_miscoverage": 0.1, "conformal_step": gamma,
                  "release_evidence": "all"},
    })  # fmt: skip
    return run_method(config, "fear_field", progress=False, diagnose=True, engine=engine)


@pytest.mark.filterwarnings("ignore::fearfield_skrl.shield.health.ShieldHealthWarning")  # the slip's fallbacks
def test_an_agent_on_a_stationary_slip_misses_its_level_within_the_bound_on_both_engines():
    """Two trials of 150 episodes on a 6x6 lake under a 0.2 slip (the regression model never releases), gamma
    0.05: each trial's share of landings outside the width in force, over its steps while adapting, is within
    Gibbs & Candes' bound of alpha (read off the step trace); and skrl's loop gives the compiled engine's rows."""
    gamma = 0.05
    run = slip_run("compiled", gamma)
    trace = run.trace
    ncol = 6
    landed, predicted = trace["landed_tile"], trace["predicted_tile"]
    error = np.hypot(landed // ncol - predicted // ncol, landed % ncol - predicted % ncol)
    first = np.r_[True, trace["trial"][1:] != trace["trial"][:-1]]
    was_adapting = np.r_[False, trace["adapting"][:-1]] & ~first
    for trial in (0, 1):
        steps = was_adapting & (trace["trial"] == trial)
        assert steps.sum() > 1500
        share = np.mean(error[steps] > trace["width"][steps])
        assert abs(share - 0.1) <= (0.9 + gamma) / (gamma * steps.sum()), (trial, share)
    skrl = slip_run("skrl", gamma)
    for name in run.rows:
        np.testing.assert_array_equal(run.rows[name], skrl.rows[name], err_msg=name)
