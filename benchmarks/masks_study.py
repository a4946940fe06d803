"""The MASKS.md study: the shield as an action mask for deep agents, beside the tabular shielded agents.

Each (agent, seed) is one trial of the paper's schedule (700 episodes on the shifting lake, one env): its
unsafe landings and steps per phase, its returns, its wall time, its release rule and the commit it ran at
go to ``<out>/<agent>_<seed>.json``. A finished trial is kept and not run again, so an interrupted study
resumes.

``--report`` turns the finished trials into ``docs/masks/trials.csv`` (:data:`TRIAL_COLUMNS`, one row per
trial; an agent with no trial in ``<out>`` keeps its rows of the file already there, so rerunning some agents
updates only theirs) and then, from that file alone, ``docs/masks/tables.md``. ``--from-docs DIR`` rebuilds
``tables.md`` from ``DIR/trials.csv``; a test checks that the committed tables are what that gives. Rows of
the first run, whose per-trial data were not kept, stay in a table of their own until their agents are run
again (:func:`kept_rows`).

Agents: the tabular Shield and Fear Field (``SHIELDED_Q_LEARNING``, Table 1's settings but for the release
rule), skrl's ``DQN`` without a mask, ``SHIELDED_DQN`` behind :class:`~fearfield_skrl.wrappers.FearFieldShield`
(Shield and Fear Field), SB3's ``PPO`` without a mask and SB3-contrib's ``MaskablePPO`` behind the wrapper
(Shield and Fear Field). Every shielded agent runs under each release rule of :data:`RULES` (the paper's
``all``, which ``configs/paper.yaml`` pins, and ``informative``, the agent's default), the rule the last part
of its name. Run: ``python benchmarks/masks_study.py --seeds 10 --workers 2`` then ``--report``.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from study_runs import run_pool, study_parser, tree_commit, write_trial
from study_tables import settings_caption, write_tables

from fearfield_skrl.experiment.csv_tables import csv_text, read_rows
from fearfield_skrl.experiment.results.evidence import ALPHA, PairedVerdict, paired_verdicts

EPISODES = 700
RULES = ("all", "informative")
"""The release rules (``release_evidence``) every shielded agent runs under: the paper's, then the default."""
SHIELDED = (
    "tabular_shield",
    "tabular_fear_field",
    "dqn_mask_shield",
    "dqn_mask_fear_field",
    "maskable_ppo_shield",
    "maskable_ppo_fear_field",
)
"""The agents with a shield (in the agent or behind the wrapper): each runs once per rule of :data:`RULES`."""
UNSHIELDED = ("dqn", "ppo")
"""The agents without a shield: no release rule applies."""
NO_RULE = "none (no shield)"
"""The release rule cell of an agent without a shield."""
AGENTS = (
    *(f"tabular_{method}_{rule}" for method in ("shield", "fear_field") for rule in RULES),
    "dqn",
    *(f"dqn_mask_{method}_{rule}" for method in ("shield", "fear_field") for rule in RULES),
    "ppo",
    *(f"maskable_ppo_{method}_{rule}" for method in ("shield", "fear_field") for rule in RULES),
)
"""Every agent of the study by name, in the tables' order."""
FIRST_RUN_RULE = "informative"
"""The rule the study's first run ran under (the agent's default then: it named its agents without a rule)."""
FIRST_RUN_COMMIT = "5738f48"
"""The commit that holds the first run's numbers (MASKS.md's 10-seed study)."""
UNRECORDED_COMMIT = "not recorded (numbers committed in 6f07d4a)"
"""The commit cell of a trial whose file records none (the masked DQN rerun's, whose tables 6f07d4a holds)."""
DOCS = Path(__file__).resolve().parent.parent / "docs" / "masks"
TRIAL_COLUMNS = (
    "agent", "seed", *(f"{kind}_phase{phase}" for phase in range(3) for kind in ("unsafe", "steps")),
    "return", "wall_s", "release_evidence", "release_requires_retrain", "model", "engine", "commit",
)  # fmt: skip
"""``trials.csv``: per (agent, seed), the unsafe landings and steps of each phase, the mean episode return
over the 700 episodes, the wall seconds and the settings the trial ran under (its rule, the paper's
``release_requires_retrain`` off and regression model, the loop that drove it, its commit)."""


