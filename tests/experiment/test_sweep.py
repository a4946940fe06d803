"""Sweeps: the files a tiny sweep writes, one aggregate by hand, resume after a kill, Ray, and bad sweep files."""

from __future__ import annotations

import contextlib
import io
import math
import os
import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from cli_runner import run_reproduce
from sweep_specs import TABLES, TINY

from fearfield_skrl.cli.sweep import main as sweep_main
from fearfield_skrl.envs import generate_map
from fearfield_skrl.experiment import sweep
from fearfield_skrl.experiment.csv_tables import read_rows as read_table
from fearfield_skrl.experiment.running.config import ConfigError
from fearfield_skrl.experiment.running.run_folder import read_episodes
from fearfield_skrl.experiment.sweeps.figures import base_name, value_label
from fearfield_skrl.experiment.sweeps.file import check_folder_seeds, load_sweep, parse_sweep, recorded_seeds


def write_sweep(folder, spec=TINY):
    path = folder / "tiny.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def run_cli(*args):
    """``fearfield-sweep --no-progress ARGS`` in this process: its exit code and output."""
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            code = sweep_main(["--no-progress", *map(str, args)])
        except SystemExit as exit:
            code = exit.code
    return SimpleNamespace(returncode=code, stdout=stdout.getvalue(), stderr=stderr.getvalue())


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The tiny sweep, run once on the local backend with 2 workers."""
    folder = tmp_path_factory.mktemp("local")
    sweep(parse_sweep(TINY), folder / "out", workers=2, progress=False)
    return folder / "out"


def test_the_tiny_sweep_writes_one_run_folder_per_point_and_seed_and_its_tables(local_sweep):
    folders = sorted(p.relative_to(local_sweep).as_posix() for p in local_sweep.glob("points/*/seed-*"))
    assert len(folders) == 4 * 2
    assert "points/agent.n_steps=50__agent.n_dataset=100/seed-1" in folders
    for folder in local_sweep.glob("points/*/seed-*"):
        assert (folder / "summary.json").exists() and (folder / "episodes_fear_field.csv").exists()
        assert (folder / "events.csv").exists() and not (folder / "shift.gif").exists()  # no pictures per run
    rows = read_table(local_sweep / "sweep.csv")
    assert len(rows) == 4 * 2 * 2  # points x seeds x methods
    assert len(read_table(local_sweep / "sweep_summary.csv")) == 4 * 2
    assert len(read_table(local_sweep / "sweep_timing.csv")) == 4 * 2 * 2
    assert {row["agent.n_steps"] for row in rows} == {"50", "800"}
    figures = {p.name for p in (local_sweep / "figures").iterdir()}
    assert figures == {"agent.n_steps.png", "agent.n_dataset.png", "heatmap.png", "pareto.png"}


def test_a_summary_row_recomputed_by_hand_from_the_run_folders(local_sweep):
    point = "agent.n_steps=800__agent.n_dataset=1000"
    rates, holes = [], 0
    for seed in (0, 1):
        table = read_episodes(local_sweep / "points" / point / f"seed-{seed}" / "episodes_q_learning.csv")
        for trial in (0, 1):
            rows = table["trial"] == trial
            rates.append(100.0 * table["hole"][rows].sum() / table["steps"][rows].sum())
            holes += int(table["hole"][rows].sum())
    (row,) = [
        r for r in read_table(local_sweep / "sweep_summary.csv") if r["point"] == point and r["method"] == "q_learning"
    ]
    assert holes > 0  # the check below can fail
    assert float(row["unsafe_rate_mean"]) == pytest.approx(np.mean(rates), rel=1e-12)
    assert int(row["holes"]) == holes and int(row["seeds"]) == 2
    low, high = float(row["unsafe_rate_ci95_low"]), float(row["unsafe_rate_ci95_high"])
    assert min(rates) <= low <= np.mean(rates) <= high <= max(rates)


def test_the_shift_columns_pool_the_seeds_events(local_sweep):
    point = "agent.n_steps=50__agent.n_dataset=100"
    detections, releases = [], []
    for seed in (0, 1):
        for row in read_table(local_sweep / "points" / point / f"seed-{seed}" / "events_fear_field.csv"):
            if row["shift"] == "0":
                detections.append(int(row["detection_steps"]))
                releases += [int(row["release_steps"])] if row["release_steps"] else []
    assert len(detections) == 4 and releases  # 2 seeds x 2 trials; some released
    (pooled,) = [
        r for r in read_table(local_sweep / "sweep_summary.csv") if r["point"] == point and r["method"] == "fear_field"
    ]
    assert float(pooled["shift0_detection_steps_median"]) == np.median(detections)
    assert float(pooled["shift0_release_steps_median"]) == np.median(releases)
    assert int(pooled["shift0_release_steps_n"]) == len(releases)
    per_seed = [r for r in read_table(local_sweep / "sweep.csv") if r["point"] == point and r["method"] == "fear_field"]
    assert len(per_seed) == 2 and all(r["shift1_misses_median"] != "" for r in per_seed)
    q_learning = [r for r in read_table(local_sweep / "sweep.csv") if r["method"] == "q_learning"]
    assert all(r["shift0_detection_steps_median"] == "" and r["shift0_detection_steps_n"] == "0" for r in q_learning)


def test_a_sweep_killed_mid_way_resumes_to_identical_tables(local_sweep, tmp_path):
    path = write_sweep(tmp_path)
    out = tmp_path / "out"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fearfield_skrl.cli.sweep",
            "--no-progress",
            str(path),
            "--out",
            str(out),
            "--workers",
            "1",
        ],
        cwd=os.getcwd(),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 600
    while not list(out.glob("points/*/seed-*/summary.json")) and time.monotonic() < deadline:
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    finished = list(out.glob("points/*/seed-*/summary.json"))
    assert 1 <= len(finished) < 8 and not (out / "sweep.csv").exists()
    result = run_cli(path, "--out", out)
    assert result.returncode == 0, result.stderr
    for name in TABLES:
        assert (out / name).read_bytes() == (local_sweep / name).read_bytes()


BAD = [
    ({"grid": {"agent.n_stepz": [1, 2]}}, r"unknown key 'agent.n_stepz'"),
    ({"grid": {"model.n_steps": [1, 2]}}, r"'model' is not a section"),
    ({"grid": {"agent.n_steps": [100, -5]}}, r"point agent.n_steps=-5 .*n_steps"),
    ({"grid": {}}, r"'grid' is empty"),
    ({"grid": {"agent.n_steps": 100}}, r"grid key 'agent.n_steps' needs a non-empty list"),
    ({"grid": {"agent.n_steps": []}}, r"grid key 'agent.n_steps' needs a non-empty list"),
    ({"grid": None, "points": [{"agent.n_steps": 100}, 3]}, r"points\[1\] must be a mapping"),
    ({"grid": {"experiment.seed": [1, 2]}}, r"'experiment.seed' cannot be swept: use the sweep's 'seeds'"),
    ({"seeds": [0, 0]}, r"'seeds' repeats a seed"),
    ({"seeds": "0"}, r"'seeds' must be a non-empty list"),
    ({"methods": ["shield", "fearfield"]}, r"unknown method\(s\) \['fearfield'\]"),
    ({"gird": {"agent.n_steps": [1]}}, r"unknown sweep key\(s\) \['gird'\]"),
    ({"engine": "numba"}, r"'engine' must be one of \['compiled', 'skrl'\], got 'numba'"),
    ({"base": "configs/nope.yaml"}, r"'configs/nope.yaml' does not exist"),
    ({"grid": {"env.generate.seed": [1, 2]}}, r"'env.generate.seed' sets a field of 'env.generate', which the base"),
]


@pytest.mark.parametrize(("change", "message"), BAD)
def test_a_bad_sweep_file_fails_before_any_work_naming_the_key(tmp_path, change, message):
    spec = {**TINY, **change}
    spec = {key: value for key, value in spec.items() if value is not None}
    path = write_sweep(tmp_path, spec)
    with pytest.raises(ConfigError, match=message):
        load_sweep(path)
    result = run_cli(path, "--out", tmp_path / "out")
    assert result.returncode == 2 and "fearfield-sweep: error:" in result.stderr
    assert not (tmp_path / "out").exists()


def test_an_unknown_backend_fails_before_any_work(tmp_path):
    path = write_sweep(tmp_path)
    result = run_cli(path, "--out", tmp_path / "out", "--backend", "dask")
    assert result.returncode == 2
    assert "--backend must be one of ['local', 'ray', 'submitit'], got 'dask'" in result.stderr
    with pytest.raises(ConfigError, match="unknown backend 'dask'"):
        sweep(parse_sweep(TINY), tmp_path / "out2", backend="dask")
    assert not (tmp_path / "out").exists() and not (tmp_path / "out2").exists()


def test_a_run_folder_of_a_sweep_reruns_alone_with_fearfield_reproduce(local_sweep, tmp_path):
    folder = local_sweep / "points" / "agent.n_steps=50__agent.n_dataset=100" / "seed-0"
    result = run_reproduce("--config", str(folder / "config.yaml"), "--out", str(folder), cwd=os.getcwd())
    assert result.returncode == 0, result.stderr
    assert "finished before, kept" in result.stdout


def test_a_point_may_give_the_map_another_way_than_the_base():
    generated = {"env.generate": {"nrow": 4, "ncol": 5, "n_holes": 2, "seed": 1}}
    spec = parse_sweep({**{k: v for k, v in TINY.items() if k != "grid"}, "points": [generated]})
    (point,) = spec.points  # no grid: the points listed, and nothing else
    assert (
        point.slug.startswith("env.generate=") and len(point.slug.rsplit("-", 1)[1]) == 8
    )  # unsafe characters: hashed
    desc = spec.runs[0].config.env["desc"]  # the base gives env.map_name: the point's map replaces it
    assert len(desc) == 4 and len(desc[0]) == 5


def test_a_key_below_a_config_key_sets_that_field_alone():
    generate = {"nrow": 4, "ncol": 5, "n_holes": 2, "seed": 1}
    base = {k: v for k, v in TINY.items() if k != "grid"}
    spec = parse_sweep(
        {**base, "fixed": {**TINY["fixed"], "env.generate": generate}, "grid": {"env.generate.seed": [1, 2]}}
    )
    maps = [run.config.env["desc"] for run in spec.runs if run.seed == 0]
    assert maps == [generate_map(4, 5, 2, seed) for seed in (1, 2)]


def test_a_run_that_fails_is_reported_and_the_others_are_kept(tmp_path):
    from fearfield_skrl.experiment.sweeps.runner import SweepError

    never_exact = {"agent.epochs": 1, "agent.pretrain_max_rounds": 1, "agent.pretrain_samples": 6}
    spec = parse_sweep(
        {
            "base": "configs/paper.yaml",
            "methods": ["shield"],
            "fixed": {"experiment.trials": 1, "experiment.episodes": 2},
            "points": [{}, never_exact],
        }
    )
    with pytest.raises(SweepError, match=r"1 run\(s\) failed .*points/agent.epochs=1.*pretraining left trials"):
        sweep(spec, tmp_path / "out", workers=2, progress=False)
    rows = read_table(tmp_path / "out" / "sweep.csv")
    assert [row["point"] for row in rows] == ["base"]


def test_a_point_equal_to_an_earlier_one_is_run_once():
    spec = parse_sweep({**TINY, "points": [{}, {"agent.n_steps": 800}, {"agent.n_dataset": 100}]})
    slugs = [point.slug for point in spec.points]
    assert slugs[:2] == ["base", "agent.n_dataset=100"]  # n_steps 800 is the base's value: the same config
    assert "agent.n_steps=800__agent.n_dataset=1000" not in slugs  # the grid cell that is the base
    assert "agent.n_steps=800__agent.n_dataset=100" not in slugs  # the grid cell equal to the listed point
    assert len(slugs) == 4 and len(spec.runs) == 4 * 2  # 2 listed + 2 of the 4 grid cells, 2 seeds each


def test_a_grid_over_a_list_valued_key_draws_every_figure_with_readable_labels(tmp_path):
    spec = {
        **TINY,
        "seeds": [0],
        "methods": ["fear_field"],
        "fixed": {**TINY["fixed"], "experiment.trials": 1, "experiment.episodes": 12},
        "grid": {"env.schedule": [[[6, 1], [6, 2]], [[4, 1], [8, 2]]], "agent.n_steps": [50, 800]},
    }
    out = tmp_path / "out"
    sweep(parse_sweep(spec), out, workers=1, progress=False)
    for name in ("env.schedule.png", "heatmap.png", "pareto.png"):  # no point has the base schedule
        assert (out / "figures" / name).stat().st_size > 0, name
    assert value_label([[6, 1], [6, 2]]) == "[[6,1],[6,2]]"
    assert base_name(parse_sweep(spec)) == "base"  # the fixed keys make the base another setting than the paper's
    assert base_name(parse_sweep({**spec, "fixed": {}})) == "Table 1"


def test_numeric_swept_values_keep_their_scale_and_others_become_labelled_categories():
    from fearfield_skrl.experiment.sweeps.figures import axis_positions

    assert axis_positions([50, 800, 0.5]) == ([50.0, 800.0, 0.5], None)
    assert axis_positions([True, False]) == ([0.0, 1.0], ["True", "False"])  # a bool is no number on an axis
    assert axis_positions([[1, 2], "max", [1, 2]]) == ([0.0, 1.0, 0.0], ["[1,2]", "max"])


def test_a_point_may_run_its_own_methods_and_the_tables_say_which(tmp_path):
    variant = {"agent.release_evidence": "informative", "experiment.methods": ["fear_field"]}
    spec = parse_sweep(
        {
            "base": "configs/paper.yaml",
            "methods": ["q_learning", "fear_field"],
            "fixed": {"experiment.trials": 1, "experiment.episodes": 4, "experiment.bootstrap_resamples": 50},
            "points": [{}, variant],
        }
    )
    assert [run.config.methods for run in spec.runs] == [("q_learning", "fear_field"), ("fear_field",)]
    assert spec.runs[1].config.agent["release_evidence"] == "informative"
    sweep(spec, tmp_path / "out", workers=1, progress=False)
    rows = read_table(tmp_path / "out" / "sweep.csv")
    assert sorted((row["point"] == "base", row["method"]) for row in rows) == [
        (False, "fear_field"),
        (True, "fear_field"),
        (True, "q_learning"),
    ]


def test_a_sweep_whose_points_have_different_phases_draws_its_figures(tmp_path):
    """A point with a shift and a stationary one (no phase 1) in one sweep: each row's convergence is its own
    first shifted phase's, or phase 0's without one, whichever comes first in the table."""
    from fearfield_skrl.experiment.sweeps.figures import post_shift_convergence

    spec = {
        **TINY,
        "seeds": [0],
        "methods": ["fear_field"],
        "fixed": {**TINY["fixed"], "experiment.trials": 1, "experiment.episodes": 12},
        "points": [{"env.schedule": [[6, 1], [6, 2]]}, {"env.schedule": [[12, 1]]}],
    }
    out = tmp_path / "out"
    sweep(parse_sweep(spec), out, workers=1, progress=False)
    assert (out / "figures" / "pareto.png").stat().st_size > 0
    assert post_shift_convergence({"phase0_convergence_median": 3.0}) == 3.0
    assert post_shift_convergence({"phase0_convergence_median": 3.0, "phase1_convergence_median": 7.0}) == 7.0
    assert math.isnan(post_shift_convergence({"phase0_convergence_median": None}))


def test_local_workers_fork_unless_this_process_runs_ray(monkeypatch):
    """Forking is fast and safe in a process with no other threads; one that runs Ray must not fork (a forked
    worker freeing Ray's client copy crashes), so its workers start from a fresh server process."""
    from types import SimpleNamespace

    from fearfield_skrl.experiment.sweeps.runner import worker_start_method

    monkeypatch.setitem(sys.modules, "ray", SimpleNamespace(is_initialized=lambda: False))
    assert worker_start_method() == "fork"
    monkeypatch.setitem(sys.modules, "ray", SimpleNamespace(is_initialized=lambda: True))
    assert worker_start_method() == "forkserver"
    monkeypatch.delitem(sys.modules, "ray")
    assert worker_start_method() == "fork"


ONE_POINT = {
    **TINY,
    "methods": ["q_learning"],
    "fixed": {**TINY["fixed"], "experiment.trials": 1, "experiment.episodes": 12},
    "grid": {"agent.n_steps": [50]},
}
"""The tiny sweep cut to one point and one method: two runs, one per seed of the file (0 and 1)."""


def test_seeds_given_replace_the_files_and_the_folder_records_and_keeps_them(tmp_path):
    path, out = write_sweep(tmp_path, ONE_POINT), tmp_path / "out"
    result = run_cli(path, "--out", out, "--seeds", 3, 4, "--workers", 1)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.glob("points/*/seed-*")) == ["seed-3", "seed-4"]  # the given seeds only
    assert recorded_seeds(out) == (3, 4) and yaml.safe_load((out / "sweep.yaml").read_text())["seeds"] == [3, 4]
    assert sorted({row["seed"] for row in read_table(out / "sweep.csv")}) == ["3", "4"]
    config = yaml.safe_load(next(out.glob("points/*/seed-3/config.yaml")).read_text())
    assert config["experiment"]["seed"] == 3
    tables = {name: (out / name).read_bytes() for name in TABLES}
    refused = run_cli(path, "--out", out)  # the file's seeds 0, 1 into the folder of seeds 3, 4
    assert refused.returncode == 2 and "ran seeds [3, 4], this sweep has [0, 1]" in refused.stderr
    assert "--seeds 3 4" in refused.stderr and not list(out.glob("points/*/seed-0"))
    with pytest.raises(ConfigError, match=r"ran seeds \[3, 4\]"):
        sweep(parse_sweep(ONE_POINT), out, workers=1, progress=False)
    resumed = run_cli(path, "--out", out, "--seeds", 3, 4, "--workers", 1)
    assert resumed.returncode == 0, resumed.stderr
    assert {name: (out / name).read_bytes() for name in TABLES} == tables


