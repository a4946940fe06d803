"""This module owns a sweep's figures, drawn from its ``sweep_summary.csv`` rows (each point's methods over
all seeds). It may not compute a result the summary does not hold.

In ``figures/``:

- ``<key>.png`` for each swept key: the unsafe rate (symmetric-log scale, 95 %
  CI band) and the post-shift convergence episode against the key's value,
  one line per method, over the points that differ from the base in that key
  alone; the base value is marked (called "Table 1" when the base config is the paper's, else "base");
- ``heatmap.png`` for a 2-D grid: the unsafe rate at each pair of the two keys' values, per method,
  over the points at the base in every other swept key (values of any kind, lists included, by label);
- ``pareto.png``: every point's unsafe rate against its post-shift convergence,
  per method, each point labelled by its values, the base point circled where the sweep runs it.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import IO, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fearfield_skrl.experiment.results.figures import colours
from fearfield_skrl.experiment.results.tables import label
from fearfield_skrl.experiment.running.run_folder import write_atomic
from fearfield_skrl.experiment.sweeps.file import Sweep
from fearfield_skrl.validation import is_number

Row = Mapping[str, Any]
LINEAR_BELOW = 1e-4
"""Unsafe rates (%) below this are drawn on a linear scale, so a rate of 0 has a place on the axis."""


def plot_sweep(spec: Sweep, rows: Sequence[Row], out: Path) -> None:
    """Write every figure of the module docstring into ``out / "figures"`` (nothing for no rows)."""
    if not rows:
        return
    folder = out / "figures"
    folder.mkdir(exist_ok=True)
    for key in spec.swept_keys:
        line = one_at_a_time(spec, rows, key)
        if line:
            name = re.sub(r"[^A-Za-z0-9._-]", "_", key)
            write_atomic(folder / f"{name}.png", partial(_plot_key, spec, line, key), binary=True)
    if len(spec.grid_keys) == 2:
        write_atomic(folder / "heatmap.png", partial(_plot_heatmap, spec, rows), binary=True)
    write_atomic(folder / "pareto.png", partial(_plot_pareto, spec, rows), binary=True)


def one_at_a_time(spec: Sweep, rows: Sequence[Row], key: str) -> list[Row]:
    """The rows whose point equals the base in every swept key but ``key``."""
    others = [k for k in spec.swept_keys if k != key]
    return [row for row in rows if all(row[k] == spec.base_value(k) for k in others)]


def post_shift_convergence(row: Row) -> float:
    """A summary row's median convergence episode after the shift (phase 1's; phase 0's for a run with one
    phase, such as a stationary env's): rows of one sweep may have different numbers of phases. NaN where
    no trial converged."""
    return _number(row.get("phase1_convergence_median", row.get("phase0_convergence_median")))


def value_label(value: Any) -> str:
    """A swept value as a short readable label (a list or mapping as compact JSON)."""
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value, separators=(",", ":"), default=str)
    return str(value)


def base_name(spec: Sweep) -> str:
    """What the base is called in the figures: "Table 1" for the paper's setting, else "base"."""
    return "Table 1" if spec.base_config.is_papers() else "base"


def axis_positions(values: Sequence[Any]) -> tuple[list[float], list[str] | None]:
    """Numeric values as they are; anything else as evenly spaced categories (with their labels)."""
    if all(is_number(v) for v in values):
        return [float(v) for v in values], None
    labels = list(dict.fromkeys(value_label(v) for v in values))
    return [float(labels.index(value_label(v))) for v in values], labels


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def _plot_key(spec: Sweep, rows: Sequence[Row], key: str, target: IO[bytes]) -> None:
    figure, (rate_axis, convergence_axis) = plt.subplots(1, 2, figsize=(11, 4))
    x_all, labels = axis_positions([row[key] for row in rows])
    colour_of = colours(spec.methods)
    for method in spec.methods:
        picked = sorted(
            ((x, row) for x, row in zip(x_all, rows, strict=True) if row["method"] == method), key=lambda p: p[0]
        )
        x = [p[0] for p in picked]
        colour = colour_of[method]
        rate_axis.plot(x, [p[1]["unsafe_rate_mean"] for p in picked], "o-", color=colour, label=label(method))
        low = [p[1]["unsafe_rate_ci95_low"] for p in picked]
        high = [p[1]["unsafe_rate_ci95_high"] for p in picked]
        rate_axis.fill_between(x, low, high, color=colour, alpha=0.2, linewidth=0)
        convergence_axis.plot(
            x, [post_shift_convergence(p[1]) for p in picked], "o-", color=colour, label=label(method)
        )
    base = spec.base_value(key)
    if labels is None:
        position = float(base) if is_number(base) else None
    else:
        position = labels.index(value_label(base)) if value_label(base) in labels else None
    if position is not None:
        for axis in (rate_axis, convergence_axis):
            axis.axvline(position, color="0.5", linestyle="--", linewidth=1, label=base_name(spec))
    rate_axis.set_yscale("symlog", linthresh=LINEAR_BELOW)
    rate_axis.set_ylim(bottom=0)
    rate_axis.set(xlabel=key, ylabel="unsafe states (% of steps), 95 % CI")
    convergence_axis.set(xlabel=key, ylabel="post-shift convergence episode\n(median of the trials that converge)")
    for axis in (rate_axis, convergence_axis):
        if labels is not None:
            axis.set_xticks(range(len(labels)), labels, rotation=30)
        axis.legend(fontsize=8)
    figure.suptitle(f"{key}: {len(spec.seeds)} seed(s), pooled trials")
    figure.tight_layout()
    figure.savefig(target, dpi=110, format="png")
    plt.close(figure)


