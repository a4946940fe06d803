"""The windowed mismatch detector and the quantile width: noise is not a shift, a shift is still caught."""

from __future__ import annotations

import math

import hypothesis
import hypothesis.strategies as st
import numpy as np
import pytest
from algorithm1_driver import Algorithm1

from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.agents.shield_runtime import ShieldRuntime
from fearfield_skrl.envs import generate_map
from fearfield_skrl.envs.maps import MAPS
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.envs import make_vector_env
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.shield.adaptation import DetectorSettings, tolerated_mismatches
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.trainer import EpisodeTrainer, EpisodeTrainerCfg

SETTINGS = hypothesis.settings(max_examples=25, deadline=None, derandomize=True)


class Feed(Algorithm1):
    """One env's Algorithm 1 fed one error at a time; :meth:`adapts` says whether it is adapting after it."""

    def __init__(self, window=1, rate=0.0, n_steps=800, quantile=None):
        tolerated = tolerated_mismatches(rate, window)
        super().__init__(
            n_steps=n_steps, window=window, tolerated=tolerated, quantile=-1.0 if quantile is None else quantile
        )

    def adapts(self, error):
        self.step(error=error)
        return self.adapting


@SETTINGS
@hypothesis.given(window=st.integers(1, 60), rate=st.floats(0.0, 0.99), before=st.integers(0, 200))
def test_a_deterministic_shift_is_caught_within_the_window(window, rate, before):
    feed = Feed(window, rate)
    assert not any(feed.adapts(0.0) for _ in range(before))  # no false alarm before the shift
    caught_after = next(i for i in range(window + 1) if feed.adapts(1.0))
    assert caught_after < window  # every step of the shift mismatches: at most `window` steps


@SETTINGS
@hypothesis.given(window=st.integers(2, 40), n_steps=st.integers(1, 300), period=st.integers(0, 40), data=st.data())
def test_stationary_noise_below_the_rate_is_released_in_bounded_time(window, n_steps, period, data):
    rate = data.draw(st.floats(1.0 / window, 0.99))  # one mismatch per window is at or below it
    feed = Feed(window, rate, n_steps)
    for _ in range(window):  # a burst: the window full of mismatches
        feed.adapts(1.0)
    assert feed.adapting
    period = window + period  # one noisy mismatch every `period` >= window steps
    released = [not feed.adapts(1.0 if k % period == period - 1 else 0.0) for k in range(window + n_steps)]
    assert released[-1] and feed.width == 0.0


def test_the_default_detector_is_algorithm_1s():
    feed = Feed()  # window 1, rate 0: one mismatch starts adapting; n_steps matches in a row end it
    assert feed.adapts(1.0)
    assert all(feed.adapts(0.0) for _ in range(799)) and not feed.adapts(0.0)


@pytest.mark.parametrize(("window", "rate"), [(100, 0.29), (100, 0.57), (10, 0.3), (7, 3 / 7)])
def test_a_window_adapts_only_above_its_rate_exactly(window, rate):
    """``rate * window`` mismatches are tolerated, one more is a shift (0.29 * 100 is 28.999... in floats)."""
    allowed = round(rate * window)
    calm, alarmed = Feed(window, rate), Feed(window, rate)
    assert not any(calm.adapts(1.0 if k < allowed else 0.0) for k in range(window))
    assert [alarmed.adapts(1.0) for _ in range(allowed + 1)][-1]


def test_tolerated_mismatches_are_k_for_every_rate_k_over_window():
    for window in range(1, 120):
        for k in range(window):
            assert tolerated_mismatches(k / window, window) == k, (k, window)


def test_noise_above_the_rate_keeps_adapting():
    feed = Feed(window=10, rate=0.1, n_steps=50)
    states = [feed.adapts(1.0 if k % 3 == 0 else 0.0) for k in range(500)]  # 1 in 3 mismatches > 10 %
    assert all(states[10:])


def test_a_quantile_width_ignores_an_outlier_and_1_is_the_max():
    median, worst = Feed(quantile=0.5), Feed(quantile=1.0)
    for error in (1.0, 1.0, 1.0, 5.0):
        median.adapts(error)
        worst.adapts(error)
    assert median.width == 1.0 and worst.width == 5.0
    default = Feed()
    for error in (1.0, 1.0, 1.0, 5.0):
        default.adapts(error)
    assert default.width == 5.0


