"""The likelihood detector: a CUSUM of log-likelihood ratios, alarming at log(1 / false_alarm_rate).

Noise the model has learnt raises no alarm (and the paper's distance detector, on the same steps, does);
a stride shift is caught at once; the threshold is where it says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fearfield_skrl.agents import SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs.moves import NUM_MOVES
from fearfield_skrl.shield.adaptation import (
    LIKELIHOOD_MIXTURE,
    AdaptationState,
    DetectorSettings,
    Observation,
    cusum_step,
    observe_kernel,
)
from fearfield_skrl.shield.move_classes import class_tiles, move_classes

SIDE = 20
CLASSES = move_classes(2)
K = len(CLASSES.turns)
LANDINGS = class_tiles(CLASSES.turns, CLASSES.strides, SIDE, SIDE)
SLIP = {1: 0.95, 2: 0.025, 4: 0.025}
"""A 0.05 slip, half to each side (the class index: forward 1, left 1, right 1)."""


def distribution(weights: dict[int, float], floor: float = 1e-4) -> np.ndarray:
    p = np.full(K, floor)
    for k, w in weights.items():
        p[k] = w
    return p / p.sum()


def settings(likelihood: bool, rate: float = 1e-3) -> DetectorSettings:
    return DetectorSettings(0.0, 1000, 800, True, 1, 0, -1.0, False, False, True, likelihood, math.log(1 / rate))


def run(model: np.ndarray, truth: np.ndarray, steps: int, likelihood: bool = True, seed: int = 0) -> list[int]:
    """``steps`` steps from tiles away from the border, the landings drawn from ``truth``, scored under
    ``model``; the steps at which the env was adapting."""
    rng = np.random.default_rng(seed)
    state = AdaptationState.zeros(1, 1000, 1, K)
    adapting = []
    for t in range(steps):
        tile = int(rng.integers(3, SIDE - 3)) * SIDE + int(rng.integers(3, SIDE - 3))
        action = int(rng.integers(0, NUM_MOVES))
        landed = LANDINGS[tile, action, rng.choice(K, p=truth)]
        hits = LANDINGS[tile, action] == landed
        predicted = LANDINGS[tile, action, model.argmax()]
        observation = Observation(
            np.array([t]), np.array([tile]), np.array([action]), np.array([predicted]), np.array([landed]),
            np.zeros(1, bool), np.ones(1, bool), model[None], hits[None],
        )  # fmt: skip
        observe_kernel(state, settings(likelihood), observation, SIDE, SIDE)
        if state.adapting[0]:
            adapting.append(t)
    return adapting


def test_a_learnt_stationary_slip_raises_no_alarm_in_10k_steps_and_the_distance_detector_does():
    learnt = distribution(SLIP)
    assert run(learnt, learnt, 10_000) == []
    assert len(run(learnt, learnt, 10_000, likelihood=False)) > 0  # the test can fail: mismatches on slips


def test_an_unlearnt_slip_is_an_alarm():
    """The pretrained model knows no slip: the first slips are a change of dynamics for it."""
    assert run(distribution({1: 1.0}, floor=1e-8), distribution(SLIP), 2000) != []


def test_a_stride_shift_is_detected_within_50_steps():
    for seed in range(5):
        adapting = run(distribution(SLIP), distribution({5: 0.95, 6: 0.025, 8: 0.025}), 200, seed=seed)
        assert adapting and adapting[0] < 50


def test_the_cusum_step_and_its_threshold_by_hand():
    # p = 0.2 with 2 of 9 classes landing there: q = 0.5 * 0.2 + 0.5 * 2 / 9
    q = (1 - LIKELIHOOD_MIXTURE) * 0.2 + LIKELIHOOD_MIXTURE * 2 / 9
    assert cusum_step(1.0, 0.2, 2, 9) == pytest.approx(1.0 + math.log(q / 0.2))
    assert cusum_step(0.0, 0.99, 1, 9) == 0.0  # a likely landing: never below 0
    assert cusum_step(0.0, 0.0, 1, 9) > 600  # an impossible landing: far above any threshold
    # one landing of probability p alarms at rate alpha exactly when log(q / p) > log(1 / alpha)
    p = 1e-4
    level = math.log((0.5 * p + 0.5 / 9) / p)
    state_below = settings(True, rate=math.exp(-level - 1e-6))
    state_above = settings(True, rate=math.exp(-level + 1e-6))
    for detector, alarms in ((state_below, False), (state_above, True)):
        state = AdaptationState.zeros(1, 10, 1, K)
        tile, landed = 10 * SIDE + 10, 10 * SIDE + 9
        hits = LANDINGS[tile, 0] == landed
        model = np.zeros(K)
        model[hits] = p / hits.sum()
        model[~hits] = (1 - p) / (~hits).sum()
        observation = Observation(
            np.array([0]), np.array([tile]), np.array([0]), np.array([tile]), np.array([landed]), np.zeros(1, bool),
            np.ones(1, bool), model[None], hits[None],
        )  # fmt: skip
        observe_kernel(state, detector, observation, SIDE, SIDE)
        assert bool(state.adapting[0]) is alarms
        assert state.cusum[0] == (0.0 if alarms else pytest.approx(level))  # it starts again after an alarm


def test_the_config_chooses_the_detector():
    assert DetectorSettings.of(SHIELDED_Q_LEARNING_CFG()).likelihood is False  # the paper's model: distances
    assert DetectorSettings.of(SHIELDED_Q_LEARNING_CFG(model="categorical")).likelihood is True
    mismatch = DetectorSettings.of(SHIELDED_Q_LEARNING_CFG(model="counts", detector="mismatch"))
    assert mismatch.likelihood is False and mismatch.probabilistic is True  # the band stays the TV one
    rate = SHIELDED_Q_LEARNING_CFG(model="counts", false_alarm_rate=0.01)
    assert DetectorSettings.of(rate).alarm_level == pytest.approx(math.log(100))
    with pytest.raises(ValueError, match="probabilistic model"):
        SHIELDED_Q_LEARNING_CFG(detector="likelihood")
    cfg = SHIELDED_Q_LEARNING_CFG(model="categorical", detector="likelihood")
    with pytest.raises(ValueError, match="probabilistic model"):
        cfg.model = "regression"
