"""The experiment configs shipped with the package (``configs/`` in the repository); data only."""
