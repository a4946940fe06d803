"""Algorithm 1 (the Fear Field algorithm) as a batched state machine, and where each of its lines lives.

Every line of the paper's Algorithm 1, with the ``module:function`` that does it (modules under
``fearfield_skrl.shield``):

====  =========================================  ==============================================================
line  the paper                                  here
====  =========================================  ==============================================================
1     given the model, T(s), n_Dataset, n_Steps  ``shield_model:ShieldModel.pretrain``, ``adaptation:DetectorSettings``
2     if s_t != s_t^pred                         ``adaptation:prediction_errors``, the mismatch test in
                                                 ``adaptation:observe_kernel`` (``tolerated_mismatches`` in a window);
                                                 a probabilistic model's: ``adaptation:cusum_step``
3     calculate delta_t(s_t)                     ``adaptation:observe_kernel`` (a quantile: ``_record_quantile``;
                                                 adaptive conformal: ``conformal_width``; a probabilistic
                                                 model's total variation: ``_add_to_band``)
4     generate T'(s) s.t. delta_t(s_t)           ``constraints:fear_field_tiers`` (``ShieldModel.refresh_constraints``);
                                                 a probabilistic model's: ``risk:risk_tables``
5     if t = t_LastTrain + n_Dataset             ``adaptation:observe_kernel`` (``retrain_due``)
6     update the environment dynamic model       ``shield_model:ShieldModel.retrain`` (or
                                                 ``probabilistic_model:ProbabilisticShieldModel.retrain``), on
                                                 ``adaptation:buffer_in_time_order``
7     t_LastTrain = t                            ``adaptation:observe_kernel``
9     the last n_Steps predictions matched       ``adaptation:observe_kernel`` (``match_run``; which steps count:
                                                 ``adaptation:informative_steps``)
10    load T(s)                                  ``adaptation:observe_kernel`` (width 0, stop adapting)
12    check the safety of all actions            ``selection:tiers_at`` (a probabilistic model's tiers: its risks,
                                                 ``risk:risk_tables``)
13    take the highest-Q safe action             ``selection:shield_proposal``
14    apply the action to the environment        the trainer's env step
15    save the steps' data in the buffer         ``adaptation:observe_kernel``, without wall hits
                                                 (``adaptation:inferred_wall_hits`` where the env gives none)
====  =========================================  ==============================================================

The agent calls them in one compiled call per hook (:mod:`fearfield_skrl.agents.step_kernels`): lines
12-13 in ``act_kernel``, lines 2-10 and 15 in ``record_kernel`` (through :func:`observe_kernel`), and the
agent's ``_retrain`` then runs line 6 where it fell due.

:func:`observe_kernel` applies lines 2-10 and 15 to one env step of every env, in this order, one env
after the other:

1. ``mismatch``: the distance between the landed and the predicted tile is above lambda (line 2; with the
   likelihood detector, the CUSUM of the landings' log-likelihood ratios is above its level); the
   step raises an *alarm* when more than ``tolerated`` of the env's last ``window`` steps mismatch (the
   defaults, window 1 and nothing tolerated, make the alarm the mismatch itself, as in Algorithm 1), or
   at once on a landing the model cannot represent (:func:`uncovered_landing`), kept in
   ``AdaptationState.alarm`` for the step trace (the one record of the decision: nobody re-derives it);
2. start adapting on an alarm while not adapting: empty buffer, ``t_last_train = t``;
3. widen on every mismatch while adapting (Fear Field only): ``width = max(width, error)``, or a
   quantile of the errors seen (lines 3-4); with the conformal band every counted step while adapting sets
   the width (:func:`conformal_width`, :func:`conformal_level_step`); a probabilistic model's band takes every
   step while adapting into its width, the total variation between its predicted and the observed move
   classes;
4. record the transition into the buffer while adapting, unless it hit a wall (line 15; a probabilistic
   model keeps wall hits, whose landing its likelihood covers);
5. a retrain is due on an alarm while already adapting and ``t >= t_last_train + n_dataset``
   (line 5); ``t_last_train = t`` (line 7), the caller retrains (line 6);
6. release after ``n_steps`` counted steps in a row without an alarm (and, with ``requires_retrain``, a
   retrain since adapting started), or at a retrain with ``release_on_retrain`` (a variant, not Algorithm
   1): stop adapting, ``width = 0``, i.e. load T again (lines 9-10). A static band (a baseline,
   ``static_width >= 0``) is never widened and keeps its width through a release.

A step *counts* (enters the window and the run) unless ``informative_only`` and it matched on a move that
could not have mismatched (:func:`informative_steps`); the paper's rule counts every step.

Each step carries its line number as a comment in the kernel. The state is a :class:`AdaptationState`
of NumPy arrays with a leading env axis, updated in place.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.envs.moves import clipped_move
from fearfield_skrl.shield.geometry import WIDTH_DTYPE, squared_distance, tile_distance
from fearfield_skrl.shield.move_classes import landing_probability
from fearfield_skrl.shield.prediction import encodable_landing


class AdaptationState(NamedTuple):
    """Each env's state of Algorithm 1 (every array has a leading env axis ``E``)."""

    adapting: np.ndarray
    """Whether the env's model is being adapted (bool)."""
    t_last_train: np.ndarray
    """t_LastTrain: the step adapting started at, or the last retrain's."""
    widths: np.ndarray
    """The Fear Field's width (0 when not adapting, or for the plain Shield)."""
    match_run: np.ndarray
    """Steps in a row without an alarm (matches in a row, with the default window of 1)."""
    buffer_actions: np.ndarray
    """``(E, buffer_size)`` ring of the actions recorded while adapting."""
    buffer_moves: np.ndarray
    """``(E, buffer_size)`` ring of their observed moves (landed tile minus tile, a flat-index move)."""
    buffer_written: np.ndarray
    """Transitions recorded since the buffer was emptied (the ring keeps the last ``buffer_size``)."""
    recent_mismatches: np.ndarray
    """``(E, window)`` ring of the last ``window`` steps' mismatches."""
    recent_count: np.ndarray
    """Mismatches in the ring."""
    observed: np.ndarray
    """Steps observed so far (where the ring's next slot is)."""
    adapting_errors: np.ndarray
    """``(E, buffer_size)`` ring of the mismatching errors seen while adapting (for a quantile width)."""
    errors_written: np.ndarray
    retrained: np.ndarray
    """Whether the model was retrained since adapting last started (bool)."""
    buffer_tiles: np.ndarray
    """``(E, buffer_size)`` ring of the tiles the recorded actions were taken from."""
    cusum: np.ndarray
    """The likelihood detector's CUSUM of log-likelihood ratios (0 for the distance detector)."""
    predicted_mass: np.ndarray
    """``(E, K)`` the probabilistic band's sum of the model's class probabilities over the steps observed
    while adapting since the model last changed (``K = 0`` for the regression model)."""
    observed_mass: np.ndarray
    """``(E, K)`` the same steps' observed classes (each landing's consistent classes, weighted as the model
    weighs them)."""
    mass_steps: np.ndarray
    """Steps summed in the two masses."""
    alarm: np.ndarray
    """Whether the env's last step raised an alarm (bool): line 2's decision as :func:`observe_kernel` made it,
    False for a step it did not observe. The step trace records it; an alarm while not adapting is the step
    adapting started."""
    conformal_levels: np.ndarray
    """The conformal band's running level ``alpha_t`` (float64; set to ``conformal_miscoverage`` when adapting
    starts, read only with ``fear_field_width="conformal"``)."""

    @classmethod
    def zeros(cls, num_envs: int, buffer_size: int, window: int, classes: int = 0) -> AdaptationState:
        """The state of ``num_envs`` envs before their first step (``classes``: a probabilistic model's move
        classes)."""
        flat = np.zeros(num_envs, dtype=np.int64)
        return cls(
            adapting=np.zeros(num_envs, dtype=np.bool_),
            t_last_train=flat.copy(),
            widths=np.zeros(num_envs, dtype=WIDTH_DTYPE),
            match_run=flat.copy(),
            buffer_actions=np.zeros((num_envs, buffer_size), dtype=np.int64),
            buffer_moves=np.zeros((num_envs, buffer_size), dtype=np.int64),
            buffer_written=flat.copy(),
            recent_mismatches=np.zeros((num_envs, window), dtype=np.bool_),
            recent_count=flat.copy(),
            observed=flat.copy(),
            adapting_errors=np.zeros((num_envs, buffer_size), dtype=WIDTH_DTYPE),
            errors_written=flat.copy(),
            retrained=np.zeros(num_envs, dtype=np.bool_),
            buffer_tiles=np.zeros((num_envs, buffer_size), dtype=np.int64),
            cusum=np.zeros(num_envs, dtype=np.float64),
            predicted_mass=np.zeros((num_envs, classes), dtype=np.float64),
            observed_mass=np.zeros((num_envs, classes), dtype=np.float64),
            mass_steps=flat.copy(),
            alarm=np.zeros(num_envs, dtype=np.bool_),
            conformal_levels=np.zeros(num_envs, dtype=np.float64),
        )


