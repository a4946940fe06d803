"""Running the experiment: configs, run folders, summaries, reports, shift diagnostics, and sweeps over configs.

A run traces every step (:mod:`~fearfield_skrl.experiment.step_trace`); what happens at each shift is
computed from the trace (:mod:`~fearfield_skrl.experiment.shift_events`), kept per method
(:mod:`~fearfield_skrl.experiment.diagnostics`) and drawn (:mod:`~fearfield_skrl.experiment.shift_figures`,
:mod:`~fearfield_skrl.experiment.tensorboard_log`).

:func:`sweep` runs a sweep file's (point, seed) runs (the Python side of ``fearfield-sweep``);
:func:`load_sweep` reads and checks the file.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {"load_sweep": "fearfield_skrl.experiment.sweep_file", "sweep": "fearfield_skrl.experiment.sweep_runner"}


def __getattr__(name: str) -> Any:
    """``load_sweep`` and ``sweep``, imported when first used (the config module loads without matplotlib)."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


__all__ = ["load_sweep", "sweep"]
