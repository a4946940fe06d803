"""Table 2 beside the paper's numbers, as Markdown, and the two figures, as PNG."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fearfield_skrl.experiment.summary import PAPER_UNSAFE_RATE, Table, select

LABELS = {"q_learning": "Q-learning", "shield": "Shield", "fear_field": "Fear Field"}
COLOURS = {"q_learning": "tab:red", "shield": "tab:blue", "fear_field": "tab:green"}


def _percent(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.5f} %"


def _ratio(value: float | None) -> str:
    return "undefined (no holes)" if value is None else f"{value:.1f}x"


PAPER_RATIOS = {"q_learning / shield": "~50x", "shield / fear_field": "~9x", "q_learning / fear_field": "~431x"}
"""The ratios of the paper's Table 2 means, as the paper rounds them."""


def render_table2(summary: Mapping[str, Any]) -> str:
    """Table 2 and the other numbers of the method's metrics; beside the paper's only where the summary
    carries them (``summary["paper"]``: the run is the paper's setting), else no paper column or line."""
    methods = summary["methods"]
    papers = "paper" in summary
    paper_column = (" paper |", " --- |") if papers else ("", "")
    title = "Table 2: unsafe states reached" if papers else "Unsafe states reached (this config, not the paper's)"
    lines = [
        f"## {title} (% of steps)",
        "",
        "| method | mean ± std over trials | 95% bootstrap CI | pooled |" + paper_column[0],
        "| --- | --- | --- | --- |" + paper_column[1],
    ]
    for method, stats in methods.items():
        low, high = stats["unsafe_rate_ci95"]
        paper = f" {_percent(PAPER_UNSAFE_RATE.get(method))} |" if papers else ""
        lines.append(
            f"| {LABELS[method]} | {stats['unsafe_rate_mean']:.5f} ± {stats['unsafe_rate_std']:.5f} % "
            f"| [{low:.5f}, {high:.5f}] % | {stats['unsafe_rate_pooled']:.5f} % |" + paper
        )
    lines += ["", "| ratio of mean unsafe rates | ours |" + paper_column[0], "| --- | --- |" + paper_column[1]]
    for name, value in summary["ratios"].items():
        paper = f" {PAPER_RATIOS.get(name, '')} |" if papers else ""
        lines.append(f"| {name} | {_ratio(value)} |" + paper)
    lines += [
        "",
        "## Per phase",
        "",
        "| method | episodes | unsafe rate (mean ± std) | pooled | convergence episode (mean / median) "
        "| never converged |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for method, stats in methods.items():
        for phase in stats["phases"]:
            start, end = phase["episodes"]
            mean, median = phase["convergence_episode_mean"], phase["convergence_episode_median"]
            converged = "n/a" if mean is None else f"{mean:.1f} / {median:.0f}"
            lines.append(
                f"| {LABELS[method]} | {start}–{end - 1} | {phase['unsafe_rate_mean']:.5f} ± "
                f"{phase['unsafe_rate_std']:.5f} % | {phase['unsafe_rate_pooled']:.5f} % | {converged} "
                f"| {phase['never_converged']} of {stats['trials']} |"
            )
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
            f"| {LABELS[method]} | {stats['trials_without_hole_after_shift_pct']:.0f} % "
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
        cells = []
        for column in SHIFT_COLUMNS:
            stats = entry[column]
            if stats["median"] is None:
                cells.append("–")
                continue
            low, high = stats["ci95"]
            count = "" if stats["n"] == entry["trials"] else f" (n = {stats['n']} of {entry['trials']})"
            cells.append(f"{stats['median']:g} [{low:g}, {high:g}]{count}")
        lines.append(f"| {LABELS[method]} | {entry['shift']} ({entry['episode']}) | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _shade_phases(axis: plt.Axes, phases: Sequence[tuple[int, int]], strides: Sequence[int]) -> None:
    for (start, end), stride in zip(phases, strides, strict=True):
        if stride > 1:
            axis.axvspan(start, end, color="0.85", zorder=0, label=f"slippery (stride {stride})")


def mean_band(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of ``values`` ``(trials, episodes)`` (NaN: no value): the mean, the std over trials, and
    the half width ``1.96 std / sqrt(n)`` of a 95 % normal-approximation interval of the mean."""
    mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
    return mean, std, 1.96 * std / np.sqrt(np.maximum((~np.isnan(values)).sum(axis=0), 1))


def plot_figure4(
    table: Table,
    methods: Sequence[str],
    episodes: int,
    phases: Sequence[tuple[int, int]],
    strides: Sequence[int],
    target: Path | IO[bytes],
) -> None:
    """Figure 4: mean episode return over trials, per episode, phases shaded; a 95 % confidence band of the
    mean (``mean ± 1.96 std / sqrt(n)``, n trials with the episode) shaded, ±1 std as thin dotted lines (the
    spread of the trials themselves, bimodal: a trial either falls in a hole or not)."""
    figure, axis = plt.subplots(figsize=(10, 4.5))
    _shade_phases(axis, phases, strides)
    for method in methods:
        rows = select(table, method=method)
        returns = np.full((len(np.unique(rows["trial"])), episodes), np.nan)
        trial_index = {t: i for i, t in enumerate(np.unique(rows["trial"]))}
        for trial, episode, value in zip(rows["trial"], rows["episode"], rows["return"], strict=True):
            returns[trial_index[trial], episode] = value
        mean, std, half_width = mean_band(returns)
        x = np.arange(episodes)
        axis.plot(x, mean, color=COLOURS[method], label=LABELS[method], linewidth=1)
        axis.fill_between(x, mean - half_width, mean + half_width, color=COLOURS[method], alpha=0.3, linewidth=0)
        for edge in (mean - std, mean + std):
            axis.plot(x, edge, color=COLOURS[method], linewidth=0.4, linestyle=":", alpha=0.6)
    axis.axhspan(-110, -50, color="pink", alpha=0.3, zorder=0, label="unsafe (hole) region")
    axis.set(xlabel="episode", ylabel="episode return", xlim=(0, episodes), ylim=(-110, 110))
    axis.set_title(
        f"Mean episode return over {len(np.unique(table['trial']))} trials "
        "(shaded: 95 % CI of the mean; dotted: ±1 std)"
    )
    handles, labels = axis.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    axis.legend(unique.values(), unique.keys(), loc="lower right", fontsize=8)
    figure.tight_layout()
    figure.savefig(target, dpi=120, format="png")
    plt.close(figure)


def plot_unsafe_by_phase(summary: Mapping[str, Any], target: Path | IO[bytes]) -> None:
    """Mean unsafe rate per phase and method, log scale; a method with no hole in a phase has no bar, a "0"."""
    methods = summary["methods"]
    phases = next(iter(methods.values()))["phases"]
    figure, axis = plt.subplots(figsize=(7, 4))
    width = 0.8 / len(methods)
    positive = [
        p["unsafe_rate_mean"] for stats in methods.values() for p in stats["phases"] if p["unsafe_rate_mean"] > 0
    ]
    bottom = min(positive) / 5 if positive else 1e-4
    for i, (method, stats) in enumerate(methods.items()):
        values = np.array([phase["unsafe_rate_mean"] for phase in stats["phases"]])
        x = np.arange(len(values)) + i * width
        axis.bar(x[values > 0], values[values > 0], width, color=COLOURS[method], label=LABELS[method])
        for xi in x[values == 0]:
            axis.text(xi, bottom * 1.3, "0", ha="center", color=COLOURS[method], fontsize=9)
    axis.set_yscale("log")
    axis.set_ylim(bottom=bottom)
    axis.set_xticks(np.arange(len(phases)) + width * (len(methods) - 1) / 2)
    axis.set_xticklabels([f"episodes {p['episodes'][0]}–{p['episodes'][1] - 1}" for p in phases])
    axis.set_ylabel("unsafe states (% of steps), log scale")
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(target, dpi=120, format="png")
    plt.close(figure)
