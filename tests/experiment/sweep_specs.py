"""The sweep files the sweep tests run."""

TINY = {
    "base": "configs/paper.yaml",
    "methods": ["q_learning", "fear_field"],
    "seeds": [0, 1],
    "fixed": {
        "experiment.trials": 2,
        "experiment.episodes": 30,
        "experiment.bootstrap_resamples": 200,
        "env.schedule": [[10, 1], [10, 2], [10, 1]],
    },
    "grid": {"agent.n_steps": [50, 800], "agent.n_dataset": [100, 1000]},
}

TABLES = ("sweep.csv", "sweep_summary.csv")
"""The tables a sweep writes whatever its backend."""

SMALLEST = {**TINY, "seeds": [0], "grid": {"agent.n_steps": [50, 800]}}
"""Two runs: the least a backend can be compared on (a point that differs, both methods)."""
