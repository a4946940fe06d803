"""The experiment, in four subpackages with one job each.

- :mod:`~fearfield_skrl.experiment.running`: the run config, one batched run per method, the run folder
  (lock, sidecars, atomic writes, resume);
- :mod:`~fearfield_skrl.experiment.results`: the summary, Table 2 and its figures;
- :mod:`~fearfield_skrl.experiment.diagnostics`: the step trace, shift events, their files, pictures and
  TensorBoard;
- :mod:`~fearfield_skrl.experiment.sweeps`: sweep files, their runs, tables and figures.

:func:`sweep` runs a sweep file's (point, seed) runs (the Python side of ``fearfield-sweep``);
:func:`load_sweep` reads and checks the file; :class:`SlurmSettings` are the cluster settings of its Slurm
backend. Nothing is imported until used, so the config module loads
without matplotlib.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "load_sweep": "fearfield_skrl.experiment.sweeps.file",
    "sweep": "fearfield_skrl.experiment.sweeps.runner",
    "SlurmSettings": "fearfield_skrl.experiment.sweeps.slurm",
}


def __getattr__(name: str) -> Any:
    """``load_sweep``, ``sweep`` and ``SlurmSettings``, imported when first used."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


__all__ = ["SlurmSettings", "load_sweep", "sweep"]
