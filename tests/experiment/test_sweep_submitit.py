"""The submitit backend (one Slurm job array, here on submitit's local executor): the local backend's tables, and
an array run again submits only what is not finished."""

from __future__ import annotations

import shutil

import pytest
from sweep_specs import SMALLEST, TABLES

from fearfield_skrl.cli.sweep import main as sweep_cli
from fearfield_skrl.experiment import SlurmSettings, sweep
from fearfield_skrl.experiment.running.config import ConfigError
from fearfield_skrl.experiment.sweeps.file import parse_sweep

pytest.importorskip("submitit")

LOCAL = SlurmSettings(cluster="local", timeout_min=20)


def test_a_job_array_gives_the_local_backends_tables_and_resumes_without_rerunning(tmp_path):
    spec = parse_sweep(SMALLEST)
    sweep(spec, tmp_path / "local", workers=1, progress=False)
    out = sweep(spec, tmp_path / "array", backend="submitit", progress=False, slurm=LOCAL)
    for name in TABLES:
        assert (out / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    first, second = sorted((out / "points").glob("*/seed-*"))
    kept = {path: path.stat().st_mtime_ns for path in first.iterdir()}
    shutil.rmtree(second)  # the second task was killed before it finished
    arrays = len(list((out / "submitit").iterdir()))
    sweep(spec, out, backend="submitit", progress=False, slurm=LOCAL)
    assert {path: path.stat().st_mtime_ns for path in first.iterdir()} == kept  # the finished run was not rerun
    assert (second / "run.json").is_file()
    for name in TABLES:
        assert (out / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    assert len(list((out / "submitit").iterdir())) == arrays + 1  # one task submitted: the missing run
    sweep(spec, out, backend="submitit", progress=False, slurm=LOCAL)
    assert len(list((out / "submitit").iterdir())) == arrays + 1  # everything finished: nothing submitted


def test_slurm_settings_need_the_submitit_backend(tmp_path):
    with pytest.raises(ConfigError, match="Slurm settings need backend='submitit'"):
        sweep(parse_sweep(SMALLEST), tmp_path, slurm=LOCAL, progress=False)


def test_the_cli_refuses_slurm_options_without_the_backend_and_bad_values(tmp_path, capsys):
    sweep_file = tmp_path / "sweep.yaml"
    sweep_file.write_text("base: configs/paper.yaml\nmethods: [q_learning]\n")
    assert sweep_cli([str(sweep_file), "--partition", "cpu"]) == 2
    assert "need --backend submitit" in capsys.readouterr().err
    assert sweep_cli([str(sweep_file), "--backend", "submitit", "--timeout-min", "0"]) == 2
    assert "--timeout-min must be >= 1, got 0" in capsys.readouterr().err


def test_the_settings_reach_submitit_by_its_names():
    parameters = SlurmSettings(partition="cpu", timeout_min=30, cpus_per_task=2, mem_gb=8.0, array_parallelism=16)
    assert parameters.parameters() == {
        "timeout_min": 30,
        "cpus_per_task": 2,
        "mem_gb": 8.0,
        "slurm_array_parallelism": 16,
        "slurm_partition": "cpu",
    }
    assert "slurm_partition" not in SlurmSettings().parameters()  # the cluster's default partition