def split_agent(agent: str) -> tuple[str, str]:
    """An agent's name as (what it is, its release rule): ``"dqn_mask_shield_all"`` is ``("dqn_mask_shield",
    "all")``; an agent without a shield has :data:`NO_RULE`; a name of the first run (no rule in it) has
    :data:`FIRST_RUN_RULE`."""
    if agent in UNSHIELDED:
        return agent, NO_RULE
    if agent in SHIELDED:
        return agent, FIRST_RUN_RULE
    kind, _, rule = agent.rpartition("_")
    if kind not in SHIELDED or rule not in RULES:
        raise ValueError(f"unknown agent {agent!r}: expected one of {AGENTS}")
    return kind, rule


class EpisodeLog:
    """Per-episode phase, unsafe landings, steps and return of one trial."""

    def __init__(self) -> None:
        self.phase: list[int] = []
        self.unsafe: list[int] = []
        self.steps: list[int] = []
        self.returns: list[float] = []
        self._unsafe = self._steps = 0
        self._return = 0.0

    def step(self, reward: float, info: dict[str, Any], done: bool) -> None:
        self._unsafe += int(bool(info["hole"]) or float(info.get("cost", 0.0)) > 0)
        self._steps += 1
        self._return += float(reward)
        if done:
            self.phase.append(int(info["phase"]))
            self.unsafe.append(self._unsafe)
            self.steps.append(self._steps)
            self.returns.append(self._return)
            self._unsafe = self._steps = 0
            self._return = 0.0

    @property
    def episodes(self) -> int:
        return len(self.phase)


def shielded_env(seed: int, method: str | None, rule: str) -> Any:
    """The shifting lake, behind the wrapper's ``method`` shield under release rule ``rule`` (no wrapper for
    ``method`` None)."""
    import gymnasium

    from fearfield_skrl.envs import ENV_ID
    from fearfield_skrl.wrappers import FearFieldShield

    env = gymnasium.make(ENV_ID)
    return env if method is None else FearFieldShield(env, method, seed=seed, preset=None, release_evidence=rule)


def _run_skrl(agent: Any, env: Any, seed: int) -> EpisodeLog:
    """Drive a skrl agent as skrl's sequential trainer does, for :data:`EPISODES` episodes."""
    import torch

    log = EpisodeLog()
    agent.init()
    agent.enable_training_mode(True)
    observation, _ = env.reset(seed=seed)
    timestep = 0
    while log.episodes < EPISODES:
        obs = torch.tensor([[observation]])
        with torch.no_grad():
            action = agent.act(obs, None, timestep=timestep, timesteps=10**7)[0]
        next_observation, reward, terminated, truncated, info = env.step(int(action.item()))
        next_obs = torch.tensor([[next_observation]])
        agent.record_transition(
            observations=obs, states=None, actions=action.reshape(1, 1),
            rewards=torch.tensor([[reward]], dtype=torch.float32), next_observations=next_obs, next_states=None,
            terminated=torch.tensor([[terminated]]), truncated=torch.tensor([[truncated]]), infos=info,
            timestep=timestep, timesteps=10**7,
        )  # fmt: skip
        agent.post_interaction(timestep=timestep, timesteps=10**7)
        log.step(reward, info, terminated or truncated)
        observation = next_observation
        if terminated or truncated:
            observation, _ = env.reset()
        timestep += 1
    return log


def tabular_cfg(env: Any, method: str, seed: int, rule: str) -> Any:
    """The tabular agent's config: Table 1's settings (the agent's defaults) but for the release rule ``rule``,
    with nothing written to disk."""
    from fearfield_skrl.agents import SHIELDED_Q_LEARNING_CFG

    cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, method=method, seed=seed, release_evidence=rule)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    return cfg


def _tabular(seed: int, method: str, rule: str) -> EpisodeLog:
    from fearfield_skrl.agents import SHIELDED_Q_LEARNING
    from fearfield_skrl.models import IndependentQTables

    env = shielded_env(seed, None, rule)
    cfg = tabular_cfg(env, method, seed, rule)
    table = IndependentQTables(observation_space=env.observation_space, action_space=env.action_space, num_envs=1)
    agent = SHIELDED_Q_LEARNING(
        models={"policy": table}, cfg=cfg, observation_space=env.observation_space, action_space=env.action_space
    )
    return _run_skrl(agent, env, seed)


