"""Model adaptation and the Fear Field width: Algorithm 1 as a batched state machine.

One :class:`Adaptation` holds, for each of ``E`` envs, whether its model is
being adapted, its retraining buffer, ``t_last_train``, the Fear Field width
``width`` and the run of matching predictions. :meth:`Adaptation.observe` takes
one step's comparison of reached and predicted tiles and applies, in order (in
the compiled :func:`observe_kernel`, one env after the other):

1. ``mismatch``: distance between reached and predicted tile > lambda (line 2);
   the step is *shifted* when more than ``rate`` of the env's last ``window``
   steps mismatch (the defaults, window 1 and rate 0, make it the mismatch
   itself, as in Algorithm 1);
2. start adapting on a shifted step while not adapting: empty buffer,
   ``t_last_train = t`` (line 2);
3. widen on every mismatch while adapting (Fear Field only): ``width =
   max(width, error)``, or a quantile of the errors seen (the paper's delta,
   lines 3-4);
4. record the transition into the buffer while adapting, unless it hit a
   wall (line 15);
5. a retrain is due on a shifted step while already adapting and
   ``t >= t_last_train + n_dataset``: ``t_last_train = t`` (lines 5-7);
6. release after ``n_steps`` steps in a row that are not shifted: stop
   adapting, ``width = 0``, i.e. load T again (lines 9-10).

Each step carries its line number as a comment in the kernel.

The state lives in NumPy arrays (it is updated every step, on 50-element
arrays; the agent exposes torch copies as ``agent.delta`` and ``agent.adapting``).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch

from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.geometry import WIDTH_DTYPE


class Adaptation:
    """Per-env state of Algorithm 1 (all arrays have a leading env axis)."""

    STATE_NAMES = (
        "adapting_flags",
        "t_last_train",
        "widths",
        "match_run",
        "buffer_actions",
        "buffer_moves",
        "buffer_written",
        "recent_mismatches",
        "recent_count",
        "observed",
        "adapting_errors",
        "errors_written",
    )

    def __init__(
        self,
        num_envs: int,
        buffer_size: int,
        n_dataset: int,
        n_steps: int,
        threshold: float,
        fear_field: bool,
        window: int = 1,
        rate: float = 0.0,
        width_quantile: float | None = None,
    ) -> None:
        self.buffer_size = buffer_size
        self.n_dataset = n_dataset
        self.n_steps = n_steps
        self.threshold = threshold
        self.fear_field = fear_field
        self.window = window
        self.rate = rate
        self.width_quantile = width_quantile
        """``None``: the width is the worst error (Algorithm 1); else this quantile of the errors."""
        self.adapting_flags = np.zeros(num_envs, dtype=bool)
        self.t_last_train = np.zeros(num_envs, dtype=np.int64)
        self.widths = np.zeros(num_envs, dtype=WIDTH_DTYPE)
        self.match_run = np.zeros(num_envs, dtype=np.int64)
        """Steps in a row at or below the mismatch rate (matches in a row, with the default window of 1)."""
        self.buffer_actions = np.zeros((num_envs, buffer_size), dtype=np.int64)
        self.buffer_moves = np.zeros((num_envs, buffer_size), dtype=np.int64)
        self.buffer_written = np.zeros(num_envs, dtype=np.int64)
        """Transitions recorded since the buffer was emptied (the buffer keeps the last ``buffer_size``)."""
        self.recent_mismatches = np.zeros((num_envs, window), dtype=bool)
        """Ring of the last ``window`` steps' mismatches."""
        self.recent_count = np.zeros(num_envs, dtype=np.int64)
        self.observed = np.zeros(num_envs, dtype=np.int64)
        """Steps observed so far (where the ring's next slot is)."""
        self.adapting_errors = np.zeros((num_envs, buffer_size), dtype=WIDTH_DTYPE)
        """Ring of the mismatching errors seen while adapting (for a quantile width)."""
        self.errors_written = np.zeros(num_envs, dtype=np.int64)

    def observe(
        self,
        t: np.ndarray,
        error: np.ndarray,
        action: np.ndarray,
        observed_move: np.ndarray,
        wall_hit: np.ndarray,
        active: np.ndarray,
    ) -> tuple[np.ndarray, bool]:
        """Apply one step of Algorithm 1 to the ``active`` envs; return which envs must retrain now, and
        whether any width changed (so T' must be recomputed).

        ``error`` is the Euclidean distance between the reached tile and the
        tile predicted for the action run, by the model as it was before this
        step; ``observed_move`` the reached flat index minus the start's. The
        steps are :func:`observe_kernel`'s.
        """
        due = np.zeros(len(t), dtype=np.bool_)
        widths_changed = observe_kernel(
            *self.kernel_state,
            np.asarray(t, dtype=np.int64),
            np.asarray(error, dtype=WIDTH_DTYPE),
            np.asarray(action, dtype=np.int64),
            np.asarray(observed_move, dtype=np.int64),
            np.asarray(wall_hit, dtype=np.bool_),
            np.asarray(active, dtype=np.bool_),
            *self.kernel_settings,
            due,
        )
        return due, widths_changed

    @functools.cached_property
    def kernel_state(self) -> tuple[np.ndarray, ...]:
        """The state arrays in :data:`STATE_NAMES` order, as :func:`observe_kernel` takes them (updated in
        place, never replaced: ``load_state_dict`` writes into them)."""
        return tuple(getattr(self, name) for name in self.STATE_NAMES)

    @property
    def kernel_settings(self) -> tuple[float, int, int, bool, int, int, float]:
        """The settings as :func:`observe_kernel` takes them (a quantile of -1: the max)."""
        quantile = -1.0 if self.width_quantile is None else float(self.width_quantile)
        return (
            float(self.threshold),
            int(self.n_dataset),
            int(self.n_steps),
            bool(self.fear_field),
            int(self.window),
            tolerated_mismatches(self.rate, self.window),
            quantile,
        )

    def training_data(self, envs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The buffers of ``envs`` in time order: actions, observed moves ``(len(envs), buffer_size)``, counts."""
        written = self.buffer_written[envs]
        counts = np.minimum(written, self.buffer_size)
        first = np.where(written > self.buffer_size, written % self.buffer_size, 0)
        index = (first[:, None] + np.arange(self.buffer_size)) % self.buffer_size
        actions = np.take_along_axis(self.buffer_actions[envs], index, axis=1)
        moves = np.take_along_axis(self.buffer_moves[envs], index, axis=1)
        return actions, moves, counts

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {name: torch.from_numpy(getattr(self, name).copy()) for name in self.STATE_NAMES}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        for name in self.STATE_NAMES:
            getattr(self, name)[...] = state[name].numpy()


def tolerated_mismatches(rate: float, window: int) -> int:
    """The most mismatches among ``window`` steps that are not a shift: ``floor(rate * window)`` as written.

    The float product's rounding is forgiven (``0.29 * 100`` is 28.999... in floats, and 29 here): a step
    is shifted when its window holds more than ``rate`` of mismatches, and ``rate = k / window`` tolerates
    exactly ``k``.
    """
    return math.floor(rate * window + _PRODUCT_ROUNDING)


_PRODUCT_ROUNDING = 1e-9
"""Far above a float product's rounding error and far below one mismatch in any window a trial can fill."""


@kernel
def observe_kernel(
    adapting: np.ndarray,
    t_last_train: np.ndarray,
    widths: np.ndarray,
    match_run: np.ndarray,
    buffer_actions: np.ndarray,
    buffer_moves: np.ndarray,
    buffer_written: np.ndarray,
    recent_mismatches: np.ndarray,
    recent_count: np.ndarray,
    observed: np.ndarray,
    adapting_errors: np.ndarray,
    errors_written: np.ndarray,
    t: np.ndarray,
    error: np.ndarray,
    action: np.ndarray,
    observed_move: np.ndarray,
    wall_hit: np.ndarray,
    active: np.ndarray,
    threshold: float,
    n_dataset: int,
    n_steps: int,
    fear_field: bool,
    window: int,
    tolerated: int,
    width_quantile: float,
    due: np.ndarray,
) -> bool:
    """One step of Algorithm 1 for every active env, in place on the state arrays; ``due`` marks retrains.

    Returns whether any width changed. Held (inactive) envs change in nothing. A step is *shifted* when the
    mismatches among the env's last ``window`` steps number more than ``tolerated``
    (:func:`tolerated_mismatches` of the rate; with the default
    window 1 and rate 0: this step mismatches, Algorithm 1's own test); shifted steps start adapting,
    trigger retrains and break the run towards release. The width grows on each mismatch while adapting:
    to the worst error, or (``width_quantile`` >= 0) to that quantile of the mismatching errors seen.
    """
    buffer_size = buffer_actions.shape[1]
    widths_changed = False
    for e in range(t.shape[0]):
        if not active[e]:
            continue
        mismatch = error[e] > threshold  # line 2
        slot = observed[e] % window  # the window of the last `window` steps
        if observed[e] >= window:
            recent_count[e] -= recent_mismatches[e, slot]
        recent_mismatches[e, slot] = mismatch
        recent_count[e] += mismatch
        observed[e] += 1
        shifted = recent_count[e] > tolerated
        was_adapting = adapting[e]
        if shifted and not was_adapting:  # line 2: start adapting, empty the buffer, t_last_train = t
            adapting[e] = True
            buffer_written[e] = 0
            errors_written[e] = 0
            t_last_train[e] = t[e]
        if fear_field and mismatch and adapting[e]:  # lines 3-4: widen by the errors seen while adapting
            width = (
                error[e]
                if width_quantile < 0
                else _record_quantile(adapting_errors, errors_written, e, error[e], width_quantile)
            )
            if width > widths[e] or (width_quantile >= 0 and width != widths[e]):
                widths[e] = width
                widths_changed = True
        if adapting[e] and not wall_hit[e]:  # line 15: (action, observed move) into the ring buffer
            slot = buffer_written[e] % buffer_size
            buffer_actions[e, slot] = action[e]
            buffer_moves[e, slot] = observed_move[e]
            buffer_written[e] += 1
        if shifted and was_adapting and t[e] >= t_last_train[e] + n_dataset:  # lines 5-7: retrain
            due[e] = True
            t_last_train[e] = t[e]
        match_run[e] = 0 if shifted else match_run[e] + 1
        if adapting[e] and match_run[e] >= n_steps:  # lines 9-10: stop adapting, load T (width 0)
            adapting[e] = False
            widths_changed = widths_changed or widths[e] != 0.0
            widths[e] = 0.0
    return widths_changed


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
