"""No stale kernel: a change to a callee's source reaches every caller on the next run."""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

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
    shutil.copytree(REPO / "fearfield_skrl", folder / "fearfield_skrl", ignore=shutil.ignore_patterns("__pycache__"))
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


ANNOUNCE_PROBE = (
    "import fearfield_skrl.agents, fearfield_skrl.envs, fearfield_skrl.compiled_trainer\n"  # every kernel decorated
    "from fearfield_skrl.compiled import announce_first_compile\n"
    "print(announce_first_compile())\n"
)


def announces(cache: Path, code: str = ANNOUNCE_PROBE) -> tuple[str, str]:
    """Run ``code`` in a fresh process on the numba cache ``cache``; its stdout and stderr."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip(), out.stderr


def test_the_first_compile_is_announced_on_a_cold_cache_and_not_on_a_warm_one(tmp_path):
    cache = tmp_path / "cache"
    said, err = announces(cache)
    assert said == "True" and "compiling its kernels" in err
    assert str(cache) in err  # it names the folder
    assert any(cache.rglob("*")), "numba made the cache's folders when the kernels were decorated"
    said, err = announces(cache)  # decorated again, still nothing compiled: still cold
    assert said == "True"
    announces(cache, PROBE)  # one kernel compiled and cached
    said, err = announces(cache)
    assert said == "False" and "compiling" not in err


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

    roots = compiled._source_roots()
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
