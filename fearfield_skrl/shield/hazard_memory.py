"""Hazard memory: the unsafe outcomes the shield has seen, as evidence against the model's risk.

An action that led from a tile to an unsafe landing is direct evidence, whatever the model says. With
``cfg.hazard_memory``, each trial keeps per (tile, action) the visits ``n`` and the unsafe outcomes ``f`` seen
since its model last changed (:func:`forget` empties a trial's memory at its retrain; with
``cfg.hazard_forgets="changed"`` only where the retrain changed the predicted landing, and with ``"alarm"``
also all of it when an alarm starts adapting: :func:`forget_started`), and combines them with
the model's risk ``R`` of that (tile, action) (:mod:`~fearfield_skrl.shield.risk`; 0 or 1 for the regression
model) as a Beta posterior on the action's true risk ``theta``:

- the prior is ``Beta(m p0, m (1 - p0))``, of mean ``p0 = clip(R, PRIOR_FLOOR, PRIOR_CEILING)`` and strength
  ``m = cfg.hazard_prior_strength`` pseudo-visits (the floor and ceiling keep the regression model's 0 and 1
  from being certainties no evidence could move);
- the posterior is ``Beta(m p0 + f, m (1 - p0) + n - f)``;
- the action is a *hazard* where ``f >= 1`` and the posterior probability that ``theta`` exceeds both the
  shield's bound and the model's own risk, ``P(theta > max(delta, p0))``, is above ``cfg.hazard_confidence``
  (``delta = cfg.risk``). Without an unsafe outcome nothing is a hazard.

With the defaults (``m = 10``, confidence 0.95, ``delta = 0.05``) an action the model calls safe (``R = 0``)
that failed on each of its visits is a hazard from its third failure, and one failure of an action whose
learnt slip risk is 0.1 is not (``tests/shield/test_hazard_memory.py`` computes both posteriors by hand).

A hazard is blocked as a tier of its own, :data:`HAZARD` (between the hole's 0 and the band's 0.5): its
tier and its safety (what ranks a fallback's candidates) are lowered to at most :data:`HAZARD`, so it runs
only in a fallback where nothing ranks higher, and a blocked hazard is counted in ``hazard_blocks`` and
takes the shield's penalty. :func:`apply_hazards` is the one place the rule is applied; the agents' and the
compiled engine's ``act_kernel`` and the mask wrappers' kernels call it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fearfield_skrl.compiled import kernel
from fearfield_skrl.shield.constraints import UNSAFE

HAZARD = 0.25
"""The tier (and the highest safety) of an action the evidence says is unsafe."""
PRIOR_FLOOR = 0.01
"""The lowest prior mean: a model's risk of 0 counts as 1 %."""
PRIOR_CEILING = 0.99
"""The highest prior mean: a model's risk of 1 counts as 99 %."""


class HazardMemory(NamedTuple):
    """Each trial's visits and unsafe outcomes per (tile, action) since its model last changed, int64
    ``(E, S, A)`` (``(E, 0, 0)``: hazard memory off)."""

    visits: np.ndarray
    failures: np.ndarray

    @classmethod
    def zeros(cls, num_envs: int, num_tiles: int, num_actions: int) -> HazardMemory:
        """An empty memory of ``num_envs`` trials (``num_tiles = 0``: off)."""
        shape = (num_envs, num_tiles, num_actions if num_tiles else 0)
        return cls(np.zeros(shape, dtype=np.int64), np.zeros(shape, dtype=np.int64))


class HazardSettings(NamedTuple):
    """The rule's settings (module docstring)."""

    strength: float
    """``m``, the prior's pseudo-visits."""
    confidence: float
    """The posterior probability above which an action is a hazard."""
    risk: float
    """delta, the shield's bound on an action's risk."""

    @classmethod
    def of(cls, cfg: object) -> HazardSettings:
        """The settings of a ``ShieldCfg``."""
        return cls(float(cfg.hazard_prior_strength), float(cfg.hazard_confidence), float(cfg.risk))  # type: ignore[attr-defined]


class HazardForgetting(NamedTuple):
    """When a shield's hazard memory forgets (``cfg.hazard_forgets``), decided here once for everyone who reads
    it: the runtime's retrain and the record kernel's settings."""

    changed_only_at_retrain: bool
    """A retrain empties only the (tile, action)s whose predicted landing it changed (:func:`forget`)."""
    at_alarm: bool
    """An alarm that starts a trial's adapting empties its memory (:func:`forget_started`)."""

    @classmethod
    def of(cls, cfg: object) -> HazardForgetting:
        """The rule of a ``ShieldCfg`` (both False without hazard memory or without a shield)."""
        on = bool(cfg.hazard_memory) and cfg.method != "q_learning"  # type: ignore[attr-defined]
        rule = cfg.hazard_forgets  # type: ignore[attr-defined]
        return cls(on and rule in ("changed", "alarm"), on and rule == "alarm")