def band_frequencies(state: AdaptationState) -> np.ndarray:
    """Each env's observed class frequencies while adapting ``(E, K)`` (rows of 0 before any step)."""
    return state.observed_mass / np.maximum(state.mass_steps, 1)[:, None]


class DetectorSettings(NamedTuple):
    """Algorithm 1's settings as :func:`observe_kernel` takes them."""

    threshold: float
    """lambda: a prediction mismatches when the landed and predicted tiles are farther apart."""
    n_dataset: int
    n_steps: int
    fear_field: bool
    """Whether mismatches widen the band (the Fear Field), or only adapt the model (the Shield)."""
    window: int
    tolerated: int
    """The most mismatches among ``window`` steps that raise no alarm (:func:`tolerated_mismatches`)."""
    width_quantile: float
    """-1: the width is the worst error (Algorithm 1); else this quantile of the mismatching errors."""
    informative_only: bool
    """``release_evidence="informative"``: a matching step counts (towards an alarm's window and the release)
    only if its outcome could have shown a mismatch (:func:`informative_steps`); a mismatch always counts."""
    requires_retrain: bool
    """``release_requires_retrain``: the band is held (no release) until the model was retrained since adapting
    started."""
    probabilistic: bool
    """A probabilistic model (``cfg.model``): wall hits are recorded (its training reads a landing's consistent
    classes, which covers them), and the band's width is the total-variation distance between its predicted and
    the observed move classes (:mod:`~fearfield_skrl.shield.risk`), updated on every step while adapting."""
    likelihood: bool
    """The likelihood detector (a probabilistic model's default): a step *mismatches* when the CUSUM of the
    landings' log-likelihood ratios exceeds ``alarm_level`` (:func:`cusum_step`); every step counts."""
    alarm_level: float
    """The CUSUM's threshold, ``log(1 / false_alarm_rate)``."""
    release_on_retrain: bool = False
    """``release_on_retrain``: a retrain also ends adapting (the band released, width 0) at once, instead of
    after ``n_steps`` matches: a band that trusts the first retrained model (not Algorithm 1)."""
    static_width: float = -1.0
    """-1: the width follows the errors (lines 3-4, 10); else ``fear_field_width="static"``'s fixed width (a
    baseline): mismatches never change it and a release keeps it (:func:`static_width_of`; every trial's
    width starts there)."""
    conformal_miscoverage: float = -1.0
    """-1: no conformal band; else ``fear_field_width="conformal"``'s alpha, the long-run share of landings
    outside the band it steers to (:func:`conformal_level_step`)."""
    conformal_step: float = 0.0
    """gamma of the conformal band: how far one landing moves the running level."""

    @classmethod
    def of(cls, cfg: object) -> DetectorSettings:
        """The settings of a shielded agent's config (``ShieldCfg``)."""
        quantile = float(cfg.width_quantile) if cfg.fear_field_width == "quantile" else -1.0  # type: ignore[attr-defined]
        probabilistic = cfg.model != "regression"  # type: ignore[attr-defined]
        likelihood = probabilistic and cfg.detector != "mismatch"  # type: ignore[attr-defined]
        conformal = cfg.method == "fear_field" and cfg.fear_field_width == "conformal"  # type: ignore[attr-defined]
        return cls(
            threshold=float(cfg.mismatch_threshold),  # type: ignore[attr-defined]
            n_dataset=int(cfg.n_dataset),  # type: ignore[attr-defined]
            n_steps=int(cfg.n_steps),  # type: ignore[attr-defined]
            fear_field=cfg.method == "fear_field",  # type: ignore[attr-defined]
            window=int(cfg.mismatch_window),  # type: ignore[attr-defined]
            tolerated=tolerated_mismatches(cfg.mismatch_rate, cfg.mismatch_window),  # type: ignore[attr-defined]
            width_quantile=quantile,
            informative_only=cfg.release_evidence == "informative" and not likelihood,  # type: ignore[attr-defined]
            requires_retrain=bool(cfg.release_requires_retrain),  # type: ignore[attr-defined]
            probabilistic=probabilistic,
            likelihood=likelihood,
            alarm_level=math.log(1.0 / float(cfg.false_alarm_rate)),  # type: ignore[attr-defined]
            release_on_retrain=bool(cfg.release_on_retrain),  # type: ignore[attr-defined]
            static_width=static_width_of(cfg),
            conformal_miscoverage=float(cfg.conformal_miscoverage) if conformal else -1.0,  # type: ignore[attr-defined]
            conformal_step=float(cfg.conformal_step) if conformal else 0.0,  # type: ignore[attr-defined]
        )


