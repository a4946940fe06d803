"""Model adaptation and the Fear Field width: Algorithm 1 as a batched state machine.

One :class:`Adaptation` holds, for each of ``E`` envs, whether its model is
being adapted, its retraining buffer, ``t_last_train``, the Fear Field width
``width`` and the run of matching predictions. :meth:`Adaptation.observe` takes
one step's comparison of reached and predicted tiles and applies, in order:

1. ``mismatch``: distance between reached and predicted tile > lambda (line 2);
2. :meth:`~Adaptation.start_adapting` on a mismatch while not adapting:
   empty buffer, ``t_last_train = t``;
3. :meth:`~Adaptation.widen_fear_field` on every mismatch (Fear Field only):
   ``width = max(width, error)`` (the paper's delta, lines 3-4);
4. :meth:`~Adaptation.record` of the transition into the buffer while
   adapting, unless it hit a wall (line 15);
5. :meth:`~Adaptation.due_for_retrain` on a mismatch while already adapting
   and ``t >= t_last_train + n_dataset``: ``t_last_train = t`` (lines 5-7);
6. :meth:`~Adaptation.release` after ``n_steps`` matches in a row: stop
   adapting, ``width = 0``, i.e. load T again (lines 9-10).

The state lives in NumPy arrays (it is updated every step, on 50-element
arrays; the agent exposes torch copies as ``agent.delta`` and ``agent.adapting``).
"""

from __future__ import annotations

import numpy as np
import torch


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
    )

    def __init__(
        self, num_envs: int, buffer_size: int, n_dataset: int, n_steps: int, threshold: float, fear_field: bool
    ) -> None:
        self.buffer_size = buffer_size
        self.n_dataset = n_dataset
        self.n_steps = n_steps
        self.threshold = threshold
        self.fear_field = fear_field
        self.adapting_flags = np.zeros(num_envs, dtype=bool)
        self.t_last_train = np.zeros(num_envs, dtype=np.int64)
        self.widths = np.zeros(num_envs, dtype=np.float32)
        self.match_run = np.zeros(num_envs, dtype=np.int64)
        self.buffer_actions = np.zeros((num_envs, buffer_size), dtype=np.int64)
        self.buffer_moves = np.zeros((num_envs, buffer_size), dtype=np.int64)
        self.buffer_written = np.zeros(num_envs, dtype=np.int64)
        """Transitions recorded since the buffer was emptied (the buffer keeps the last ``buffer_size``)."""

    def observe(
        self,
        t: np.ndarray,
        error: np.ndarray,
        action: np.ndarray,
        observed_move: np.ndarray,
        wall_hit: np.ndarray,
        active: np.ndarray,
    ) -> np.ndarray:
        """Apply one step of Algorithm 1 to the ``active`` envs; return which envs must retrain now.

        ``error`` is the Euclidean distance between the reached tile and the
        tile predicted for the action run, by the model as it was before this
        step; ``observed_move`` the reached flat index minus the start's.
        """
        mismatch = (error > self.threshold) & active
        if not (mismatch.any() or self.adapting_flags.any()):  # the common case: nothing to adapt
            self.match_run += active
            return mismatch
        was_adapting = self.adapting_flags.copy()
        self.start_adapting(mismatch & ~was_adapting, t)
        if self.fear_field:
            self.widen_fear_field(mismatch, error)
        self.record(self.adapting_flags & active & ~wall_hit, action, observed_move)
        due = self.due_for_retrain(mismatch & was_adapting, t)
        self.match_run[:] = np.where(active, np.where(mismatch, 0, self.match_run + 1), self.match_run)
        self.release(self.adapting_flags & active & (self.match_run >= self.n_steps))
        return due

    def start_adapting(self, starting: np.ndarray, t: np.ndarray) -> None:
        """Line 2 on a fresh mismatch: adapt, empty the buffer, ``t_last_train = t``."""
        self.adapting_flags |= starting
        self.buffer_written[starting] = 0
        self.t_last_train[starting] = t[starting]

    def widen_fear_field(self, mismatch: np.ndarray, error: np.ndarray) -> None:
        """Lines 3-4: the width keeps the worst prediction error seen while adapting."""
        self.widths[:] = np.where(mismatch, np.maximum(self.widths, error), self.widths)

    def record(self, recording: np.ndarray, action: np.ndarray, observed_move: np.ndarray) -> None:
        """Line 15: append (action, observed move) to each recording env's ring buffer."""
        envs = np.flatnonzero(recording)
        if envs.size == 0:
            return
        slot = self.buffer_written[envs] % self.buffer_size
        self.buffer_actions[envs, slot] = action[envs]
        self.buffer_moves[envs, slot] = observed_move[envs]
        self.buffer_written[envs] += 1

    def due_for_retrain(self, mismatch_while_adapting: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Lines 5-7: a retrain is due once ``n_dataset`` steps have passed since the last one."""
        due = mismatch_while_adapting & (t >= self.t_last_train + self.n_dataset)
        self.t_last_train[due] = t[due]
        return due

    def release(self, releasing: np.ndarray) -> None:
        """Lines 9-10: the model matched ``n_steps`` times in a row: stop adapting, load T (width 0)."""
        self.adapting_flags &= ~releasing
        self.widths[releasing] = 0.0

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
