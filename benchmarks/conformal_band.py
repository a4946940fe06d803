"""The conformal band beside today's max band, paired by (seed, trial): a development measurement.

    flock /tmp/heavy.lock nice -n 5 .venv/bin/python benchmarks/conformal_band.py [--seeds 0 1 2] [--trials 10]

``configs/paper.yaml``'s Fear Field (Table 1, the regression model, ``release_evidence: all``) with
``fear_field_width`` ``max`` (Algorithm 1) and ``conformal`` (its defaults: ``conformal_miscoverage`` 0.1,
``conformal_step`` 0.005), on the paper's lake, in two cases:

- ``stationary slip``: every episode slips (``slip`` of ``--slip``, stride 1), ``--slip-episodes`` episodes;
- ``stride shift``: the paper's schedule (350 episodes at stride 1, 200 at stride 2, 150 at stride 1).

Both rules run the same trials (the same streams and pretrained models, so each trial is a pair) on the
compiled engine. Per trial: the unsafe landings per 100 steps, the share of steps adapting, the share of steps
with a band in force (width above 0), the share of steps adapting whose landing fell outside the width in
force (the miscoverage), and the mean return. Each line gives the mean over trials of each rule, the mean
paired difference (conformal - max) and the two-sided sign-flip p-value of the unsafe rate's differences, Holm's
adjustment over the two cases.
"""

from __future__ import annotations

import argparse
import copy
import os
import time
from pathlib import Path

import numpy as np

from fearfield_skrl.envs import MAPS
from fearfield_skrl.experiment.results.evidence import holm, sign_flip_p_value
from fearfield_skrl.experiment.running.config import parse_config, read_yaml
from fearfield_skrl.experiment.running.run import run_method

CONFIGS = Path(__file__).parents[1] / "configs"
RULES = ("max", "conformal")
METRICS = ("unsafe_per_100", "adapting_share", "band_share", "miscoverage", "mean_return")


def case_schedules(slip: float, slip_episodes: int) -> dict[str, list]:
    """Each case's schedule, as ``env.schedule`` takes it."""
    return {
        "stationary slip": [[slip_episodes, {"stride": 1, "slip": slip}]],
        "stride shift": [[350, 1], [200, 2], [150, 1]],
    }


def trial_metrics(rows: dict, trace: dict, ncol: int) -> dict[str, np.ndarray]:
    """Each trial's :data:`METRICS` from a run's episode rows and step trace."""
    trials = np.unique(rows["trial"])
    landed, predicted = trace["landed_tile"], trace["predicted_tile"]
    error = np.hypot(landed // ncol - predicted // ncol, landed % ncol - predicted % ncol)
    first = np.r_[True, trace["trial"][1:] != trace["trial"][:-1]]
    was_adapting = np.r_[False, trace["adapting"][:-1]] & ~first
    out: dict[str, list[float]] = {name: [] for name in METRICS}
    for trial in trials:
        episodes, steps = rows["trial"] == trial, trace["trial"] == trial
        adapting = steps & was_adapting
        out["unsafe_per_100"].append(100.0 * rows["unsafe"][episodes].sum() / rows["steps"][episodes].sum())
        out["adapting_share"].append(float(trace["adapting"][steps].mean()))
        out["band_share"].append(float((trace["width"][steps] > 0).mean()))
        missed = error[adapting] > trace["width"][adapting]
        out["miscoverage"].append(float(missed.mean()) if missed.size else float("nan"))
        out["mean_return"].append(float(rows["return"][episodes].mean()))
    return {name: np.array(values) for name, values in out.items()}


def run_rule(raw: dict, rule: str, seed: int, trials: int, schedule: list) -> dict[str, np.ndarray]:
    """One rule's trials of one seed and case."""
    config = copy.deepcopy(raw)
    config["experiment"].update({"methods": ["fear_field"], "trials": trials, "seed": seed})
    config["experiment"]["episodes"] = sum(phase[0] for phase in schedule)
    config["env"]["schedule"] = schedule
    config["agent"]["fear_field_width"] = rule
    parsed = parse_config(config)
    run = run_method(parsed, "fear_field", progress=False, diagnose=True, engine="compiled")
    return trial_metrics(run.rows, run.trace, len(MAPS[raw["env"]["map_name"]][0]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--trials", type=int, default=10, help="trials per seed")
    parser.add_argument("--slip", type=float, default=0.1)
    parser.add_argument("--slip-episodes", type=int, default=300)
    args = parser.parse_args()
    raw = read_yaml(CONFIGS / "paper.yaml")
    started = time.perf_counter()
    lines, p_values = [], []
    for case, schedule in case_schedules(args.slip, args.slip_episodes).items():
        per_rule = {rule: {name: [] for name in METRICS} for rule in RULES}
        for seed in args.seeds:
            for rule in RULES:
                for name, values in run_rule(raw, rule, seed, args.trials, schedule).items():
                    per_rule[rule][name].append(values)
        merged = {rule: {name: np.concatenate(v) for name, v in metrics.items()} for rule, metrics in per_rule.items()}
        differences = merged["conformal"]["unsafe_per_100"] - merged["max"]["unsafe_per_100"]
        p_values.append(sign_flip_p_value(differences))
        lines.append((case, merged))
    adjusted = holm(p_values)
    pairs = len(args.seeds) * args.trials
    print(f"seeds {args.seeds}, {args.trials} trials each ({pairs} pairs); slip {args.slip} for {args.slip_episodes}")
    for (case, merged), p, p_holm in zip(lines, p_values, adjusted, strict=True):
        for name in METRICS:
            mx, cf = merged["max"][name], merged["conformal"][name]
            print(f"{case} | {name} | max {np.nanmean(mx):.4f} | conformal {np.nanmean(cf):.4f} | "
                  f"difference {np.nanmean(cf - mx):+.4f}")  # fmt: skip
        print(f"{case} | unsafe_per_100 paired sign-flip p {p:.4f} | Holm {p_holm:.4f}")
    print(f"elapsed: {time.perf_counter() - started:.1f} s; load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