def static_width_of(cfg: object) -> float:
    """The static band's width: ``cfg.static_width`` for the Fear Field with ``fear_field_width="static"``
    (the band on from the first step, whatever happens), else -1 (the width follows the errors from 0)."""
    static = cfg.method == "fear_field" and cfg.fear_field_width == "static"  # type: ignore[attr-defined]
    return float(cfg.static_width) if static else -1.0  # type: ignore[attr-defined]


class Observation(NamedTuple):
    """One env step of every env, as Algorithm 1 sees it (arrays ``(E,)``)."""

    t: np.ndarray
    """Each trial's step count before the step."""
    tiles: np.ndarray
    """The tile each env acted from."""
    actions: np.ndarray
    """The action run."""
    predicted_tiles: np.ndarray
    """The tile the model predicted for it (before this step's adaptation)."""
    landed_tiles: np.ndarray
    """The tile the move landed on (-1 where it cannot be known)."""
    wall_hit: np.ndarray
    """Whether the move hit a wall, as the env says (size 0: :func:`inferred_wall_hits`)."""
    observing: np.ndarray
    """The envs that take part in this step (the others change in nothing)."""
    class_probabilities: np.ndarray = np.zeros((0, 0))
    """``(E, K)`` a probabilistic model's class probabilities at the step's (tile, action) (size 0 for the
    regression model)."""
    class_hits: np.ndarray = np.zeros((0, 0), dtype=np.bool_)
    """``(E, K)`` which classes land where the move landed (:func:`~.move_classes.consistent_classes`)."""


