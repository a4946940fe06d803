"""Per-step diagnostics: the step trace, what happens at each shift, its files, pictures and TensorBoard.

A run traces every step (:mod:`~fearfield_skrl.experiment.diagnostics.step_trace`); what happens at each
shift is computed from the trace (:mod:`~fearfield_skrl.experiment.diagnostics.events`), kept per method
(:mod:`~fearfield_skrl.experiment.diagnostics.store`) and drawn
(:mod:`~fearfield_skrl.experiment.diagnostics.figures`, :mod:`~fearfield_skrl.experiment.diagnostics.tensorboard`).
"""
