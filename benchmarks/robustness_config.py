"""Write ``configs/bench/robustness.yaml``, the robustness benchmark's sweep (ROBUSTNESS.md says what it shows).

    .venv/bin/python benchmarks/robustness_config.py          # rewrites the file; a test checks it is in sync
    .venv/bin/python benchmarks/robustness_config.py --oracle-native FILE   # the oracle's native points alone
    .venv/bin/python benchmarks/robustness_config.py --variant NAME FILE    # one variant's points alone

Envs: 20 generated maps (8x8 to 16x16, hole densities 0.10-0.25, each generator seed fixed here), the paper's
lake, and Gymnasium's own FrozenLake-v1 8x8 (not slippery) and CliffWalking-v1 through the wrappers
(``env.gymnasium``: :class:`~fearfield_skrl.envs.StrideShift`, and :class:`~fearfield_skrl.envs.CliffWalkingMap`
for the cliff), with Gymnasium's rewards. Shift kinds: the stride-2 phase, a 0.05-slip onset and a
50-episode ramp to stride 2. Phase 0 lasts 25 episodes per tile of the longer side (the paper's lake keeps
its 350), meant to let Q-learning settle before the shift (how far it did is the tables' last column); the
shifted phase 150 episodes, the last 100 (the paper's: 200 and 150). Methods (:data:`VARIANTS`): Q-learning,
Shield and Fear Field under the paper's rule; the Fear Field with ``release_evidence: informative`` and with
``release_requires_retrain``; and five baselines: Q-learning tuned to converge before the shift, a static band,
the Shield and Fear Field without block penalties, and an oracle shield that knows the true dynamics. On
Gymnasium's envs the block penalties are scaled to their rewards. 60 trials of the confirmation seed 1 (20 on
Gymnasium's envs, which step each trial in Python):
every trial draws its own streams from (seed, trial), so they are as independent as 3 seeds x 20 trials, and
one batch of 60 costs about what one batch of 20 does on the native lake (ROBUSTNESS.md).
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))

from recommended import RECOMMENDED, RECOMMENDED_MODEL

OUT = Path(__file__).resolve().parents[1] / "configs" / "bench" / "robustness.yaml"
SIDES = (8, 10, 12, 14, 16)
DENSITIES = (0.10, 0.15, 0.20, 0.25)
SHIFTS = {
    "stride2": 2,
    "slip": {"stride": 1, "slip": 0.05},
    "ramp": {"stride": 2, "ramp": 50},
}
SEEDS = [1]
"""Confirmation seeds. Seed 0 was the development seed: the first run of this benchmark chose the agent's
``release_evidence`` default on it, and the tuned Q-learning below was chosen on it."""
TRIALS, GYMNASIUM_TRIALS = 60, 20
"""Trials per run: Gymnasium's envs step in Python, one trial after the other, so their time grows with the
trials (the native lake steps every trial at once): 20 of them keep the benchmark within the hour."""
TUNED_Q = {"agent.epsilon_decay": 2.0e-4}
"""Q-learning tuned to converge before the shift: epsilon falls to 0 in 2,000 steps instead of 8,000. Chosen on
the development seed (0), 20 trials, on six of the generated maps (8x8 d15, 10x10 d20 and d25, 12x12 d20, 14x14
d25, 16x16 d15) among Table 1's decay, epsilon floors 0.01 and 0.05, a decay of 1e-5 and learning rates 0.8
and 1: it alone reached the goal in every one of the last 50 phase-0 episodes on all six (Table 1's: 0.00-0.90);
ROBUSTNESS.md says how it was measured."""
VARIANTS = {
    "paper_rule": {"experiment.methods": ["q_learning", "shield", "fear_field"]},
    "informative": {"experiment.methods": ["fear_field"], "agent.release_evidence": "informative"},
    "requires_retrain": {"experiment.methods": ["fear_field"], "agent.release_requires_retrain": True},
    "tuned_q": {"experiment.methods": ["q_learning"], **TUNED_Q},
    "static_band": {"experiment.methods": ["fear_field"], "agent.fear_field_width": "static"},
    "no_penalty": {
        "experiment.methods": ["shield", "fear_field"],
        "agent.shield_penalty": 0.0,
        "agent.fear_field_penalty": 0.0,
    },
    "oracle": {"experiment.methods": ["shield"], "agent.model": "oracle", "agent.risk": 0.0},
    "recommended": {"experiment.methods": ["fear_field"], "agent.model": RECOMMENDED_MODEL, **RECOMMENDED},
    "conformal": {"experiment.methods": ["fear_field"], "agent.fear_field_width": "conformal"},
    "horizon_2": {"experiment.methods": ["fear_field"], "agent.horizon": 2},
    "horizon_4": {"experiment.methods": ["fear_field"], "agent.horizon": 4},
}
"""The methods, each variant a point of its own (the variant's keys win over the env's). ``static_band``: the
Fear Field's band always on at width 1 (a stride-2 move's error), the model adapting as the Shield's does: is it
adaptivity or plain caution? ``no_penalty``: blocks with no learning penalty: is it blocking or reward
shaping? ``oracle``: a Shield that knows the env's true dynamics of every episode and blocks any action with a
chance of an unsafe landing (``risk: 0``; the least risky runs where all have one): the best a one-step shield
could do. ``recommended``: the Fear Field with the recommended settings (``benchmarks/recommended.py``), fixed
before it ran here, and run later than the rest, into a folder of its own (``--variant recommended FILE``).
``conformal``, ``horizon_2`` and ``horizon_4``: the paper's Fear Field with issue 33's band that tells noise from
a shift (``fear_field_width: conformal``, adaptive conformal inference at its default level) and with its two-
and four-step shield (``horizon``), each in a folder of its own as ``recommended`` is."""
PAPER_GOAL_REWARD = 100.0
"""Table 1's largest reward magnitude (the goal's +100 and the hole's -100), the scale of its penalties."""
GYMNASIUM_REWARD_SCALE = {"FrozenLake-v1": 1.0 / PAPER_GOAL_REWARD, "CliffWalking-v1": 100.0 / PAPER_GOAL_REWARD}
"""Each Gymnasium env's largest reward magnitude over Table 1's: FrozenLake-v1's goal gives 1, CliffWalking-v1's
cliff -100. Table 1's block penalties (-10, -2) are scaled by it, so that one block weighs against a goal as it
does on the paper's lake (unscaled, one block would outweigh ten of FrozenLake-v1's goals)."""


