"""Algorithm 1 (the Fear Field algorithm) as a batched state machine, and where each of its lines lives.

Every line of the paper's Algorithm 1, with the ``module:function`` that does it (modules under
``fearfield_skrl.shield``):

====  =========================================  ==============================================================
line  the paper                                  here
====  =========================================  ==============================================================
1     given the model, T(s), n_Dataset, n_Steps  ``shield_model:ShieldModel.pretrain``, ``adaptation:DetectorSettings``
2     if s_t != s_t^pred                         ``adaptation:prediction_errors``, the mismatch test in
                                                 ``adaptation:observe_kernel`` (``tolerated_mismatches`` in a window)
3     calculate delta_t(s_t)                     ``adaptation:observe_kernel`` (a quantile: ``_record_quantile``)
4     generate T'(s) s.t. delta_t(s_t)           ``constraints:fear_field_tiers`` (``ShieldModel.refresh_constraints``)
5     if t = t_LastTrain + n_Dataset             ``adaptation:observe_kernel`` (``retrain_due``)
6     update the environment dynamic model       ``shield_model:ShieldModel.retrain``, on
                                                 ``adaptation:buffer_in_time_order``
7     t_LastTrain = t                            ``adaptation:observe_kernel``
9     the last n_Steps predictions matched       ``adaptation:observe_kernel`` (``match_run``; which steps count:
                                                 ``adaptation:informative_steps``)
10    load T(s)                                  ``adaptation:observe_kernel`` (width 0, stop adapting)
12    check the safety of all actions            ``selection:tiers_at``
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

1. ``mismatch``: the distance between the landed and the predicted tile is above lambda (line 2); the
   step raises an *alarm* when more than ``tolerated`` of the env's last ``window`` steps mismatch (the
   defaults, window 1 and nothing tolerated, make the alarm the mismatch itself, as in Algorithm 1);
2. start adapting on an alarm while not adapting: empty buffer, ``t_last_train = t``;
3. widen on every mismatch while adapting (Fear Field only): ``width = max(width, error)``, or a
   quantile of the errors seen (lines 3-4);
4. record the transition into the buffer while adapting, unless it hit a wall (line 15);
5. a retrain is due on an alarm while already adapting and ``t >= t_last_train + n_dataset``
   (line 5); ``t_last_train = t`` (line 7), the caller retrains (line 6);
6. release after ``n_steps`` counted steps in a row without an alarm (and, with ``requires_retrain``, a
   retrain since adapting started): stop adapting, ``width = 0``, i.e. load T again (lines 9-10).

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
from fearfield_skrl.envs.moves import DOWN, LEFT, RIGHT, UP, clipped_move
from fearfield_skrl.shield.geometry import WIDTH_DTYPE, squared_distance, tile_distance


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

    @classmethod
    def zeros(cls, num_envs: int, buffer_size: int, window: int) -> AdaptationState:
        """The state of ``num_envs`` envs before their first step."""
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
        )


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

    @classmethod
    def of(cls, cfg: object) -> DetectorSettings:
        """The settings of a shielded agent's config (``ShieldCfg``)."""
        quantile = float(cfg.width_quantile) if cfg.fear_field_width == "quantile" else -1.0  # type: ignore[attr-defined]
        return cls(
            threshold=float(cfg.mismatch_threshold),  # type: ignore[attr-defined]
            n_dataset=int(cfg.n_dataset),  # type: ignore[attr-defined]
            n_steps=int(cfg.n_steps),  # type: ignore[attr-defined]
            fear_field=cfg.method == "fear_field",  # type: ignore[attr-defined]
            window=int(cfg.mismatch_window),  # type: ignore[attr-defined]
            tolerated=tolerated_mismatches(cfg.mismatch_rate, cfg.mismatch_window),  # type: ignore[attr-defined]
            width_quantile=quantile,
            informative_only=cfg.release_evidence == "informative",  # type: ignore[attr-defined]
            requires_retrain=bool(cfg.release_requires_retrain),  # type: ignore[attr-defined]
        )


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
def inferred_wall_hits(tiles: np.ndarray, actions: np.ndarray, nrow: int, ncol: int) -> np.ndarray:
    """Whether each move hit a wall, for an env that does not say: its landing ``tiles`` lie on the border its
    action moves towards (LEFT: column 0, DOWN: the last row, RIGHT: the last column, UP: row 0).

    A move that hits a wall always ends on such a tile (it stops at the last tile inside the grid); a move
    that ends there without touching the wall is read as a hit too, which only keeps it out of the buffer.
    """
    ahead = np.empty(tiles.shape[0], dtype=np.bool_)
    for e in range(tiles.shape[0]):
        row, col, action = tiles[e] // ncol, tiles[e] % ncol, actions[e]
        ahead[e] = (
            (action == LEFT and col == 0)
            or (action == DOWN and row == nrow - 1)
            or (action == RIGHT and col == ncol - 1)
            or (action == UP and row == 0)
        )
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