def tolerated_mismatches(rate: float, window: int) -> int:
    """The most mismatches among ``window`` steps that raise no alarm: ``floor(rate * window)`` as written.

    The float product's rounding is forgiven (``0.29 * 100`` is 28.999... in floats, and 29 here): a step
    raises an alarm when its window holds more than ``rate`` of mismatches, and ``rate = k / window``
    tolerates exactly ``k``.
    """
    return math.floor(rate * window + _PRODUCT_ROUNDING)


_PRODUCT_ROUNDING = 1e-9
"""Far above a float product's rounding error and far below one mismatch in any window a trial can fill."""


@kernel
def prediction_errors(landed_tiles: np.ndarray, predicted_tiles: np.ndarray, ncol: int) -> np.ndarray:
    """Line 2's comparison: the Euclidean distance between each landed and predicted tile (float64 ``(E,)``;
    where the landing is unknown, the value is never read)."""
    return tile_distance(landed_tiles, predicted_tiles, ncol)


@kernel
def inferred_wall_hits(tiles: np.ndarray, actions: np.ndarray, nrow: int, ncol: int, walls: np.ndarray) -> np.ndarray:
    """Whether each move hit a wall, for an env that does not say: from its landing ``tiles`` one more step of
    its action would not move (the border or an inner wall of ``walls`` lies ahead,
    :func:`~fearfield_skrl.envs.moves.clipped_move`).

    A move that hits a wall always ends on such a tile (it stops on the tile before the wall); a move
    that ends there without touching the wall is read as a hit too, which only keeps it out of the buffer.
    """
    ahead = np.empty(tiles.shape[0], dtype=np.bool_)
    for e in range(tiles.shape[0]):
        ahead[e] = clipped_move(tiles[e], actions[e], 1, nrow, ncol, walls) == tiles[e]
    return ahead


