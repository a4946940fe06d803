"""Shared test settings: a hypothesis profile sized for a 2-core machine, and on a cold kernel cache one compile
before the xdist workers start."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("default", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("default")

PAPER_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"


def pytest_sessionstart(session: pytest.Session) -> None:
    """On a cold cache, under ``pytest -n N`` (the xdist controller, before it starts its workers), compile the
    kernels of both engines once (``fearfield-compile``'s warm-up): else each worker, and each process a test
    spawns (sweep workers, skrl's ParallelTrainer, Ray, submitit), compiles the same kernels at the same time.
    Run without ``-n``, or on a warm cache, it does nothing. It runs before pytest's clock starts: the line it
    prints gives its time."""
    from xdist import is_xdist_controller

    if not is_xdist_controller(session):
        return
    from fearfield_skrl.compiled import cache_is_warm

    if cache_is_warm():
        return
    from fearfield_skrl.cli.compile import warm_up
    from fearfield_skrl.experiment.running.config import load_config

    start = time.perf_counter()
    config = load_config(PAPER_CONFIG)
    compiled = sum(warm_up(config, engine) for engine in ("skrl", "compiled"))
    print(f"\ntests: {compiled} kernels compiled once before the workers ({time.perf_counter() - start:.0f} s)",
          file=sys.stderr)  # fmt: skip
