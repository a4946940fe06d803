"""``fearfield-compile``: compile and cache the kernels a run needs, before any run (a cluster image, a first run).

    fearfield-compile [--config configs/paper.yaml] [--engine compiled|skrl]

Also ``python -m fearfield_skrl.cli.compile`` and ``make compile``. It runs every method of the config, and the
Fear Field with each probabilistic model, for two trials on a short schedule with a shift (so that the
detector, the retrain and the band compile too), through the same code a run takes, and says how many kernels
compiled and how long it took. On a warm cache it compiles nothing and says so. ``fearfield-reproduce`` and
``fearfield-sweep`` call :func:`warm_up` themselves on a cold cache, so the compiling happens before their
progress bars start.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TextIO

from fearfield_skrl.agents.shield_cfg import PROBABILISTIC_MODELS
from fearfield_skrl.compiled import CACHE_DIRECTORY, COMPILE_NOTICE
from fearfield_skrl.experiment.running.config import ENGINES, ConfigError, ExperimentConfig, load_config, parse_config

DEFAULT_CONFIG = Path("configs/paper.yaml")
WARM_SCHEDULE = [[2, 1], [3, 2], [2, 1]]
"""A short schedule with a shift: every rule of Algorithm 1 runs (mismatches, a retrain, the band, a release)."""
WARM_AGENT = {"n_dataset": 60, "n_steps": 40}
"""Small sizes of the same types, so that the warm-up's retrains come quickly; the kernels compile for types,
not sizes."""


def warm_configs(config: ExperimentConfig) -> list[tuple[ExperimentConfig, str]]:
    """The tiny runs that compile what ``config``'s run needs: each of its methods, and the Fear Field with each
    probabilistic model, on :data:`WARM_SCHEDULE` with two trials."""
    base = config.to_dict()
    base["experiment"].update(trials=2, episodes=sum(length for length, _ in WARM_SCHEDULE), trial=None)
    base["env"] = {**base["env"], "schedule": WARM_SCHEDULE}
    base["agent"] = {**base["agent"], **WARM_AGENT}
    runs = [(parse_config(base, source="warm-up"), method) for method in config.methods]
    for model in PROBABILISTIC_MODELS:
        variant = {**base, "agent": {**base["agent"], "model": model}, "experiment": {**base["experiment"]}}
        variant["experiment"]["methods"] = ["fear_field"]
        runs.append((parse_config(variant, source="warm-up"), "fear_field"))
    return runs


def warm_up(config: ExperimentConfig, engine: str = "compiled", stream: TextIO | None = None) -> int:
    """Compile the kernels ``config``'s run needs (:func:`warm_configs`), saying on ``stream`` (stderr by default)
    how many compiled after each tiny run; how many compiled in all (0 on a warm cache)."""
    from fearfield_skrl.experiment.running.run import run_method  # torch and skrl, only once a warm-up runs

    stream = stream or sys.stderr
    before, start = COMPILE_NOTICE.compiled, time.perf_counter()
    runs = warm_configs(config)
    for done, (tiny, method) in enumerate(runs, start=1):
        run_method(tiny, method, progress=False, diagnose=True, engine=engine)
        compiled = COMPILE_NOTICE.compiled - before
        print(
            f"fearfield-skrl: compiling: {done} of {len(runs)} warm-up runs, {compiled} kernels compiled, "
            f"{time.perf_counter() - start:.0f} s",
            file=stream,
            flush=True,
        )
    return COMPILE_NOTICE.compiled - before


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="fearfield-compile", description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help=f"the run's config ({DEFAULT_CONFIG})")
    parser.add_argument("--engine", choices=ENGINES, default="compiled", help="the step loop to compile for")
    args = parser.parse_args(argv)
    try:
        config = load_config(args.config)
    except ConfigError as error:
        print(f"fearfield-compile: error: {error}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    compiled = warm_up(config, args.engine)
    seconds = time.perf_counter() - start
    said = "nothing to compile: the cache is warm" if compiled == 0 else f"{compiled} kernels compiled"
    print(f"fearfield-compile: {said} ({seconds:.1f} s); cache {CACHE_DIRECTORY}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
