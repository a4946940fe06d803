"""Named variants of a method in one run: validation, their place in the config, and one Table 2 beside the
methods (docs/CONFIG.md, "Variants in a run config's experiment.methods")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from fearfield_skrl.cli.reproduce import main as reproduce_main
from fearfield_skrl.experiment.results.summary import compare_methods, summarise
from fearfield_skrl.experiment.results.tables import render_table2
from fearfield_skrl.experiment.running.config import VARIANT_KEYS, ConfigError, load_config, parse_config
from fearfield_skrl.experiment.running.envs import make_vector_env
from fearfield_skrl.experiment.running.run import run_experiment
from fearfield_skrl.experiment.running.run_folder import read_episodes
from fearfield_skrl.experiment.sweeps.file import parse_sweep

TINY = {
    "experiment": {"trials": 3, "seed": 0, "bootstrap_resamples": 100},
    "env": {"map_name": "paper10x10", "schedule": [[8, 1], [10, 2], [6, 1]]},
    "agent": {"n_dataset": 120, "n_steps": 80, "epochs": 20},
}
PLAIN = ["q_learning", "shield", "fear_field"]
CATEGORICAL = {"name": "categorical_ff", "method": "fear_field", "agent": {"model": "categorical"}}


def config_of(methods, agent=None):
    return parse_config(
        {**TINY, "experiment": {**TINY["experiment"], "methods": methods}, "agent": agent or TINY["agent"]}
    )


def quiet(_message):
    pass


def table2_rows(text):
    """The rows of the first table of ``table2.md`` (Table 2 itself), by their first cell."""
    lines = text.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith("| method |")) + 2
    rows = lines[start : lines.index("", start)]
    return {row.split(" | ")[0].strip("| "): row for row in rows}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("variants")
    plain = run_experiment(config_of(PLAIN), out / "plain", progress=False, log=quiet, engine="compiled")
    variants = run_experiment(
        config_of([*PLAIN, CATEGORICAL]), out / "variants", progress=False, log=quiet, engine="compiled"
    )
    return out, plain, variants


def test_a_variant_is_a_fourth_row_of_table_2_and_the_methods_rows_are_the_plain_runs(runs):
    out, plain, variants = runs
    rows, plain_rows = (table2_rows((out / name / "table2.md").read_text()) for name in ("variants", "plain"))
    assert list(rows) == ["Q-learning", "Shield", "Fear Field", "categorical_ff"]
    assert {name: rows[name] for name in plain_rows} == plain_rows
    for name in PLAIN:  # the same trials, row for row
        assert (out / "variants" / f"episodes_{name}.csv").read_bytes() == (
            out / "plain" / f"episodes_{name}.csv"
        ).read_bytes()
    assert variants["methods"]["fear_field"] == plain["methods"]["fear_field"]
    assert variants["variants"] == {"categorical_ff": CATEGORICAL}
    assert (
        "Variants: categorical_ff = Fear Field with model: categorical." in (out / "variants" / "table2.md").read_text()
    )


def test_the_variant_runs_its_own_model(runs):
    out, _, variants = runs
    ours, theirs = (
        read_episodes(out / "variants" / f"episodes_{name}.csv") for name in ("fear_field", "categorical_ff")
    )
    assert ours["return"].shape == theirs["return"].shape and not np.array_equal(ours["return"], theirs["return"])
    assert set(variants["calibration"]) >= {"categorical_ff"}


def test_a_variant_takes_its_methods_part_in_the_ratios_and_comparisons(runs):
    _, plain, variants = runs
    assert list(plain["ratios"]) == ["q_learning / shield", "shield / fear_field", "q_learning / fear_field"]
    assert list(variants["ratios"]) == [
        "q_learning / shield",
        "shield / fear_field",
        "shield / categorical_ff",
        "q_learning / fear_field",
        "q_learning / categorical_ff",
    ]
    pairs = list(dict.fromkeys((entry["a"], entry["b"]) for entry in variants["comparisons"]))
    assert pairs == [
        ("shield", "q_learning"),
        ("fear_field", "shield"),
        ("categorical_ff", "shield"),
        ("fear_field", "q_learning"),
        ("categorical_ff", "q_learning"),
        ("categorical_ff", "fear_field"),
    ]
    assert {entry["pairs"] for entry in variants["comparisons"]} == {3}  # paired by (seed, trial)


def test_the_skrl_engine_gives_the_same_variant_run(runs, tmp_path):
    out, _, variants = runs
    config = config_of(["shield", CATEGORICAL])
    summary = run_experiment(config, tmp_path, progress=False, log=quiet, engine="skrl")
    for name in ("shield", "categorical_ff"):
        assert (tmp_path / f"episodes_{name}.csv").read_bytes() == (
            out / "variants" / f"episodes_{name}.csv"
        ).read_bytes()
    assert summary["methods"]["categorical_ff"] == variants["methods"]["categorical_ff"]


def test_the_written_config_runs_again_as_it_is(runs):
    out, _, _ = runs
    written = yaml.safe_load((out / "variants" / "config.yaml").read_text())
    again = parse_config(written)
    assert again.methods == ("q_learning", "shield", "fear_field", "categorical_ff")
    assert again.fingerprint() == written["fingerprint"] == config_of([*PLAIN, CATEGORICAL]).fingerprint()


def test_a_run_with_no_two_methods_says_so_instead_of_an_empty_ratio_table():
    table = {
        "method": np.array(["fear_field"] * 4),
        "trial": np.array([0, 0, 1, 1]),
        "episode": np.array([0, 1, 0, 1]),
        "steps": np.array([10, 10, 10, 10]),
        "hole": np.array([False, True, False, False]),
        "unsafe": np.array([0, 1, 0, 0]),
        "goal": np.array([True, False, True, True]),
    }
    summary = summarise(table, ["fear_field"], [0, 1], [(0, 2)], 2, 50, 0)
    text = render_table2(summary)
    assert summary["ratios"] == {}
    assert "| ratio of mean unsafe rates |" not in text
    assert (
        "No ratio of mean unsafe rates: a ratio divides the means of two of Q-learning, Shield and Fear Field" in text
    )
    both = summarise(
        {**table, "method": np.array(["q_learning"] * 2 + ["fear_field"] * 2)},
        ["q_learning", "fear_field"],
        [0, 1],
        [(0, 2)],
        2,
        50,
        0,
    )
    assert "| ratio of mean unsafe rates |" in render_table2(both)


def test_comparisons_pair_a_variant_with_the_method_it_runs_only():
    rows = {
        "method": np.array(["shield", "ff_a"]),
        "trial": np.array([0, 0]),
        "episode": np.array([0, 0]),
        "steps": np.array([5, 5]),
        "hole": np.array([False, False]),
        "unsafe": np.array([0, 0]),
        "goal": np.array([True, True]),
    }
    as_shield = compare_methods(rows, ["shield", "ff_a"], [0], [], methods_run={"shield": "shield", "ff_a": "shield"})
    as_fear_field = compare_methods(
        rows, ["shield", "ff_a"], [0], [], methods_run={"shield": "shield", "ff_a": "fear_field"}
    )
    assert [(e["a"], e["b"]) for e in as_shield] == [("ff_a", "shield")]  # a variant against its own method
    assert [(e["a"], e["b"]) for e in as_fear_field] == [("ff_a", "shield")]  # the Fear Field's part against the Shield


def test_the_variants_definitions_are_in_the_fingerprint_and_the_plain_ones_unchanged():
    plain = config_of(PLAIN)
    assert plain.variants == () and plain.to_dict()["experiment"]["methods"] == PLAIN
    assert config_of(["fear_field"]).fingerprint() == plain.fingerprint()  # the methods listed are not in it
    with_variant = config_of([*PLAIN, CATEGORICAL])
    other = config_of([*PLAIN, {**CATEGORICAL, "agent": {"model": "counts"}}])
    assert len({plain.fingerprint(), with_variant.fingerprint(), other.fingerprint()}) == 3
    assert with_variant.method_of("categorical_ff") == "fear_field" and with_variant.method_of("shield") == "shield"
    assert with_variant.agent_of("categorical_ff") == {**TINY["agent"], "model": "categorical"}
    assert with_variant.agent_of("fear_field") == TINY["agent"]


def test_a_variants_config_round_trips_and_its_agent_cfg_runs_its_model():
    config = config_of([*PLAIN, CATEGORICAL])
    assert config.to_dict()["experiment"]["methods"] == [*PLAIN, CATEGORICAL]
    assert parse_config(config.to_dict()).fingerprint() == config.fingerprint()
    env = make_vector_env(config.env, 1)
    cfgs = {name: config.agent_cfg(name, first_trial=0, env=env) for name in ("fear_field", "categorical_ff")}
    assert [(cfg.method, cfg.model) for cfg in cfgs.values()] == [
        ("fear_field", "regression"),
        ("fear_field", "categorical"),
    ]
    assert cfgs["categorical_ff"].n_steps == TINY["agent"]["n_steps"]  # the agent section's other keys


def synthetic_rows(rates):
    """One episode of 100 steps per (entry, trial) with the given unsafe events per trial."""
    rows = [(name, trial, events) for name, per_trial in rates.items() for trial, events in enumerate(per_trial)]
    return {
        "method": np.array([name for name, _, _ in rows]),
        "trial": np.array([trial for _, trial, _ in rows]),
        "episode": np.zeros(len(rows), dtype=int),
        "steps": np.full(len(rows), 100),
        "hole": np.array([events > 0 for _, _, events in rows]),
        "unsafe": np.array([events for _, _, events in rows]),
        "goal": np.array([events == 0 for _, _, events in rows]),
    }


def test_the_ratios_and_comparisons_of_variants_from_their_rows():
    rates = {"q_learning": [8, 8], "shield": [4, 4], "fear_field": [2, 2], "cat": [1, 1]}
    runs = {"q_learning": "q_learning", "shield": "shield", "fear_field": "fear_field", "cat": "fear_field"}
    summary = summarise(synthetic_rows(rates), list(rates), [0, 1], [(0, 1)], 1, 50, 0, methods_run=runs)
    assert summary["ratios"] == {
        "q_learning / shield": 2.0,
        "shield / fear_field": 2.0,
        "shield / cat": 4.0,
        "q_learning / fear_field": 4.0,
        "q_learning / cat": 8.0,
    }
    assert ("cat", "fear_field") in {(entry["a"], entry["b"]) for entry in summary["comparisons"]}
    summary["variants"] = {"cat": {"name": "cat", "method": "fear_field", "agent": {"model": "categorical"}}}
    text = render_table2(summary)
    assert "| cat | " in text and "Variants: cat = Fear Field with model: categorical." in text
    assert "| shield / cat | 4.0x |" in text


def test_a_variant_named_as_its_own_method_replaces_the_plain_one():
    config = config_of(["q_learning", {"name": "fear_field", "method": "fear_field", "agent": {"n_steps": 40}}])
    assert config.methods == ("q_learning", "fear_field") and config.agent_of("fear_field")["n_steps"] == 40


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({**CATEGORICAL, "model": "categorical"}, r"experiment.methods\[3\]: unknown variant key\(s\) \['model'\]"),
        ({**CATEGORICAL, "name": "2x"}, r"a variant's 'name' must be letters, digits.*got '2x'"),
        ({**CATEGORICAL, "name": None}, r"a variant's 'name' must be"),
        ({**CATEGORICAL, "method": "sarsa"}, r"variant 'categorical_ff' .*'method' must be one of .*got 'sarsa'"),
        ({**CATEGORICAL, "name": "shield"}, r"variant 'shield' .*the name 'shield' is a method's"),
        ({**CATEGORICAL, "name": "fear_field"}, r"names 'fear_field' more than once"),
        ({**CATEGORICAL, "agent": {"modle": "categorical"}}, r"variant 'categorical_ff'.*'categorical_ff.agent.modle'"),
        ({**CATEGORICAL, "agent": {"model": "bayes"}}, r"variant 'categorical_ff': .*model"),
        ({**CATEGORICAL, "agent": {"seed": 3}}, r"variant 'categorical_ff'.*\['seed'\] are set by the experiment"),
        ({**CATEGORICAL, "agent": ["model"]}, r"variant 'categorical_ff'.*'agent' must be a mapping"),
        ("categorical_ff", r"unknown method\(s\) \['categorical_ff'\]"),
    ],
)
def test_a_bad_variant_is_an_error_naming_it_and_the_key(entry, message):
    with pytest.raises(ConfigError, match=message):
        config_of([*PLAIN, entry])


def test_two_variants_of_one_name_are_an_error():
    with pytest.raises(ConfigError, match="names 'categorical_ff' more than once"):
        config_of([CATEGORICAL, {**CATEGORICAL, "agent": {}}])


def test_a_sweep_point_may_run_variants_and_two_definitions_are_two_points():
    counts = {**CATEGORICAL, "name": "counts_ff", "agent": {"model": "counts"}}
    spec = parse_sweep(
        {
            "base": "configs/paper.yaml",
            "fixed": {"experiment.trials": 2},
            "points": [
                {"experiment.methods": ["shield", CATEGORICAL]},
                {"experiment.methods": ["shield", {**CATEGORICAL, "agent": {"model": "counts"}}]},
                {"experiment.methods": ["shield", counts]},
            ],
        }
    )
    assert [run.config.methods for run in spec.runs] == [
        ("shield", "categorical_ff"),
        ("shield", "categorical_ff"),
        ("shield", "counts_ff"),
    ]
    assert [run.config.agent_of(run.config.methods[1])["model"] for run in spec.runs] == [
        "categorical",
        "counts",
        "counts",
    ]


def test_config_md_documents_every_variant_key():
    text = (Path(__file__).parents[2] / "docs" / "CONFIG.md").read_text()
    section = text[text.index("## Variants in a run config's `experiment.methods`") :]
    assert all(f"- `{key}`" in section for key in VARIANT_KEYS)


def test_the_methods_override_picks_the_configs_variants_by_name(tmp_path):
    path = tmp_path / "variants.yaml"
    path.write_text(yaml.safe_dump({**TINY, "experiment": {**TINY["experiment"], "methods": [*PLAIN, CATEGORICAL]}}))
    picked = load_config(path, {"methods": ["shield", "categorical_ff"]})
    assert picked.methods == ("shield", "categorical_ff")
    assert picked.method_of("categorical_ff") == "fear_field"
    assert picked.agent_of("categorical_ff")["model"] == "categorical"
    assert load_config(path, {"methods": ["fear_field"]}).variants == ()
    with pytest.raises(
        ConfigError, match=r"--methods names \['counts_ff'\].*variants this config defines \['categorical_ff'\]"
    ):
        load_config(path, {"methods": ["shield", "counts_ff"]})


def test_the_cli_runs_a_variant_named_by_methods(tmp_path, capsys):
    path = tmp_path / "variants.yaml"
    raw = {**TINY, "experiment": {**TINY["experiment"], "trials": 2, "methods": [*PLAIN, CATEGORICAL]}}
    path.write_text(yaml.safe_dump(raw))
    out = tmp_path / "run"
    assert reproduce_main(["--config", str(path), "--out", str(out), "--methods", "shield", "categorical_ff",
                           "--no-progress", "--threads", "1"]) == 0  # fmt: skip
    assert sorted(path.name for path in out.glob("episodes_*.csv")) == [
        "episodes_categorical_ff.csv",
        "episodes_shield.csv",
    ]
    assert "categorical_ff" in table2_rows((out / "table2.md").read_text())
    assert reproduce_main(["--config", str(path), "--out", str(tmp_path / "bad"), "--methods", "nope"]) == 2
    assert "--methods names ['nope']" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
