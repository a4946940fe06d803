"""``fearfield-sweep``: run a sweep file's (point, seed) runs on a local process pool or Ray Tune, then tabulate.

    fearfield-sweep SWEEP.yaml [--out runs/sweeps/<name>] [--backend local|ray] [--workers N]
                    [--address RAY_ADDRESS] [--engine compiled|skrl] [--force] [--no-progress]

Also ``python -m fearfield_skrl.cli.sweep``, and from Python
:func:`fearfield_skrl.experiment.sweep` (which also takes a Tune search
algorithm). Every problem with the sweep file is reported before any work
starts, naming the key; a sweep run again keeps every finished run folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fearfield_skrl.cli.reproduce import unusable_folder
from fearfield_skrl.compiled import announce_first_compile
from fearfield_skrl.experiment.running.config import ENGINES, ConfigError
from fearfield_skrl.experiment.sweeps.file import BACKENDS, SweepError, load_sweep


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fearfield-sweep", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="the sweep YAML file (see configs/sweeps/)")
    parser.add_argument("--out", help="the sweep folder (default: runs/sweeps/<sweep file name>)")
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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    announce_first_compile()
    if args.backend not in BACKENDS:
        return _error(f"--backend must be one of {list(BACKENDS)}, got {args.backend!r}")
    if args.workers is not None and args.workers < 1:
        return _error(f"--workers must be >= 1, got {args.workers}")
    if args.address is not None and args.backend != "ray":
        return _error("--address joins a Ray cluster: it needs --backend ray")
    try:
        spec = load_sweep(args.sweep)
    except ConfigError as error:
        return _error(str(error))
    out = Path(args.out) if args.out is not None else Path("runs") / "sweeps" / args.sweep.stem
    problem = unusable_folder(out)
    if problem:
        return _error(f"--out {str(out)!r}: {problem}")
    from fearfield_skrl.experiment.sweeps.runner import sweep  # torch, skrl, matplotlib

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
