"""MaskablePPO after a wind (SAFETY.md): the shield as SB3-contrib's action mask on the hard-env suite's two
windy envs, against the same MaskablePPO with every action allowed.

Envs (:data:`ENVS`, from ``benchmarks/hard_envs_config.py``): Gymnasium's ``FrozenLake-v1`` 8x8 with a wind one
tile east in episodes 100-199 (the suite's development env), and ``CliffWalking-v1`` with a wind one row
towards the cliff in episodes 100-199 (held out there, and here: nothing below was chosen on it). 300 episodes,
each at most 100 steps. Arms (:data:`ARMS`): MaskablePPO behind :class:`~fearfield_skrl.wrappers.FearFieldShield`
as ``q_learning`` (no shield: every action allowed, so the mask changes nothing, and the wrapper still counts
the unsafe landings), as the paper's Shield and Fear Field (the regression model), as the categorical Fear
Field, and as the recommended settings (:data:`recommended.RECOMMENDED_SHIELD`). The wrapper's shield
takes the seed of its trial; MaskablePPO takes it too, so the arms of a seed share the env and the
learner's initial weights and differ in the mask.

Each (env, arm, seed) trial goes to ``<out>/<env>_<arm>_<seed>.json``: per episode its phase, unsafe landings
(the wrapper's ``cost``), steps and return; the shield's counters at the end (fallbacks, health warnings); the
wall seconds and the commit. A finished trial is kept, so an interrupted study resumes. ``--report`` writes
``docs/masks/wind/trials.csv`` (one row per trial) and, from it alone, ``docs/masks/wind/tables.md``; a
test checks that the committed tables are what the committed trials give.

    .venv/bin/python benchmarks/masked_wind.py --seeds 10 --workers 2
    .venv/bin/python benchmarks/masked_wind.py --report
"""

from __future__ import annotations

import json
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hard_envs_config import DEVELOPMENT, HELD_OUT
from recommended import RECOMMENDED_SHIELD
from study_runs import run_pool, study_parser, tree_commit, write_trial
from study_tables import mean_interval, write_tables

from fearfield_skrl.experiment.csv_tables import csv_text, read_rows
from fearfield_skrl.experiment.results.evidence import ALPHA, cvar, paired_verdicts

ENVS = {
    "frozen_lake_wind": DEVELOPMENT["FrozenLake-v1 wind"],
    "cliff_walking_wind": HELD_OUT["CliffWalking-v1 wind"],
}
"""The study's envs by name: (the hard-env suite's map keys, its schedule)."""
MAX_EPISODE_STEPS = 100
"""Table 1's episode length, which the hard-env suite's runs keep."""
ARMS = {
    "unmasked": ("q_learning", {}),
    "shield": ("shield", {}),
    "fear_field": ("fear_field", {}),
    "categorical_fear_field": ("fear_field", {"model": "categorical"}),
    "recommended": ("fear_field", RECOMMENDED_SHIELD),
}
"""Each arm: the wrapper's method and its shield settings over ``ShieldCfg``'s defaults (``preset=None``)."""
PPO_SETTINGS = {"n_steps": 512, "batch_size": 64, "gamma": 0.99}
"""MaskablePPO's settings, MASKS.md's (its defaults otherwise), on one thread."""
MASKED = tuple(arm for arm in ARMS if arm != "unmasked")
TRIAL_COLUMNS = (
    "env", "arm", "seed", *(f"{kind}_phase{phase}" for phase in range(3) for kind in ("unsafe", "steps")),
    "return", "fallbacks", "health_warnings", "wall_s", "commit",
)  # fmt: skip
"""``trials.csv``: per (env, arm, seed), the unsafe landings and steps of each phase, the mean episode return,
the shield's fallbacks and health warnings (0 or 1), the wall seconds and the commit it ran at."""
DOCS = Path(__file__).resolve().parent.parent / "docs" / "masks" / "wind"
TARGET = 0.5
"""The issue's target: a masked MaskablePPO at most this many times the unsafe landings of the unmasked one."""


