"""This module owns the one decorator of every compiled kernel, and a numba cache that cannot go stale. It
may not know what any kernel computes.

numba's ``cache=True`` keys a kernel's cache on its own source file only, yet a
kernel keeps a compiled copy of every kernel it calls: change a callee in
another file and the caller's cache would keep running the old callee.
:func:`kernel` therefore caches every kernel of the package in one directory
named by a hash of the source of every module of the package (``envs``
included), the package version and numba's: any change to any of them starts
a fresh cache, and an unchanged tree reuses its compiled kernels. Files are hashed, and their kernels
filed, by their module path (:func:`module_files`, :class:`SourceTreeCacheLocator`), not by where they lie: a
source tree, a clean clone of it and an install of the same sources share one cache. The first kernel
of the package that compiles in a process says so on stderr (:data:`COMPILE_NOTICE`, numba's compile event).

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
from numba.core import event as numba_event
from numba.core.caching import UserProvidedCacheLocator

F = TypeVar("F", bound=Callable)

PACKAGE_ROOT = Path(__file__).resolve().parent


def source_roots() -> list[Path]:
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


def module_files() -> dict[str, Path]:
    """Every ``.py`` file of the package, each once, by its path as a module of the installed package
    (``"fearfield_skrl/envs/maps.py"``), whether ``envs`` lies inside the package (an install) or beside it (a
    source tree): the same sources give the same names however they are installed."""
    named = {}
    for root in source_roots():
        prefix = "fearfield_skrl" if root == PACKAGE_ROOT else "fearfield_skrl/envs"
        for path in root.rglob("*.py"):
            named[f"{prefix}/{path.relative_to(root).as_posix()}"] = path
    return dict(sorted(named.items()))


def source_hash() -> str:
    """SHA-256 (first 16 hex digits) of every ``.py`` file of the package by its module path
    (:func:`module_files`), the package's version and numba's."""
    digest = hashlib.sha256(numba.__version__.encode())
    try:
        from importlib.metadata import version

        digest.update(version("fearfield-skrl").encode())
    except Exception:  # not installed: the sources alone
        pass
    for name, path in module_files().items():
        digest.update(name.encode())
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


MODULE_FOLDERS = {path.resolve(): name.rpartition("/")[0] for name, path in module_files().items()}
"""Each source file of the package (resolved) to its folder as a module path (``"fearfield_skrl/envs"``)."""


class SourceTreeCacheLocator(UserProvidedCacheLocator):
    """numba's cache locator for the package's kernels: a kernel is filed in :data:`CACHE_DIRECTORY` under its
    file's folder as a module path (:data:`MODULE_FOLDERS`), where numba's own locator files it under a hash of
    the file's absolute path, so that a second copy of the same sources compiled everything again. numba's source
    stamp is a hash of the file's content, so the copy's kernels are valid for the original and back."""

    def __init__(self, py_func: Callable, py_file: str) -> None:
        super().__init__(py_func, py_file)
        folder = MODULE_FOLDERS.get(Path(py_file).resolve())
        self._folder = str(CACHE_DIRECTORY / folder) if folder else super().get_cache_path()

    def get_cache_path(self) -> str:
        return self._folder


@contextlib.contextmanager
def _numba_cache_dir(directory: Path) -> Iterator[None]:
    """numba picks a kernel's cache folder when it is decorated: point it at ``directory``, through
    :class:`SourceTreeCacheLocator`, for that moment."""
    before = numba_config.CACHE_DIR, numba_config.CACHE_LOCATOR_CLASSES
    numba_config.CACHE_DIR = str(directory)
    numba_config.CACHE_LOCATOR_CLASSES = f"{__name__}.{SourceTreeCacheLocator.__qualname__}"
    try:
        yield
    finally:
        numba_config.CACHE_DIR, numba_config.CACHE_LOCATOR_CLASSES = before


def kernel(function: F | None = None, *, nogil: bool = False, ieee_division: bool = False) -> F | Callable[[F], F]:
    """``numba.njit(cache=True)`` with the cache in :data:`CACHE_DIRECTORY`; ``@kernel`` or ``@kernel(nogil=True)``.

    ``ieee_division=True`` compiles the kernel's divisions as IEEE ones (numba's ``error_model="numpy"``): no
    check for a zero divisor, which lets LLVM vectorize its loops, and the same value for every other divisor.
    Only for a kernel whose every divisor is nonzero by construction (its docstring says why), since a zero one
    then gives ``inf`` or ``nan`` where the default raises ``ZeroDivisionError``.
    """

    def decorate(py_function: F) -> F:
        error_model = "numpy" if ieee_division else "python"
        with _numba_cache_dir(CACHE_DIRECTORY):
            return numba.njit(cache=True, nogil=nogil, error_model=error_model)(py_function)

    return decorate(function) if function is not None else decorate


class FirstCompileNotice(numba_event.Listener):
    """Says once per process, on stderr, that the kernels compile, when the first kernel of the package compiles
    (numba's ``numba:compile`` event fires on a cache miss only: a warm cache says nothing), and counts the
    package's kernels compiled since (:attr:`compiled`), for a progress line."""

    def __init__(self) -> None:
        self.said = False
        self.compiled = 0
        """How many of the package's kernel signatures compiled in this process."""
        self.stream: TextIO | None = None
        """Where the notice goes (``None``: ``sys.stderr`` as it is when the notice is due)."""

    def on_start(self, event: numba_event.Event) -> None:
        if not _ours(event) or self.said:
            return
        self.said = True
        print(
            f"fearfield-skrl: compiling its kernels for this version (once, about a minute; `fearfield-compile` "
            f"does it ahead); cached in {CACHE_DIRECTORY}",
            file=self.stream or sys.stderr,
            flush=True,
        )

    def on_end(self, event: numba_event.Event) -> None:
        if _ours(event):
            self.compiled += 1


def _ours(event: numba_event.Event) -> bool:
    """Whether a compile event is of a kernel of this package."""
    function = getattr(event.data.get("dispatcher"), "py_func", None)
    return getattr(function, "__module__", "").startswith("fearfield_skrl")


COMPILE_NOTICE = FirstCompileNotice()
"""The package's one compile listener (registered on import)."""
numba_event.register("numba:compile", COMPILE_NOTICE)


def cache_is_warm() -> bool:
    """Whether this tree's cache holds any compiled kernel (numba's ``*.nbi`` index files; numba makes the cache's
    folders when the kernels are decorated, so folders alone say nothing)."""
    return any(CACHE_DIRECTORY.rglob("*.nbi"))
