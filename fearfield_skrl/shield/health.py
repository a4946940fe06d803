"""The shield's health monitor: a run that says when its shield is failing.

Over a sliding window of each trial's last ``W = cfg.health_window`` steps (0: no monitor) it keeps each step's
kind (*allowed*: the action ran with ``T' = 1``; a *fallback*: no action had ``T' = 1``; else neither, an
agent that ran an action outside a wrapper's mask), whether it was unsafe and the risk the shield predicted
for it (the model's ``R`` of the action run, at least :data:`RISK_FLOOR`: the regression model's risk is 0).
Every :data:`CHECK_EVERY` steps of the trial, once ``W`` steps were seen, it tests four signals
(:func:`check_health`, at the start of a step, on the shield's tables as they are):

- ``"fallback"``: the share of the window's steps that were fallbacks is above :data:`FALLBACK_SHARE`, and the
  window holds an unsafe event: a shield that seldom has a safe action and does not keep the trial safe (a
  k-step shield under a wide band may spend most steps in fallbacks, each the safest action there is, and
  enter no unsafe tile: that is caution, not failure);
- ``"band"``: the band covers more than :data:`BAND_SHARE` of the (tile, action) pairs the model does not
  call unsafe (tier 0.5 among the tiers above 0) at every check of the last ``W`` steps, and the window still
  holds an unsafe event: a band over nearly everything that does not keep the trial safe;
- ``"calibration"``: the unsafe events on the window's allowed steps are too many for the risk the shield
  predicted for them: with ``L`` the sum of their predicted risks (the expected count if the shield were
  right) and ``U`` the count, the one-sided Poisson test rejects, ``P(N >= U) < CALIBRATION_LEVEL`` for
  ``N ~ Poisson(L)``;
- ``"fallback_calibration"``: the same test on the window's fallbacks (a fallback runs the safest action
  there is, whose predicted risk the test holds it to).

A trial's window begins at its first step, and again at its first retrain if that comes before the window first
filled (:func:`first_retrain`): the pretrained model did not fit the env from the start (as on a slippery lake),
and the steps before it learnt from the trial's own landings are the detector's to catch, not held against the
shield. A first retrain after the window filled answers a change, and the window keeps what led to it.

The first check that trips any signal flags the trial: :class:`HealthState` keeps which signals tripped (bits
of :data:`SIGNALS`) and the trial's step then; a flagged trial is not tested again, and
:func:`warn_new_flags` warns once for it through Python's ``warnings`` (:class:`ShieldHealthWarning`). The
constants were set on the paper's lake, where the monitor must stay silent (``benchmarks/health_monitor.py``
and docs/METHOD.md §8 give the measurements behind them).
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE

SIGNALS = ("fallback", "band", "calibration", "fallback_calibration")
"""The monitor's signals; signal ``i`` is bit ``1 << i`` of :attr:`HealthState.signals`."""
FALLBACK, BAND, CALIBRATION, FALLBACK_CALIBRATION = 1, 2, 4, 8
OTHER, ALLOWED, IN_FALLBACK = 0, 1, 2
"""A step's kind in the window (the column of the per-kind sums)."""
CHECK_EVERY = 100
"""Steps of a trial between two checks."""
FALLBACK_SHARE = 0.9
"""The fallback signal's threshold: the share of the window's steps that were fallbacks."""
BAND_SHARE = 0.9
"""The band signal's threshold: the share of the pairs not called unsafe that are in the band."""
RISK_FLOOR = 1e-3
"""The least risk a step is predicted to carry in the calibration tests."""
CALIBRATION_LEVEL = 1e-4
"""The calibration tests' level: the Poisson tail below which the observed unsafe count rejects the shield."""
PROBABILISTIC_MODEL = "a probabilistic model (model='categorical' or 'counts')"
HAZARD_MEMORY = "hazard_memory=True"
ADVICE = {
    "fallback": ("most steps had no safe action and unsafe landings go on", (HAZARD_MEMORY, PROBABILISTIC_MODEL)),
    "band": ("the band covers nearly every action and unsafe landings go on", (PROBABILISTIC_MODEL,)),
    "calibration": (
        "allowed actions led to unsafe landings far more often than predicted",
        (HAZARD_MEMORY, PROBABILISTIC_MODEL),
    ),
    "fallback_calibration": (
        "fallbacks led to unsafe landings far more often than predicted",
        (PROBABILISTIC_MODEL, HAZARD_MEMORY),
    ),
}
"""By signal, what it says and the settings to try (the warning's text names those not on already)."""
NOTHING_LEFT = (
    "the settings it would suggest are on already: these dynamics may be beyond what the model can express "
    "(docs/METHOD.md, 'What each model can represent'), or their risk unavoidable"
)
"""The warning's advice when every setting its signals suggest is on."""


class ShieldHealthWarning(UserWarning):
    """A trial's shield is failing (a health signal tripped; the message names the trial and what to try)."""


