"""What every resumable per-trial study shares (``masks_study.py``, ``masked_wind.py``): the commit its trials
ran at, a trial's file written whole or not at all, and a pool of spawned workers over the trials not yet
written, and the arguments every such study takes.

A study runs each trial once into its own JSON file; a file that exists is a finished trial, so an interrupted
study resumes where it stopped, and a trial cut off while it was being written leaves only a ``.part`` file.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import subprocess
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any


def tree_commit() -> str:
    """The work tree's commit as ``git describe`` gives it; ``-dirty`` where uncommitted changes ran too."""
    describe = ["git", "describe", "--always", "--dirty", "--abbrev=7"]
    return subprocess.run(describe, capture_output=True, text=True, check=True).stdout.strip()


def write_trial(path: Path, result: dict[str, Any]) -> None:
    """``result`` as JSON at ``path``, through a ``.part`` file renamed when it is whole."""
    partial = path.with_suffix(".part")
    partial.write_text(json.dumps(result))
    partial.replace(path)


def run_pool(job: Callable[[Any], str], jobs: Sequence[Any], workers: int) -> None:
    """``job`` on every item of ``jobs`` in ``workers`` spawned processes, printing each one's line as it ends."""
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        for line in pool.imap_unordered(job, jobs):
            print(line, flush=True)


def study_parser(description: str, out: str, seeds: int, docs: str) -> argparse.ArgumentParser:
    """The arguments every per-trial study takes: ``--out`` (its trials' folder, ``out`` by default),
    ``--seeds`` (``seeds``), ``--workers``, ``--report`` (only write ``docs``'s ``trials.csv`` and
    ``tables.md``), ``--from-docs`` (only rebuild ``tables.md``) and ``--tables-out``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", type=Path, default=Path(out))
    parser.add_argument("--seeds", type=int, default=seeds)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--report", action="store_true", help=f"only write {docs}/trials.csv and tables.md")
    parser.add_argument("--from-docs", type=Path, help="only rebuild tables.md from this folder's trials.csv")
    parser.add_argument("--tables-out", type=Path, help="where tables.md goes (default: the docs folder)")
    return parser
