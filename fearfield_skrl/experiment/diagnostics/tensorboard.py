"""Per-episode TensorBoard scalars of a run, one TensorBoard run per method, with skrl's tag names.

``write_tensorboard(folder, ...)`` writes ``folder/<method>/events.out.tfevents.*``
through ``torch.utils.tensorboard`` (the writer skrl uses), one point per
episode (the step is the episode index), each the mean over the trials:

==========================================  ===========================================================
tag                                         value at episode ``e``
==========================================  ===========================================================
``Reward / Total reward (mean)``            the episode's return
``Safety / Holes entered so far (mean)``    holes entered in episodes ``0 .. e``
``Shield / Blocked actions (mean)``         proposals blocked by the shield (T' = 0) in the episode
``Fear Field / Blocked actions (mean)``     proposals blocked by the band (T' = 0.5) in the episode
``Shield / Adapting share (mean)``          the share of the episode's steps taken while adapting
``Fear Field / Width (mean)``               the mean band width over the episode's steps
==========================================  ===========================================================
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from torch.utils.tensorboard import SummaryWriter

from fearfield_skrl.experiment.results.summary import Table, select

TAGS = {
    "Reward / Total reward (mean)": "return",
    "Safety / Holes entered so far (mean)": "holes_so_far",
    "Shield / Blocked actions (mean)": "shield_blocks",
    "Fear Field / Blocked actions (mean)": "fear_field_blocks",
    "Shield / Adapting share (mean)": "episode_adapting_share",
    "Fear Field / Width (mean)": "episode_mean_width",
}
"""Tag -> the per-episode series it plots (see the module docstring)."""


def episode_series(table: Table, arrays: Mapping[str, np.ndarray], episodes: int) -> dict[str, np.ndarray]:
    """One method's series of :data:`TAGS`, each ``(episodes,)``: means over the trials of its rows ``table``."""
    trials = np.unique(table["trial"])
    index = np.searchsorted(trials, table["trial"])
    series = {}
    for name in ("return", "hole", "shield_blocks", "fear_field_blocks"):
        grid = np.full((trials.size, episodes), np.nan)
        grid[index, table["episode"]] = np.asarray(table[name], dtype=np.float64)
        series[name] = np.nanmean(grid, axis=0)
        if name == "hole":
            series["holes_so_far"] = np.nancumsum(grid, axis=1).mean(axis=0)
    return {**series, **{name: arrays[name] for name in ("episode_adapting_share", "episode_mean_width")}}


def write_tensorboard(
    folder: Path, table: Table, arrays: Mapping[str, Mapping[str, np.ndarray]], methods: Sequence[str]
) -> None:
    """Write every method's scalars of :data:`TAGS` under ``folder/<method>`` (see the module docstring)."""
    for method in methods:
        rows = select(table, method=method)
        episodes = int(np.asarray(rows["episode"]).max()) + 1
        series = episode_series(rows, arrays[method], episodes)
        writer = SummaryWriter(log_dir=str(folder / method))
        try:
            for tag, name in TAGS.items():
                for episode, value in enumerate(series[name]):
                    writer.add_scalar(tag, float(value), global_step=episode)
        finally:
            writer.close()
