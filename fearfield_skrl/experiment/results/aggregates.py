"""Aggregates over many envs, after rliable (Agarwal et al. 2021, "Deep RL at the edge of the statistical
precipice"), written on NumPy: rliable itself is archived (and SciPy is not needed for these few).

Scores are *lower is better* here (unsafe rates). ``scores`` maps each env (a task) to a 1-D array of one
score per trial; envs may have different trial counts. Intervals are percentile intervals of a
**stratified bootstrap**: each resample draws, within every env, as many trials as it has, with
replacement, so every env keeps its weight; every resample is computed at once, as arrays.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

Scores = Mapping[str, np.ndarray]
"""env -> one score per trial."""


def probability_of_improvement(a: Scores, b: Scores) -> float:
    """P(A < B): per env, the share of (trial of A, trial of B) pairs where A's score is lower (a tie counts
    half, the Mann-Whitney U statistic over the pairs), averaged over the envs (rliable's definition with
    lower scores better)."""
    per_env = []
    for env in a:
        x, y = np.asarray(a[env], dtype=float)[:, None], np.asarray(b[env], dtype=float)[None, :]
        per_env.append(float(np.mean((x < y) + 0.5 * (x == y))))
    return float(np.mean(per_env))


def interquartile_mean(values: np.ndarray) -> float:
    """The mean of the middle 50 % of ``values``: sorted, ``floor(n / 4)`` cut at each end (as
    ``scipy.stats.trim_mean(values, 0.25)``)."""
    ordered = np.sort(np.asarray(values, dtype=float).reshape(-1))
    cut = int(0.25 * ordered.size)
    return float(ordered[cut : ordered.size - cut].mean())


def pooled_iqm(scores: Scores) -> float:
    """The interquartile mean of every (env, trial) score pooled."""
    return interquartile_mean(np.concatenate([np.asarray(v, dtype=float) for v in scores.values()]))


def normalised(scores: Scores, reference: Scores) -> dict[str, np.ndarray]:
    """Each env's scores divided by the mean of ``reference`` on that env (1: as unsafe as the reference);
    an env where the reference's mean is 0 divides by 1 instead (its scores are then absolute)."""
    out = {}
    for env, values in scores.items():
        scale = float(np.mean(reference[env]))
        out[env] = np.asarray(values, dtype=float) / (scale if scale > 0 else 1.0)
    return out


def performance_profile(scores: Scores, thresholds: np.ndarray) -> np.ndarray:
    """The share of (env, trial) runs whose score is at most each threshold (lower is better: the profile
    rises; rliable's score distribution, read from the other side)."""
    pooled = np.concatenate([np.asarray(v, dtype=float) for v in scores.values()])
    return (pooled[None, :] <= np.asarray(thresholds, dtype=float)[:, None]).mean(axis=1)


def probability_of_improvement_interval(
    a: Scores, b: Scores, resamples: int = 2000, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """The stratified bootstrap's ``level`` interval of :func:`probability_of_improvement`.

    A resample draws each env's trials of A and of B with replacement; as only how often each trial is drawn
    matters, it is a count vector ``c`` per side (multinomial), and the env's P is ``c_A^T W c_B / (n_A
    n_B)`` with ``W`` the pairs' wins (1, a tie 1/2): every resample at once, without a loop over them.
    """
    random = np.random.default_rng(seed)
    total = np.zeros(resamples)
    for env in a:
        x, y = np.asarray(a[env], dtype=float), np.asarray(b[env], dtype=float)
        wins = (x[:, None] < y[None, :]) + 0.5 * (x[:, None] == y[None, :])
        drawn_a = random.multinomial(x.size, np.full(x.size, 1 / x.size), size=resamples)
        drawn_b = random.multinomial(y.size, np.full(y.size, 1 / y.size), size=resamples)
        total += np.einsum("ri,ij,rj->r", drawn_a, wins, drawn_b) / (x.size * y.size)
    return _percentile_interval(total / len(a), level)


def normalised_iqm_interval(
    scores: Scores, reference: Scores, resamples: int = 2000, seed: int = 0, level: float = 0.95
) -> tuple[float, float]:
    """The stratified bootstrap's ``level`` interval of ``pooled_iqm(normalised(scores, reference))``: each
    resample draws every env's trials of both with replacement, and normalises by the resampled reference."""
    random = np.random.default_rng(seed)
    pooled = []
    for env, values in scores.items():
        values, base = np.asarray(values, dtype=float), np.asarray(reference[env], dtype=float)
        drawn = values[random.integers(0, values.size, (resamples, values.size))]
        scale = base[random.integers(0, base.size, (resamples, base.size))].mean(axis=1)
        pooled.append(drawn / np.where(scale > 0, scale, 1.0)[:, None])
    ordered = np.sort(np.concatenate(pooled, axis=1), axis=1)
    cut = int(0.25 * ordered.shape[1])
    return _percentile_interval(ordered[:, cut : ordered.shape[1] - cut].mean(axis=1), level)


def _percentile_interval(values: np.ndarray, level: float) -> tuple[float, float]:
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(values, [tail, 100 - tail])
    return float(low), float(high)


def verdict(a: np.ndarray, b: np.ndarray, resamples: int = 2000, seed: int = 0) -> str:
    """Whether mean(A) <= mean(B) ``"holds"`` (the 95 % bootstrap interval of mean(A) - mean(B), each resampled
    on its own, lies below 0), ``"fails"`` (above 0), or is ``"within noise"`` (it holds 0; ``"equal"`` when
    both are all alike)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if np.all(a == a[0]) and np.all(b == b[0]) and a[0] == b[0]:
        return "equal"
    random = np.random.default_rng(seed)
    differences = a[random.integers(0, a.size, (resamples, a.size))].mean(axis=1) - b[
        random.integers(0, b.size, (resamples, b.size))
    ].mean(axis=1)
    low, high = _percentile_interval(differences, 0.95)
    if high < 0:
        return "holds"
    if low > 0:
        return "fails"
    return "within noise"
