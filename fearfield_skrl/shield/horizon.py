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
- the safety ``1 - R'`` ranks a fallback's candidates, so where every action is blocked the one least likely
  to reach an unsafe tile within ``k`` steps runs (the regression model's one-step fallback ranks by tier).

With ``k = 1`` the models keep their own one-step tables (the paper's rule for the regression model), which
these equal for ``k = 1`` (``tests/shield/test_horizon.py``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fearfield_skrl.shield.constraints import FEAR_FIELD, SAFE, UNSAFE
from fearfield_skrl.shield.grid import Grid
from fearfield_skrl.shield.lookahead import Outcomes, risks_of
from fearfield_skrl.shield.risk import ShieldTables

OutcomesOf = Callable[[int, bool], Outcomes]
"""A model's outcomes of env ``e``, with its band (``True``) or as it is (``False``)."""


def horizon_tiers(model_risks: np.ndarray, band_risks: np.ndarray, risk: float) -> np.ndarray:
    """The tiers of one env's ``(S, A)`` k-step risks of the model and of its band (the module docstring)."""
    tiers = np.where(band_risks > risk, FEAR_FIELD, SAFE)
    return np.where(model_risks > risk, UNSAFE, tiers).astype(np.float32)


class HorizonTables:
    """One model's k-step tables between refreshes: each env's ``R`` and ``R'`` as last computed, and what they
    were computed from, so that a refresh recomputes only the envs whose model or band changed. While a trial
    adapts its band's width moves on every step; the other trials' tables stay as they are."""

    def __init__(self) -> None:
        self._horizon: int | None = None
        self._model_inputs = np.zeros(0)
        self._band_inputs = np.zeros(0)
        self._model_risks = np.zeros((0, 0, 0))
        self._band_risks = np.zeros((0, 0, 0))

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
            self._model_risks = np.zeros(tables.tiers.shape)
            self._band_risks = np.zeros(tables.tiers.shape)
            model_changed = band_changed = np.ones(num_envs, dtype=bool)
        else:
            model_changed = changed_rows(self._model_inputs, model_inputs)
            band_changed = model_changed | changed_rows(self._band_inputs, band_inputs)
        for env in np.flatnonzero(band_changed):
            if model_changed[env]:
                self._model_risks[env] = risks_of(outcomes_of(env, False), grid.hole_mask, grid.goal_mask, horizon)
            banded = outcomes_of(env, True)
            no_band = banded.budget <= 0.0
            band = self._model_risks[env] if no_band else risks_of(banded, grid.hole_mask, grid.goal_mask, horizon)
            self._band_risks[env] = band
        self._horizon = horizon
        self._model_inputs, self._band_inputs = np.array(model_inputs), np.array(band_inputs)
        tables.tiers[:] = horizon_tiers(self._model_risks, self._band_risks, risk)
        tables.safety[:] = 1.0 - self._band_risks
        tables.risks[:] = self._model_risks


def changed_rows(before: np.ndarray, now: np.ndarray) -> np.ndarray:
    """Which rows (envs) of ``now`` differ from ``before``, an array of the same shape."""
    return np.any((before != np.asarray(now)).reshape(before.shape[0], -1), axis=1)
