"""Running the experiment: configs, run folders, summaries, reports, and sweeps over configs.

:func:`sweep` runs a sweep file's (point, seed) runs (the Python side of ``fearfield-sweep``).
"""

from fearfield_skrl.experiment.sweep_runner import sweep

__all__ = ["sweep"]
