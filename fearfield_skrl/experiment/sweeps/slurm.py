"""The cluster settings of the ``"submitit"`` sweep backend (a Slurm job array), light enough for the CLI to
import before torch: :mod:`~fearfield_skrl.experiment.sweeps.runner` submits with them.

On a cluster, one task runs one (point, seed) on one thread; a robustness-benchmark run takes about a minute
on a 2-core laptop, so the default limit of an hour leaves room for the slowest (Gymnasium's envs step in
Python). A typical submission from a login node::

    fearfield-sweep configs/bench/robustness.yaml --backend submitit --partition cpu --timeout-min 30

The job array's logs are in ``<sweep folder>/submitit/<job id>/``. Submitting the same command again submits
only the runs that are not finished, so a killed or timed-out array resumes.
"""

from __future__ import annotations

import dataclasses
from typing import Any


@dataclasses.dataclass(frozen=True)
class SlurmSettings:
    """What the ``"submitit"`` backend asks of the cluster for each array task (one run on one thread)."""

    cluster: str = "slurm"
    """submitit's executor: ``"slurm"``, or ``"local"`` / ``"debug"`` to run the array on this machine."""
    partition: str | None = None
    """The Slurm partition (``--partition``); ``None``: the cluster's default."""
    timeout_min: int = 60
    """The time limit of each task, in minutes (a 16x16 run of the robustness benchmark takes about 1)."""
    cpus_per_task: int = 1
    """CPUs per task: a run uses one thread, so more only helps torch's retraining a little."""
    mem_gb: float = 4.0
    """Memory per task, in GB."""
    array_parallelism: int = 256
    """The most tasks of the array running at once (``%`` in ``--array``)."""

    def parameters(self) -> dict[str, Any]:
        """The settings as ``submitit.AutoExecutor.update_parameters`` takes them."""
        parameters: dict[str, Any] = {
            "timeout_min": self.timeout_min,
            "cpus_per_task": self.cpus_per_task,
            "mem_gb": self.mem_gb,
            "slurm_array_parallelism": self.array_parallelism,
        }
        if self.partition is not None:
            parameters["slurm_partition"] = self.partition
        return parameters
