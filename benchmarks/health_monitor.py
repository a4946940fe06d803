"""The health monitor on the cases where a shield fails, and on the paper's lake and a stationary one.

    flock /tmp/heavy.lock nice -n 10 .venv/bin/python benchmarks/health_monitor.py [--cases paper ...] [--trials N]

Each case runs the shielded methods of a config (the compiled engine where it can, skrl's loop on a Gymnasium
grid) with the monitor at its defaults (``health_window`` 3000) and counts the ``ShieldHealthWarning``s raised,
per method: trials, unsafe events per 100 steps, trials warned, the signals that tripped and the first step
warned; and, from the step trace, what the signals read: the largest fallback share of any trial's window of
3000 steps, the unsafe events on allowed steps and on fallbacks (all trials), and the widest band (the
largest width of any trial). The cases (``--cases``, all by default):

- ``paper``: ``configs/paper.yaml`` (50 trials), where the monitor must stay silent;
- ``stationary``: the paper's lake at stride 1 throughout (50 trials), silent too;
- ``fidelity2007``: the fidelity study's lake 2007 (``configs/sweeps/fidelity.yaml``'s generator seed 2007, the
  paper's schedule, 50 trials), where the Fear Field is less safe than no shield after the shift;
- ``hard_envs``: the hard-env suite's native envs (``benchmarks/hard_envs_config.py``: the slip on and off, the
  ramp and slip, on its development and held-out maps; its 20 trials, seed 0), where the paper's Fear Field is
  less safe than no shield or than the Shield;
- ``slippery``: Gymnasium's slippery lake (``configs/slippery_lake.yaml``, 20 trials) with the paper's
  regression model, which cannot represent a slip, with the config's categorical model, and with the
  recommended shield (``preset_settings("recommended")`` over the config's agent).
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hard_envs_config import DEVELOPMENT, HELD_OUT
from hard_envs_config import TRIALS as HARD_ENV_TRIALS

from fearfield_skrl.experiment.running.config import parse_config, read_yaml
from fearfield_skrl.experiment.running.run import run_method
from fearfield_skrl.presets import preset_settings
from fearfield_skrl.shield.health import ShieldHealthWarning, signal_names

CONFIGS = Path(__file__).parents[1] / "configs"
SHIELDED = ("shield", "fear_field")
WINDOW = 3000
"""The window the trace's fallback shares are read over (the monitor's default ``health_window``)."""


def case_configs(name: str) -> list[tuple[str, dict[str, Any]]]:
    """The raw configs of case ``name``, labelled."""
    paper = read_yaml(CONFIGS / "paper.yaml")
    if name == "paper":
        return [("paper", paper)]
    if name == "stationary":
        raw = copy.deepcopy(paper)
        raw["env"]["schedule"] = [[700, 1]]
        return [("stationary (stride 1)", raw)]
    if name == "fidelity2007":
        raw = copy.deepcopy(paper)
        raw["env"].pop("map_name")
        raw["env"]["generate"] = {"nrow": 10, "ncol": 10, "n_holes": 16, "seed": 2007}
        return [("fidelity lake 2007", raw)]
    if name == "slippery":
        slippery = read_yaml(CONFIGS / "slippery_lake.yaml")
        regression = copy.deepcopy(slippery)
        regression["agent"]["model"] = "regression"
        regression["agent"].pop("risk")
        regression["agent"].pop("false_alarm_rate")
        recommended = copy.deepcopy(slippery)
        recommended["agent"].update(preset_settings("recommended"))
        return [
            ("slippery lake, regression", regression),
            ("slippery lake, categorical", slippery),
            ("slippery lake, recommended", recommended),
        ]
    if name == "hard_envs":  # the hard-env suite's native envs, where the paper's Fear Field is the failing shield
        labelled = []
        for env, (keys, schedule) in {**DEVELOPMENT, **HELD_OUT}.items():
            if "env.gymnasium" in keys:
                continue
            raw = copy.deepcopy(paper)
            raw["env"].pop("map_name")
            raw["env"].update({key.removeprefix("env."): value for key, value in keys.items()})
            raw["env"]["schedule"] = schedule
            raw["experiment"]["trials"] = HARD_ENV_TRIALS
            labelled.append((env, raw))
        return labelled
    raise ValueError(f"unknown case {name!r}")


def run_case(label: str, raw: dict[str, Any], trials: int | None) -> list[dict[str, Any]]:
    """One row per shielded method of the config: its unsafe rate and the warnings its run raised."""
    overrides = {"trials": trials, "methods": list(SHIELDED)}
    config = parse_config(raw, source=label, overrides=overrides)
    rows = []
    for method in config.methods:
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ShieldHealthWarning)
            run = run_method(config, method, progress=False, diagnose=True, engine="compiled")
        warned = [w for w in caught if issubclass(w.category, ShieldHealthWarning)]
        arrays = run.diagnostics.arrays
        signals = sorted({name for bits in arrays["health_signals"] for name in signal_names(int(bits))})
        steps = run.rows["steps"].sum()
        trace = run.trace
        rows.append({
            "case": label, "method": method, "trials": config.trials,
            "unsafe_per_100": 100 * run.rows["unsafe"].sum() / steps,
            "warned": len(warned), "flagged": int(arrays["health_trial"].size),
            "signals": ", ".join(signals) or "-",
            "first_step": int(arrays["health_first_step"].min()) if arrays["health_trial"].size else None,
            "seconds": time.perf_counter() - start, "engine": run.timing["engine"],
            "max_fallback_share": max_window_share(trace, WINDOW),
            "unsafe_allowed": int((trace["unsafe"] & ~trace["fallback"] & (trace["action_tier"] == 1)).sum()),
            "unsafe_fallback": int((trace["unsafe"] & trace["fallback"]).sum()),
            "max_width": float(trace["width_after"].max()),
        })  # fmt: skip
        print(rows[-1], flush=True)
    return rows


def max_window_share(trace: dict[str, np.ndarray], window: int) -> float:
    """The largest share of fallbacks in any trial's ``window`` consecutive steps (0 for a trial with fewer)."""
    largest = 0.0
    for trial in np.unique(trace["trial"]):
        fallbacks = np.concatenate([[0], np.cumsum(trace["fallback"][trace["trial"] == trial])])
        if fallbacks.size > window:
            largest = max(largest, float((fallbacks[window:] - fallbacks[:-window]).max()) / window)
    return largest


def render(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table."""
    lines = [
        "| case | method | trials | unsafe per 100 steps | warnings | trials flagged | signals | first step "
        "| max fallback share (3000 steps) | unsafe on allowed steps | unsafe in fallbacks | max width | engine |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        first = "-" if r["first_step"] is None else str(r["first_step"])
        lines.append(
            f"| {r['case']} | {r['method']} | {r['trials']} | {r['unsafe_per_100']:.3f} | {r['warned']} | "
            f"{r['flagged']} | {r['signals']} | {first} | {r['max_fallback_share']:.3f} | {r['unsafe_allowed']} | "
            f"{r['unsafe_fallback']} | {r['max_width']:.2f} | {r['engine']} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["paper", "stationary", "fidelity2007", "slippery", "hard_envs"])
    parser.add_argument("--trials", type=int, default=None, help="trials per case (default: the config's)")
    args = parser.parse_args()
    cases = [(label, raw) for name in args.cases for label, raw in case_configs(name)]
    rows = [row for label, raw in cases for row in run_case(label, raw, args.trials)]
    print(render(rows))
    assert all(np.isfinite(r["unsafe_per_100"]) for r in rows)


if __name__ == "__main__":
    main()
