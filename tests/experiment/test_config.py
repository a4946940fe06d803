"""A bad config fails before any work, with a message that names the key."""

from pathlib import Path

import pytest
import yaml

from fearfield_skrl.experiment.running.config import ConfigError, load_config, parse_config
from fearfield_skrl.experiment.running.envs import make_vector_env
from fearfield_skrl.experiment.sweeps.file import load_sweep


def test_the_paper_config_is_table_1(tmp_path):
    config = load_config("configs/paper.yaml")
    assert config.methods == ("q_learning", "shield", "fear_field")
    assert (config.trials, config.episodes, config.seed) == (50, 700, 0)
    assert config.phase_bounds == [(0, 350), (350, 550), (550, 700)]
    cfg = config.agent_cfg("fear_field", first_trial=0, env=make_vector_env(config.env, 1))
    assert (cfg.method, cfg.autoreset_mode, cfg.seed, cfg.desc) == ("fear_field", "same_step", 0, config.env["desc"])
    assert (cfg.learning_rate, cfg.discount_factor, cfg.epsilon_start, cfg.epsilon_decay) == (0.4, 0.999, 0.4, 5e-5)
    assert (cfg.shield_penalty, cfg.fear_field_penalty, cfg.n_dataset, cfg.n_steps) == (-10.0, -2.0, 1000, 800)
    assert config.env["rewards"] == {"step": -0.01, "wall": -1.0, "hole": -100.0, "goal": 100.0}
    assert len(config.env["desc"]) == 10


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"agent": {"alpha": 0.4}}, r"unknown key\(s\) 'agent.alpha'"),
        ({"envs": {}}, r"unknown section\(s\) \['envs'\]"),
        ({"experiment": {"methods": ["dqn"]}}, r"unknown method\(s\) \['dqn'\]"),
        ({"experiment": {"trials": 0}}, "experiment.trials must be an int >= 1"),
        ({"experiment": {"trials": 2, "trial": 5}}, "experiment.trial 5 is not one of the 2 trials"),
        ({"agent": {"learning_rate": 5}}, "learning_rate must be in"),
        ({"agent": {"method": "shield"}}, "set by the experiment"),
        ({"env": {"map_name": "nope"}}, "unknown map name 'nope'"),
        ({"env": {"desc": ["SHF", "HFG"]}}, "cannot be reached"),
        ({"env": {"schedule": [[0, 1]]}}, "lengths must be positive"),
        ({"env": {"rewards": {"walls": -1}}}, r"unknown reward key\(s\) \['walls'\]"),
        ({"env": {"map_name": "paper10x10", "desc": ["SG"]}}, "only one of"),
        ({"env": {"generate": {"nrows": 3}}}, "env.generate takes the keys"),
        ({"trainer": {"retrain_max_wait": 5}}, r"unknown section\(s\) \['trainer'\]"),
        ({"experiment": {"algorithm": "dqn"}}, "experiment.algorithm must be one of"),
        ({"env": {"gymnasium": "Taxi-v4"}}, "env.gymnasium must be one of"),
        ({"env": {"gymnasium": "CliffWalking-v1", "rewards": {"hole": -5}}}, "env.rewards cannot be set"),
        ({"env": {"gymnasium": "CliffWalking-v1", "desc": ["SG"]}}, "only one of"),
        ({"agent": {"release_evidence": "some"}}, r"release_evidence must be one of \('all', 'informative'\)"),
        ({"agent": {"release_requires_retrain": 1}}, "release_requires_retrain must be True or False"),
        ({"agent": {"unsafe_tiles": "F"}}, "unsafe_tiles must be a non-empty string of map letters other than S F G"),
    ],
)
def test_bad_configs_name_the_problem(raw, message):
    with pytest.raises(ConfigError, match=message):
        parse_config(raw)


def test_generated_map_and_overrides(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"env": {"generate": {"nrow": 5, "ncol": 6, "n_holes": 4, "seed": 3}}}))
    config = load_config(path, {"trials": 3, "episodes": 900, "methods": ["shield"]})
    assert len(config.env["desc"]) == 5 and sum(row.count("H") for row in config.env["desc"]) == 4
    assert config.trials == 3 and config.methods == ("shield",)
    assert config.phase_bounds == [(0, 350), (350, 550), (550, 900)]  # the last stride holds past the schedule


def test_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("agent: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)


def test_the_paper_config_is_shipped_with_the_package(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no configs/ folder here
    assert load_config("configs/paper.yaml").trials == 50


def test_a_config_without_a_schedule_runs_the_papers():
    assert parse_config({}).env["schedule"] == [[350, 1], [200, 2], [150, 1]]
    assert parse_config({}).env["schedule"] == load_config("configs/paper.yaml").env["schedule"]


def test_a_resolved_gymnasium_config_as_a_run_folder_writes_it_loads_again_as_it_was():
    config = parse_config({"env": {"gymnasium": "FrozenLake-v1/8x8-slippery", "schedule": [[3, 1]]}})
    written = yaml.safe_load(yaml.safe_dump({"fingerprint": config.fingerprint(), **config.to_dict()}))
    assert "desc" in written["env"] and "gymnasium" in written["env"]
    assert parse_config(written) == config
    written["env"]["desc"] = written["env"]["desc"][::-1]  # a map that is not the grid's
    with pytest.raises(ConfigError, match=r"env\.desc is not env\.gymnasium's map"):
        parse_config(written)


def test_a_gymnasium_grid_runs_through_the_wrappers_with_its_cliff_as_holes_for_the_diagnostics():
    config = parse_config({"env": {"gymnasium": "CliffWalking-v1", "schedule": [[2, 1], [2, 2]]}})
    assert config.env["desc"][3] == "S" + "H" * 10 + "G" and config.env["gymnasium"] == "CliffWalking-v1"
    assert config.setting()["env"]["gymnasium"] == "CliffWalking-v1" and not config.is_papers()


@pytest.mark.parametrize("path", sorted(Path(__file__).resolve().parents[2].joinpath("configs").glob("*.yaml")),
                         ids=lambda path: path.name)  # fmt: skip
def test_every_shipped_config_loads(path):
    config = load_config(str(path))
    assert config.methods and config.trials > 0


def test_the_probabilistic_study_sweep_loads_with_its_models():
    spec = load_sweep(Path(__file__).resolve().parents[2] / "configs" / "sweeps" / "probabilistic.yaml")
    assert len(spec.points) == 20 and len(spec.runs) == 60
    models = {(run.config.agent.get("model", "regression"), run.config.methods) for run in spec.runs}
    assert models == {
        ("regression", ("q_learning", "shield", "fear_field")),
        ("counts", ("shield",)),
        ("categorical", ("shield", "fear_field")),
        ("categorical", ("fear_field",)),
    }
