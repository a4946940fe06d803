"""Running the experiment: the run config, one batched run per method, and the run folder it writes."""