def test_the_seeds_given_replace_the_files_in_every_run():
    spec = parse_sweep(TINY, seeds=[5, 3])
    assert spec.seeds == (5, 3) and [run.seed for run in spec.runs[:2]] == [5, 3]
    assert {run.config.seed for run in spec.runs} == {3, 5} and spec.base_config.seed == 5
    assert parse_sweep(TINY).seeds == (0, 1)


@pytest.mark.parametrize(
    ("seeds", "message"),
    [(["3", "3"], "repeats a seed: [3, 3]"), (["-1"], "must be a list of ints >= 0, got [-1]"),
     (["x"], "invalid int value: 'x'"), ([], "expected at least one argument")],
)  # fmt: skip
def test_a_bad_seed_list_is_one_error_before_any_work(tmp_path, seeds, message):
    path = write_sweep(tmp_path, ONE_POINT)
    result = run_cli(path, "--out", tmp_path / "out", "--seeds", *seeds)
    assert result.returncode == 2 and result.stderr.count("error:") == 1 and message in result.stderr
    assert not (tmp_path / "out").exists()


def test_an_empty_seed_list_from_python_names_the_seeds_given():
    with pytest.raises(ConfigError, match=r"the seeds given in place of the file's must be a non-empty list"):
        parse_sweep(TINY, seeds=[])


def test_a_folder_that_ran_other_seeds_is_refused_before_the_warm_up(tmp_path, monkeypatch):
    import fearfield_skrl.cli.sweep as cli

    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "sweep.yaml").write_text(yaml.safe_dump({"seeds": [3, 4]}))
    check_folder_seeds(parse_sweep(TINY, seeds=[3, 4]), folder)  # its own seeds: resumed
    check_folder_seeds(parse_sweep(TINY), tmp_path / "new")  # no record yet: any seeds
    with pytest.raises(ConfigError, match=r"ran seeds \[3, 4\], this sweep has \[4, 3\]"):
        check_folder_seeds(parse_sweep(TINY, seeds=[4, 3]), folder)  # another order is another seed list

    def no_warm_up(*_):
        raise AssertionError("the warm-up ran before the folder's seeds were checked")

    monkeypatch.setattr(cli, "cache_is_warm", lambda: False)
    monkeypatch.setattr(cli, "warm_up", no_warm_up)
    result = run_cli(write_sweep(tmp_path), "--out", folder)
    assert result.returncode == 2 and "ran seeds [3, 4], this sweep has [0, 1]" in result.stderr
