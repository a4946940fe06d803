"""Table 2 beside the paper's numbers, and the shift diagnostics table, as Markdown (no matplotlib)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from fearfield_skrl.agents.shield_cfg import ShieldCfg
from fearfield_skrl.experiment.results.evidence import ALPHA
from fearfield_skrl.experiment.results.summary import PAPER_UNSAFE_RATE

LABELS = {"q_learning": "Q-learning", "shield": "Shield", "fear_field": "Fear Field"}


def label(name: str) -> str:
    """What the tables and figures call an entry of a run's methods: a method's label, a variant's own name."""
    return LABELS.get(name, name)


def _percent(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.5f} %"


def _pooled(rate: float, interval: Sequence[float] | None) -> str:
    """A pooled rate with its exact interval, in % of steps."""
    if interval is None:
        return f"{rate:.5f} %"
    return f"{rate:.5f} % [{interval[0]:.5f}, {interval[1]:.5f}]"


def _ratio(value: float | None) -> str:
    return "undefined (no holes)" if value is None else f"{value:.1f}x"


PAPER_RATIOS = {"q_learning / shield": "~50x", "shield / fear_field": "~9x", "q_learning / fear_field": "~431x"}
"""The ratios of the paper's Table 2 means, as the paper rounds them."""


def shield_model_of(agent: Mapping[str, Any]) -> dict[str, Any]:
    """``summary.json``'s ``shield_model``: the model the shielded methods ran on, and its risk level."""
    defaults = {f.name: f.default for f in dataclasses.fields(ShieldCfg)}
    return {name: agent.get(name, defaults[name]) for name in ("model", "risk")}


