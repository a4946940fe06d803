"""One shield serving ``E`` trials: its dynamics model, each trial's state and Algorithm 1's step.

:class:`ShieldRuntime` is what the tabular agents (:mod:`fearfield_skrl.agents.shielded_agent`) and the
action-mask wrappers (:mod:`fearfield_skrl.wrappers`) share, so both run the same code: the model and its
tables (what ``act`` reads, Algorithm 1 lines 12-13), and :meth:`ShieldRuntime.record`, which reads one
env step into :func:`~fearfield_skrl.agents.step_kernels.record_kernel` (lines 2-10 and 15), generates T'
again where a width changed (line 4) and retrains where a retrain fell due (line 6).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fearfield_skrl.agents.env_facts import DESC_FORM, contract_hint
from fearfield_skrl.agents.env_protocol import NO_FLAGS, EnvReading
from fearfield_skrl.agents.shield_cfg import PROBABILISTIC_MODELS, ShieldCfg
from fearfield_skrl.agents.step_kernels import LakeMap, RecordOutcome, Step, record_entry
from fearfield_skrl.agents.trial_state import TrialState
from fearfield_skrl.envs.moves import NO_WALLS
from fearfield_skrl.shield.adaptation import DetectorSettings, buffer_in_time_order
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.hazard_memory import HazardForgetting, HazardSettings, forget
from fearfield_skrl.shield.health import HAZARD_MEMORY, PROBABILISTIC_MODEL, first_retrain, warn_new_flags
from fearfield_skrl.shield.probabilistic_model import ClassSet, MoveTables
from fearfield_skrl.shield.risk import ShieldTables
from fearfield_skrl.shield.shield_model import make_shield_model

_NO_LAKE = LakeMap(NO_FLAGS, NO_FLAGS, 0, 1, NO_WALLS, NO_FLAGS)
"""The map as :func:`record_kernel` takes it without one."""


class ShieldRuntime:
    """The shield of ``len(trials)`` trials (one per env) under ``cfg``; no shield for ``method="q_learning"``.

    ``grid`` is the map (required for the shielded methods); each trial's model, random streams and
    pretraining come from ``(seed, trial)``. ``pretrain=False`` leaves the freshly initialised models (a
    checkpoint load replaces them). The attributes are the live state the kernels update in place.
    """

    def __init__(
        self, cfg: ShieldCfg, grid: Grid | None, seed: int, trials: np.ndarray, *, pretrain: bool = True
    ) -> None:
        self.shielded = cfg.method != "q_learning"
        if self.shielded and grid is None:
            raise ValueError(contract_hint(f"method {cfg.method!r} needs the grid map (cfg.desc: {DESC_FORM})"))
        num_envs = int(trials.size)
        classes = ClassSet.of(cfg).classes.size if cfg.model in PROBABILISTIC_MODELS else 0
        hazard_tiles = grid.num_tiles if self.shielded and grid is not None and cfg.hazard_memory else 0
        health_window = cfg.health_window if self.shielded else 0
        self.trial_state = TrialState.zeros(
            num_envs, cfg.buffer_size, cfg.mismatch_window, classes, hazard_tiles, health_window
        )
        """Every trial's step count, counters and Algorithm 1 state, updated in place by the step kernels."""
        self.trial_plain = self.trial_state.plain()
        """The trial state as the kernel entries take it (the same arrays)."""
        self.counters: dict[str, np.ndarray] = self.trial_state.counters._asdict()
        """The :data:`~fearfield_skrl.agents.trial_state.COUNTERS` by name (the trial state's arrays)."""
        lake = (
            LakeMap(grid.hole_mask, grid.goal_mask, grid.nrow, grid.ncol, grid.walls, grid.hole_tiles)
            if grid
            else _NO_LAKE
        )
        self.lake = tuple(lake)
        detector = DetectorSettings.of(cfg)
        self.detector = tuple(detector)
        self.hazard_settings = tuple(HazardSettings.of(cfg))
        """The hazard memory's rule (:mod:`~fearfield_skrl.shield.hazard_memory`) as the act kernels take it."""
        self.forgetting = HazardForgetting.of(cfg)
        """When hazard memory forgets (``cfg.hazard_forgets``)."""
        self.method = cfg.method
        in_use = {PROBABILISTIC_MODEL: cfg.model in PROBABILISTIC_MODELS, HAZARD_MEMORY: cfg.hazard_memory}
        self.advice_in_use = frozenset(setting for setting, on in in_use.items() if on)
        """The health warning's suggestions the shield runs with already (not suggested again)."""
        self.follows_episodes = self.shielded and cfg.model == "oracle"
        """The model reads each env's episode ends (the oracle's tables follow the episode under way)."""
        self.trials = trials
        """Each env's trial number (what a health warning names)."""
        self.widths[:] = max(detector.static_width, 0.0)  # a static band is on from the first step
        no_tiers = np.ones((num_envs, 1, 1), dtype=np.float32)
        no_risks = np.full((num_envs, 1, 1), -1.0, dtype=np.float32)
        no_clearance = np.zeros(1, dtype=np.int64)
        self._unshielded = ShieldTables(
            np.full((num_envs, 1, 1), -1, dtype=np.int64), no_tiers, no_tiers, no_risks, no_clearance
        )
        self._no_moves = tuple(MoveTables.none(num_envs))
        self.model: Any = None
        """The dynamics model (:func:`~fearfield_skrl.shield.shield_model.make_shield_model`), ``None`` without
        a shield."""
        if self.shielded:
            assert grid is not None
            self.model = make_shield_model(grid, cfg, seed, trials, self.trial_state.adaptation)
            if pretrain:
                self.model.pretrain(self.widths)

    @property
    def widths(self) -> np.ndarray:
        """Each trial's Fear Field width (the trial state's array, float64)."""
        return self.trial_state.adaptation.widths

    @property
    def tables(self) -> ShieldTables:
        """What acting reads: the predicted tiles, T', safety and risks of every (trial, tile, action); a
        ``(E, 1, 1)`` stand-in without a shield."""
        return self.model.tables if self.shielded else self._unshielded

    def move_tables(self) -> tuple:
        """What the record kernel scores landings with: a probabilistic model's class probabilities (none for
        the regression model, nor without a shield)."""
        return tuple(self.model.move_tables) if self.shielded else self._no_moves

    def record(self, step: Step, reading: tuple, settings: tuple, active: np.ndarray) -> RecordOutcome:
        """One env step (``reading`` an :class:`~fearfield_skrl.agents.env_protocol.EnvReading` and
        ``settings`` a :class:`~fearfield_skrl.agents.step_kernels.RecordSettings`, as plain tuples) after
        ``step``: Algorithm 1's step and the counts, then T' again if a width changed (line 4) and the
        retrains that fell due (line 6), so the next step acts on the new model."""
        outcome = record_entry(
            tuple(step), reading, self.lake, self.trial_plain, self.detector, settings, active, self.move_tables()
        )
        if self.follows_episodes:
            ended = EnvReading(*reading)
            self.model.episodes_ended(np.flatnonzero(step.stepping & (ended.terminated | ended.truncated)))
        if outcome.widths_changed:  # line 4: generate T'
            self.model.refresh_constraints(self.widths)
        if outcome.retrain_envs.size:
            self.retrain(outcome.retrain_envs)
        return outcome

    def warn_health(self) -> int:
        """Warn once for every trial the health monitor flagged since the last call
        (:func:`~fearfield_skrl.shield.health.warn_new_flags`); how many were warned for."""
        health = self.trial_state.health
        if int(self.trial_state.counters.health_warnings.sum()) == int(health.warned.sum()):
            return 0  # nothing new flagged (checked this way on every step: two sums)
        return warn_new_flags(health, self.trials, self.method, self.advice_in_use)

    def retrain(self, envs: np.ndarray) -> None:
        """Algorithm 1 line 6 for ``envs``, now: from the current weights, on their buffers in time order."""
        buffer = buffer_in_time_order(self.trial_state.adaptation, envs)
        retrain_index = self.counters["retrains"][envs]  # this retrain's number within its trial
        changed_only = self.forgetting.changed_only_at_retrain
        predicted = self.tables.predicted_tiles[envs] if changed_only else None  # a copy (fancy index)
        self.model.retrain(envs, buffer, retrain_index, self.widths)
        self.counters["retrains"][envs] += 1
        first = envs[retrain_index == 0]
        first_retrain(self.trial_state.health, first, self.trial_state.steps[first])
        changed = None if predicted is None else self.tables.predicted_tiles[envs] != predicted
        forget(self.trial_state.hazards, envs, changed)  # the memory holds what was seen since the model changed