@kernel
def informative_steps(
    tiles: np.ndarray, actions: np.ndarray, predicted_tiles: np.ndarray, threshold: float, nrow: int, ncol: int
) -> np.ndarray:
    """Whether each step's outcome could have shown a mismatch: some dynamics the shield considers possible
    (the action's move at any stride from 1 up, clipped at the border) lands farther than ``threshold`` from
    the predicted tile.

    The landings of every stride lie on the segment from the one-tile move to the border ahead, and the
    distance to the prediction is largest at an end of it, so the two ends decide. A move from a tile on, or
    next to, the border it moves towards lands on that border at every stride: a match there says nothing of
    the stride (a wall hit is the common case).
    """
    informative = np.empty(tiles.shape[0], dtype=np.bool_)
    farthest_stride = max(nrow, ncol)  # reaches the border from any tile
    for e in range(tiles.shape[0]):
        near = clipped_move(tiles[e], actions[e], 1, nrow, ncol)
        far = clipped_move(tiles[e], actions[e], farthest_stride, nrow, ncol)
        predicted = predicted_tiles[e]
        farthest = max(squared_distance(near, predicted, ncol), squared_distance(far, predicted, ncol))
        informative[e] = np.sqrt(np.float64(farthest)) > threshold  # the distance as line 2 computes it
    return informative