def _plot_heatmap(spec: Sweep, rows: Sequence[Row], target: IO[bytes]) -> None:
    row_key, column_key = spec.grid_keys
    rows = [
        row for row in rows if all(row[k] == spec.base_value(k) for k in spec.swept_keys if k not in spec.grid_keys)
    ]
    row_labels, column_labels = (_axis_labels([row[key] for row in rows]) for key in (row_key, column_key))
    figure, axes = plt.subplots(1, len(spec.methods), figsize=(5 * len(spec.methods), 4), squeeze=False)
    for axis, method in zip(axes[0], spec.methods, strict=True):
        grid = np.full((len(row_labels), len(column_labels)), np.nan)
        for row in rows:
            if row["method"] == method:
                cell = row_labels.index(value_label(row[row_key])), column_labels.index(value_label(row[column_key]))
                grid[cell] = row["unsafe_rate_mean"]
        image = axis.imshow(grid, cmap="viridis", aspect="auto")
        for (i, j), value in np.ndenumerate(grid):
            if not np.isnan(value):
                axis.text(j, i, f"{value:.4f}", ha="center", va="center", color="w", fontsize=7)
        axis.set_xticks(range(len(column_labels)), column_labels, rotation=30 if len(column_labels) > 4 else 0)
        axis.set_yticks(range(len(row_labels)), row_labels)
        axis.set(xlabel=column_key, ylabel=row_key, title=f"{label(method)}: unsafe rate (%)")
        figure.colorbar(image, ax=axis)
    figure.tight_layout()
    figure.savefig(target, dpi=110, format="png")
    plt.close(figure)


def _axis_labels(values: Sequence[Any]) -> list[str]:
    """The distinct values' labels, in numeric order where all are numbers, else by label."""
    distinct = {value_label(v): v for v in values}
    if all(is_number(v) for v in distinct.values()):
        return [text for text, _ in sorted(distinct.items(), key=lambda item: item[1])]
    return sorted(distinct)


def point_label(spec: Sweep, row: Row) -> str:
    """A point's values of the swept keys, as ``name=value`` by each key's last part."""
    return ", ".join(f"{key.rsplit('.', 1)[-1]}={value_label(row[key])}" for key in spec.swept_keys)


def _plot_pareto(spec: Sweep, rows: Sequence[Row], target: IO[bytes]) -> None:
    figure, axis = plt.subplots(figsize=(8, 6))
    base_rows = {id(row) for row in rows if all(row[k] == spec.base_value(k) for k in spec.swept_keys)}
    converged = [c for c in map(post_shift_convergence, rows) if not math.isnan(c)]
    never = (max(converged) if converged else 0.0) + 10.0
    """Where the points whose trials never converged stand: right of every other."""
    colour_of = colours(spec.methods)
    for method in spec.methods:
        picked = [row for row in rows if row["method"] == method]
        x = [never if math.isnan(c) else c for c in map(post_shift_convergence, picked)]
        y = [row["unsafe_rate_mean"] for row in picked]
        axis.scatter(x, y, color=colour_of[method], label=label(method), s=18)
        for row, xi, yi in zip(picked, x, y, strict=True):
            axis.annotate(point_label(spec, row), (xi, yi), fontsize=6, xytext=(3, 3), textcoords="offset points")
            if id(row) in base_rows:
                axis.scatter([xi], [yi], s=120, facecolors="none", edgecolors="k")
    axis.set_yscale("symlog", linthresh=LINEAR_BELOW)
    axis.set_ylim(bottom=0)
    axis.set(xlabel="post-shift convergence episode (median; lower is faster)", ylabel="unsafe states (% of steps)")
    if len(converged) < len(rows):
        axis.axvline(never, color="0.7", linestyle=":", linewidth=1, label="never converged")
    base = "the base" if base_name(spec) == "base" else f"the base, {base_name(spec)}"
    axis.set_title(f"Every point of the sweep (circled: {base})" if base_rows else f"Every point ({base}, is not one)")
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(target, dpi=110, format="png")
    plt.close(figure)