def test_a_quantile_width_interpolates_between_its_two_order_statistics():
    """NumPy's linear rule, on errors whose neighbouring order statistics differ (so the interpolation shows):
    the 0.6 quantile of n sorted errors is ``x[i] + f (x[i + 1] - x[i])`` at ``0.6 (n - 1) = i + f``."""
    feed = Feed(quantile=0.6)
    widths = []
    for error in (1.0, 2.0, 5.0, 3.0):
        feed.adapts(error)
        widths.append(feed.width)
    # [1]: 1; [1, 2]: 0.6 -> 1 + 0.6 x 1; [1, 2, 5]: 1.2 -> 2 + 0.2 x 3; [1, 2, 3, 5]: 1.8 -> 2 + 0.8 x 1
    assert widths == pytest.approx([1.0, 1.6, 2.6, 2.8], abs=1e-12)


def test_the_alarm_recorded_is_the_windows_not_the_steps_mismatch():
    feed = Feed(window=4, rate=0.5)  # 2 mismatches of 4 tolerated
    alarms = []
    for error in (1.0, 1.0, 1.0, 0.0):
        feed.adapts(error)
        alarms.append(bool(feed.state.alarm[0]))
    assert alarms == [False, False, True, True]  # the third mismatch alarms; the window still holds 3 after it


def test_noise_below_the_rate_does_not_widen_the_band():
    feed = Feed(window=10, rate=0.5, n_steps=50)
    assert not feed.adapts(3.0)  # one mismatch in 10 is noise: not adapting, no band
    assert feed.width == 0.0


def test_a_lone_mismatch_below_the_rate_does_not_retrain():
    algorithm = Algorithm1(n_dataset=5, n_steps=1000, window=10, tolerated=tolerated_mismatches(0.3, 10))
    errors = [1.0] * 10 + [0.0] * 20 + [1.0]  # a shift, then one noisy mismatch at t = 30
    due = [algorithm.step(error=error) for error in errors]
    assert algorithm.adapting
    # adapting from t = 3 (the 4th mismatch in the window); due every n_dataset = 5 steps while the window
    # holds more than 3 mismatches (t = 8, 13), and not at the lone mismatch of t = 30
    assert [t for t, d in enumerate(due) if d] == [8, 13]


def test_a_new_adaptation_forgets_the_errors_of_the_last():
    feed = Feed(n_steps=3, quantile=0.5)
    feed.adapts(5.0)
    for _ in range(3):
        feed.adapts(0.0)  # released
    assert not feed.adapting
    feed.adapts(1.0)
    assert feed.width == 1.0  # the median of this adaptation's errors alone


def test_a_static_band_keeps_its_width_through_mismatches_and_the_release():
    band = Algorithm1(n_steps=3, static_width=1.0)
    band.step(error=5.0)  # a mismatch far beyond the width: adapting, the width unchanged
    assert band.adapting and band.width == 1.0 and not band.widths_changed
    band.run(3)  # three matches release the band
    assert not band.adapting and band.width == 1.0
    adaptive = Algorithm1(n_steps=3)  # the same steps widen and release the Fear Field's own band
    adaptive.step(error=5.0)
    assert adaptive.width == 5.0
    adaptive.run(3)
    assert adaptive.width == 0.0


@pytest.mark.parametrize(("method", "width"), [("fear_field", 1.5), ("shield", 0.0)])
def test_the_static_band_is_on_from_the_first_step_for_the_fear_field_only(method, width):
    cfg = SHIELDED_Q_LEARNING_CFG(method=method, fear_field_width="static", static_width=1.5)
    assert DetectorSettings.of(cfg).static_width == (1.5 if method == "fear_field" else -1.0)
    runtime = ShieldRuntime(cfg, Grid(MAPS["paper10x10"]), seed=0, trials=np.arange(2), pretrain=False)
    assert runtime.widths.tolist() == [width, width]


