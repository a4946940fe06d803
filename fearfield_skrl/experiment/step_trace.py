"""Every step of every trial of one method's run, as the experiment layer sees it (the agent never reads it).

:class:`StepTrace` is called by :class:`~fearfield_skrl.trainer.EpisodeTrainer`
twice per batched step: :meth:`StepTrace.after_act` (what the shield saw and
decided: the tier of the proposal and of the action run, the width in force)
and :meth:`StepTrace.after_record` (what happened: the true landing, whether it
was a hole, the adaptation state after Algorithm 1's step). One row is kept per
stepping env and step, in time order within each trial; the columns are
:data:`TRACE_COLUMNS`. The per-shift events, the hole rows and the pictures
are computed from it (:mod:`fearfield_skrl.experiment.shift_events`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import literal_unroll, njit

from fearfield_skrl.agents.shielded_agent import ShieldedTabularAgent

TRACE_COLUMNS: dict[str, type] = {
    "trial": np.int32,
    "episode": np.int32,
    "t": np.int64,
    "tile": np.int32,
    "proposal": np.int8,
    "proposal_predicted": np.int32,
    "proposal_tier": np.float32,
    "action": np.int8,
    "predicted": np.int32,
    "action_tier": np.float32,
    "fallback": np.bool_,
    "width": np.float32,
    "landed": np.int32,
    "hole": np.bool_,
    "adapting": np.bool_,
    "width_after": np.float32,
    "retrains": np.int32,
}
"""One row per trial step: the trial, its episode and step count ``t`` (before the step), the tile acted
from, the proposal with its predicted tile and tier (T' at act time), the action run with its predicted
tile and tier, whether it ran as a fallback, the width in force, the true landing and whether it was a
hole, then after Algorithm 1's step: adapting or not, the width and the trial's retrain count. Without a
shield the predicted tiles are -1 and the tiers 1."""


class StepTrace:
    """The step rows of one method's run (see the module docstring); :meth:`columns` gives them."""

    def __init__(self, agent: ShieldedTabularAgent, capacity: int = 1 << 16) -> None:
        self.agent = agent
        self._columns = {name: np.empty(capacity, dtype=dtype) for name, dtype in TRACE_COLUMNS.items()}
        self._rows = 0
        self._acted: tuple[np.ndarray, ...] = ()
        self._fallbacks_seen: np.ndarray | None = None

    def after_act(self) -> None:
        """Keep what ``act`` decided and saw (call after ``act``, before the env steps)."""
        agent = self.agent
        step = agent.last_step
        envs = np.arange(step.tiles.size)
        if self._fallbacks_seen is None:
            self._fallbacks_seen = np.zeros(step.tiles.size, dtype=np.int64)
        if agent.shielded:
            model = agent.shield_model
            proposal_predicted = model.predicted_tiles[envs, step.tiles, step.proposals]
            proposal_tier = model.tiers[envs, step.tiles, step.proposals]
            action_tier = model.tiers[envs, step.tiles, step.actions]
        else:
            proposal_predicted = np.full(envs.size, -1, dtype=np.int64)
            proposal_tier = action_tier = np.ones(envs.size, dtype=np.float32)
        fallbacks = agent.counters["fallbacks"]
        self._acted = (
            agent.steps.copy(),
            proposal_predicted,
            proposal_tier,
            action_tier,
            fallbacks > self._fallbacks_seen,
            agent.adaptation.widths.copy(),
        )
        self._fallbacks_seen = fallbacks.copy()

    def after_record(self, infos: dict[str, Any]) -> None:
        """Append the stepping envs' rows (call after ``record_transition``)."""
        agent = self.agent
        step, transition = agent.last_step, agent.last_transition
        stepping = np.flatnonzero(step.stepping)
        if self._rows + stepping.size > self._columns["trial"].size:
            self._grow(self._rows + stepping.size)
        t, proposal_predicted, proposal_tier, action_tier, fallback, width = self._acted
        values = (
            agent.trials,
            np.asarray(infos["episode_index"]),
            t,
            step.tiles,
            step.proposals,
            proposal_predicted,
            proposal_tier,
            step.actions,
            step.predicted_tiles,
            action_tier,
            fallback,
            width,
            transition.bootstrap_tiles,
            np.asarray(infos["hole"]),
            agent.adaptation.adapting_flags,
            agent.adaptation.widths,
            agent.counters["retrains"],
        )
        self._rows = _append(tuple(zip(self._columns.values(), values, strict=True)), self._rows, stepping)

    def columns(self) -> dict[str, np.ndarray]:
        """The rows as columns (copies), ordered by trial, then step (the order within a trial is kept)."""
        rows = {name: column[: self._rows].copy() for name, column in self._columns.items()}
        order = np.argsort(rows["trial"], kind="stable")
        return {name: column[order] for name, column in rows.items()}

    def _grow(self, needed: int) -> None:
        size = max(needed, 2 * self._columns["trial"].size)
        for name, column in self._columns.items():
            grown = np.empty(size, dtype=column.dtype)
            grown[: self._rows] = column[: self._rows]
            self._columns[name] = grown


@njit(cache=True)
def _append(pairs: tuple, rows: int, envs: np.ndarray) -> int:  # type: ignore[type-arg]
    """For each ``(column, values)`` of ``pairs``, write ``values[e]`` from row ``rows`` on, one row per env
    of ``envs``; the new row count."""
    for pair in literal_unroll(pairs):
        column, value = pair
        for i in range(envs.shape[0]):
            column[rows + i] = value[envs[i]]
    return rows + envs.shape[0]
