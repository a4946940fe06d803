"""Model adaptation and the Fear Field width: Algorithm 1 as a batched state machine.

One :class:`Adaptation` holds, for each of ``E`` envs, whether its model is
being adapted, its retraining buffer, ``t_last_train``, the Fear Field width
``delta`` and the run of matching predictions. :meth:`Adaptation.observe` takes
one step's comparison of reached and predicted tiles and applies, in order:

1. ``mismatch``: distance between reached and predicted tile > lambda (line 2);
2. :meth:`~Adaptation.start_adapting` on a mismatch while not adapting:
   empty buffer, ``t_last_train = t``;
3. :meth:`~Adaptation.widen_fear_field` on every mismatch (Fear Field only):
   ``delta = max(delta, error)`` (lines 3-4);
4. :meth:`~Adaptation.record` of the transition into the buffer while
   adapting, unless it hit a wall (line 15);
5. :meth:`~Adaptation.due_for_retrain` on a mismatch while already adapting
   and ``t >= t_last_train + n_dataset``: ``t_last_train = t`` (lines 5-7);
6. :meth:`~Adaptation.release` after ``n_steps`` matches in a row: stop
   adapting, ``delta = 0``, i.e. load T again (lines 9-10).
"""

from __future__ import annotations

import torch


class Adaptation:
    """Per-env state of Algorithm 1 (all tensors have a leading env axis)."""

    def __init__(
        self, num_envs: int, buffer_size: int, n_dataset: int, n_steps: int, threshold: float, fear_field: bool
    ) -> None:
        self.buffer_size = buffer_size
        self.n_dataset = n_dataset
        self.n_steps = n_steps
        self.threshold = threshold
        self.fear_field = fear_field
        self.adapting = torch.zeros(num_envs, dtype=torch.bool)
        self.t_last_train = torch.zeros(num_envs, dtype=torch.int64)
        self.delta = torch.zeros(num_envs, dtype=torch.float32)
        self.match_run = torch.zeros(num_envs, dtype=torch.int64)
        self.buffer_actions = torch.zeros(num_envs, buffer_size, dtype=torch.int64)
        self.buffer_deltas = torch.zeros(num_envs, buffer_size, dtype=torch.float32)
        self.buffer_written = torch.zeros(num_envs, dtype=torch.int64)
        """Transitions recorded since the buffer was emptied (the buffer keeps the last ``buffer_size``)."""

    STATE_NAMES = (
        "adapting",
        "t_last_train",
        "delta",
        "match_run",
        "buffer_actions",
        "buffer_deltas",
        "buffer_written",
    )

    def observe(
        self,
        t: torch.Tensor,
        error: torch.Tensor,
        action: torch.Tensor,
        observed_delta: torch.Tensor,
        wall_hit: torch.Tensor,
        active: torch.Tensor,
    ) -> torch.Tensor:
        """Apply one step of Algorithm 1 to the ``active`` envs; return which envs must retrain now.

        ``error`` is the Euclidean distance between the reached tile and the
        tile predicted for the action run, by the model as it was before this
        step; ``observed_delta`` the reached flat index minus the start's.
        """
        mismatch = (error > self.threshold) & active
        if not (mismatch.any() or self.adapting.any()):  # the common case: nothing to adapt
            self.match_run += active
            return mismatch
        was_adapting = self.adapting.clone()
        self.start_adapting(mismatch & ~was_adapting, t)
        if self.fear_field:
            self.widen_fear_field(mismatch, error)
        self.record(self.adapting & active & ~wall_hit, action, observed_delta)
        due = self.due_for_retrain(mismatch & was_adapting, t)
        self.match_run = torch.where(active, torch.where(mismatch, 0, self.match_run + 1), self.match_run)
        self.release(self.adapting & active & (self.match_run >= self.n_steps))
        return due

    def start_adapting(self, starting: torch.Tensor, t: torch.Tensor) -> None:
        """Line 2 on a fresh mismatch: adapt, empty the buffer, ``t_last_train = t``."""
        self.adapting |= starting
        self.buffer_written = torch.where(starting, 0, self.buffer_written)
        self.t_last_train = torch.where(starting, t, self.t_last_train)

    def widen_fear_field(self, mismatch: torch.Tensor, error: torch.Tensor) -> None:
        """Lines 3-4: the width keeps the worst prediction error seen while adapting."""
        self.delta = torch.where(mismatch, torch.maximum(self.delta, error), self.delta)

    def record(self, recording: torch.Tensor, action: torch.Tensor, observed_delta: torch.Tensor) -> None:
        """Line 15: append (action, observed delta) to each recording env's ring buffer."""
        envs = recording.nonzero().squeeze(-1)
        if envs.numel() == 0:
            return
        slot = self.buffer_written[envs] % self.buffer_size
        self.buffer_actions[envs, slot] = action[envs]
        self.buffer_deltas[envs, slot] = observed_delta[envs].to(torch.float32)
        self.buffer_written[envs] += 1

    def due_for_retrain(self, mismatch_while_adapting: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """Lines 5-7: a retrain is due once ``n_dataset`` steps have passed since the last one."""
        due = mismatch_while_adapting & (t >= self.t_last_train + self.n_dataset)
        self.t_last_train = torch.where(due, t, self.t_last_train)
        return due

    def release(self, releasing: torch.Tensor) -> None:
        """Lines 9-10: the model matched ``n_steps`` times in a row: stop adapting, load T (delta 0)."""
        self.adapting &= ~releasing
        self.delta = torch.where(releasing, 0.0, self.delta)

    def training_data(self, envs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The buffers of ``envs`` in time order: actions, deltas ``(len(envs), buffer_size)`` and counts."""
        written = self.buffer_written[envs]
        counts = written.clamp_max(self.buffer_size)
        first = torch.where(written > self.buffer_size, written % self.buffer_size, 0)
        index = (first.unsqueeze(-1) + torch.arange(self.buffer_size)) % self.buffer_size
        actions = torch.gather(self.buffer_actions[envs], 1, index)
        deltas = torch.gather(self.buffer_deltas[envs], 1, index)
        return actions, deltas, counts

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {name: getattr(self, name).clone() for name in self.STATE_NAMES}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        for name in self.STATE_NAMES:
            setattr(self, name, state[name].clone())
