"""The oracle shield (``cfg.model="oracle"``): no learnt model, the env's true dynamics of the current episode.

It bounds what any shield could do with one step of look-ahead: it knows, for every (tile, action), the true
probability ``R`` of an unsafe landing in the episode under way (:class:`~fearfield_skrl.envs.true_dynamics.
TrueDynamics`, read from the env), and the shield's rule is the probabilistic one (docs/METHOD.md §6): an
action with ``R > risk`` is blocked (tier 0), any other is safe (tier 1, no band), and where every action is
blocked the least risky runs (safety ``1 - R``); with ``cfg.horizon = k > 1``, ``R`` is the true ``R_k``, and
a fallback's ties go to the shorter horizons (:func:`~fearfield_skrl.shield.horizon.fallback_safety`).
Under deterministic dynamics ``R`` is 0 or 1, so it blocks
exactly the moves that land on an unsafe tile.

It follows each env's episodes itself (:meth:`OracleShieldModel.episodes_ended`, called by the runtime at
every step) and refreshes an env's tables when its new episode's dynamics differ. It owns no rule of
Algorithm 1: it never adapts, retrains or widens (the runtime does not run Algorithm 1 for it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from fearfield_skrl.envs.moves import NUM_MOVES
from fearfield_skrl.shield.constraints import SAFE, UNSAFE
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.horizon import fallback_safety
from fearfield_skrl.shield.lookahead import Outcomes, risks_by_step
from fearfield_skrl.shield.probabilistic_model import MoveTables
from fearfield_skrl.shield.risk import ShieldTables
from fearfield_skrl.shield.selection import fallback_clearance

if TYPE_CHECKING:
    from fearfield_skrl.agents.shield_cfg import ShieldCfg


class OracleShieldModel:
    """Each env's true current dynamics as the shield's tables (module docstring).

    ``params`` (what a checkpoint saves) is each env's episode count: the one thing it learns as it goes.
    """

    def __init__(self, grid: Grid, cfg: ShieldCfg, num_envs: int) -> None:
        if cfg.oracle is None:
            raise ValueError(
                "model='oracle' needs cfg.oracle, the env's true dynamics: ShieldCfg.for_env(env, model='oracle') "
                "reads it, or set oracle=true_dynamics_of(env)"
            )
        dynamics = cfg.oracle
        if dynamics.landings.shape[1:3] != (grid.num_tiles, NUM_MOVES):
            raise ValueError(
                f"cfg.oracle has {dynamics.landings.shape[1]} tiles but the map has {grid.num_tiles}: it was read "
                "from another env"
            )
        self.dynamics = dynamics
        self.model = self
        """The model whose ``params`` a checkpoint saves (this object: it has no network)."""
        self.params = np.zeros(num_envs, dtype=np.int64)
        """Each env's episode index: how many of its episodes ended since its first step."""
        self.move_tables = MoveTables.none(num_envs)
        """No move classes: the oracle scores no landing (it runs no detector)."""
        if cfg.horizon == 1:
            risks = dynamics.risks(grid.hole_mask)
            self._safety = (1.0 - risks).astype(np.float32)
        else:  # R_1 .. R_k of each set of dynamics; a fallback's ties go to the shorter horizons
            by_step = [
                risks_by_step(self._outcomes_of(d), grid.hole_mask, grid.goal_mask, cfg.horizon)
                for d in range(dynamics.landings.shape[0])
            ]
            risks = np.stack([steps[-1] for steps in by_step])
            self._safety = np.stack([fallback_safety(steps, steps) for steps in by_step])
        self._risks = risks.astype(np.float32)
        self._tiers = np.where(risks > cfg.risk, UNSAFE, SAFE).astype(np.float32)
        self._predicted = dynamics.most_likely_landings()
        shape = (num_envs, grid.num_tiles, NUM_MOVES)
        self.tables = ShieldTables(
            np.zeros(shape, dtype=np.int64),
            np.zeros(shape, dtype=np.float32),
            np.zeros(shape, dtype=np.float32),
            np.zeros(shape, dtype=np.float32),
            fallback_clearance(grid.hole_moves, cfg.fallback_distance),
        )
        """The current episode's predicted tiles, tiers, safety, risks and clearance of every env (refreshed in
        place)."""
        self._current = np.full(num_envs, -1, dtype=np.int64)
        self.refresh_predictions(np.zeros(num_envs))

    def episodes_ended(self, envs: np.ndarray) -> None:
        """``envs`` (indices) ended an episode: count it, and refresh the tables of those whose next episode's
        dynamics differ."""
        if envs.size:
            self.params[envs] += 1
            self._refresh(envs)

    def outcomes(self, env: int, band: bool = False) -> Outcomes:
        """Env ``env``'s current episode's true dynamics, as the look-ahead and the model checker read them (it
        has no band: ``band`` changes nothing)."""
        return self._outcomes_of(int(self._current[env]))

    def _outcomes_of(self, d: int) -> Outcomes:
        landings, probabilities = self.dynamics.landings[d], self.dynamics.probabilities[d]
        return Outcomes(landings.copy(), probabilities.copy(), np.zeros(landings.shape, dtype=np.bool_), 0.0)

    def refresh_predictions(self, widths: np.ndarray) -> None:
        """Every env's tables for its current episode (``widths`` is ignored: the oracle has no band)."""
        self._current[:] = -1
        self._refresh(np.arange(self.params.shape[0]))

    def refresh_constraints(self, widths: np.ndarray) -> None:
        """Nothing: the oracle has no band for a width to widen."""

    def pretrain(self, widths: np.ndarray) -> None:
        """Nothing to learn: the tables are the truth from the first step."""

    def retrain(self, envs: np.ndarray, buffer: object, retrain_index: np.ndarray, widths: np.ndarray) -> None:
        """Never called: the runtime runs no Algorithm 1 for the oracle."""
        raise RuntimeError("the oracle shield never retrains (the runtime runs no Algorithm 1 for it)")

    def _refresh(self, envs: np.ndarray) -> None:
        wanted = self.dynamics.of_episodes(self.params[envs])
        changed = wanted != self._current[envs]
        for env, d in zip(envs[changed].tolist(), wanted[changed].tolist(), strict=True):
            self.tables.predicted_tiles[env] = self._predicted[d]
            self.tables.tiers[env] = self._tiers[d]
            self.tables.safety[env] = self._safety[d]
            self.tables.risks[env] = self._risks[d]
            self._current[env] = d
