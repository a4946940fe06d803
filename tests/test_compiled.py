"""No stale kernel: a change to a callee's source reaches every caller on the next run."""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

import fearfield_skrl
from fearfield_skrl import compiled

REPO = Path(fearfield_skrl.__file__).resolve().parent.parent
PROBE = (
    "import numpy as np\n"
    "from fearfield_skrl.agents.step_kernels import step_draws\n"
    "from fearfield_skrl.compiled import CACHE_DIRECTORY\n"
    "print(step_draws(np.array([7], dtype=np.uint64), np.array([0]), 1)[0, 0], CACHE_DIRECTORY)\n"
)


def copy_of_the_package(folder: Path) -> Path:
    """The package as an install lays it out (``envs`` inside it), in ``folder``."""
    skipped = shutil.ignore_patterns("__pycache__", "envs")  # a work tree's link to envs: copied below
    shutil.copytree(REPO / "fearfield_skrl", folder / "fearfield_skrl", ignore=skipped)
    shutil.copytree(REPO / "envs", folder / "fearfield_skrl" / "envs", ignore=shutil.ignore_patterns("__pycache__"))
    return folder / "fearfield_skrl"


def run_probe(folder: Path, cache: Path) -> tuple[float, str]:
    env = {**os.environ, "PYTHONPATH": str(folder), "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=folder, env=env, capture_output=True, text=True, check=True)
    value, directory = out.stdout.split()
    return float(value), directory


def test_changing_only_a_callee_recompiles_its_callers(tmp_path):
    package = copy_of_the_package(tmp_path)
    cache = tmp_path / "cache"
    first, first_dir = run_probe(tmp_path, cache)
    assert first_dir.startswith(str(tmp_path))  # the copy ran, not the installed package
    assert any(Path(first_dir).rglob("*.nbi"))  # and its kernels were cached
    assert run_probe(tmp_path, cache) == (first, first_dir)  # an unchanged tree reuses its cache
    streams = package / "random_streams.py"
    source = streams.read_text()
    assert "* _TO_UNIT\n" in source
    streams.write_text(source.replace("* _TO_UNIT\n", "* _TO_UNIT * 0.5\n", 1))  # step_draws' callee alone
    second, second_dir = run_probe(tmp_path, cache)
    assert second == first * 0.5
    assert second_dir != first_dir


TWO_KERNELS = (
    "import numpy as np\n"
    "from fearfield_skrl.agents.step_kernels import step_draws\n"
    "from fearfield_skrl.envs.moves import clipped_move, NO_WALLS\n"
    "from fearfield_skrl.compiled import COMPILE_NOTICE\n"
    "step_draws(np.array([7], dtype=np.uint64), np.array([0]), 1)\n"
    "clipped_move(0, 1, 1, 2, 2, NO_WALLS)\n"
    "print(COMPILE_NOTICE.compiled)\n"
)


def announces(cache: Path, code: str = TWO_KERNELS, package_from: Path | None = None) -> tuple[str, str]:
    """Run ``code`` in a fresh process on the numba cache ``cache`` (the package imported from the folder
    ``package_from``, if given); its stdout and stderr."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    if package_from is not None:
        env["PYTHONPATH"] = str(package_from)
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=package_from, env=env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip(), out.stderr


def test_the_library_says_once_on_stderr_that_it_compiles_and_nothing_on_a_warm_cache(tmp_path):
    cache = tmp_path / "cache"
    compiled, err = announces(cache)
    assert int(compiled) >= 2  # both kernels (and their callees) compiled, counted
    assert err.count("compiling its kernels") == 1 and str(cache) in err  # once, naming the folder
    compiled, err = announces(cache)
    assert compiled == "0" and "compiling" not in err  # loaded from the cache: silent


def test_an_installed_copy_and_the_source_tree_share_one_cache_key(tmp_path):
    probe = "from fearfield_skrl.compiled import SOURCE_HASH; print(SOURCE_HASH)"

    def source_hash(root: Path) -> str:
        env = {**os.environ, "PYTHONPATH": str(root)}
        return subprocess.run(
            [sys.executable, "-c", probe], cwd=root, env=env, capture_output=True, text=True, check=True
        ).stdout.strip()

    copy_of_the_package(tmp_path)  # envs inside the package, as pip installs it
    assert source_hash(tmp_path) == source_hash(REPO)  # envs beside it, as in the source tree
    assert source_hash(tmp_path) == compiled.SOURCE_HASH


def test_a_copy_of_the_sources_elsewhere_loads_the_kernels_another_copy_compiled(tmp_path):
    cache = tmp_path / "cache"
    code = TWO_KERNELS + "import fearfield_skrl; print(fearfield_skrl.__file__)\n"
    for name in ("first", "second"):
        copy_of_the_package(tmp_path / name)  # the install's layout, each in its own folder
    compiled, file = announces(cache, code, tmp_path / "first")[0].split()
    assert int(compiled) >= 2 and file.startswith(str(tmp_path / "first"))  # the first copy ran and compiled
    compiled, file = announces(cache, code, tmp_path / "second")[0].split()
    assert compiled == "0" and file.startswith(str(tmp_path / "second"))  # the second loaded them
    compiled, file = announces(cache, code, REPO)[0].split()
    assert compiled == "0" and file.startswith(str(REPO))  # and the source tree (envs beside the package)


def test_the_cache_folder_changes_with_any_source_file_of_the_package_envs_included(tmp_path):
    package = copy_of_the_package(tmp_path)
    probe = "from fearfield_skrl.compiled import CACHE_DIRECTORY; print(CACHE_DIRECTORY)"
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def folder() -> str:
        return subprocess.run(
            [sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True, check=True
        ).stdout.strip()

    first = folder()
    maps = package / "envs" / "maps.py"
    maps.write_text(maps.read_text() + "\n# an edit\n")
    assert folder() != first


def test_the_hash_covers_the_envs_wherever_they_are_installed_from():
    import fearfield_skrl.envs

    roots = compiled.source_roots()
    assert Path(fearfield_skrl.envs.__file__).resolve().parent in roots  # `envs/` at the top in a source install
    assert compiled.PACKAGE_ROOT in roots


def test_an_unwritable_cache_home_falls_back_to_the_temporary_folder(tmp_path):
    (tmp_path / "a_file").write_text("")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "a_file" / "cache")  # under a file: no folder can be made there
    probe = "from fearfield_skrl.compiled import CACHE_DIRECTORY; print(CACHE_DIRECTORY)"
    folder = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    fallback = Path(tempfile.gettempdir()) / f"fearfield_skrl-{os.getuid()}"
    assert Path(folder.stdout.strip()).parent == fallback


def _ieee_ratio(a: float, b: float) -> float:
    return a / b


def _checked_ratio(a: float, b: float) -> float:
    return a / b


def test_ieee_division_gives_infinity_for_a_zero_divisor_where_the_default_raises_and_agrees_elsewhere():
    ieee, checked = compiled.kernel(ieee_division=True)(_ieee_ratio), compiled.kernel(_checked_ratio)
    assert ieee(1.0, 0.0) == float("inf")
    with pytest.raises(ZeroDivisionError):
        checked(1.0, 0.0)
    assert ieee(1.0, 3.0) == checked(1.0, 3.0) == 1.0 / 3.0