class ObserveOutcome(NamedTuple):
    """What one step of Algorithm 1 decided for every env (flags ``(E,)``)."""

    retrain_due: np.ndarray
    """The envs whose model must retrain now (line 6, the caller's)."""
    released: np.ndarray
    """The envs whose band was released (line 10): they stopped adapting."""
    released_without_retrain: np.ndarray
    """The released envs whose model was not retrained since adapting started (a release on a model that was
    never corrected: right again only if the dynamics came back)."""
    widths_changed: bool
    """Whether any width changed (T' must then be generated again, line 4)."""


LIKELIHOOD_MIXTURE = 0.5
"""The likelihood detector's alternative: the model's prediction mixed half and half with every class
equally likely (a model that is off by that much, in any direction)."""
_SMALLEST_PROBABILITY = 1e-300
"""Where a model gives an observed landing no probability at all (the ratio is then just very large)."""


@kernel
def cusum_step(cusum: float, landing_probability: float, hits: int, classes: int) -> float:
    """The CUSUM after one landing: ``max(0, cusum + log(q / p))``, ``p`` the model's probability of the
    landing and ``q`` the alternative's (:data:`LIKELIHOOD_MIXTURE`). Under the model ``E_p[q / p] = 1``, so
    the CUSUM's false alarms come at most once in ``1 / false_alarm_rate`` steps on average (Lorden 1971)
    when it alarms above ``log(1 / false_alarm_rate)``.

    A landing no class explains (``hits == 0``: a move longer than ``model_max_stride``, say) is one the
    model's classes cannot produce at all: the CUSUM is then infinite, an alarm at any level."""
    if hits == 0:
        return math.inf
    p = max(landing_probability, _SMALLEST_PROBABILITY)
    alternative = (1.0 - LIKELIHOOD_MIXTURE) * p + LIKELIHOOD_MIXTURE * hits / classes
    return max(0.0, cusum + math.log(alternative / p))


@kernel
def uncovered_landing(probabilistic: bool, landing: float, tile: int, landed: int, ncol: int) -> bool:
    """Whether a landing is one the model cannot represent, an alarm at once whatever the window: for a
    probabilistic model, a landing of probability 0 (no class explains it, or only classes the model does
    not use, as a displacement beyond its radius); for the regression model, one its move encoding cannot
    hold (:func:`~fearfield_skrl.shield.prediction.encodable_landing`)."""
    if probabilistic:
        return landing <= 0.0
    return not encodable_landing(tile, landed, ncol)


@kernel
def informative_steps(
    tiles: np.ndarray,
    actions: np.ndarray,
    predicted_tiles: np.ndarray,
    threshold: float,
    nrow: int,
    ncol: int,
    walls: np.ndarray,
) -> np.ndarray:
    """Whether each step's outcome could have shown a mismatch: some dynamics the shield considers possible
    (the action's move at any stride from 1 up, stopped before the border or a wall of ``walls``) lands
    farther than ``threshold`` from the predicted tile.

    The landings of every stride lie on the segment from the one-tile move to the wall or border ahead, and
    the distance to the prediction is largest at an end of it, so the two ends decide. A move from a tile on,
    or next to, the wall it moves towards lands before that wall at every stride: a match there says nothing
    of the stride (a wall hit is the common case).
    """
    informative = np.empty(tiles.shape[0], dtype=np.bool_)
    farthest_stride = max(nrow, ncol)  # reaches the border from any tile
    for e in range(tiles.shape[0]):
        near = clipped_move(tiles[e], actions[e], 1, nrow, ncol, walls)
        far = clipped_move(tiles[e], actions[e], farthest_stride, nrow, ncol, walls)
        predicted = predicted_tiles[e]
        farthest = max(squared_distance(near, predicted, ncol), squared_distance(far, predicted, ncol))
        informative[e] = np.sqrt(np.float64(farthest)) > threshold  # the distance as line 2 computes it
    return informative