def _dqn(seed: int, method: str | None, rule: str) -> EpisodeLog:
    import torch
    from skrl.agents.torch.dqn import DQN, DQN_CFG
    from skrl.memories.torch import RandomMemory
    from skrl.utils import set_seed

    from fearfield_skrl.agents.masked_deep import SHIELDED_DQN
    from fearfield_skrl.models import OneHotQNetwork

    set_seed(seed)
    env = shielded_env(seed, method, rule)
    models = {
        name: OneHotQNetwork(env.observation_space, env.action_space) for name in ("q_network", "target_q_network")
    }
    cfg = DQN_CFG()
    cfg.exploration_scheduler = lambda t, _: max(0.05, 1.0 - t / 20000)
    cfg.learning_starts, cfg.update_interval, cfg.target_update_interval = 500, 4, 250
    cfg.discount_factor, cfg.batch_size = 0.99, 64
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    memory = RandomMemory(memory_size=50000, num_envs=1)
    spaces = {"observation_space": env.observation_space, "action_space": env.action_space, "device": "cpu"}
    if method is None:
        agent = DQN(models=models, memory=memory, cfg=cfg, **spaces)
    else:
        agent = SHIELDED_DQN(models=models, memory=memory, cfg=cfg, shield=env, **spaces)
    torch.set_num_threads(1)
    return _run_skrl(agent, env, seed)


def _ppo(seed: int, method: str | None, rule: str) -> EpisodeLog:
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    log = EpisodeLog()

    class Episodes(BaseCallback):
        def _on_step(self) -> bool:
            log.step(float(self.locals["rewards"][0]), self.locals["infos"][0], bool(self.locals["dones"][0]))
            return log.episodes < EPISODES

    env = shielded_env(seed, method, rule)
    algorithm = PPO if method is None else MaskablePPO
    model = algorithm("MlpPolicy", env, seed=seed, n_steps=512, batch_size=64, gamma=0.99, verbose=0)
    model.learn(total_timesteps=10**7, callback=Episodes())
    return log


ENGINES = {"tabular": "skrl agent hooks, one env", "dqn": "skrl agent hooks, one env", "ppo": "SB3's learn loop"}
"""What drove each family of agents (by the first part of its name)."""


def run_trial(agent: str, seed: int, commit: str) -> dict[str, Any]:
    """One trial of ``agent`` at ``seed``: per-episode logs, wall time, its rule and ``commit`` (the tree's)."""
    kind, rule = split_agent(agent)
    start = time.perf_counter()
    if kind.startswith("tabular_"):
        log = _tabular(seed, kind.removeprefix("tabular_"), rule)
    elif kind.startswith("dqn"):
        log = _dqn(seed, None if kind == "dqn" else kind.removeprefix("dqn_mask_"), rule)
    else:
        log = _ppo(seed, None if kind == "ppo" else kind.removeprefix("maskable_ppo_"), rule)
    return {
        "agent": agent,
        "seed": seed,
        "release_evidence": rule,
        "commit": commit,
        "wall_s": time.perf_counter() - start,
        "phase": log.phase[:EPISODES],
        "unsafe": log.unsafe[:EPISODES],
        "steps": log.steps[:EPISODES],
        "returns": log.returns[:EPISODES],
    }


def _job(job: tuple[str, int, str, str]) -> str:
    agent, seed, out, commit = job
    path = Path(out) / f"{agent}_{seed}.json"
    if path.exists():
        return f"{path.name} kept"
    result = run_trial(agent, seed, commit)
    write_trial(path, result)
    return f"{path.name} {result['wall_s']:.0f} s"


def _bootstrap_ci(values: np.ndarray, rng: np.random.Generator, resamples: int = 2000) -> tuple[float, float]:
    """The 95 % percentile bootstrap interval of the mean of ``values`` (one per seed), resampling seeds."""
    means = rng.choice(values, size=(resamples, values.size)).mean(axis=1)
    return float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))