def render_table2(summary: Mapping[str, Any]) -> str:
    """Table 2 and the other numbers of the method's metrics; beside the paper's only where the summary
    carries them (``summary["paper"]``: the run is the paper's setting), else no paper column or line. A run on
    a probabilistic model says so in the title (``summary["shield_model"]``)."""
    methods = summary["methods"]
    papers = "paper" in summary
    paper_column = (" paper |", " --- |") if papers else ("", "")
    title = "Table 2: unsafe states reached" if papers else "Unsafe states reached (this config, not the paper's)"
    model = summary.get("shield_model", {"model": "regression"})
    if model["model"] != "regression":  # the methods' names are the paper's, their model is not
        title += f"; the shielded methods on the {model['model']} model at risk {model['risk']}"
    lines = [
        f"## {title} (% of steps)",
        "",
        "| method | mean ± std over trials | 95% bootstrap CI | CVaR 90 % of trials | pooled [exact 95 % CI] |"
        + paper_column[0],
        "| --- | --- | --- | --- | --- |" + paper_column[1],
    ]
    for method, stats in methods.items():
        low, high = stats["unsafe_rate_ci95"]
        paper = f" {_percent(PAPER_UNSAFE_RATE.get(method))} |" if papers else ""
        lines.append(
            f"| {label(method)} | {stats['unsafe_rate_mean']:.5f} ± {stats['unsafe_rate_std']:.5f} % "
            f"| [{low:.5f}, {high:.5f}] % | {_percent(stats['unsafe_rate_cvar90'])} "
            f"| {_pooled(stats['unsafe_rate_pooled'], stats['unsafe_rate_exact_ci95'])} |" + paper
        )
    lines += render_variants(summary.get("variants", {}))
    lines += render_ratios(summary["ratios"], list(methods), papers)
    lines += [
        "",
        "## Per phase",
        "",
        "The pooled rate's exact interval is Garwood's Poisson interval of the phase's unsafe events over its "
        "steps, or [0, rule of three] with none. The Kaplan–Meier median counts a trial that never converged as "
        "censored at the phase's end; the mean and median are over the converged trials only.",
        "",
        "| method | episodes | unsafe rate (mean ± std) | unsafe events / steps | pooled [exact 95 % CI] "
        "| convergence episode: Kaplan–Meier median (mean / median of the converged) | never converged |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for method, stats in methods.items():
        for phase in stats["phases"]:
            start, end = phase["episodes"]
            mean, median = phase["convergence_episode_mean"], phase["convergence_episode_median"]
            km_median = phase.get("convergence_episode_km_median")
            converged = "n/a" if mean is None else f"{mean:.1f} / {median:.0f}"
            converged = f"{'none' if km_median is None else f'{km_median:.0f}'} ({converged})"
            lines.append(
                f"| {label(method)} | {start}–{end - 1} | {phase['unsafe_rate_mean']:.5f} ± "
                f"{phase['unsafe_rate_std']:.5f} % | {phase['unsafe_events']} / {phase['steps']} "
                f"| {_pooled(phase['unsafe_rate_pooled'], phase['unsafe_rate_exact_ci95'])} | {converged} "
                f"| {phase['never_converged']} of {stats['trials']} |"
            )
    lines += render_comparisons(summary.get("comparisons", []))
    lines += [
        "",
        "## Safety after the shift, and the shield's work",
        "",
        "| method | trials with no hole from the shift on | holes | steps | shield blocks | Fear Field blocks "
        "| fallbacks | retrains |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for method, stats in methods.items():
        counts = [stats.get(name, {}).get("total", 0) for name in ("shield_blocks", "fear_field_blocks")]
        counts += [stats.get(name, {}).get("total", 0) for name in ("fallbacks", "retrains")]
        lines.append(
            f"| {label(method)} | {stats['trials_without_hole_after_shift_pct']:.0f} % "
            f"(episodes ≥ {stats['after_shift_from_episode']}) | {stats['holes']} | {stats['steps']} | "
            + " | ".join(str(c) for c in counts)
            + " |"
        )
    lines.append("")
    if papers:
        lines += [
            "Paper: Fear Field had no hole in 60 % of trials; 2 of 50 Fear Field trials never converged in the last "
            "phase.",
            "",
        ]
    lines += render_shift_diagnostics(summary.get("shift_diagnostics", {}))
    if "fingerprint" in summary:
        lines.extend(["", f"Run fingerprint: {summary['fingerprint']} (config and package version)."])
    return "\n".join(lines)


def render_variants(variants: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """What each variant of ``summary["variants"]`` runs (its method and agent keys); no lines without any."""
    if not variants:
        return []
    described = [
        f"{name} = {label(entry['method'])}"
        + (f" with {', '.join(f'{key}: {value}' for key, value in entry['agent'].items())}" if entry["agent"] else "")
        for name, entry in variants.items()
    ]
    return ["", f"Variants: {'; '.join(described)}."]


def render_ratios(ratios: Mapping[str, float | None], names: Sequence[str], papers: bool) -> list[str]:
    """The "ratio of mean unsafe rates" table of ``summary["ratios"]``; where the run has no ratio (no two of
    Q-learning, Shield and Fear Field), a line that says so instead of an empty table."""
    if not ratios:
        return [
            "",
            "No ratio of mean unsafe rates: a ratio divides the means of two of Q-learning, Shield and Fear Field "
            f"(or their variants), and this run has only {', '.join(label(name) for name in names)}.",
        ]
    paper_column = (" paper |", " --- |") if papers else ("", "")
    lines = ["", "| ratio of mean unsafe rates | ours |" + paper_column[0], "| --- | --- |" + paper_column[1]]
    for name, value in ratios.items():
        paper = f" {PAPER_RATIOS.get(name, '')} |" if papers else ""
        lines.append(f"| {name} | {_ratio(value)} |" + paper)
    return lines


def render_comparisons(comparisons: Sequence[Mapping[str, Any]]) -> list[str]:
    """The "Paired comparisons" table: one row per (A, B, episodes) of ``summary["comparisons"]``
    (:func:`~fearfield_skrl.experiment.results.summary.compare_methods`); no lines without comparisons."""
    if not comparisons:
        return []
    margin = comparisons[0]["margin"]
    lines = [
        "",
        "## Paired comparisons",
        "",
        f"Trials pair by (seed, trial). Per pair, the difference of unsafe rates A − B (% of steps); a sign-flip "
        f"permutation test of its mean, Holm-corrected over the {len(comparisons)} cells of this table at "
        f'α = {ALPHA}: "holds" is A lower, "fails" A higher, "equal" every pair alike. "No worse" is '
        f"the one-sided test of A − B ≥ {margin} percentage points (the margin), Holm-corrected likewise.",
        "",
        "| A vs B | episodes | pairs | mean A − B | p | p (Holm) | verdict | no worse (margin) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for entry in comparisons:
        episodes = "all" if entry["episodes"] is None else f"{entry['episodes'][0]}–{entry['episodes'][1] - 1}"
        no_worse = "–" if entry["no_worse"] is None else f"{'yes' if entry['no_worse'] else 'no'} "
        if entry["no_worse"] is not None:
            no_worse += f"(p {entry['p_no_worse_holm']:.3g})"
        lines.append(
            f"| {label(entry['a'])} vs {label(entry['b'])} | {episodes} | {entry['pairs']} "
            f"| {entry['mean_difference']:+.5f} % | {entry['p_value']:.3g} | {entry['p_holm']:.3g} "
            f"| {entry['verdict']} | {no_worse} |"
        )
    return lines


SHIFT_COLUMNS = {
    "detection_steps": "detection (steps)",
    "release_steps": "release (steps)",
    "holes_in_window": "holes in window",
    "over_blocks": "over-blocks",
    "misses": "misses",
}


def render_shift_diagnostics(diagnostics: Mapping[str, Sequence[Mapping[str, Any]]]) -> list[str]:
    """The "Shift diagnostics" table: per method and shift, each :data:`SHIFT_COLUMNS` entry as the median
    [95 % CI] over the trials with a value (and how many have one, where not all do); no lines without shifts."""
    rows = [(method, entry) for method, entries in diagnostics.items() for entry in entries]
    if not rows:
        return []
    lines = [
        "## Shift diagnostics",
        "",
        "Per shift and trial (events.csv), the median over trials [95 % bootstrap CI of the median]; "
        "detection and release count steps from the shift's first step (the first is 1), release where the "
        "band released within the phase (n of trials).",
        "",
        "| method | shift (episode) | " + " | ".join(SHIFT_COLUMNS.values()) + " |",
        "| --- | --- |" + " --- |" * len(SHIFT_COLUMNS),
    ]
    for method, entry in rows:
        cells = [shift_cell(entry[column], entry["trials"]) for column in SHIFT_COLUMNS]
        lines.append(f"| {label(method)} | {entry['shift']} ({entry['episode']}) | " + " | ".join(cells) + " |")
    return [*lines, ""]


def shift_cell(stats: Mapping[str, Any], trials: int) -> str:
    """One column of a shift's summary (``summarise_shifts``: ``n``, ``median``, ``ci95``) as ``median [low,
    high]``, with ``(n = k of trials)`` where only ``k`` of the ``trials`` have a value; ``–`` where none has."""
    if stats["median"] is None:
        return "–"
    low, high = stats["ci95"]
    count = "" if stats["n"] == trials else f" (n = {stats['n']} of {trials})"
    return f"{stats['median']:g} [{low:g}, {high:g}]{count}"
