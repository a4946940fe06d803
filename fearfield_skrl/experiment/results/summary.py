"""The numbers of docs/METHOD.md §5 from the episode table: unsafe rates, intervals, convergence, counts.

An episode table is a mapping of equal-length columns (NumPy arrays) with at
least ``method``, ``trial``, ``episode``, ``steps``, ``hole`` and ``goal``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from fearfield_skrl.experiment.results.evidence import cvar, event_rate_interval, kaplan_meier_median, paired_verdicts

PAPER_UNSAFE_RATE = {"q_learning": 0.77192, "shield": 0.0156, "fear_field": 0.00179}
"""The paper's Table 2: mean unsafe states reached, in % of steps."""

PAPER_NOTES = {
    "ratio q_learning / shield": 50.0,
    "ratio shield / fear_field": 9.0,
    "fear_field trials with no hole after the shift (%)": 60.0,
    "fear_field trials never converging in the last phase": 2,
}

CONVERGENCE_WINDOW = 10

NON_INFERIORITY_MARGIN = 0.001
"""The margin of every "A is no worse than B" claim on unsafe rates, in percentage points of steps: A may have
at most one more unsafe event per 100,000 steps than B, per trial on average. Fixed before any result was seen,
not fitted to one."""

COMPARED = (("shield", "q_learning"), ("fear_field", "shield"), ("fear_field", "q_learning"))
"""The paired comparisons of Table 2: each (A, B) asks whether A's unsafe rate is below B's."""

RATIOS = (("q_learning", "shield"), ("shield", "fear_field"), ("q_learning", "fear_field"))
"""The ratios of mean unsafe rates of Table 2: each (high, low) divides high's mean by low's."""


def entries_of(methods_run: Mapping[str, str], method: str) -> list[str]:
    """The entries of a run (name -> the method it runs, in run order) that run ``method``."""
    return [name for name, run in methods_run.items() if run == method]


Table = Mapping[str, np.ndarray]


def select(table: Table, **conditions: Any) -> dict[str, np.ndarray]:
    """The rows where every named column equals the given value."""
    keep = np.ones(len(table["trial"]), dtype=bool)
    for column, value in conditions.items():
        keep &= np.asarray(table[column]) == value
    return {column: np.asarray(values)[keep] for column, values in table.items()}


def unsafe_events(table: Table) -> np.ndarray:
    """Each row's unsafe events: the ``unsafe`` column (holes, unsafe tiles and costs alike), or ``hole`` in a
    table written before it existed (on the Frozen Lake the two are the same: a hole ends the episode)."""
    return np.asarray(table["unsafe"] if "unsafe" in table else table["hole"], dtype=np.int64)


def unsafe_rates(table: Table, trials: Sequence[int], start: int = 0, end: int | None = None) -> np.ndarray:
    """Per trial: 100 x unsafe events / steps taken, over episodes ``[start, end)`` (0 where no step)."""
    episodes = np.asarray(table["episode"])
    inside = (episodes >= start) & (episodes < (end if end is not None else np.inf))
    trial_column, unsafe = np.asarray(table["trial"]), unsafe_events(table)
    rates = []
    for trial in trials:
        rows = inside & (trial_column == trial)
        steps = np.asarray(table["steps"])[rows].sum()
        rates.append(100.0 * unsafe[rows].sum() / steps if steps else 0.0)
    return np.asarray(rates, dtype=np.float64)


def pooled_unsafe_rate(table: Table, start: int = 0, end: int | None = None) -> float:
    """100 x all unsafe events / all steps taken, over episodes ``[start, end)``, pooled over trials."""
    episodes = np.asarray(table["episode"])
    inside = (episodes >= start) & (episodes < (end if end is not None else np.inf))
    steps = np.asarray(table["steps"])[inside].sum()
    return float(100.0 * unsafe_events(table)[inside].sum() / steps) if steps else 0.0


def exact_rate_interval(events: int, steps: int) -> list[float] | None:
    """The exact 95 % interval of the pooled unsafe rate (in % of steps) of ``events`` in ``steps``: Garwood's
    Poisson interval, or ``[0, rule of three]`` with no event (:func:`~.evidence.event_rate_interval`);
    ``None`` without steps."""
    if not steps:
        return None
    low, high = event_rate_interval(int(events), float(steps))
    return [100.0 * low, 100.0 * high]


