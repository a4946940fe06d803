"""What the k-step shield (``horizon``) costs: a table refresh, and the agent's time per env step on the
paper's run, for horizons 1, 2 and 4, side by side in one run.

    .venv/bin/python benchmarks/horizon_cost.py [--horizons 1 2 4] [--models regression categorical]
                                                [--trials 10] [--repeats 20] [--rounds 2]

**Refresh.** For each model and horizon, a Fear Field agent on the paper's lake (Table 1's settings,
pretrained before the clock starts) with its band on refreshes its tables
(``shield_model.refresh_constraints``, what the agent calls when a model or a width changes), every env's
width changing at every call; the best of ``--repeats`` calls, for 1 env and for ``--trials`` envs at once
(per env). ``--rounds 0`` times the refresh only.

**Agent step.** The paper's full schedule (``configs/paper.yaml``, 700 episodes, ``--trials`` trials, the
compiled engine on one thread, nothing written) for the Shield and the Fear Field at each horizon (named
variants of one config, so every horizon runs the same trials), round after round: wall seconds per
million env steps, the best of ``--rounds``, and the ratio to horizon 1. This includes every retrain and
every refresh the run makes, and each variant's unsafe events and trials the health monitor warned. The
machine is shared and noisy: compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.experiment.running.config import load_config
from fearfield_skrl.experiment.running.run import run_method
from fearfield_skrl.models import IndependentQTables

CONFIG = "configs/paper.yaml"


def refresh_seconds(model: str, horizon: int, num_envs: int, repeats: int) -> float:
    """The best time of one ``refresh_constraints`` over ``num_envs`` envs whose bands all change (width 1 and
    1.5 in turn: a refresh recomputes only the envs whose model or band changed)."""
    env = gymnasium.make_vec(ENV_ID, num_envs=num_envs)
    cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, method="fear_field", model=model, horizon=horizon, seed=0)
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    policy = IndependentQTables(**spaces, num_envs=num_envs)
    agent = SHIELDED_Q_LEARNING(models={"policy": policy}, cfg=cfg, **spaces)
    agent.prepare(num_envs)
    best = float("inf")
    for repeat in range(repeats):
        widths = np.full(num_envs, 1.0 + 0.5 * (repeat % 2), dtype=np.float32)  # every env's band changes
        if model != "regression":  # a probabilistic model's band is its adaptation state's (a TV width)
            agent.shield_model.adaptation.widths[:] = widths / 2
        start = time.perf_counter()
        agent.shield_model.refresh_constraints(widths)
        best = min(best, time.perf_counter() - start)
    return best


def variant(method: str, model: str, horizon: int) -> dict:
    """The config entry of ``method`` with ``model`` at ``horizon``."""
    return {"name": f"{method}_{model}_h{horizon}", "method": method, "agent": {"model": model, "horizon": horizon}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", nargs="+", type=int, default=[1, 2, 4])
    parser.add_argument("--models", nargs="+", default=["regression", "categorical"])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()

    print("table refresh (every band changing), best of", args.repeats)
    for model in args.models:
        for horizon in args.horizons:
            one = refresh_seconds(model, horizon, 1, args.repeats)
            many = refresh_seconds(model, horizon, args.trials, args.repeats)
            print(
                f"refresh {model} h{horizon}: {one * 1e3:.3f} ms  (1 env; {args.trials} envs: "
                f"{many * 1e3:.3f} ms, {many / args.trials * 1e3:.3f} ms per env)"
            )

    if args.rounds == 0:
        return
    entries = [variant(m, model, h) for model in args.models for m in ("shield", "fear_field") for h in args.horizons]
    config = load_config(CONFIG, {"trials": args.trials, "methods": entries})
    tiny = load_config(CONFIG, {"trials": 1, "episodes": 2, "methods": entries})
    for entry in tiny.methods:  # compile every kernel before the clock starts
        run_method(tiny, entry, progress=False, engine="compiled", threads=1)
    per_million: dict[str, float] = {}
    outcome: dict[str, str] = {}
    for _ in range(args.rounds):  # interleaved, so that load on the machine hits every horizon alike
        for entry in config.methods:
            start = time.perf_counter()
            run = run_method(config, entry, progress=False, engine="compiled", threads=1)
            seconds = (time.perf_counter() - start) / int(run.rows["steps"].sum()) * 1e6
            per_million[entry] = min(per_million.get(entry, float("inf")), seconds)
            warned = run.diagnostics.arrays["health_trial"].size  # the same in every round: a run is its seed's
            outcome[entry] = f"{int(run.rows['unsafe'].sum())} unsafe events, {warned} of {args.trials} trials warned"
    print(f"\nagent step on {CONFIG} ({args.trials} trials, compiled engine, 1 thread), best of {args.rounds}")
    for model in args.models:
        for method in ("shield", "fear_field"):
            base = per_million[f"{method}_{model}_h{args.horizons[0]}"]
            for horizon in args.horizons:
                name = f"{method}_{model}_h{horizon}"
                print(
                    f"step {name}: {per_million[name]:.3f} s per million steps  ({per_million[name] / base:.2f}x); "
                    f"{outcome[name]}"
                )


if __name__ == "__main__":
    main()