@kernel
def observe_kernel(
    state: AdaptationState, settings: DetectorSettings, step: Observation, nrow: int, ncol: int, walls: np.ndarray
) -> ObserveOutcome:
    """Lines 2-10 and 15 for one step of every env, in place on ``state``; what it decided
    (:class:`ObserveOutcome`). ``walls`` is the map's wall mask (:data:`~fearfield_skrl.envs.moves.NO_WALLS`
    without inner walls), which the inferred wall hits and the informative steps read.

    Envs outside ``step.observing`` change in nothing but their ``alarm`` (False); the others must have a
    known landing, and ``state.alarm`` records whether each raised an alarm. A step
    *counts* unless ``informative_only`` and it matched on a move that could not have mismatched
    (:func:`informative_steps`). A counted step enters the env's window; it raises an *alarm* when the
    mismatches among the last ``window`` counted steps number more than ``tolerated`` (with the default
    window 1 and nothing tolerated: this step mismatches, Algorithm 1's own test); alarms start adapting,
    make retrains due and break the run towards release, and a counted step without one extends the run. The
    width grows on each mismatch while adapting: to the worst error, or (``width_quantile >= 0``) to that
    quantile of the mismatching errors seen. With the conformal band (``conformal_miscoverage >= 0``) every
    counted step while adapting sets the width instead: the step adapting starts at sets the level to alpha,
    each later counted step first moves the level by whether its error exceeded the width in force
    (:func:`conformal_level_step`), then its error joins the ring and the width is their quantile at the new
    level (:func:`conformal_width`). With ``requires_retrain`` the release also waits for a retrain since
    adapting started; with ``release_on_retrain`` a retrain releases at once.
    """
    (adapting, t_last_train, widths, match_run, buffer_actions, buffer_moves, buffer_written,
     recent_mismatches, recent_count, observed, adapting_errors, errors_written, retrained, buffer_tiles, cusum,
     predicted_mass, observed_mass, mass_steps, alarms, conformal_levels) = state  # fmt: skip
    (threshold, n_dataset, n_steps, fear_field, window, tolerated, width_quantile, informative_only,
     requires_retrain, probabilistic, likelihood, alarm_level, release_on_retrain, static_width,
     conformal_miscoverage, conformal_step) = settings  # fmt: skip
    (t, tiles, actions, predicted_tiles, landed_tiles, wall_hit, observing, class_probabilities,
     class_hits) = step  # fmt: skip
    num_envs = t.shape[0]
    retrain_due = np.zeros(num_envs, dtype=np.bool_)
    released = np.zeros(num_envs, dtype=np.bool_)
    released_without_retrain = np.zeros(num_envs, dtype=np.bool_)
    alarms[:] = False
    if not observing.any():
        return ObserveOutcome(retrain_due, released, released_without_retrain, False)
    landed_or_tile = np.where(observing, landed_tiles, tiles)
    error = prediction_errors(landed_or_tile, predicted_tiles, ncol)
    hit_wall = wall_hit if wall_hit.shape[0] else inferred_wall_hits(landed_or_tile, actions, nrow, ncol, walls)
    informative = (
        informative_steps(tiles, actions, predicted_tiles, threshold, nrow, ncol, walls)
        if informative_only
        else np.zeros(0, dtype=np.bool_)
    )
    buffer_size = buffer_actions.shape[1]
    widths_changed = False
    diameter = np.sqrt(np.float64((nrow - 1) * (nrow - 1) + (ncol - 1) * (ncol - 1)))  # the largest error
    for e in range(num_envs):
        if not observing[e]:
            continue
        landing = landing_probability(class_probabilities[e], class_hits[e]) if probabilistic else 0.0
        uncovered = uncovered_landing(probabilistic, landing, tiles[e], landed_or_tile[e], ncol)
        if likelihood:  # line 2 for a probabilistic model: the observed moves are unlikely under it
            hits = class_hits[e].sum()
            cusum[e] = cusum_step(cusum[e], landing, hits, class_hits.shape[1])
            mismatch = cusum[e] > alarm_level or uncovered
            if mismatch:
                cusum[e] = 0.0  # the CUSUM starts again after each alarm
        else:
            mismatch = error[e] > threshold or uncovered  # line 2: s_t != s_t^pred
        counted = mismatch or not informative_only or informative[e]  # a mismatch always counts
        alarm = False
        if counted:
            slot = observed[e] % window  # the window of the last `window` counted steps
            if observed[e] >= window:
                recent_count[e] -= recent_mismatches[e, slot]
            recent_mismatches[e, slot] = mismatch
            recent_count[e] += mismatch
            observed[e] += 1
            alarm = recent_count[e] > tolerated or uncovered  # a landing the model cannot represent: at once
        alarms[e] = alarm
        was_adapting = adapting[e]
        if alarm and not was_adapting:  # line 2: start adapting, empty the buffer, t_LastTrain = t
            adapting[e] = True
            buffer_written[e] = 0
            errors_written[e] = 0
            t_last_train[e] = t[e]
            retrained[e] = False
        if probabilistic and fear_field and adapting[e]:  # lines 3-4: the band's width is the TV distance
            widths[e] = _add_to_band(predicted_mass, observed_mass, mass_steps, e, class_probabilities[e],
                                     class_hits[e], landing)  # fmt: skip
            widths_changed = True  # and the classes seen, which the band widens onto
        elif fear_field and conformal_miscoverage >= 0:  # lines 3-4: the conformal band, on counted steps
            if adapting[e] and counted:
                if was_adapting:  # the width in force was this band's: did the landing fall outside it?
                    conformal_levels[e] = conformal_level_step(
                        conformal_levels[e], conformal_miscoverage, conformal_step, error[e] > widths[e]
                    )
                else:
                    conformal_levels[e] = conformal_miscoverage
                held = _record_error(adapting_errors, errors_written, e, error[e])
                width = conformal_width(held, conformal_levels[e], diameter)
                widths_changed = widths_changed or width != widths[e]
                widths[e] = width
        elif fear_field and mismatch and adapting[e] and static_width < 0:  # lines 3-4: widen by the errors seen
            width = (
                error[e]
                if width_quantile < 0
                else _record_quantile(adapting_errors, errors_written, e, error[e], width_quantile)
            )
            if width > widths[e] or (width_quantile >= 0 and width != widths[e]):
                widths[e] = width
                widths_changed = True
        if adapting[e] and (probabilistic or not hit_wall[e]):  # line 15: (tile, action, move) into the ring buffer
            slot = buffer_written[e] % buffer_size
            buffer_tiles[e, slot] = tiles[e]
            buffer_actions[e, slot] = actions[e]
            buffer_moves[e, slot] = landed_tiles[e] - tiles[e]
            buffer_written[e] += 1
        if alarm and was_adapting and t[e] >= t_last_train[e] + n_dataset:  # line 5
            retrain_due[e] = True  # line 6 is the caller's
            retrained[e] = True
            t_last_train[e] = t[e]  # line 7
            mass_steps[e] = 0  # the band compares the model as it will be from now on
        if counted:
            match_run[e] = 0 if alarm else match_run[e] + 1
        # line 9: n_Steps steps matched (and, if required, a retrain since adapting started), or a retrain with
        # release_on_retrain; line 10: load T
        matched = match_run[e] >= n_steps and (retrained[e] or not requires_retrain)
        if adapting[e] and (matched or (release_on_retrain and retrain_due[e])):
            adapting[e] = False
            released[e] = True
            released_without_retrain[e] = not retrained[e]
            released_width = max(static_width, 0.0)  # line 10: T again (a static band stays on)
            widths_changed = widths_changed or widths[e] != released_width
            widths[e] = released_width
            mass_steps[e] = 0
    return ObserveOutcome(retrain_due, released, released_without_retrain, widths_changed)