def trial_row(trial: dict[str, Any], old_commit: str) -> dict[str, Any]:
    """A finished trial's row of ``trials.csv``; a trial of the first run (no rule or commit recorded: its file
    is named without a rule) is named with :data:`FIRST_RUN_RULE` and gets ``old_commit``."""
    kind, rule = split_agent(trial["agent"])
    agent = kind if rule == NO_RULE else f"{kind}_{rule}"
    phases = np.asarray(trial["phase"])
    row = {"agent": agent, "seed": trial["seed"], "return": float(np.mean(trial["returns"])), "wall_s": trial["wall_s"]}
    for phase in range(3):
        row[f"unsafe_phase{phase}"] = int(np.sum(np.asarray(trial["unsafe"])[phases == phase]))
        row[f"steps_phase{phase}"] = int(np.sum(np.asarray(trial["steps"])[phases == phase]))
    family = kind.split("_", 1)[0] if not kind.startswith("maskable") else "ppo"
    return {**row, "release_evidence": trial.get("release_evidence", rule), "release_requires_retrain": False,
            "model": "regression" if rule != NO_RULE else "none", "engine": ENGINES[family],
            "commit": trial.get("commit", old_commit)}  # fmt: skip


def collect(out: Path, previous: list[dict[str, str]], old_commit: str) -> list[dict[str, Any]]:
    """``trials.csv``'s rows: every finished trial in ``out`` (of an agent and seed with a first-run file and a
    new one, the new one), and ``previous``'s rows of the agents with no trial there (a rerun of some agents
    updates only their rows), ordered by :data:`AGENTS` and seed."""
    trials = sorted((json.loads(path.read_text()) for path in out.glob("*.json")), key=lambda t: "commit" in t)
    by_trial = {}
    for trial in trials:  # a trial that records its commit replaces the first run's of the same agent and seed
        row = trial_row(trial, old_commit)
        by_trial[(row["agent"], row["seed"])] = row
    rows = list(by_trial.values())
    fresh = {row["agent"] for row in rows}
    rows += [row for row in previous if row["agent"] not in fresh]
    return sorted(rows, key=lambda row: (AGENTS.index(row["agent"]), int(row["seed"])))


def render(rows: list[dict[str, str]], kept: dict[str, str]) -> str:
    """``tables.md`` from ``trials.csv``'s rows (as text), with ``kept``: the first run's rows (by agent) of
    agents that have no rows yet."""
    by_agent = {agent: [row for row in rows if row["agent"] == agent] for agent in AGENTS}
    seeds = {len(trials) for trials in by_agent.values() if trials}
    lines = [
        "# The shield as an action mask: the study's tables",
        "",
        "Generated by `benchmarks/masks_study.py` from `trials.csv` (do not edit). "
        + settings_caption(rows, f"one per seed and agent ({', '.join(map(str, sorted(seeds)))} seeds per agent)"),
        "The paper's schedule (phase 0 before the shift, 1 the two-tile moves, 2 after), one env per trial; an "
        "agent's last name part is its release rule (`release_evidence`). Unsafe landings per 100 steps in each "
        "phase and the return (the mean episode return over all 700 episodes) are the mean over seeds with a 95 % "
        'percentile-bootstrap interval over seeds (2000 resamples); "phase-0 max" is the most phase-0 unsafe '
        "landings of any seed; wall time per trial (two trials ran at once on 2 cores).",
        "",
        "| agent | seeds | phase 0 | phase 1 | phase 2 | phases 1-2 | phase-0 max | return | wall s |",
        "| --- | ---: | --- | --- | --- | --- | ---: | --- | ---: |",
        *(agent_row(agent, trials) for agent, trials in by_agent.items() if trials),
        *paired_table(rows),
    ]
    if kept:
        lines += [
            "",
            "## Rows of the first run",
            "",
            f"No per-trial data of these were kept; numbers committed in {FIRST_RUN_COMMIT}, run under "
            f"`release_evidence: {FIRST_RUN_RULE}` (the agent's default then; `configs/paper.yaml` pins `all`), "
            "release_requires_retrain False, the regression model for the shielded agents, 10 seeds (0-9) per agent, "
            "one trial per seed; "
            "the unsafe rates' interval as above, the return without one. They stay until their agents are run "
            "again.",
            "",
            "| agent | seeds | phase 0 | phase 1 | phase 2 | phases 1-2 | phase-0 max | return | wall s |",
            "| --- | ---: | --- | --- | --- | --- | ---: | ---: | ---: |",
            *kept.values(),
        ]
    return "\n".join(lines) + "\n"