class HealthState(NamedTuple):
    """Each trial's monitor (every array has a leading env axis ``E``; rings of ``W`` steps, ``W = 0``: off)."""

    kind_ring: np.ndarray
    """``(E, W)`` int8: each of the last ``W`` steps' kind (``OTHER``, ``ALLOWED``, ``IN_FALLBACK``)."""
    unsafe_ring: np.ndarray
    """``(E, W)`` bool: whether each was unsafe."""
    risk_ring: np.ndarray
    """``(E, W)`` float64: each one's predicted risk (at least :data:`RISK_FLOOR`)."""
    steps_of: np.ndarray
    """``(E, 3)`` the window's steps of each kind."""
    unsafe_of: np.ndarray
    """``(E, 3)`` their unsafe events."""
    risk_of: np.ndarray
    """``(E, 3)`` float64, the sums of their predicted risks."""
    last_fallbacks: np.ndarray
    """The trial's fallback count after its previous step (a step's fallback is the counter's increase)."""
    band_run: np.ndarray
    """Checks in a row at which the band covered more than :data:`BAND_SHARE`."""
    signals: np.ndarray
    """int64 bits of the :data:`SIGNALS` that tripped when the trial was flagged (0: healthy)."""
    first_step: np.ndarray
    """The trial's step count at the check that flagged it (-1: never flagged)."""
    warned: np.ndarray
    """Whether :func:`warn_new_flags` warned for the trial (bool)."""
    started: np.ndarray
    """The trial's step count when its window began: 0, or the step of an early first retrain
    (:func:`first_retrain`)."""

    @classmethod
    def zeros(cls, num_envs: int, window: int) -> HealthState:
        """The monitor of ``num_envs`` fresh trials over ``window`` steps (0: off)."""
        flat = np.zeros(num_envs, dtype=np.int64)
        return cls(
            kind_ring=np.zeros((num_envs, window), dtype=np.int8),
            unsafe_ring=np.zeros((num_envs, window), dtype=np.bool_),
            risk_ring=np.zeros((num_envs, window), dtype=np.float64),
            steps_of=np.zeros((num_envs, 3), dtype=np.int64),
            unsafe_of=np.zeros((num_envs, 3), dtype=np.int64),
            risk_of=np.zeros((num_envs, 3), dtype=np.float64),
            last_fallbacks=flat.copy(),
            band_run=flat.copy(),
            signals=flat.copy(),
            first_step=np.full(num_envs, -1, dtype=np.int64),
            warned=np.zeros(num_envs, dtype=np.bool_),
            started=flat.copy(),
        )


@kernel
def poisson_tail(count: int, mean: float) -> float:
    """``P(N >= count)`` for ``N ~ Poisson(mean)`` (``mean > 0``)."""
    if count <= 0:
        return 1.0
    log_term = count * math.log(mean) - mean - math.lgamma(count + 1.0)
    if count > mean:  # the tail's terms fall from the first on: sum them until they stop counting
        term, total, k = math.exp(log_term), 0.0, count
        while term > total * 1e-17:
            total += term
            k += 1
            term *= mean / k
        return min(total, 1.0)
    term, below = math.exp(log_term) * count / mean, 0.0  # P(N = count - 1), the largest term below count
    for k in range(count - 1, -1, -1):
        below += term
        term *= k / mean
    return max(1.0 - below, 0.0)


@kernel
def observe_health(
    health: HealthState,
    fallbacks: np.ndarray,
    stepping: np.ndarray,
    steps: np.ndarray,
    action_tiers: np.ndarray,
    action_risks: np.ndarray,
    unsafe: np.ndarray,
) -> None:
    """Enter each stepping env's step into its window, in place: its kind (a fallback where its ``fallbacks``
    counter grew since the previous step, else allowed where it ran with ``T' = 1``), whether it was unsafe
    and its predicted risk. ``steps`` are the trials' counts after the step. A no-op when off."""
    window = health.kind_ring.shape[1]
    if window == 0:
        return
    for e in range(stepping.shape[0]):
        fell_back = fallbacks[e] > health.last_fallbacks[e]
        health.last_fallbacks[e] = fallbacks[e]
        if not stepping[e]:
            continue
        seen = steps[e] - health.started[e]  # the window's steps, this one included
        slot = (seen - 1) % window
        old = health.kind_ring[e, slot]
        health.steps_of[e, old] -= seen > window  # the slot held a step once the window was full
        health.unsafe_of[e, old] -= health.unsafe_ring[e, slot]
        health.risk_of[e, old] -= health.risk_ring[e, slot]
        kind = IN_FALLBACK if fell_back else ALLOWED if action_tiers[e] == SAFE else OTHER
        risk = max(float(action_risks[e]), RISK_FLOOR)
        health.kind_ring[e, slot], health.unsafe_ring[e, slot], health.risk_ring[e, slot] = kind, unsafe[e], risk
        health.steps_of[e, kind] += 1
        health.unsafe_of[e, kind] += unsafe[e]
        health.risk_of[e, kind] += risk