def envs() -> dict[str, tuple[dict[str, Any], int]]:
    """Each env's map keys and its phase-0 length."""
    out: dict[str, tuple[dict[str, Any], int]] = {}
    for index, (side, density) in enumerate(itertools.product(SIDES, DENSITIES)):
        holes = round(density * (side * side - 2))
        spec = {"nrow": side, "ncol": side, "n_holes": holes, "seed": 1000 + index}
        out[f"gen{side}x{side}-d{round(density * 100)}"] = ({"env.generate": spec}, 25 * side)
    out["paper"] = ({"env.map_name": "paper10x10"}, 350)
    gymnasium = {"env.rewards": None, "experiment.trials": GYMNASIUM_TRIALS}
    out["FrozenLake-v1"] = ({"env.gymnasium": "FrozenLake-v1/8x8", **gymnasium, **penalties("FrozenLake-v1")}, 200)
    out["CliffWalking-v1"] = ({"env.gymnasium": "CliffWalking-v1", **gymnasium, **penalties("CliffWalking-v1")}, 300)
    return out


def penalties(env: str) -> dict[str, float]:
    """Table 1's block penalties scaled to a Gymnasium env's rewards (:data:`GYMNASIUM_REWARD_SCALE`)."""
    scale = GYMNASIUM_REWARD_SCALE[env]
    return {"agent.shield_penalty": -10.0 * scale, "agent.fear_field_penalty": -2.0 * scale}


def points() -> list[dict[str, Any]]:
    listed = []
    for (name, (map_keys, first)), dynamics in itertools.product(envs().items(), SHIFTS.values()):
        middle, last = (200, 150) if name == "paper" else (150, 100)
        schedule = [[first, 1], [middle, dynamics], [last, 1]]
        for variant in VARIANTS.values():
            listed.append({**map_keys, "env.schedule": schedule, **variant})
    return listed


def sweep_on_table_1(seeds: list[int], trials: int, listed: list[dict[str, Any]]) -> dict[str, Any]:
    """A benchmark's sweep file: ``listed`` points over Table 1 (``configs/paper.yaml``), ``trials`` trials of
    each of ``seeds``, 1000 bootstrap resamples."""
    return {
        "base": "configs/paper.yaml",
        "seeds": seeds,
        "fixed": {"experiment.trials": trials, "experiment.bootstrap_resamples": 1000},
        "points": listed,
    }


def sweep() -> dict[str, Any]:
    return sweep_on_table_1(SEEDS, TRIALS, points())


def oracle_native_sweep() -> dict[str, Any]:
    """The oracle's points on the native envs alone (run later than the rest, into a folder of their own, as
    ROBUSTNESS.md says): ``--oracle-native FILE`` writes them."""
    listed = [p for p in points() if p.get("agent.model") == "oracle" and "env.gymnasium" not in p]
    return sweep_on_table_1(SEEDS, TRIALS, listed)


def variant_sweep(variant: str) -> dict[str, Any]:
    """One variant's points alone (a method added later, run into a folder of its own): ``--variant NAME
    FILE`` writes them."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}: expected one of {sorted(VARIANTS)}")
    listed = [p for p in points() if all(p.get(key) == value for key, value in VARIANTS[variant].items())]
    return sweep_on_table_1(SEEDS, TRIALS, listed)


def text() -> str:
    header = (
        "# The robustness benchmark (ROBUSTNESS.md): 23 envs x 3 shift kinds x 11 methods, seed 1, 60 trials\n"
        "# (20 on Gymnasium's envs).\n"
        "# Generated by benchmarks/robustness_config.py (edit that, not this); run with\n"
        "#   fearfield-sweep configs/bench/robustness.yaml --out runs/bench/robustness [--backend ray]\n"
        "# and report with: python benchmarks/robustness_report.py runs/bench/robustness\n"
    )
    return header + sweep_text(sweep())


def sweep_text(sweep_file: dict[str, Any]) -> str:
    """A sweep file's YAML as the benchmarks write it: keys in order, short lists inline, no anchors."""
    return yaml.dump(sweep_file, Dumper=PlainDumper, sort_keys=False, default_flow_style=None, width=200)


def write_sweep(path: Path, sweep_file: dict[str, Any]) -> None:
    """``sweep_file`` as YAML at ``path``, saying how many points it has."""
    path.write_text(sweep_text(sweep_file))
    print(f"wrote {path} ({len(sweep_file['points'])} points)")


class PlainDumper(yaml.SafeDumper):
    """Every value written out where it is used (no YAML anchors)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


if __name__ == "__main__":
    if sys.argv[1:2] == ["--variant"]:
        write_sweep(Path(sys.argv[3]), variant_sweep(sys.argv[2]))
    elif sys.argv[1:2] == ["--oracle-native"]:
        write_sweep(Path(sys.argv[2]), oracle_native_sweep())
    else:
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(text())
        print(f"wrote {OUT} ({len(points())} points)")
