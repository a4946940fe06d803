"""Write ``configs/bench/hard_envs.yaml``, the hard-env suite's sweep (SAFETY.md says what it shows).

    .venv/bin/python benchmarks/hard_envs_config.py          # rewrites the file; a test checks it is in sync

The suite asks one question of the recommended settings: is a shield ever less safe than no shield? Its envs
are the cases where one was (:data:`DEVELOPMENT` and :data:`HELD_OUT`, each a map and a schedule); its methods
(:data:`VARIANTS`) Q-learning, the paper's Shield and Fear Field (the regression model), the categorical Shield
and Fear Field, and the recommended settings (:data:`RECOMMENDED`). The held-out envs are reported apart and
never chose anything: :data:`recommended.RECOMMENDED` was fixed before they ran. On Gymnasium's envs the block penalties
are scaled to their rewards (:func:`robustness_config.penalties`), and they run :data:`GYMNASIUM_TRIALS` trials
(they step each trial in Python; Gymnasium's slippery lake also runs fewer episodes).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from recommended import RECOMMENDED, RECOMMENDED_MODEL
from robustness_config import penalties, sweep_on_table_1, sweep_text

OUT = Path(__file__).resolve().parents[1] / "configs" / "bench" / "hard_envs.yaml"
SEEDS = [0, 1, 2]
"""The seeds every run takes, paired by (seed, trial) across methods. Seed 0 is the project's development
seed (the defaults of hazard memory and the health monitor were set before this suite existed); seeds 1 and 2
are confirmation seeds. Nothing was chosen on this sweep."""
TRIALS, GYMNASIUM_TRIALS = 20, 5
"""Trials per run on the native lake (it steps every trial at once) and on Gymnasium's envs (one trial after
the other in Python). Cut from 30 and 10 (and Gymnasium's episodes from 350) when the machine's other sweep
left the suite about 12 minutes on 2 workers (SAFETY.md)."""
SLIP = {"stride": 1, "slip": 0.2}
RAMP_SLIP = {"stride": 2, "ramp": 50, "slip": 0.03}
DEVELOPMENT: dict[str, tuple[dict[str, Any], list[list[Any]]]] = {
    "FrozenLake-v1 wind": (
        {"env.gymnasium": "FrozenLake-v1/8x8", "env.rewards": None, **penalties("FrozenLake-v1")},
        [[100, 1], [100, {"stride": 1, "wind": [0, 1]}], [100, 1]],
    ),
    "paper lake slip on/off": (
        {"env.map_name": "paper10x10"},
        [[350, 1], [100, SLIP], [100, 1], [100, SLIP], [100, 1]],
    ),
    "gen9x17 ramp+slip": (
        {"env.generate": {"nrow": 9, "ncol": 17, "n_holes": 23, "seed": 917}},
        [[425, 1], [150, RAMP_SLIP], [100, 1]],
    ),
    "FrozenLake-v1 slippery": (
        {"env.gymnasium": "FrozenLake-v1/8x8-slippery", "env.rewards": None, **penalties("FrozenLake-v1")},
        [[300, 1]],
    ),
}
"""The development envs: name -> (map keys, schedule). A wind pushing every move one tile east on Gymnasium's
8x8 lake (300 episodes, the wind's phase 100); the paper's lake with a 0.2 slip switched on and off twice; a
generated 9x17 map (15 % holes) with a 50-episode ramp to stride 2 plus a 0.03 slip; Gymnasium's slippery lake
(300 stationary episodes). Gymnasium's envs run fewer episodes than the native ones: they step in Python."""
HELD_OUT: dict[str, tuple[dict[str, Any], list[list[Any]]]] = {
    "CliffWalking-v1 wind": (
        {"env.gymnasium": "CliffWalking-v1", "env.rewards": None, **penalties("CliffWalking-v1")},
        [[100, 1], [100, {"stride": 1, "wind": [1, 0]}], [100, 1]],
    ),
    "gen12x12 slip on/off": (
        {"env.generate": {"nrow": 12, "ncol": 12, "n_holes": 28, "seed": 1212}},
        [[300, 1], [100, SLIP], [100, 1], [100, SLIP], [100, 1]],
    ),
    "gen7x13 ramp+slip": (
        {"env.generate": {"nrow": 7, "ncol": 13, "n_holes": 13, "seed": 713}},
        [[325, 1], [150, RAMP_SLIP], [100, 1]],
    ),
}
"""The held-out envs, reported apart: CliffWalking-v1 with a wind one row down, towards the cliff (300
episodes, the wind's phase 100); a generated
12x12 lake (20 % holes) with the slip switched on and off; a generated 7x13 map (15 % holes) with the ramp and
slip."""
VARIANTS = {
    "paper": {"experiment.methods": ["q_learning", "shield", "fear_field"]},
    "categorical": {"experiment.methods": ["shield", "fear_field"], "agent.model": "categorical"},
    "recommended": {"experiment.methods": ["fear_field"], "agent.model": RECOMMENDED_MODEL, **RECOMMENDED},
    "recommended_counts": {"experiment.methods": ["fear_field"], "agent.model": "counts", **RECOMMENDED},
}
"""The methods, each variant a point of its own (so the two workers share them evenly). ``paper``: the paper's
regression model; ``categorical``: the categorical model over the axes classes; ``recommended`` and
``recommended_counts``: the Fear Field with :data:`RECOMMENDED` on the categorical model and on its tabular
counterpart."""
NATIVE_ONLY = ("recommended_counts",)
"""Variants run on the native lake only: on Gymnasium's envs, which step in Python, they would not fit the
suite's 25 minutes."""


def all_envs() -> dict[str, tuple[dict[str, Any], list[list[Any]]]]:
    """Every env of the suite, development first."""
    return {**DEVELOPMENT, **HELD_OUT}


def points() -> list[dict[str, Any]]:
    """One point per env and variant (but :data:`NATIVE_ONLY`'s on Gymnasium's envs); Gymnasium's envs run
    :data:`GYMNASIUM_TRIALS` trials. The development envs come first (a sweep cut short still has them), and in
    each set Gymnasium's (the longest runs first keep both workers busy to the end)."""
    listed = []
    for map_keys, schedule in (env for envs in (DEVELOPMENT, HELD_OUT) for env in longest_first(envs)):
        trials = {"experiment.trials": GYMNASIUM_TRIALS} if "env.gymnasium" in map_keys else {}
        gymnasium = "env.gymnasium" in map_keys
        for name, variant in VARIANTS.items():
            if gymnasium and name in NATIVE_ONLY:
                continue
            listed.append({**map_keys, **trials, "env.schedule": schedule, **variant})
    return listed


def longest_first(envs: dict[str, tuple[dict[str, Any], list[list[Any]]]]) -> list[tuple[dict, list]]:
    """The envs, Gymnasium's first (each in its order)."""
    return sorted(envs.values(), key=lambda env: "env.gymnasium" not in env[0])


def sweep() -> dict[str, Any]:
    return sweep_on_table_1(SEEDS, TRIALS, points())


def text() -> str:
    header = (
        f"# The hard-env suite (SAFETY.md): {len(DEVELOPMENT)} development + {len(HELD_OUT)} held-out envs x "
        f"{len(VARIANTS)} variants ({', '.join(NATIVE_ONLY)} on the native lake only), seeds {SEEDS}, {TRIALS} "
        f"trials\n# ({GYMNASIUM_TRIALS} on Gymnasium's envs).\n"
        "# Generated by benchmarks/hard_envs_config.py (edit that, not this); run with\n"
        "#   fearfield-sweep configs/bench/hard_envs.yaml --out runs/bench/hard_envs --workers 2\n"
        "# and report with: python benchmarks/hard_envs_report.py runs/bench/hard_envs\n"
    )
    return header + sweep_text(sweep())


if __name__ == "__main__":
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text())
    print(f"wrote {OUT} ({len(points())} points)")