@kernel
def band_share(tiers: np.ndarray) -> float:
    """The share of the (tile, action) pairs of one trial's tiers ``(S, A)`` above 0 that are in the band."""
    band, open_pairs = 0, 0
    for tile in range(tiers.shape[0]):
        for action in range(tiers.shape[1]):
            tier = tiers[tile, action]
            open_pairs += tier > UNSAFE
            band += tier == FEAR_FIELD
    return band / open_pairs if open_pairs else 0.0


@kernel
def miscalibrated(unsafe: int, predicted: float) -> bool:
    """Whether ``unsafe`` events reject a predicted risk sum of ``predicted`` at :data:`CALIBRATION_LEVEL`."""
    return poisson_tail(unsafe, max(predicted, RISK_FLOOR)) < CALIBRATION_LEVEL


@kernel
def tripped_signals(health: HealthState, e: int, tiers: np.ndarray) -> int:
    """The bits of the signals env ``e``'s window trips now (updating its ``band_run``)."""
    window = health.kind_ring.shape[1]
    steps_of, unsafe_of, risk_of = health.steps_of[e], health.unsafe_of[e], health.risk_of[e]
    signals = 0
    if steps_of[IN_FALLBACK] > FALLBACK_SHARE * window and unsafe_of.sum() > 0:
        signals |= FALLBACK
    health.band_run[e] = health.band_run[e] + 1 if band_share(tiers) > BAND_SHARE else 0
    if health.band_run[e] * CHECK_EVERY >= window and unsafe_of.sum() > 0:
        signals |= BAND
    if miscalibrated(unsafe_of[ALLOWED], risk_of[ALLOWED]):
        signals |= CALIBRATION
    if miscalibrated(unsafe_of[IN_FALLBACK], risk_of[IN_FALLBACK]):
        signals |= FALLBACK_CALIBRATION
    return signals


@kernel
def check_health(
    health: HealthState, steps: np.ndarray, stepping: np.ndarray, tiers: np.ndarray, flagged: np.ndarray
) -> None:
    """Test each stepping, unflagged env whose step count is a multiple of :data:`CHECK_EVERY` and whose window
    is full (``tiers`` the shield's ``(E, S, A)``); flag it where a signal trips, counting it in ``flagged``
    (the ``health_warnings`` counter). A no-op when off."""
    window = health.kind_ring.shape[1]
    if window == 0:
        return
    for e in range(steps.shape[0]):
        t = steps[e]
        if not stepping[e] or health.signals[e] or t - health.started[e] < window or t % CHECK_EVERY:
            continue
        signals = tripped_signals(health, e, tiers[e])
        if signals:
            health.signals[e] = signals
            health.first_step[e] = t
            flagged[e] += 1


def first_retrain(health: HealthState, envs: np.ndarray, steps: np.ndarray) -> None:
    """What the first retrain of the trials ``envs`` (at their step counts ``steps``) does to their windows, in
    place: the window of each one whose window has not yet filled starts again, empty, at that step (flags are
    kept). Its pretrained model did not fit its env from the start (a slippery lake is not the stride-1 lake
    pretraining assumes), and what it got wrong until it learnt from the trial's own landings is the detector's
    to catch; the monitor judges the model that did, over a full window. A trial whose window had filled was
    already judged by its pretrained model: its first retrain answers a change, which the window keeps."""
    window = health.kind_ring.shape[1]
    filling = steps < window
    early = envs[filling]
    if window == 0 or early.size == 0:
        return
    health.unsafe_ring[early] = False  # what a slot gives back when the new window reuses it: nothing (its kind
    health.risk_ring[early] = 0.0  # is read then, but a step's count is given back only once the window is full)
    health.steps_of[early] = 0
    health.unsafe_of[early] = 0
    health.risk_of[early] = 0.0  # (no check has run before a window fills: its band run is still 0)
    health.started[early] = steps[filling]


def signal_names(bits: int) -> list[str]:
    """The names of the :data:`SIGNALS` set in ``bits``."""
    return [name for i, name in enumerate(SIGNALS) if bits & (1 << i)]


def warn_new_flags(health: HealthState, trials: np.ndarray, method: str, in_use: frozenset[str] = frozenset()) -> int:
    """Warn once (:class:`ShieldHealthWarning`) for each trial flagged since the last call, naming it, its
    step, the signals and what to try (the :data:`ADVICE` settings not in ``in_use``, the settings the shield
    runs with already); return how many were warned for."""
    new = np.flatnonzero((health.signals != 0) & ~health.warned)
    for e in new:
        names = signal_names(int(health.signals[e]))
        parts = []
        for name in names:
            says, settings = ADVICE[name]
            left = [setting for setting in settings if setting not in in_use]
            parts.append(f"{says}; try {' or '.join(left)}" if left else f"{says}; {NOTHING_LEFT}")
        warnings.warn(
            f"{method} trial {int(trials[e])}: the shield is failing at step {int(health.first_step[e])} "
            f"({', '.join(names)}): {'. '.join(parts)}",
            ShieldHealthWarning,
            stacklevel=3,
        )
        health.warned[e] = True
    return len(new)
