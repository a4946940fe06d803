"""``fearfield-sweep``: run a sweep file's (point, seed) runs on a local process pool or Ray Tune, then tabulate.

    fearfield-sweep SWEEP.yaml [--out runs/sweeps/<name>] [--seeds S [S ...]] [--backend local|ray|submitit]
                    [--workers N]
                    [--address RAY_ADDRESS] [--engine compiled|skrl] [--force] [--no-progress]
                    [--cluster slurm|local] [--partition P] [--timeout-min M] [--cpus-per-task C]
                    [--mem-gb G] [--array-parallelism N]

``--backend submitit`` submits one Slurm job array of the runs not finished yet (the ``--cluster`` options
are its settings; ``--cluster local`` runs the array on this machine). Run the same command again to resume
a killed array: only what is not finished is submitted.

``--seeds 3 4 5`` runs the file's points on those seeds instead of its ``seeds`` (a confirmation on fresh
seeds, say); the folder's ``sweep.yaml`` records them, and a folder that ran other seeds is refused, so give
each seed list its own ``--out``.

Also ``python -m fearfield_skrl.cli.sweep``, and from Python
:func:`fearfield_skrl.experiment.sweep` (which also takes a Tune search
algorithm). Every problem with the sweep file is reported before any work
starts, naming the key; a sweep run again keeps every finished run folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fearfield_skrl.cli.compile import warm_up
from fearfield_skrl.cli.reproduce import unusable_folder
from fearfield_skrl.compiled import cache_is_warm
from fearfield_skrl.experiment.running.config import ENGINES, ConfigError
from fearfield_skrl.experiment.sweeps.file import BACKENDS, SweepError, check_folder_seeds, load_sweep
from fearfield_skrl.experiment.sweeps.slurm import SlurmSettings


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fearfield-sweep", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="the sweep YAML file (see configs/sweeps/)")
    parser.add_argument("--out", help="the sweep folder (default: runs/sweeps/<sweep file name>)")
    parser.add_argument(
        "--seeds", nargs="+", type=int, help="run the points on these seeds instead of the file's (e.g. 3 4 5)"
    )
    parser.add_argument("--backend", default="local", help=f"one of {list(BACKENDS)} (default: local)")
    parser.add_argument("--workers", type=int, help="runs at once (default: the CPU count)")
    parser.add_argument("--address", help="join this Ray cluster (backend ray; default: start Ray locally)")
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        help="the step loop of every run: compiled or skrl's (default: the sweep file's engine, else compiled)",
    )
    parser.add_argument("--force", action="store_true", help="rerun run folders that hold another config's results")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    slurm = parser.add_argument_group("Slurm (--backend submitit)")
    defaults = SlurmSettings()
    slurm.add_argument("--cluster", choices=("slurm", "local", "debug"), help="submitit's executor (default: slurm)")
    slurm.add_argument("--partition", help="the Slurm partition (default: the cluster's)")
    slurm.add_argument("--timeout-min", type=int, help=f"each task's time limit (default: {defaults.timeout_min})")
    slurm.add_argument("--cpus-per-task", type=int, help=f"CPUs per task (default: {defaults.cpus_per_task})")
    slurm.add_argument("--mem-gb", type=float, help=f"memory per task (default: {defaults.mem_gb})")
    slurm.add_argument("--array-parallelism", type=int, help=f"tasks at once (default: {defaults.array_parallelism})")
    return parser


SLURM_OPTIONS = ("cluster", "partition", "timeout_min", "cpus_per_task", "mem_gb", "array_parallelism")
"""The options that are :class:`SlurmSettings` fields (by the same names)."""


def slurm_settings(args: argparse.Namespace) -> SlurmSettings | None:
    """The Slurm options given, over :class:`SlurmSettings`' defaults; ``None`` if none was given."""
    given = {name: getattr(args, name) for name in SLURM_OPTIONS if getattr(args, name) is not None}
    return SlurmSettings(**given) if given else None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.backend not in BACKENDS:
        return _error(f"--backend must be one of {list(BACKENDS)}, got {args.backend!r}")
    if args.workers is not None and args.workers < 1:
        return _error(f"--workers must be >= 1, got {args.workers}")
    if args.address is not None and args.backend != "ray":
        return _error("--address joins a Ray cluster: it needs --backend ray")
    slurm = slurm_settings(args)
    if slurm is not None and args.backend != "submitit":
        return _error("the Slurm options (--cluster, --partition, ...) need --backend submitit")
    for name in ("timeout_min", "cpus_per_task", "array_parallelism"):
        value = getattr(args, name)
        if value is not None and value < 1:
            return _error(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    if args.mem_gb is not None and not args.mem_gb > 0:
        return _error(f"--mem-gb must be above 0, got {args.mem_gb}")
    out = Path(args.out) if args.out is not None else Path("runs") / "sweeps" / args.sweep.stem
    problem = unusable_folder(out)
    if problem:
        return _error(f"--out {str(out)!r}: {problem}")
    try:
        spec = load_sweep(args.sweep, seeds=args.seeds)
        check_folder_seeds(spec, out)  # before the warm-up's compiling
    except ConfigError as error:
        return _error(str(error))
    from fearfield_skrl.experiment.sweeps.runner import sweep  # torch, skrl, matplotlib

    if not cache_is_warm() and args.backend != "submitit":  # compile once, here, before the workers start
        warm_up(spec.runs[0].config, args.engine or "compiled")
    try:
        sweep(
            spec,
            out,
            backend=args.backend,
            workers=args.workers,
            address=args.address,
            force=args.force,
            progress=not args.no_progress,
            engine=args.engine,
            slurm=slurm,
        )
    except (ConfigError, SweepError) as error:
        return _error(str(error))
    print(f"{len(spec.runs)} runs in {out}/points/; tables: sweep.csv, sweep_summary.csv, sweep_timing.csv; figures/")
    return 0


def _error(message: str) -> int:
    print(f"fearfield-sweep: error: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