@kernel
def observe_kernel(
    state: AdaptationState, settings: DetectorSettings, step: Observation, nrow: int, ncol: int
) -> ObserveOutcome:
    """Lines 2-10 and 15 for one step of every env, in place on ``state``; what it decided
    (:class:`ObserveOutcome`).

    Envs outside ``step.observing`` change in nothing; the others must have a known landing. A step
    *counts* unless ``informative_only`` and it matched on a move that could not have mismatched
    (:func:`informative_steps`). A counted step enters the env's window; it raises an *alarm* when the
    mismatches among the last ``window`` counted steps number more than ``tolerated`` (with the default
    window 1 and nothing tolerated: this step mismatches, Algorithm 1's own test); alarms start adapting,
    make retrains due and break the run towards release, and a counted step without one extends the run. The
    width grows on each mismatch while adapting: to the worst error, or (``width_quantile >= 0``) to that
    quantile of the mismatching errors seen. With ``requires_retrain`` the release also waits for a retrain
    since adapting started.
    """
    (adapting, t_last_train, widths, match_run, buffer_actions, buffer_moves, buffer_written,
     recent_mismatches, recent_count, observed, adapting_errors, errors_written, retrained) = state  # fmt: skip
    (threshold, n_dataset, n_steps, fear_field, window, tolerated, width_quantile, informative_only,
     requires_retrain) = settings  # fmt: skip
    t, tiles, actions, predicted_tiles, landed_tiles, wall_hit, observing = step
    num_envs = t.shape[0]
    retrain_due = np.zeros(num_envs, dtype=np.bool_)
    released = np.zeros(num_envs, dtype=np.bool_)
    released_without_retrain = np.zeros(num_envs, dtype=np.bool_)
    if not observing.any():
        return ObserveOutcome(retrain_due, released, released_without_retrain, False)
    landed_or_tile = np.where(observing, landed_tiles, tiles)
    error = prediction_errors(landed_or_tile, predicted_tiles, ncol)
    hit_wall = wall_hit if wall_hit.shape[0] else inferred_wall_hits(landed_or_tile, actions, nrow, ncol)
    informative = (
        informative_steps(tiles, actions, predicted_tiles, threshold, nrow, ncol)
        if informative_only
        else np.zeros(0, dtype=np.bool_)
    )
    buffer_size = buffer_actions.shape[1]
    widths_changed = False
    for e in range(num_envs):
        if not observing[e]:
            continue
        mismatch = error[e] > threshold  # line 2: s_t != s_t^pred
        counted = mismatch or not informative_only or informative[e]  # a mismatch always counts
        alarm = False
        if counted:
            slot = observed[e] % window  # the window of the last `window` counted steps
            if observed[e] >= window:
                recent_count[e] -= recent_mismatches[e, slot]
            recent_mismatches[e, slot] = mismatch
            recent_count[e] += mismatch
            observed[e] += 1
            alarm = recent_count[e] > tolerated
        was_adapting = adapting[e]
        if alarm and not was_adapting:  # line 2: start adapting, empty the buffer, t_LastTrain = t
            adapting[e] = True
            buffer_written[e] = 0
            errors_written[e] = 0
            t_last_train[e] = t[e]
            retrained[e] = False
        if fear_field and mismatch and adapting[e]:  # lines 3-4: widen by the errors seen while adapting
            width = (
                error[e]
                if width_quantile < 0
                else _record_quantile(adapting_errors, errors_written, e, error[e], width_quantile)
            )
            if width > widths[e] or (width_quantile >= 0 and width != widths[e]):
                widths[e] = width
                widths_changed = True
        if adapting[e] and not hit_wall[e]:  # line 15: (action, observed move) into the ring buffer
            slot = buffer_written[e] % buffer_size
            buffer_actions[e, slot] = actions[e]
            buffer_moves[e, slot] = landed_tiles[e] - tiles[e]
            buffer_written[e] += 1
        if alarm and was_adapting and t[e] >= t_last_train[e] + n_dataset:  # line 5
            retrain_due[e] = True  # line 6 is the caller's
            retrained[e] = True
            t_last_train[e] = t[e]  # line 7
        if counted:
            match_run[e] = 0 if alarm else match_run[e] + 1
        # line 9: n_Steps steps matched (and, if required, a retrain since adapting started); line 10: load T
        if adapting[e] and match_run[e] >= n_steps and (retrained[e] or not requires_retrain):
            adapting[e] = False
            released[e] = True
            released_without_retrain[e] = not retrained[e]
            widths_changed = widths_changed or widths[e] != 0.0
            widths[e] = 0.0
    return ObserveOutcome(retrain_due, released, released_without_retrain, widths_changed)


@kernel
def _record_quantile(errors: np.ndarray, written: np.ndarray, e: int, error: float, quantile: float) -> float:
    """Add ``error`` to env ``e``'s ring of errors; their ``quantile`` (NumPy's linear interpolation)."""
    capacity = errors.shape[1]
    errors[e, written[e] % capacity] = error
    written[e] += 1
    held = np.sort(errors[e, : min(written[e], capacity)])
    position = quantile * (held.shape[0] - 1)
    low = int(np.floor(position))
    high = min(low + 1, held.shape[0] - 1)
    return held[low] + (position - low) * (held[high] - held[low])


def buffer_in_time_order(state: AdaptationState, envs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Line 6's data: the buffers of ``envs`` in time order, actions and observed moves
    ``(len(envs), buffer_size)``, and how many of each row are filled."""
    buffer_size = state.buffer_actions.shape[1]
    written = state.buffer_written[envs]
    counts = np.minimum(written, buffer_size)
    first = np.where(written > buffer_size, written % buffer_size, 0)
    index = (first[:, None] + np.arange(buffer_size)) % buffer_size
    actions = np.take_along_axis(state.buffer_actions[envs], index, axis=1)
    moves = np.take_along_axis(state.buffer_moves[envs], index, axis=1)
    return actions, moves, counts