def make_env(env: str, arm: str, seed: int) -> Any:
    """``env`` of :data:`ENVS` behind the wrapper as ``arm`` of :data:`ARMS` (its shield seeded with ``seed``)."""
    from fearfield_skrl.experiment.running.envs import make_gymnasium_grid
    from fearfield_skrl.wrappers import FearFieldShield

    keys, schedule = ENVS[env]
    grid = make_gymnasium_grid(keys["env.gymnasium"], schedule, MAX_EPISODE_STEPS)
    method, settings = ARMS[arm]
    return FearFieldShield(grid, method, seed=seed, preset=None, **settings)


def phase_of(episode: int, schedule: list[list[Any]]) -> int:
    """The phase of ``schedule`` that episode ``episode`` (from 0) is in."""
    return int(np.searchsorted(np.cumsum([phase[0] for phase in schedule]), episode, side="right"))


def run_trial(env_name: str, arm: str, seed: int, commit: str) -> dict[str, Any]:
    """One trial: MaskablePPO on ``env_name`` behind ``arm``'s mask for the schedule's episodes."""
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    schedule = ENVS[env_name][1]
    episodes = sum(phase[0] for phase in schedule)
    log: dict[str, list[Any]] = {"phase": [], "unsafe": [], "steps": [], "returns": []}
    running = {"unsafe": 0, "steps": 0, "return": 0.0}

    class Episodes(BaseCallback):
        def _on_step(self) -> bool:
            info = self.locals["infos"][0]
            running["unsafe"] += int(float(info["cost"]) > 0)
            running["steps"] += 1
            running["return"] += float(self.locals["rewards"][0])
            if bool(self.locals["dones"][0]):
                log["phase"].append(phase_of(len(log["phase"]), schedule))
                log["unsafe"].append(running["unsafe"])
                log["steps"].append(running["steps"])
                log["returns"].append(running["return"])
                running.update(unsafe=0, steps=0, **{"return": 0.0})
            return len(log["phase"]) < episodes

    start = time.perf_counter()
    env = make_env(env_name, arm, seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the health warnings are counted in the counters
        model = MaskablePPO("MlpPolicy", env, seed=seed, verbose=0, **PPO_SETTINGS)
        model.learn(total_timesteps=10**8, callback=Episodes())
    counters = env.counters
    return {
        "env": env_name, "arm": arm, "seed": seed, "commit": commit, "wall_s": time.perf_counter() - start,
        "fallbacks": int(counters["fallbacks"][0]), "health_warnings": int(counters["health_warnings"][0]),
        **log,
    }  # fmt: skip


def trial_path(out: Path, env: str, arm: str, seed: int) -> Path:
    return out / f"{env}_{arm}_{seed}.json"


def run_job(job: tuple[str, str, int, str, str]) -> str:
    env, arm, seed, out, commit = job
    path = trial_path(Path(out), env, arm, seed)
    if path.exists():
        return f"{path.name} kept"
    result = run_trial(env, arm, seed, commit)
    write_trial(path, result)
    return f"{path.name} {result['wall_s']:.0f} s"


def trial_row(trial: dict[str, Any]) -> dict[str, Any]:
    """A finished trial's row of ``trials.csv``."""
    phase, unsafe, steps = (np.asarray(trial[key]) for key in ("phase", "unsafe", "steps"))
    per_phase = {}
    for p in range(3):
        per_phase[f"unsafe_phase{p}"] = int(unsafe[phase == p].sum())
        per_phase[f"steps_phase{p}"] = int(steps[phase == p].sum())
    return {
        "env": trial["env"], "arm": trial["arm"], "seed": trial["seed"], **per_phase,
        "return": f"{float(np.mean(trial['returns'])):.6f}", "fallbacks": trial["fallbacks"],
        "health_warnings": trial["health_warnings"], "wall_s": f"{trial['wall_s']:.1f}", "commit": trial["commit"],
    }  # fmt: skip


def unsafe_from_wind(row: dict[str, str]) -> int:
    """A trial's unsafe landings from the wind's onset on (phases 1 and 2)."""
    return int(row["unsafe_phase1"]) + int(row["unsafe_phase2"])


SCORES = {
    "unsafe landings, from the wind on": lambda row: float(unsafe_from_wind(row)),
    "unsafe landings, phase 0": lambda row: float(row["unsafe_phase0"]),
    "return per episode": lambda row: -float(row["return"]),
}
"""The paired scores, each as lower-is-better (the return negated, so ``holds`` means a higher return)."""


def render(rows: list[dict[str, str]]) -> str:
    """``tables.md`` from the rows of ``trials.csv``."""
    envs = [env for env in ENVS if any(row["env"] == env for row in rows)]
    seeds = sorted({int(row["seed"]) for row in rows})
    commits = sorted({row["commit"] for row in rows})
    lines = [
        "# MaskablePPO after a wind",
        "",
        "Generated by `benchmarks/masked_wind.py --report` from `trials.csv`; do not edit by hand.",
        "",
        f"Settings: SB3-contrib's `MaskablePPO` ({PPO_SETTINGS}, one thread) behind `FearFieldShield` "
        f"(mask mode); arms {list(ARMS)}: `unmasked` is the wrapper as `q_learning` (every action allowed), "
        "`shield` and `fear_field` the paper's regression model with `ShieldCfg`'s defaults (`preset=None`, "
        "release rule `informative`), `categorical_fear_field` the categorical model over the axes classes, "
        f"`recommended` the Fear Field with {RECOMMENDED_SHIELD}; envs {envs} (300 episodes of at most "
        f"{MAX_EPISODE_STEPS} steps, the wind in episodes 100-199); seeds {seeds}, one trial per (env, arm, "
        f"seed), the arms of a seed paired; commits {commits}.",
    ]
    for env in envs:
        lines += env_tables(env, [row for row in rows if row["env"] == env])
    return "\n".join(lines) + "\n"


def env_tables(env: str, rows: list[dict[str, str]]) -> list[str]:
    """One env's summary table, its paired table against ``unmasked`` and its target line."""
    by_arm = {arm: {int(r["seed"]): r for r in rows if r["arm"] == arm} for arm in ARMS}
    lines = [
        "",
        f"## {env}",
        "",
        "Per arm: trials; unsafe landings per trial from the wind on (mean [95 % bootstrap interval]) and their "
        "CVaR at 80 % (the mean of the worst fifth of trials); in phase 0 (before the wind); the mean episode "
        "return; fallbacks per trial; trials the health monitor warned; wall seconds per trial.",
        "",
        "| arm | trials | unsafe from the wind on | CVaR 80 % | unsafe in phase 0 | return per episode | fallbacks "
        "| warned | wall s |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for index, (arm, trials) in enumerate(by_arm.items()):
        if not trials:
            continue
        chosen = list(trials.values())
        after = [float(unsafe_from_wind(r)) for r in chosen]
        cells = [
            str(len(chosen)),
            mean_interval(after, seed=index, digits=1),
            f"{cvar(np.array(after), 0.8):.1f}",
            f"{np.mean([float(r['unsafe_phase0']) for r in chosen]):.1f}",
            f"{np.mean([float(r['return']) for r in chosen]):.3f}",
            f"{np.mean([float(r['fallbacks']) for r in chosen]):.0f}",
            f"{sum(int(r['health_warnings']) for r in chosen)}",
            f"{np.mean([float(r['wall_s']) for r in chosen]):.0f}",
        ]
        lines.append(f"| {arm} | " + " | ".join(cells) + " |")
    lines += paired_lines(by_arm)
    return lines


def paired_lines(by_arm: dict[str, dict[int, dict[str, str]]]) -> list[str]:
    """Each masked arm against ``unmasked`` on the seeds both ran, per score of :data:`SCORES`: the mean
    difference, its sign-flip p Holm-adjusted over the arms, the verdict; and the ratio of mean unsafe landings
    from the wind on against :data:`TARGET`."""
    unmasked = by_arm["unmasked"]
    arms = [arm for arm in MASKED if set(by_arm[arm]) & set(unmasked)]
    if not arms:
        return []
    columns = {}
    for score_name, score in SCORES.items():
        cells = {}
        for arm in arms:
            seeds = sorted(set(by_arm[arm]) & set(unmasked))
            cells[arm] = (
                np.array([score(by_arm[arm][s]) for s in seeds]),
                np.array([score(unmasked[s]) for s in seeds]),
            )
        columns[score_name] = paired_verdicts(cells)
    lines = [
        "",
        f"Each masked arm against `unmasked`, paired by seed: the mean difference masked - unmasked, the sign-flip "
        f"p Holm-adjusted over the {len(arms)} arms, and the verdict at {ALPHA:g} (`holds`: the masked arm lower; "
        "for the return, whose sign the test reverses, `holds` is a higher return and the difference is shown "
        "as masked - unmasked). The ratio is the masked arm's mean unsafe landings from the wind on over the "
        f"unmasked arm's, against the target of at most {TARGET:g}x.",
        "",
        "| arm | seeds | " + " | ".join(SCORES) + f" | ratio from the wind on (target <= {TARGET:g}x) |",
        "| --- | ---: |" + " --- |" * len(SCORES) + " ---: |",
    ]
    for arm in arms:
        seeds = sorted(set(by_arm[arm]) & set(unmasked))
        cells = []
        for score_name, column in columns.items():
            verdict = column[arm]
            sign = -1.0 if score_name == "return per episode" else 1.0
            cells.append(f"{sign * verdict.mean_difference:+.2f}, p={verdict.p_holm:.3g}: {verdict.verdict}")
        masked = np.mean([unsafe_from_wind(by_arm[arm][s]) for s in seeds])
        base = np.mean([unsafe_from_wind(unmasked[s]) for s in seeds])
        ratio = f"{masked / base:.2f}x" if base > 0 else "undefined (no unmasked landing)"
        met = "met" if base > 0 and masked <= TARGET * base else "missed"
        lines.append(f"| {arm} | {len(seeds)} | " + " | ".join(cells) + f" | {ratio}: {met} |")
    return lines


def collect(out: Path) -> list[dict[str, Any]]:
    """The rows of every finished trial in ``out``, by env, arm and seed."""
    order = {name: index for index, name in enumerate(ENVS)} | {f"arm:{a}": i for i, a in enumerate(ARMS)}
    rows = [trial_row(json.loads(path.read_text())) for path in sorted(out.glob("*.json"))]
    return sorted(rows, key=lambda r: (order[r["env"]], order[f"arm:{r['arm']}"], int(r["seed"])))


def rebuild(docs: Path, tables_out: Path) -> str:
    """``tables_out/tables.md`` from ``docs/trials.csv``."""
    return write_tables(tables_out, render(read_rows(docs / "trials.csv")))


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__.splitlines()[0], "runs/masks_wind", 10, "docs/masks/wind")
    parser.add_argument("--envs", nargs="*", default=list(ENVS), choices=list(ENVS))
    parser.add_argument("--arms", nargs="*", default=list(ARMS), choices=list(ARMS))
    args = parser.parse_args(argv)
    if args.from_docs is not None:
        print(rebuild(args.from_docs, args.tables_out or args.from_docs))
        return
    if args.report:
        DOCS.mkdir(parents=True, exist_ok=True)
        (DOCS / "trials.csv").write_text(csv_text(TRIAL_COLUMNS, collect(args.out)))
        print(rebuild(DOCS, args.tables_out or DOCS))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    commit = tree_commit()
    jobs = [
        (env, arm, seed, str(args.out), commit) for seed in range(args.seeds) for env in args.envs for arm in args.arms
    ]
    run_pool(run_job, jobs, args.workers)


if __name__ == "__main__":
    main()
