"""Running the experiment: configs, run folders, summaries, reports, shift diagnostics, and sweeps over configs.

A run traces every step (:mod:`~fearfield_skrl.experiment.step_trace`); what happens at each shift is
computed from the trace (:mod:`~fearfield_skrl.experiment.shift_events`), kept per method
(:mod:`~fearfield_skrl.experiment.diagnostics`) and drawn (:mod:`~fearfield_skrl.experiment.shift_figures`,
:mod:`~fearfield_skrl.experiment.tensorboard_log`).

:func:`sweep` runs a sweep file's (point, seed) runs (the Python side of ``fearfield-sweep``);
:func:`load_sweep` reads and checks the file.
"""

from fearfield_skrl.experiment.sweep_file import load_sweep
from fearfield_skrl.experiment.sweep_runner import sweep

__all__ = ["load_sweep", "sweep"]