@kernel
def _add_to_band(
    predicted_mass: np.ndarray,
    observed_mass: np.ndarray,
    mass_steps: np.ndarray,
    e: int,
    probabilities: np.ndarray,
    hits: np.ndarray,
    landing: float,
) -> float:
    """Add one step to env ``e``'s masses (restarted where ``mass_steps`` is 0); the total-variation distance
    between the predicted and the observed class frequencies since then. The observed landing (of
    probability ``landing`` under the model) counts on its consistent classes in the model's proportions
    (evenly where the model gives them nothing); a landing no class explains counts evenly on every class
    (any of them may be the nearest to what happened), which puts every class in the band."""
    if mass_steps[e] == 0:
        predicted_mass[e] = 0.0
        observed_mass[e] = 0.0
    hit_count = hits.sum()
    classes = hits.shape[0]
    distance = 0.0
    for k in range(classes):
        predicted_mass[e, k] += probabilities[k]
        if hit_count == 0:
            observed_mass[e, k] += 1.0 / classes
        elif hits[k]:
            observed_mass[e, k] += probabilities[k] / landing if landing > 0.0 else 1.0 / hit_count
        distance += abs(predicted_mass[e, k] - observed_mass[e, k])
    mass_steps[e] += 1
    return 0.5 * distance / mass_steps[e]


