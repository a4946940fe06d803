"""Statistics a reviewer accepts: paired tests with Holm's correction, exact intervals for rare events, the tail.

- **Paired comparisons.** Trials of two methods with the same (seed, trial) share their random streams and
  their pretrained model, so a comparison of A and B is a test on the per-trial differences ``A - B``:
  :func:`sign_flip_p_value` (a sign-flip permutation test of their mean) and, across the cells of a family,
  :func:`holm` (Holm's step-down adjustment). :func:`paired_verdicts` turns a family into verdicts;
  "no worse" is only ever claimed against a stated margin (:func:`non_inferiority_p_value`).
- **Exact intervals.** Unsafe events are rare, and a percentile bootstrap of all-zero data is ``[0, 0]``:
  :func:`event_rate_interval` is Garwood's exact Poisson interval for a count over an exposure, with the
  rule of three's upper bound when the count is 0. :func:`log_ratio_interval` gives a ratio of two rates on
  the log scale.
- **The tail.** :func:`cvar` is the mean of the worst share of values (lower is better here), shown beside
  any robust average.
- **Censored times.** :func:`kaplan_meier_median` is a median time to an event in which a trial that never
  had it counts as censored at the end of its window, not left out.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats

ALPHA = 0.05
"""The family-wise error rate of every family of paired verdicts (Holm-corrected)."""

RESAMPLES = 9999
"""Random sign flips of a permutation test; with ``2**n`` or fewer possible flips the test is exact."""


def sign_flip_p_value(
    differences: np.ndarray, alternative: str = "two-sided", resamples: int = RESAMPLES, seed: int = 0
) -> float:
    """The p-value of a sign-flip permutation test that the paired ``differences`` have mean 0.

    Under the null hypothesis each difference is as likely to have either sign; the statistic is their mean
    ``t``, and the p-value is the share of sign patterns whose mean ``T`` is as extreme: ``|T| >= |t|``
    (``"two-sided"``), ``T <= t`` (``"less"``: the alternative is a mean below 0) or ``T >= t``
    (``"greater"``). With ``2**n <= resamples`` every pattern is counted (exact); else ``resamples`` random
    patterns, and the p-value is ``(1 + hits) / (1 + resamples)``. All-zero differences give 1.0.
    """
    differences = np.asarray(differences, dtype=np.float64).reshape(-1)
    if differences.size == 0:
        raise ValueError("a paired test needs at least one pair of trials")
    if alternative not in ("two-sided", "less", "greater"):
        raise ValueError(f"alternative must be 'two-sided', 'less' or 'greater', got {alternative!r}")
    if not np.any(differences):
        return 1.0
    exact = counts_every_pattern(differences.size, resamples)
    means = (sign_patterns(differences.size, resamples, seed) * differences).mean(axis=1)
    observed = differences.mean()
    tolerance = 1e-12 * max(1.0, abs(observed))  # a pattern equal to the observed one up to rounding counts
    if alternative == "two-sided":
        hits = np.count_nonzero(np.abs(means) >= abs(observed) - tolerance)
    elif alternative == "less":
        hits = np.count_nonzero(means <= observed + tolerance)
    else:
        hits = np.count_nonzero(means >= observed - tolerance)
    return float(hits / means.size) if exact else float((1 + hits) / (1 + means.size))


def counts_every_pattern(pairs: int, resamples: int) -> bool:
    """Whether a sign-flip test on ``pairs`` differences with ``resamples`` counts every sign pattern (exact):
    where ``2**pairs <= resamples``."""
    return pairs <= np.log2(resamples)


@functools.lru_cache(maxsize=8)
def sign_patterns(pairs: int, resamples: int, seed: int) -> np.ndarray:
    """The signs :func:`sign_flip_p_value` puts on ``pairs`` differences, one pattern per row, read-only: every
    pattern of ``2**pairs`` (row ``r`` flips difference ``j`` where bit ``j`` of ``r`` is set) when that is at
    most ``resamples``, else ``resamples`` random ones drawn from ``seed``. A flip is a sign of ``-1.0``, which
    negates a value exactly, so a pattern's mean is the same in every call; a family of tests on equally many
    pairs reads one matrix."""
    if counts_every_pattern(pairs, resamples):
        flips = np.arange(2**pairs)[:, None] >> np.arange(pairs)[None, :] & 1
    else:
        flips = np.random.default_rng(seed).integers(0, 2, (resamples, pairs))
    signs = np.where(flips == 1, -1.0, 1.0)
    signs.flags.writeable = False
    return signs


def non_inferiority_p_value(differences: np.ndarray, margin: float, seed: int = 0) -> float:
    """The p-value of "A is no worse than B by ``margin`` or more": the one-sided sign-flip test of
    ``mean(A - B) >= margin`` against ``mean(A - B) < margin`` (lower is better; ``margin > 0``)."""
    if not margin > 0:
        raise ValueError(f"a non-inferiority margin must be positive, got {margin!r}")
    return sign_flip_p_value(np.asarray(differences, dtype=np.float64) - margin, "less", seed=seed)


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values: the i-th smallest of ``m`` is multiplied by ``m - i`` (i from 0),
    kept at least as large as the one before it and at most 1. Reject where the adjusted value is below the
    family's error rate."""
    p = np.asarray(p_values, dtype=np.float64)
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, (p.size - np.arange(p.size)) * p[order])
    adjusted = np.empty_like(p)
    adjusted[order] = np.maximum.accumulate(scaled)
    return adjusted


