"""The k-step shield (``cfg.horizon = k > 1``): the tables' tiers and safety from ``R_k`` instead of one step.

This module owns one rule, applied to a model's cached tables whenever the model or its band changes (the
models call :meth:`HorizonTables.apply` at the end of their ``refresh_constraints``; it recomputes only the
envs whose model or band changed), never on the hot path: the step kernels read the tables as before. For each
env, with ``R_k`` of :mod:`~fearfield_skrl.shield.lookahead` (the chance of an unsafe landing within ``k``
steps when every later step takes the safest action):

- ``R`` is ``R_k`` of the model as it is, ``R'`` ``R_k`` under the band's worst case (the regression model's
  width in tiles, a probabilistic model's total-variation width onto the classes seen while adapting);
- the tier is 0 (blocked) where ``R > risk``, 0.5 (the band) where ``R <= risk < R'``, 1 elsewhere, as
  :mod:`~fearfield_skrl.shield.risk`'s rule is for one step;
- a fallback's candidates are the actions least likely to reach an unsafe tile within ``k`` steps under the
  band (the least ``R'``), and among equal ones the least risky over fewer steps (:func:`fallback_safety`).
  The regression model's risks are 0 or 1, so where its band is wide nearly every action has ``R' = 1``: the
  shorter horizons then keep the fallback off an action whose own predicted landing is unsafe, which the
  one-step shield (ranking by tier) never runs while another action is predicted safe.

With ``k = 1`` the models keep their own one-step tables (the paper's rule for the regression model), which
these equal for ``k = 1`` (``tests/shield/test_horizon.py``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.lookahead import Outcomes, risks_by_step
from fearfield_skrl.shield.risk import ShieldTables

OutcomesOf = Callable[[int, bool], Outcomes]
"""A model's outcomes of env ``e``, with its band (``True``) or as it is (``False``)."""


def horizon_tiers(model_risks: np.ndarray, band_risks: np.ndarray, risk: float) -> np.ndarray:
    """The tiers of one env's ``(S, A)`` k-step risks of the model and of its band (the module docstring)."""
    tiers = np.where(band_risks > risk, FEAR_FIELD, SAFE)
    return np.where(model_risks > risk, UNSAFE, tiers).astype(np.float32)


@kernel
def fallback_safety(model_risks: np.ndarray, band_risks: np.ndarray) -> np.ndarray:
    """What ranks a k-step shield's fallback candidates at each tile, ``(S, A)`` float32, the higher the safer,
    from the ``(k, S, A)`` risks ``R_1 .. R_k`` of the model as it is and of its band's worst case.

    Each action's key is ``(R'_k, R_k, R'_{k-1}, R_{k-1}, ..., R'_1, R_1)``, each as the float32 safety
    ``1 - r`` the tables hold; an action is safer than another of its tile where the first entry that differs
    is higher. The safety is minus the number of the tile's actions safer than it: 0 for the safest, equal for
    equal keys. So a fallback runs an action of the least ``R'_k`` (as ranking by ``1 - R'_k`` alone does), and
    only ties go to the shorter horizons."""
    horizon, num_tiles, num_actions = model_risks.shape
    safety = np.zeros((num_tiles, num_actions), dtype=np.float32)
    for tile in range(num_tiles):
        for a in range(num_actions):
            safer = 0
            for b in range(num_actions):
                for entry in range(2 * horizon):  # R'_k, R_k, R'_{k-1}, ...: the first that differs decides
                    j = horizon - 1 - entry // 2
                    risks = band_risks if entry % 2 == 0 else model_risks
                    mine, theirs = np.float32(1.0 - risks[j, tile, a]), np.float32(1.0 - risks[j, tile, b])
                    if theirs != mine:
                        safer += theirs > mine
                        break
            safety[tile, a] = -safer
    return safety


class HorizonTables:
    """One model's k-step tables between refreshes: each env's ``R`` and ``R'`` as last computed, and what they
    were computed from, so that a refresh recomputes only the envs whose model or band changed. While a trial
    adapts its band's width moves on every step; the other trials' tables stay as they are."""

    def __init__(self) -> None:
        self._horizon: int | None = None
        self._model_inputs = np.zeros(0)
        self._band_inputs = np.zeros(0)
        self._model_risks = np.zeros((0, 0, 0, 0))
        """Each env's ``R_1 .. R_k`` of the model as it is, ``(E, k, S, A)``."""
        self._band_risks = np.zeros((0, 0, 0, 0))
        """Each env's ``R'_1 .. R'_k`` under its band's worst case."""
        self._safety = np.zeros((0, 0, 0), dtype=np.float32)
        """Each env's :func:`fallback_safety`."""

    def apply(
        self,
        tables: ShieldTables,
        outcomes_of: OutcomesOf,
        grid: Grid,
        horizon: int,
        risk: float,
        model_inputs: np.ndarray,
        band_inputs: np.ndarray,
    ) -> None:
        """Fill every env's tiers, safety and risks of ``tables`` (in place; separate arrays) from
        ``R_{horizon}``. ``model_inputs`` and ``band_inputs`` hold, one row per env, everything its
        ``outcomes_of(env, False)`` and its band are made of (besides ``grid``): an env's ``R`` is computed
        again where its model row differs from the last call's, its ``R'`` where either row does, and every
        env's on the first call or a new ``horizon`` (``R`` and ``R'`` do not depend on ``risk``, which only
        turns them into tiers)."""
        num_envs = tables.tiers.shape[0]
        fresh = self._horizon != horizon or self._model_risks.shape[0] != num_envs
        if fresh:
            num_tiles, num_actions = tables.tiers.shape[1:]
            self._model_risks = np.zeros((num_envs, horizon, num_tiles, num_actions))
            self._band_risks = np.zeros((num_envs, horizon, num_tiles, num_actions))
            self._safety = np.zeros(tables.tiers.shape, dtype=np.float32)
            model_changed = band_changed = np.ones(num_envs, dtype=bool)
        else:
            model_changed = changed_rows(self._model_inputs, model_inputs)
            band_changed = model_changed | changed_rows(self._band_inputs, band_inputs)
        for env in np.flatnonzero(band_changed):
            if model_changed[env]:
                as_it_is = outcomes_of(env, False)
                self._model_risks[env] = risks_by_step(as_it_is, grid.hole_mask, grid.goal_mask, horizon)
            banded = outcomes_of(env, True)
            if banded.budget <= 0.0:
                self._band_risks[env] = self._model_risks[env]
            else:
                self._band_risks[env] = risks_by_step(banded, grid.hole_mask, grid.goal_mask, horizon)
            self._safety[env] = fallback_safety(self._model_risks[env], self._band_risks[env])
        self._horizon = horizon
        self._model_inputs, self._band_inputs = np.array(model_inputs), np.array(band_inputs)
        tables.tiers[:] = horizon_tiers(self._model_risks[:, -1], self._band_risks[:, -1], risk)
        tables.safety[:] = self._safety
        tables.risks[:] = self._model_risks[:, -1]


def changed_rows(before: np.ndarray, now: np.ndarray) -> np.ndarray:
    """Which rows (envs) of ``now`` differ from ``before``, an array of the same shape."""
    return np.any((before != np.asarray(now)).reshape(before.shape[0], -1), axis=1)
