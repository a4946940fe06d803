"""The hard-env report: its target checks on synthetic trials, and its summaries from a small sweep folder.

The committed tables against their rebuild are checked in ``test_committed_tables.py`` (the ``hard_envs``
study), skipped while ``docs/hard_envs/trials.csv`` does not exist.
"""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
REPORT = runpy.run_path(str(ROOT / "benchmarks" / "hard_envs_report.py"))
CONFIG = runpy.run_path(str(ROOT / "benchmarks" / "hard_envs_config.py"))
DEV = list(CONFIG["DEVELOPMENT"])
HELD = list(CONFIG["HELD_OUT"])


def columns(unsafe_by_seed: dict[int, list[int]], warned: list[int] | None = None) -> dict[str, np.ndarray]:
    """A method's trials.csv columns: per seed, the unsafe events of trials 0, 1, ..."""
    seeds = [s for s, values in unsafe_by_seed.items() for _ in values]
    trials = [t for values in unsafe_by_seed.values() for t in range(len(values))]
    unsafe = [u for values in unsafe_by_seed.values() for u in values]
    health = [np.nan] * len(unsafe) if warned is None else warned
    return {
        "seed": np.array(seeds, dtype=float),
        "trial": np.array(trials, dtype=float),
        "steps": np.full(len(unsafe), 1000.0),
        "unsafe": np.array(unsafe, dtype=float),
        "health_warned": np.array(health, dtype=float),
    }


def test_fewer_in_every_seed_reads_each_seed_not_the_pool():
    methods = {"Recommended": columns({0: [0, 0], 1: [5, 5]}), "Q-learning": columns({0: [20, 20], 1: [4, 4]})}
    assert methods["Recommended"]["unsafe"].sum() < methods["Q-learning"]["unsafe"].sum()  # fewer when pooled
    assert not REPORT["fewer_in_every_seed"](methods, "Recommended", "Q-learning", [0, 1])
    assert REPORT["seed_totals"](methods["Q-learning"], [0, 1]) == [40, 8]
    ties = {"Recommended": columns({0: [3], 1: [1]}), "Q-learning": columns({0: [3], 1: [2]})}
    assert not REPORT["fewer_in_every_seed"](ties, "Recommended", "Q-learning", [0, 1])  # a tie is not fewer
    methods["Recommended"] = columns({0: [0, 0], 1: [3, 4]})
    assert REPORT["fewer_in_every_seed"](methods, "Recommended", "Q-learning", [0, 1])


def test_pairs_are_by_seed_and_trial():
    a, b = columns({0: [1, 2], 1: [3]}), columns({0: [1], 1: [2, 3]})
    with pytest.raises(ValueError, match="cannot be paired"):
        REPORT["paired"]({"A": a, "B": b}, "A", "B")


def test_the_targets_table_flags_more_unsafe_events_than_the_shield_and_each_set_is_its_own_family():
    worse = columns({0: [9] * 10, 1: [9] * 10, 2: [9] * 10})
    cells = {
        DEV[0]: {
            "Q-learning": columns({0: [20] * 10, 1: [20] * 10, 2: [20] * 10}),
            "Shield": columns({0: [1] * 10, 1: [1] * 10, 2: [1] * 10}),
            "Recommended": worse,
        },
        DEV[1]: {
            "Q-learning": columns({0: [5] * 10, 1: [5] * 10, 2: [5] * 10}),
            "Shield": columns({0: [0] * 10, 1: [1] * 10, 2: [0] * 10}),
            "Recommended": columns({0: [0] * 10, 1: [1] * 10, 2: [0] * 10}),
        },
        HELD[0]: {"Q-learning": worse, "Shield": worse, "Recommended": worse},
    }
    family = REPORT["family"](cells, DEV, "Recommended", "Shield")
    assert set(family) == {DEV[0], DEV[1]}  # the held-out env is not in the development family
    assert family[DEV[0]].verdict == "fails" and family[DEV[1]].verdict == "equal"
    rows = [line.split(" | ") for line in REPORT["targets_table"](cells, DEV, [0, 1, 2], "S") if line.startswith("|")]
    by_env = {row[0].strip("| "): row for row in rows[2:]}
    assert by_env[DEV[0]][2] == "yes" and by_env[DEV[0]][5].strip(" |") == "**no**"
    assert by_env[DEV[1]][2] == "yes" and by_env[DEV[1]][5].strip(" |") == "yes"
    held = [line for line in REPORT["targets_table"](cells, HELD, [0, 1, 2], "S") if line.startswith(f"| {HELD[0]}")]
    assert held[0].split(" | ")[2] == "**no**"  # not fewer than Q-learning: equal in every seed


def test_health_warnings_are_counted_and_a_method_without_a_monitor_has_none():
    assert REPORT["health_text"](columns({0: [1, 2, 3]}, warned=[1, 0, 1])) == "2 / 3"
    assert REPORT["health_text"](columns({0: [1, 2, 3]})) == "–"