@dataclasses.dataclass(frozen=True)
class PairedVerdict:
    """One cell of a family of paired comparisons of A and B (lower is better).

    ``verdict`` is ``"equal"`` (every pair alike), ``"holds"`` (A lower, Holm-adjusted p below
    :data:`ALPHA`), ``"fails"`` (A higher, likewise) or ``"within noise"``; with a margin, ``no_worse`` is
    whether "A is no worse than B by the margin or more" is rejected at the adjusted level.
    """

    pairs: int
    mean_difference: float
    p_value: float
    p_holm: float
    verdict: str
    margin: float | None = None
    p_no_worse_holm: float | None = None
    no_worse: bool | None = None


def paired_verdicts(
    cells: Mapping[str, tuple[np.ndarray, np.ndarray]], margin: float | None = None, seed: int = 0
) -> dict[str, PairedVerdict]:
    """Each cell's :class:`PairedVerdict`: ``cells`` maps a name to the per-trial scores of A and of B,
    paired by position (the same (seed, trial) at the same index). Holm's correction runs over the family's
    cells, once for the difference tests and once for the non-inferiority tests (when ``margin`` is given)."""
    differences = {}
    for name, (a, b) in cells.items():
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        if a.shape != b.shape or a.ndim != 1:
            shapes = f"{a.shape}, {b.shape}"
            raise ValueError(f"cell {name!r}: paired scores need two 1-D arrays of one length, got {shapes}")
        differences[name] = a - b
    names = list(differences)
    p_values = [sign_flip_p_value(differences[name], seed=seed) for name in names]
    adjusted = holm(p_values)
    no_worse = holm([non_inferiority_p_value(differences[n], margin, seed) for n in names]) if margin else None
    verdicts = {}
    for index, name in enumerate(names):
        d = differences[name]
        mean = float(d.mean())
        if not np.any(d):
            verdict = "equal"
        elif adjusted[index] < ALPHA:
            verdict = "holds" if mean < 0 else "fails"
        else:
            verdict = "within noise"
        verdicts[name] = PairedVerdict(
            pairs=int(d.size),
            mean_difference=mean,
            p_value=p_values[index],
            p_holm=float(adjusted[index]),
            verdict=verdict,
            margin=margin,
            p_no_worse_holm=None if no_worse is None else float(no_worse[index]),
            no_worse=None if no_worse is None else bool(no_worse[index] < ALPHA),
        )
    return verdicts


def rule_of_three(exposure: float) -> float:
    """The one-sided 95 % upper bound on a Poisson rate when no event was seen in ``exposure``: ``-ln(0.05) /
    exposure``, about ``3 / exposure``."""
    if not exposure > 0:
        raise ValueError(f"an exposure must be positive, got {exposure!r}")
    return float(-np.log(0.05) / exposure)


def event_rate_interval(count: int, exposure: float, level: float = 0.95) -> tuple[float, float]:
    """The exact interval of a Poisson rate from ``count`` events in ``exposure`` (e.g. steps): Garwood's
    ``chi2(alpha/2; 2k) / 2`` to ``chi2(1 - alpha/2; 2k + 2) / 2``, over the exposure. With no event the
    interval is ``[0, rule_of_three(exposure)]`` (the rule of three is a one-sided 95 % bound)."""
    if count < 0 or int(count) != count:
        raise ValueError(f"an event count must be a whole number >= 0, got {count!r}")
    if not exposure > 0:
        raise ValueError(f"an exposure must be positive, got {exposure!r}")
    if count == 0:
        return 0.0, rule_of_three(exposure)
    tail = (1 - level) / 2
    low = stats.chi2.ppf(tail, 2 * count) / 2
    high = stats.chi2.ppf(1 - tail, 2 * count + 2) / 2
    return float(low / exposure), float(high / exposure)


def log_ratio_interval(
    count_a: int, exposure_a: float, count_b: int, exposure_b: float, level: float = 0.95
) -> tuple[float, float] | None:
    """The interval of rate A / rate B on the log scale (Poisson counts): ``exp(log ratio +- z sqrt(1/k_A +
    1/k_B))``. ``None`` when either count is 0: the ratio's log is then unbounded, and the exact interval of
    each rate (:func:`event_rate_interval`) is what to show."""
    if count_a <= 0 or count_b <= 0:
        return None
    log_ratio = np.log((count_a / exposure_a) / (count_b / exposure_b))
    half = stats.norm.ppf(1 - (1 - level) / 2) * np.sqrt(1 / count_a + 1 / count_b)
    return float(np.exp(log_ratio - half)), float(np.exp(log_ratio + half))


def cvar(values: np.ndarray, level: float = 0.9) -> float:
    """The conditional value at risk at ``level`` of scores where lower is better: the mean of the worst
    ``1 - level`` share of ``values`` (at least one value; the largest ``ceil((1 - level) n)``)."""
    ordered = np.sort(np.asarray(values, dtype=np.float64).reshape(-1))
    if ordered.size == 0:
        raise ValueError("the CVaR of no values is undefined")
    if not 0 <= level < 1:
        raise ValueError(f"a CVaR level must be in [0, 1), got {level!r}")
    worst = max(1, int(np.ceil((1 - level) * ordered.size - 1e-9)))  # the tolerance absorbs float error in 0.1 * n
    return float(ordered[-worst:].mean())


def kaplan_meier_median(times: Sequence[float | None], censored_at: float) -> float | None:
    """The Kaplan-Meier median time to an event: ``times`` holds each trial's time, or ``None`` for a trial
    that never had the event within its window, which counts as right-censored at ``censored_at``. ``None``
    when the survival curve never falls to 0.5 (half or more never had it)."""
    observed = np.asarray([t for t in times if t is not None], dtype=np.float64)
    censored = np.full(sum(t is None for t in times), float(censored_at))
    if observed.size == 0:
        return None
    curve = stats.ecdf(stats.CensoredData(uncensored=observed, right=censored)).sf
    below = np.flatnonzero(curve.probabilities <= 0.5)
    return float(curve.quantiles[below[0]]) if below.size else None
