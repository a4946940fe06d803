"""Drives Algorithm 1 through the entry point the agent uses (``observe_kernel``), one env step at a time.

A step is given as the prediction error and the observed move the test wants; the driver turns them into
tiles on a 101x101 grid (acting from its centre, the predicted tile offset from the landed one by an
integer vector of that length), so the kernel computes the error itself, as in production.
"""

from __future__ import annotations

import math

import numpy as np

from fearfield_skrl.envs.moves import NO_WALLS
from fearfield_skrl.shield.adaptation import AdaptationState, DetectorSettings, Observation, observe_kernel

SIDE = 101
CENTRE = (SIDE // 2) * SIDE + SIDE // 2


def offset_for(error: float) -> tuple[int, int]:
    """An integer ``(drow, dcol)`` of length exactly ``error`` (its square must be an integer)."""
    squared = round(error * error)
    assert math.isclose(squared, error * error), f"no tile offset has length {error}"
    for drow in range(math.isqrt(squared) + 1):
        dcol = math.isqrt(squared - drow * drow)
        if drow * drow + dcol * dcol == squared:
            return drow, dcol
    raise AssertionError(f"no tile offset has length {error}")


class Algorithm1:
    """``num_envs`` envs' Algorithm 1 state, fed one step at a time with t counted as a trial does."""

    def __init__(
        self,
        num_envs: int = 1,
        buffer_size: int = 1000,
        n_dataset: int = 1000,
        n_steps: int = 800,
        threshold: float = 0.0,
        fear_field: bool = True,
        window: int = 1,
        tolerated: int = 0,
        quantile: float = -1.0,
        informative_only: bool = False,
        requires_retrain: bool = False,
        static_width: float = -1.0,
        conformal_miscoverage: float = -1.0,
        conformal_step: float = 0.0,
    ) -> None:
        self.state = AdaptationState.zeros(num_envs, buffer_size, window)
        self.state.widths[:] = max(static_width, 0.0)  # as the agent's runtime starts a static band
        self.settings = DetectorSettings(
            threshold,
            n_dataset,
            n_steps,
            fear_field,
            window,
            tolerated,
            quantile,
            informative_only,
            requires_retrain,
            False,
            False,
            0.0,
            static_width=static_width,
            conformal_miscoverage=conformal_miscoverage,
            conformal_step=conformal_step,
        )
        self.num_envs = num_envs
        self.t = np.zeros(num_envs, dtype=np.int64)

    def step(self, error=0.0, action=1, move=10, wall_hit=False, active=True) -> bool:
        """One step of every env: whether env 0's retrain fell due (the changes are in :attr:`state`)."""
        n = self.num_envs
        drow, dcol = offset_for(error)
        landed = CENTRE + move
        observation = Observation(
            t=self.t.copy(),
            tiles=np.full(n, CENTRE),
            actions=np.full(n, action),
            predicted_tiles=np.full(n, landed + drow * SIDE + dcol),
            landed_tiles=np.full(n, landed),
            wall_hit=np.full(n, wall_hit),
            observing=np.full(n, active),
        )
        self.outcome = observe_kernel(self.state, self.settings, observation, SIDE, SIDE, NO_WALLS)
        self.widths_changed = self.outcome.widths_changed
        self.t += np.full(n, active)
        return bool(self.outcome.retrain_due[0])

    def run(self, steps: int, **step) -> list[bool]:
        return [self.step(**step) for _ in range(steps)]

    @property
    def adapting(self) -> bool:
        return bool(self.state.adapting[0])

    @property
    def width(self) -> float:
        return float(self.state.widths[0])