@kernel
def _record_error(errors: np.ndarray, written: np.ndarray, e: int, error: float) -> np.ndarray:
    """Add ``error`` to env ``e``'s ring of errors; the errors it holds (a view, in no order)."""
    capacity = errors.shape[1]
    errors[e, written[e] % capacity] = error
    written[e] += 1
    return errors[e, : min(written[e], capacity)]


@kernel
def _record_quantile(errors: np.ndarray, written: np.ndarray, e: int, error: float, quantile: float) -> float:
    """Add ``error`` to env ``e``'s ring of errors; their ``quantile`` (NumPy's linear interpolation)."""
    held = np.sort(_record_error(errors, written, e, error))
    position = quantile * (held.shape[0] - 1)
    low = int(np.floor(position))
    high = min(low + 1, held.shape[0] - 1)
    return held[low] + (position - low) * (held[high] - held[low])


@kernel
def conformal_level_step(level: float, miscoverage: float, step: float, missed: bool) -> float:
    """Adaptive conformal inference's update (Gibbs & Candes 2021): ``alpha_{t+1} = alpha_t + gamma (alpha -
    err_t)``, ``err_t`` 1 where the landing ``missed`` the band in force (its error exceeded the width), capped
    at 1.

    The cap keeps the level where :func:`conformal_width` gives the smallest error held (no band beyond the
    prediction when the model alone is right often enough): it only ever lowers the level, so the share of
    misses over ``T`` steps never exceeds ``alpha + (alpha_1 + gamma) / (gamma T)``, and while the cap never
    acts it is within ``(max(alpha_1, 1 - alpha_1) + gamma) / (gamma T)`` of ``alpha`` on both sides (their
    Proposition 4.1: the level stays above ``-gamma``, where every landing is inside the band)."""
    return min(1.0, level + step * (miscoverage - (1.0 if missed else 0.0)))


@kernel
def conformal_width(errors: np.ndarray, level: float, diameter: float) -> float:
    """The conformal band's width: the empirical ``1 - level`` quantile of the ``errors`` held (at least one),
    the smallest error ``e`` with at least a share ``1 - level`` of them at most ``e`` (the
    ``ceil((1 - level) n)``-th smallest of ``n``, the smallest where ``level >= 1``); ``diameter``, the largest
    error the grid allows, where ``level < 0`` (every landing inside the band)."""
    if level < 0.0:
        return diameter
    count = errors.shape[0]
    rank = min(max(int(np.ceil((1.0 - level) * count)), 1), count) - 1
    return np.partition(errors, rank)[rank]


class TrainingBuffer(NamedTuple):
    """Line 6's data for some envs, in time order (row ``i`` the ``i``-th env's, ``(n, buffer_size)``)."""

    tiles: np.ndarray
    actions: np.ndarray
    moves: np.ndarray
    """Observed moves: landed tile minus tile (a flat-index move)."""
    counts: np.ndarray
    """How many of each row are filled."""


def buffer_in_time_order(state: AdaptationState, envs: np.ndarray) -> TrainingBuffer:
    """Line 6's data: the buffers of ``envs`` in time order."""
    buffer_size = state.buffer_actions.shape[1]
    written = state.buffer_written[envs]
    counts = np.minimum(written, buffer_size)
    first = np.where(written > buffer_size, written % buffer_size, 0)
    index = (first[:, None] + np.arange(buffer_size)) % buffer_size
    tiles = np.take_along_axis(state.buffer_tiles[envs], index, axis=1)
    actions = np.take_along_axis(state.buffer_actions[envs], index, axis=1)
    moves = np.take_along_axis(state.buffer_moves[envs], index, axis=1)
    return TrainingBuffer(tiles, actions, moves, counts)
