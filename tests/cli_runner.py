"""Running the CLI as a user runs it, for the tests: in this process (``main(argv)``), or in a subprocess."""

import contextlib
import io
import os
import subprocess
import sys
from types import SimpleNamespace

from fearfield_skrl.cli.reproduce import main


def run_reproduce(*args: str, cwd) -> SimpleNamespace:
    """``fearfield-reproduce --no-progress ARGS`` in ``cwd``, in this process: its exit code and output."""
    stdout, stderr = io.StringIO(), io.StringIO()
    before = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            try:
                code = main(["--no-progress", *args])
            except SystemExit as exit:  # argparse's own errors
                code = exit.code
    finally:
        os.chdir(before)
    return SimpleNamespace(returncode=code, stdout=stdout.getvalue(), stderr=stderr.getvalue())


def run_reproduce_subprocess(*args: str, cwd) -> subprocess.CompletedProcess:
    """The same in a subprocess (``python -m fearfield_skrl.cli.reproduce``), as a user's shell starts it."""
    return subprocess.run(
        [sys.executable, "-m", "fearfield_skrl.cli.reproduce", "--no-progress", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )
