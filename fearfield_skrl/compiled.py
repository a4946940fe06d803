"""The one decorator of every compiled kernel, and a numba cache that cannot go stale.

numba's ``cache=True`` keys a kernel's cache on its own source file only, yet a
kernel keeps a compiled copy of every kernel it calls: change a callee in
another file and the caller's cache would keep running the old callee.
:func:`kernel` therefore caches every kernel of the package in one directory
named by a hash of the source of every module of the package (``envs``
included), the package version and numba's: any change to any of them starts
a fresh cache, and an unchanged tree reuses its compiled kernels.

The directory is ``$NUMBA_CACHE_DIR/fearfield_skrl-<hash>`` when the user sets
``NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/fearfield_skrl/numba-<hash>``
(``~/.cache`` by default), or a folder in the system's temporary folder where that one cannot be written.
Kernels of other packages are not affected.

**Records.** Kernels take and return ``typing.NamedTuple`` records of arrays and read them by name. numba
types a NamedTuple argument at each call in about three times a plain tuple's time (0.4 µs an array
against 0.15), which on the agent's hot path is tens of microseconds a step; so a hot kernel has an entry
(``*_entry``) that takes its records as plain tuples (:func:`plain`) and rebuilds them, by their class,
before calling the kernel. The kernel is the one tested and the one run.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TextIO, TypeVar

import numba
from numba.core import config as numba_config

F = TypeVar("F", bound=Callable)

PACKAGE_ROOT = Path(__file__).resolve().parent


def _source_roots() -> list[Path]:
    """The folders of the package's modules: the package and its ``envs`` (installed from elsewhere)."""
    from importlib.util import find_spec

    roots = [PACKAGE_ROOT]
    spec = find_spec("fearfield_skrl.envs")
    if spec is not None and spec.submodule_search_locations:
        roots += [Path(p).resolve() for p in spec.submodule_search_locations]
    return sorted(set(roots))


def plain(record: tuple) -> tuple:
    """A NamedTuple record as a plain tuple of the same items, nested records included (a kernel entry's
    argument)."""
    return tuple(plain(item) if isinstance(item, tuple) else item for item in record)


def source_hash() -> str:
    """SHA-256 (first 16 hex digits) of every ``.py`` file of the package, its version and numba's."""
    digest = hashlib.sha256(numba.__version__.encode())
    try:
        from importlib.metadata import version

        digest.update(version("fearfield-skrl").encode())
    except Exception:  # not installed: the sources alone
        pass
    for root in _source_roots():
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_directory() -> Path:
    """Where this source tree's kernels are cached (see the module docstring); a folder that cannot be made
    or written (a read-only home) falls back to one in the system's temporary folder."""
    user_dir = os.environ.get("NUMBA_CACHE_DIR")
    if user_dir:
        wanted = Path(user_dir) / f"fearfield_skrl-{SOURCE_HASH}"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        wanted = base / "fearfield_skrl" / f"numba-{SOURCE_HASH}"
    if _writable(wanted):
        return wanted
    return Path(tempfile.gettempdir()) / f"fearfield_skrl-{os.getuid()}" / f"numba-{SOURCE_HASH}"


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK | os.X_OK)


SOURCE_HASH = source_hash()
CACHE_DIRECTORY = cache_directory()


@contextlib.contextmanager
def _numba_cache_dir(directory: Path) -> Iterator[None]:
    """numba picks a kernel's cache folder when it is decorated: point it at ``directory`` for that moment."""
    before = numba_config.CACHE_DIR
    numba_config.CACHE_DIR = str(directory)
    try:
        yield
    finally:
        numba_config.CACHE_DIR = before


def kernel(function: F | None = None, *, nogil: bool = False) -> F | Callable[[F], F]:
    """``numba.njit(cache=True)`` with the cache in :data:`CACHE_DIRECTORY`; ``@kernel`` or ``@kernel(nogil=True)``."""

    def decorate(py_function: F) -> F:
        with _numba_cache_dir(CACHE_DIRECTORY):
            return numba.njit(cache=True, nogil=nogil)(py_function)

    return decorate(function) if function is not None else decorate


def announce_first_compile(stream: TextIO | None = None) -> bool:
    """Say on ``stream`` that the kernels compile once (about a minute) if this tree has no cached kernel yet.

    Returns whether it said so. Call it before the first kernel runs (the CLIs do). The cache counts as warm
    once it holds a kernel's index (numba's ``*.nbi``): numba makes the cache's folders as soon as a kernel
    is decorated, so folders alone say nothing.
    """
    if any(CACHE_DIRECTORY.rglob("*.nbi")):
        return False
    print(
        f"fearfield-skrl: compiling its kernels for this version (once, about a minute); cached in {CACHE_DIRECTORY}",
        file=stream or sys.stderr,
        flush=True,
    )
    return True