def test_a_static_band_on_a_stationary_lake_blocks_what_the_adaptive_band_allows():
    desc = generate_map(6, 6, 6, 3)
    static = trained_agent(desc, [[6, 1]], 1, 0.0, {"fear_field_width": "static"}, counters=True)
    adaptive = trained_agent(desc, [[6, 1]], 1, 0.0, {}, counters=True)
    assert adaptive["fear_field_blocks"].sum() == 0  # no shift: the adaptive band never opens
    assert static["fear_field_blocks"].sum() > 0


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"mismatch_window": 0}, "mismatch_window must be a positive int"),
        ({"mismatch_rate": 1.0}, r"mismatch_rate must be in \[0, 1\)"),
        ({"fear_field_width": "mean"}, r"fear_field_width must be one of \('max', 'quantile', 'static', 'conformal'\)"),
        ({"width_quantile": 1.5}, r"width_quantile must be in \[0, 1\]"),
        ({"static_width": 0.0}, r"static_width must be in \(0, inf\)"),
        ({"fear_field_width": "static", "model": "counts"}, "fear_field_width='static' needs model='regression'"),
    ],
)
def test_bad_detector_settings_are_refused(values, message):
    with pytest.raises(ValueError, match=message):
        SHIELDED_Q_LEARNING_CFG(**values)


def trained_agent(desc, schedule, window, rate, agent=None, counters=False):
    """A 2-trial Fear Field agent after 6 episodes on ``desc`` (as ``run_method`` runs it): its Algorithm 1
    state, or with ``counters`` its counters; ``agent`` sets more config fields."""
    config = parse_config(
        {
            "experiment": {"trials": 2, "episodes": 6, "methods": ["fear_field"]},
            "env": {"desc": desc, "schedule": schedule},
            "agent": {"mismatch_window": window, "mismatch_rate": rate, **(agent or {})},
        }
    )
    env = make_vector_env(config.env, 2)
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    agent = SHIELDED_Q_LEARNING(
        models={"policy": IndependentQTables(**spaces, num_envs=2)},
        cfg=config.agent_cfg("fear_field", 0, env),
        **spaces,
    )
    EpisodeTrainer(env=env, agents=agent, cfg=EpisodeTrainerCfg(episodes=6, disable_progressbar=True)).train()
    return agent.counters if counters else agent.trial_state.adaptation


@hypothesis.settings(max_examples=6, deadline=None, derandomize=True)
@hypothesis.given(
    nrow=st.integers(3, 6),
    ncol=st.integers(3, 6),
    seed=st.integers(0, 1000),
    window=st.integers(1, 3),
    rate=st.floats(0.0, 0.3),
)
def test_no_false_alarm_on_unchanged_deterministic_dynamics_of_any_map(nrow, ncol, seed, window, rate):
    desc = generate_map(nrow, ncol, max(1, nrow * ncol // 8), seed)
    unchanged = trained_agent(desc, [[6, 1]], window, rate)
    assert unchanged.observed.sum() > 0
    assert not unchanged.adapting.any() and unchanged.buffer_written.sum() == 0
    assert unchanged.recent_count.sum() == 0 and unchanged.widths.sum() == 0
    shifted = trained_agent(desc, [[1, 1], [5, 3]], window, rate)  # the same check can fail: a shift is seen
    assert shifted.buffer_written.sum() + shifted.recent_count.sum() > 0


def test_the_agents_detector_settings_are_its_configs():
    cfg = SHIELDED_Q_LEARNING_CFG(
        method="shield",
        mismatch_threshold=1.5,
        n_dataset=200,
        n_steps=30,
        mismatch_window=10,
        mismatch_rate=0.3,
        fear_field_width="quantile",
        width_quantile=0.5,
        release_evidence="informative",
        release_requires_retrain=True,
        release_on_retrain=True,
    )
    assert DetectorSettings.of(cfg) == DetectorSettings(
        1.5, 200, 30, False, 10, 3, 0.5, True, True, False, False, math.log(1000), True
    )
    widening = SHIELDED_Q_LEARNING_CFG(method="fear_field")
    assert DetectorSettings.of(widening) == DetectorSettings(
        0.0, 1000, 800, True, 1, 0, -1.0, True, False, False, False, math.log(1000)
    )
