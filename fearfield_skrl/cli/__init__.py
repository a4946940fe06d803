"""The command lines: ``fearfield-reproduce`` (:mod:`~fearfield_skrl.cli.reproduce`) and ``fearfield-sweep``
(:mod:`~fearfield_skrl.cli.sweep`). Each checks its arguments and config before importing torch."""