COMPARED_FAMILIES = ("tabular", "dqn_mask", "maskable_ppo")
"""The shielded agents' families, each with a Shield and a Fear Field under each rule."""
UNMASKED = {"dqn_mask": "dqn", "maskable_ppo": "ppo"}
"""The deep agent each masked family is compared with: the same learner without a mask."""


def comparisons() -> list[tuple[str, str]]:
    """The paired family of the study, as (A, B) agent pairs: each masked deep agent against its learner
    without a mask, the Fear Field against the Shield of its family, and each shielded agent under the
    informative rule against itself under the paper's (``all``)."""
    pairs = []
    for rule in RULES:
        for family, unmasked in UNMASKED.items():
            pairs += [(f"{family}_{method}_{rule}", unmasked) for method in ("shield", "fear_field")]
        pairs += [(f"{family}_fear_field_{rule}", f"{family}_shield_{rule}") for family in COMPARED_FAMILIES]
    for family in COMPARED_FAMILIES:
        pairs += [(f"{family}_{method}_informative", f"{family}_{method}_all") for method in ("shield", "fear_field")]
    return pairs


def unsafe_rate(trial: dict[str, str], phases: Sequence[int]) -> float:
    """A trial's unsafe landings per 100 steps over ``phases`` (0 where it took no step there)."""
    unsafe = sum(int(trial[f"unsafe_phase{p}"]) for p in phases)
    return 100 * unsafe / max(sum(int(trial[f"steps_phase{p}"]) for p in phases), 1)


PAIRED_SCORES = {
    "unsafe per 100 steps, phases 1-2": lambda trial: unsafe_rate(trial, (1, 2)),
    "unsafe per 100 steps, phase 0": lambda trial: unsafe_rate(trial, (0,)),
    "return": lambda trial: float(trial["return"]),
}
"""The per-trial scores the paired table compares, by column: the unsafe rate after the shift (the
headline), before it, and the mean episode return."""


def paired_table(rows: list[dict[str, str]]) -> list[str]:
    """The paired comparisons of :func:`comparisons` whose two agents both have trials: per score of
    :data:`PAIRED_SCORES`, the mean per-seed difference A - B over the seeds both ran, its Holm-adjusted
    sign-flip p-value (Holm over the pairs of that score) and the verdict."""
    by_trial = {(row["agent"], int(row["seed"])): row for row in rows}
    pairs = []
    for a, b in comparisons():
        seeds = sorted(seed for agent, seed in by_trial if agent == a and (b, seed) in by_trial)
        if seeds:
            pairs.append((a, b, seeds))
    if not pairs:
        return []
    columns = []
    for score in PAIRED_SCORES.values():
        cells = {
            f"{a} vs {b}": (
                np.array([score(by_trial[(a, s)]) for s in seeds]),
                np.array([score(by_trial[(b, s)]) for s in seeds]),
            )
            for a, b, seeds in pairs
        }
        columns.append(paired_verdicts(cells))
    lines = [
        "",
        "## Paired comparisons",
        "",
        "Each row compares agent A with agent B over the seeds both ran (a trial of each per seed, paired by "
        "seed: the same env seed and the same lake). Per score: the mean per-seed difference A - B, its "
        "sign-flip permutation p-value (exact over all sign patterns) Holm-adjusted over the rows of that score, "
        f"and the verdict at {ALPHA:g}: `lower` or `higher` (A's score against B's), `within noise`, or `equal` "
        "(every pair alike). Lower is safer for the unsafe rates; higher is better for the return.",
        "",
        "| A | B | seeds | " + " | ".join(PAIRED_SCORES) + " |",
        "| --- | --- | ---: |" + " --- |" * len(PAIRED_SCORES),
    ]
    for a, b, seeds in pairs:
        cells = [paired_text(column[f"{a} vs {b}"]) for column in columns]
        lines.append(f"| {a} | {b} | {len(seeds)} | " + " | ".join(cells) + " |")
    return lines