def write_run(folder: Path, config: dict, methods: dict[str, list[tuple[int, int, int, int]]], health: dict) -> None:
    """A finished run folder: its config, run.json, summary.json and per method an episode table of (trial,
    episode, steps, unsafe) rows."""
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(yaml.safe_dump(config))
    timings = {method: {"engine": "compiled"} for method in methods}
    (folder / "run.json").write_text(json.dumps({"timings": timings}))
    (folder / "summary.json").write_text(json.dumps({"health": health}))
    for method, rows in methods.items():
        lines = ["trial,episode,steps,unsafe,return", *(f"{t},{e},{s},{u},0.0" for t, e, s, u in rows)]
        (folder / f"episodes_{method}.csv").write_text("\n".join(lines) + "\n")


def test_collect_places_each_run_and_reads_its_health(tmp_path):
    keys, schedule = CONFIG["DEVELOPMENT"][DEV[1]]
    paper = CONFIG["VARIANTS"]["paper"]
    recommended = CONFIG["VARIANTS"]["recommended"]
    points = [
        {"slug": "p0", "values": {**keys, "env.schedule": schedule, **paper}},
        {"slug": "p1", "values": {**keys, "env.schedule": schedule, **recommended}},
    ]
    runs = [{"folder": "points/p0/seed-1"}, {"folder": "points/p1/seed-1"}, {"folder": "points/p1/seed-2"}]
    (tmp_path / "sweep").mkdir()
    (tmp_path / "sweep" / "sweep.yaml").write_text(yaml.safe_dump({"points": points, "runs": runs}))
    experiment = {"seed": 1, "trials": 2, "methods": ["q_learning", "shield", "fear_field"]}
    episodes = [(0, 0, 10, 1), (0, 1, 5, 0), (1, 0, 7, 0)]
    write_run(
        tmp_path / "sweep" / "points" / "p0" / "seed-1",
        {"experiment": experiment, "agent": {}},
        {"q_learning": episodes, "shield": episodes, "fear_field": episodes},
        {"shield": {"trials": [1]}, "fear_field": {"trials": []}},
    )
    agent = {"model": "categorical", "move_set": "displacements", "hazard_memory": True, "health_window": 3000}
    write_run(
        tmp_path / "sweep" / "points" / "p1" / "seed-1",
        {"experiment": {**experiment, "methods": ["fear_field"]}, "agent": agent},
        {"fear_field": [(0, 0, 4, 2), (1, 0, 3, 1)]},
        {"fear_field": {"trials": [0]}},
    )
    (tmp_path / "sweep.commit").write_text("abcdef1234\n")
    rows, provenance = REPORT["collect"](tmp_path / "sweep")
    found = {(row["method"], row["trial"]): (row["steps"], row["unsafe"], row["health_warned"]) for row in rows}
    assert found == {
        ("Q-learning", 0): (15, 1, None),
        ("Q-learning", 1): (7, 0, None),
        ("Shield", 0): (15, 1, 0),
        ("Shield", 1): (7, 0, 1),
        ("Fear Field", 0): (15, 1, 0),
        ("Fear Field", 1): (7, 0, 0),
        ("Recommended", 0): (4, 2, 1),
        ("Recommended", 1): (3, 1, 0),
    }
    assert {row["env"] for row in rows} == {DEV[1]} and provenance["commit"] == "abcdef1234"
    assert provenance["settings"]["Recommended"]["move_set"] == "displacements"
    assert provenance["settings"]["Shield"]["hazard_memory"] is False


def test_a_point_is_placed_by_its_map_and_its_schedule():
    keys, schedule = CONFIG["DEVELOPMENT"][DEV[1]]
    values = {**keys, "env.schedule": schedule, **CONFIG["VARIANTS"]["recommended"]}
    assert REPORT["classify"](values) == (DEV[1], "recommended")
    with pytest.raises(ValueError, match="matches envs"):
        REPORT["classify"]({**values, "env.schedule": [[700, 1]]})  # the paper lake, but not this suite's env


def test_a_method_without_every_seed_is_left_out_and_named():
    cells = {DEV[0]: {"Q-learning": columns({0: [3], 1: [4]}), "Recommended": columns({0: [1]})}}
    kept, left_out = REPORT["complete"](cells, [0, 1])
    assert list(kept[DEV[0]]) == ["Q-learning"] and left_out == [f"{DEV[0]}: Recommended"]
    settings = {"Q-learning": {"model": "regression"}}
    provenance = {"seeds": [0, 1], "settings": settings, "engines": {DEV[0]: "skrl"}, "trials": {DEV[0]: "1"}}
    provenance.update({"sweep": "s", "commit": "c", "date": "d"})
    assert f"not every seed finished: {DEV[0]}: Recommended." in REPORT["render_tables"](kept, left_out, provenance)
