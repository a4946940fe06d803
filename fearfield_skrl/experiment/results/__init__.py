"""A run's results: the per-method summary, Table 2 and its figures."""