@kernel
def beta_continued_fraction(x: float, a: float, b: float) -> float:
    """The continued fraction of the regularized incomplete beta function (modified Lentz), for
    ``x < (a + 1) / (a + b + 2)``."""
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    value = d
    for m in range(1, 500):
        even = m * (b - m) * x / ((a + 2 * m - 1.0) * (a + 2 * m))
        d = 1.0 + even * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + even / c
        c = c if abs(c) > tiny else tiny
        value *= d * c
        odd = -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1.0))
        d = 1.0 + odd * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + odd / c
        c = c if abs(c) > tiny else tiny
        step = d * c
        value *= step
        if abs(step - 1.0) < 1e-15:
            break
    return value


@kernel
def beta_survival(x: float, a: float, b: float) -> float:
    """``P(X > x)`` for ``X ~ Beta(a, b)`` (``a, b > 0``): one minus the regularized incomplete beta function
    ``I_x(a, b)``."""
    if x <= 0.0:
        return 1.0
    if x >= 1.0:
        return 0.0
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    front = math.exp(log_front)
    if x < (a + 1.0) / (a + b + 2.0):
        return 1.0 - front * beta_continued_fraction(x, a, b) / a
    return front * beta_continued_fraction(1.0 - x, b, a) / b


@kernel
def prior_mean(model_risk: float) -> float:
    """``p0``: the model's risk clipped to ``[PRIOR_FLOOR, PRIOR_CEILING]``."""
    return min(max(model_risk, PRIOR_FLOOR), PRIOR_CEILING)


@kernel
def is_hazard(model_risk: float, visits: int, failures: int, settings: HazardSettings) -> bool:
    """Whether the evidence says the action is unsafe: ``f >= 1`` and ``P(theta > max(delta, p0)) >
    confidence`` under the posterior ``Beta(m p0 + f, m (1 - p0) + n - f)`` (module docstring)."""
    if failures < 1:
        return False
    p0 = prior_mean(model_risk)
    a = settings.strength * p0 + failures
    b = settings.strength * (1.0 - p0) + (visits - failures)
    return beta_survival(max(settings.risk, p0), a, b) > settings.confidence


@kernel
def apply_hazards(
    memory: HazardMemory,
    settings: HazardSettings,
    tiles: np.ndarray,
    tier_rows: np.ndarray,
    safety_rows: np.ndarray,
    risks: np.ndarray,
) -> None:
    """Lower the tier and the safety of each env's hazards at its tile to at most :data:`HAZARD`, in place
    (``tier_rows`` and ``safety_rows`` ``(E, A)``, ``risks`` the model's ``(E, S, A)``); a tier already 0
    stays 0 (the model blocks it). Nothing changes with the memory off."""
    if memory.visits.shape[1] == 0:
        return
    for e in range(tiles.shape[0]):
        tile = tiles[e]
        for a in range(tier_rows.shape[1]):
            if tier_rows[e, a] == UNSAFE:
                continue
            if is_hazard(risks[e, tile, a], memory.visits[e, tile, a], memory.failures[e, tile, a], settings):
                tier_rows[e, a] = min(tier_rows[e, a], HAZARD)
                safety_rows[e, a] = min(safety_rows[e, a], HAZARD)


@kernel
def remember(
    memory: HazardMemory, tiles: np.ndarray, actions: np.ndarray, unsafe: np.ndarray, observing: np.ndarray
) -> None:
    """Count each observing env's visit of (tile, action) and whether it was unsafe (a no-op when off)."""
    if memory.visits.shape[1] == 0:
        return
    for e in range(tiles.shape[0]):
        if observing[e]:
            memory.visits[e, tiles[e], actions[e]] += 1
            memory.failures[e, tiles[e], actions[e]] += unsafe[e]


@kernel
def forget_started(memory: HazardMemory, was_adapting: np.ndarray, adapting: np.ndarray) -> None:
    """Empty the memory of the trials whose adapting started on this step (``cfg.hazard_forgets="alarm"``; a
    no-op when off)."""
    if memory.visits.shape[1] == 0:
        return
    for e in range(adapting.shape[0]):
        if adapting[e] and not was_adapting[e]:
            memory.visits[e] = 0
            memory.failures[e] = 0


def forget(memory: HazardMemory, envs: np.ndarray, changed: np.ndarray | None = None) -> None:
    """Empty the memory of the trials ``envs`` (their model just changed): all of it, or with ``changed``
    (``(len(envs), S, A)`` bool, ``cfg.hazard_forgets="changed"``) only the (tile, action)s where it is True."""
    if changed is None:
        memory.visits[envs] = 0
        memory.failures[envs] = 0
        return
    if memory.visits.shape[1] == 0:
        return
    for row, env in enumerate(envs):
        memory.visits[env][changed[row]] = 0
        memory.failures[env][changed[row]] = 0
