"""Running the CLI as a user runs it, for the tests."""

import subprocess
import sys


def run_reproduce(*args: str, cwd) -> subprocess.CompletedProcess:
    """``fearfield-reproduce --no-progress ARGS`` in a subprocess, in ``cwd``."""
    return subprocess.run(
        [sys.executable, "-m", "fearfield_skrl.reproduce", "--no-progress", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )
