"""Running the experiment: configs, run folders, summaries, reports, and sweeps over configs.

:func:`sweep` runs a sweep file's (point, seed) runs (the Python side of ``fearfield-sweep``);
:func:`load_sweep` reads and checks the file.
"""

from fearfield_skrl.experiment.sweep_file import load_sweep
from fearfield_skrl.experiment.sweep_runner import sweep

__all__ = ["load_sweep", "sweep"]
