"""The Ray backend: the same tables as the local one, and a Tune search algorithm's points in the tables."""

from __future__ import annotations

import json

import pytest
import yaml
from sweep_specs import SMALLEST, TABLES, TINY

from fearfield_skrl.experiment import sweep
from fearfield_skrl.experiment.csv_tables import read_rows as read_table
from fearfield_skrl.experiment.sweeps.file import parse_sweep
from fearfield_skrl.experiment.sweeps.runner import worker_start_method


@pytest.fixture(scope="module")
def ray_session():
    """One local Ray session for this module's Ray tests (starting Ray is most of their time)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def test_the_ray_backend_and_skrls_loop_give_byte_identical_tables(tmp_path, ray_session):
    assert worker_start_method() == "forkserver"  # this process runs Ray: the local workers must not fork it
    sweep(parse_sweep(SMALLEST), tmp_path / "local", workers=1, progress=False)  # the compiled loop
    sweep(parse_sweep(SMALLEST), tmp_path / "out", backend="ray", workers=2, progress=False, engine="skrl")
    for name in TABLES:
        assert (tmp_path / "out" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    assert yaml.safe_load((tmp_path / "out" / "sweep.yaml").read_text())["engine"] == "skrl"
    for folder, engine in (("local", "compiled"), ("out", "skrl")):  # the sweep file's default, then the override
        run = json.loads(next((tmp_path / folder / "points").glob("*/seed-*/run.json")).read_text())
        assert {timing["engine"] for timing in run["timings"].values()} == {engine}
    assert len(list((tmp_path / "out" / "ray" / "tune").glob("*/result.json"))) == 2


def test_a_tune_search_algorithm_samples_points_that_the_tables_include(tmp_path, ray_session):
    from ray import tune
    from ray.tune.search import BasicVariantGenerator

    spec = parse_sweep({**TINY, "methods": ["fear_field"], "seeds": [0], "grid": {"agent.n_steps": [800]}})
    sweep(
        spec,
        tmp_path / "out",
        backend="ray",
        workers=2,
        progress=False,
        search_alg=BasicVariantGenerator(random_state=0),
        param_space={"agent.n_dataset": tune.grid_search([100, 200])},
        metric="fear_field/unsafe_rate_mean",
        mode="min",
    )
    rows = read_table(tmp_path / "out" / "sweep.csv")
    sampled = {row["agent.n_dataset"] for row in rows if row["point"].startswith("agent.n_dataset=")}
    assert sampled == {"100", "200"}