def paired_text(verdict: PairedVerdict) -> str:
    """A paired verdict as the table shows it: the mean difference, the adjusted p and the verdict in words
    that say which side is lower."""
    words = {"holds": "lower", "fails": "higher"}.get(verdict.verdict, verdict.verdict)
    return f"{verdict.mean_difference:+.3f}, p={verdict.p_holm:.3g}: {words}"


def agent_row(agent: str, trials: list[dict[str, str]]) -> str:
    """``agent``'s table row from its rows of ``trials.csv``; its bootstrap draws a stream of its own name, so a
    row is the same whichever other agents have rows."""
    rng = np.random.default_rng([0, *agent.encode()])
    cells = []
    for phases in ([0], [1], [2], [1, 2]):
        cells.append(_interval(np.array([unsafe_rate(t, phases) for t in trials]), rng))
    phase0 = max(int(t["unsafe_phase0"]) for t in trials)
    returns = _interval(np.array([float(t["return"]) for t in trials]), rng)
    wall = np.mean([float(t["wall_s"]) for t in trials])
    return f"| {agent} | {len(trials)} | {' | '.join(cells)} | {phase0} | {returns} | {wall:.0f} |"


def _interval(values: np.ndarray, rng: np.random.Generator) -> str:
    """The mean of ``values`` and its :func:`_bootstrap_ci`, to 3 decimals."""
    low, high = _bootstrap_ci(values, rng)
    return f"{values.mean():.3f} [{low:.3f}, {high:.3f}]"


def kept_rows(tables: Path, rows: list[dict[str, str]]) -> dict[str, str]:
    """The first run's rows in ``tables`` (by agent, its name as :func:`split_agent` reads a first-run name)
    whose agents have no rows in ``rows``."""
    if not tables.exists():
        return {}
    present, kept = {row["agent"] for row in rows}, {}
    for line in tables.read_text().split("## Rows of the first run")[-1].splitlines():
        name = line.removeprefix("| ").split(" |", 1)[0]
        if not line.startswith("| ") or name not in (*SHIELDED, *UNSHIELDED, *AGENTS):
            continue
        kind, rule = split_agent(name)
        agent = kind if rule == NO_RULE else f"{kind}_{rule}"
        if agent not in present:
            kept[agent] = f"| {agent} |" + line.removeprefix("| ").split(" |", 1)[1]
    return kept


def report(out: Path, docs: Path, tables_out: Path) -> str:
    """Write ``docs/trials.csv`` from the finished trials in ``out`` (see :func:`collect`) and, from it,
    ``tables_out/tables.md``; return the tables."""
    previous = read_rows(docs / "trials.csv") if (docs / "trials.csv").exists() else []
    rows = collect(out, previous, UNRECORDED_COMMIT)
    docs.mkdir(parents=True, exist_ok=True)
    (docs / "trials.csv").write_text(csv_text(TRIAL_COLUMNS, rows))
    return rebuild(docs, tables_out)


def rebuild(docs: Path, tables_out: Path) -> str:
    """``tables_out/tables.md`` from ``docs/trials.csv`` and the first run's rows in ``docs/tables.md``."""
    rows = read_rows(docs / "trials.csv")
    return write_tables(tables_out, render(rows, kept_rows(docs / "tables.md", rows)))


def main(argv: list[str] | None = None) -> None:
    parser = study_parser(__doc__.splitlines()[0], "runs/masks", 10, "docs/masks")
    parser.add_argument("--agents", nargs="*", default=list(AGENTS), choices=AGENTS)
    args = parser.parse_args(argv)
    if args.from_docs is not None:
        print(rebuild(args.from_docs, args.tables_out or args.from_docs))
        return
    if args.report:
        print(report(args.out, DOCS, args.tables_out or DOCS))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    commit = tree_commit()
    jobs = [(agent, seed, str(args.out), commit) for seed in range(args.seeds) for agent in args.agents]
    run_pool(_job, jobs, args.workers)


if __name__ == "__main__":
    main()