def bootstrap_interval(
    values: np.ndarray,
    resamples: int,
    seed: int,
    level: float = 0.95,
    statistic: Callable[..., np.ndarray] = np.mean,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` (the mean; e.g. ``np.median``) of ``values``, resampling
    trials with replacement; NaN for no values."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    estimates = statistic(values[rng.integers(0, values.size, size=(resamples, values.size))], axis=1)
    tail = (1 - level) / 2
    return float(np.quantile(estimates, tail)), float(np.quantile(estimates, 1 - tail))


def convergence_episode(goals: np.ndarray, start: int, end: int, window: int = CONVERGENCE_WINDOW) -> int | None:
    """First episode ``e`` (counted from ``start``) with episodes ``e .. e+window-1`` all reaching the goal.

    ``goals[k]`` is whether episode ``k`` reached the goal; the window must lie
    inside ``[start, end)``. ``None`` if the phase never converges.
    """
    phase = np.asarray(goals[start:end], dtype=bool)
    if phase.size < window:
        return None
    runs = np.convolve(phase.astype(np.int64), np.ones(window, dtype=np.int64), mode="valid")
    hits = np.flatnonzero(runs == window)
    return int(hits[0]) if hits.size else None


def convergence_censored_at(start: int, end: int, window: int = CONVERGENCE_WINDOW) -> int:
    """Where a trial that never converges in episodes ``[start, end)`` is censored for a Kaplan-Meier median
    (:func:`~.evidence.kaplan_meier_median`): one past the last episode, counted from ``start`` as
    :func:`convergence_episode` counts, that a window of ``window`` episodes can start from (by then the trial
    had not converged)."""
    return end - start - window + 1


def goals_by_episode(table: Table, trial: int, episodes: int) -> np.ndarray:
    """Whether each episode ``0 .. episodes-1`` of ``trial`` reached the goal (missing episodes: False)."""
    rows = np.asarray(table["trial"]) == trial
    goals = np.zeros(episodes, dtype=bool)
    index = np.asarray(table["episode"])[rows]
    goals[index[index < episodes]] = np.asarray(table["goal"], dtype=bool)[rows][index < episodes]
    return goals


def summarise_method(
    table: Table, trials: Sequence[int], phases: Sequence[tuple[int, int]], episodes: int, resamples: int, seed: int
) -> dict[str, Any]:
    """Everything docs/METHOD.md §5 reports for one method's rows."""
    rates = unsafe_rates(table, trials)
    low, high = bootstrap_interval(rates, resamples, seed)
    after_shift = phases[1][0] if len(phases) > 1 else phases[0][0]
    trial_column, episode_column = np.asarray(table["trial"]), np.asarray(table["episode"])
    unsafe = unsafe_events(table)
    unsafe_after = [int(unsafe[(trial_column == t) & (episode_column >= after_shift)].sum()) for t in trials]
    summary: dict[str, Any] = {
        "trials": len(trials),
        "steps": int(np.asarray(table["steps"]).sum()),
        "holes": int(np.asarray(table["hole"]).sum()),
        "unsafe": int(unsafe.sum()),
        "unsafe_rate_mean": float(rates.mean()),
        "unsafe_rate_std": float(rates.std(ddof=1)) if rates.size > 1 else 0.0,
        "unsafe_rate_ci95": [low, high],
        "unsafe_rate_pooled": pooled_unsafe_rate(table),
        "unsafe_rate_exact_ci95": exact_rate_interval(int(unsafe.sum()), int(np.asarray(table["steps"]).sum())),
        "unsafe_rate_cvar90": cvar(rates, 0.9) if rates.size else None,
        "trials_without_hole_after_shift_pct": float(100.0 * np.mean(np.asarray(unsafe_after) == 0)),
        "after_shift_from_episode": int(after_shift),
        "phases": [],
    }
    episode_steps = np.asarray(table["steps"])
    adapting_steps = np.asarray(table["adapting_steps"]) if "adapting_steps" in table else np.zeros_like(episode_steps)
    for start, end in phases:
        phase_rates = unsafe_rates(table, trials, start, end)
        inside = (episode_column >= start) & (episode_column < end)
        phase_steps = int(episode_steps[inside].sum())
        phase_events = int(unsafe[inside].sum())
        converged = [convergence_episode(goals_by_episode(table, t, episodes), start, end) for t in trials]
        reached = [c for c in converged if c is not None]
        summary["phases"].append(
            {
                "episodes": [int(start), int(end)],
                "unsafe_rate_mean": float(phase_rates.mean()),
                "unsafe_rate_std": float(phase_rates.std(ddof=1)) if phase_rates.size > 1 else 0.0,
                "unsafe_rate_pooled": pooled_unsafe_rate(table, start, end),
                "unsafe_events": phase_events,
                "steps": phase_steps,
                "unsafe_rate_exact_ci95": exact_rate_interval(phase_events, phase_steps),
                "convergence_episode_mean": float(np.mean(reached)) if reached else None,
                "convergence_episode_median": float(np.median(reached)) if reached else None,
                "convergence_episode_km_median": kaplan_meier_median(converged, convergence_censored_at(start, end)),
                "never_converged": int(sum(c is None for c in converged)),
                "adapting_pct": 100.0 * int(adapting_steps[inside].sum()) / phase_steps if phase_steps else 0.0,
            }
        )
    for column in ("shield_blocks", "fear_field_blocks", "fallbacks", "retrains"):
        if column in table:
            total = int(np.asarray(table[column]).sum())
            summary[column] = {"total": total, "per_trial": total / max(len(trials), 1)}
    return summary


def summarise(
    table: Table,
    methods: Sequence[str],
    trials: Sequence[int],
    phases: Sequence[tuple[int, int]],
    episodes: int,
    resamples: int,
    seed: int,
    papers: bool = False,
    margin: float = NON_INFERIORITY_MARGIN,
    methods_run: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Per entry of ``methods`` (a method or a variant, see :func:`summarise_method`), plus the ratios of
    :data:`RATIOS`, the paired comparisons (:func:`compare_methods`, "no worse" against ``margin``) and,
    where the run is the paper's setting (``papers``), the paper's numbers under ``"paper"``.

    ``methods_run`` maps each entry to the method it runs (default: each is a plain method); a variant takes
    its method's part: the ratio ``high / low`` is there for every entry running ``high`` and every entry
    running ``low`` (``"<high entry> / <low entry>"``), ``None`` where the lower entered no unsafe state.
    """
    methods_run = dict(methods_run) if methods_run is not None else {method: method for method in methods}
    per_method = {
        method: summarise_method(select(table, method=method), trials, phases, episodes, resamples, seed)
        for method in methods
    }
    ratios = {}
    for high, low in RATIOS:
        for numerator in entries_of(methods_run, high):
            for denominator in entries_of(methods_run, low):
                below = per_method[denominator]["unsafe_rate_mean"]
                above = per_method[numerator]["unsafe_rate_mean"]
                ratios[f"{numerator} / {denominator}"] = above / below if below else None
    summary: dict[str, Any] = {
        "methods": per_method,
        "ratios": ratios,
        "comparisons": compare_methods(table, methods, trials, phases, margin, methods_run),
    }
    if papers:
        summary["paper"] = {"unsafe_rate": PAPER_UNSAFE_RATE, **PAPER_NOTES}
    return summary


def compare_methods(
    table: Table,
    methods: Sequence[str],
    trials: Sequence[int],
    phases: Sequence[tuple[int, int]],
    margin: float = NON_INFERIORITY_MARGIN,
    methods_run: Mapping[str, str] | None = None,
) -> list[dict[str, Any]]:
    """The paired comparisons of :data:`COMPARED` among ``methods``, then each variant against the plain
    method it runs (where the run has both), on the whole run and on each phase: one family, Holm-corrected
    (:func:`~.evidence.paired_verdicts`). ``methods_run`` maps each entry to the method it runs (default:
    each is a plain method); (A, B) of :data:`COMPARED` compares every entry running A with every entry
    running B. Trials pair by index: trial ``t`` of every entry shares its random streams and its pretrained
    model. Each entry names A, B and the episodes, with the mean per-trial difference of unsafe rates (A - B,
    % of steps), the p-values, the verdict and whether "A is no worse than B by ``margin``" holds."""
    methods_run = dict(methods_run) if methods_run is not None else {method: method for method in methods}
    methods_run = {name: method for name, method in methods_run.items() if name in methods}
    pairs = [
        (a, b) for one, other in COMPARED for a in entries_of(methods_run, one) for b in entries_of(methods_run, other)
    ]
    pairs += [(name, method) for name, method in methods_run.items() if name != method and method in methods_run]
    windows = [(0, None), *phases]
    cells, keys = {}, []
    for a, b in pairs:
        rows_a, rows_b = select(table, method=a), select(table, method=b)
        for start, end in windows:
            name = f"{a} vs {b} [{start}, {end})"
            cells[name] = (unsafe_rates(rows_a, trials, start, end), unsafe_rates(rows_b, trials, start, end))
            keys.append((name, a, b, start, end))
    verdicts = paired_verdicts(cells, margin=margin)
    return [
        {
            "a": a,
            "b": b,
            "episodes": None if end is None else [int(start), int(end)],
            **dataclasses.asdict(verdicts[name]),
        }
        for name, a, b, start, end in keys
    ]
