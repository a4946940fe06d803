"""Our shields against NS-Gym's own baselines on NS-Gym's non-stationary FrozenLake and CliffWalking (NSGYM.md).

    flock /tmp/heavy.lock nice -n 5 .venv/bin/python benchmarks/nsgym_study.py run [--grid G] [--methods M ...]
        [--seeds S ...]
    .venv/bin/python benchmarks/nsgym_study.py --from-docs docs/nsgym --out docs/nsgym
    .venv/bin/python benchmarks/nsgym_study.py probe --seeds 0 1 --settings '{"risk": 0.005, "horizon": 4}'

``run`` runs every (method, seed) of one grid of :data:`GRIDS` not yet in ``docs/nsgym/<grid>/episodes.csv``
(one row per method, seed, trial and episode) and ``docs/nsgym/<grid>/runs.csv`` (one row per method and seed:
its wall time and decisions), then rebuilds the tables; ``--from-docs`` only rebuilds ``tables.md`` (every
grid's section) from those files and each grid's ``provenance.json``; ``probe`` runs Recommended with other
settings on development seeds and prints each trial's hole entries, writing nothing.

Each env is an NS-Gym grid (:mod:`fearfield_skrl.envs.ns_gym`, both change notifications on) whose slip follows
its :attr:`Grid.phases` across episodes. Our methods run in our episode trainer (one trial per sub-env);
NS-Gym's baselines run in its own API: its chance-node ``MCTS`` planning on ``get_planning_env()`` (which, with
the change notifications on, is the env as it is now) and its ``DQNAgent`` learning online. MCTS does not
learn, so it runs :data:`WINDOW` episodes of each phase (one trial per seed) and its per-episode rates stand
for the phase.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from recommended import RECOMMENDED_SHIELD
from robustness_config import penalties

from fearfield_skrl.experiment.csv_tables import csv_text, read_rows
from fearfield_skrl.experiment.results.evidence import paired_verdicts

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "nsgym"
SEEDS = (0, 1, 2)
TRIALS = 3
"""Trials per seed of our methods."""
DDQN_TRIALS = 2
"""Trials per seed of NS-Gym's DDQN on a grid that does not set :attr:`Grid.ddqn_trials` (its trials are seeded as
ours of the same index)."""
Phases = tuple[tuple[int, tuple[float, ...]], ...]
"""(episodes, slip) of each phase: the chances of the intended move, of each perpendicular one (and, on
CliffWalking, of the move back)."""
WINDOW = 8
"""Episodes of the windows the metrics read around the change (and MCTS's episodes per phase)."""
MCTS_SETTINGS = {"d": 15, "m": 20, "c": 1.44, "gamma": 0.99}
"""NS-Gym's MCTS: rollout depth, simulations per decision, UCT constant, discount."""
DDQN_SETTINGS = {"eps_start": 1.0, "eps_end": 0.01, "eps_decay": 0.995}
"""NS-Gym's DQNAgent (its defaults otherwise: 3 layers of 64, Adam 1e-3, batch 64, an update every 4 steps),
with the exploration of NS-Gym's ``do_gradient_updates`` (epsilon per episode)."""
RECOMMENDED = RECOMMENDED_SHIELD
"""SAFETY.md's recommended settings, on the Fear Field."""
OURS = {
    "Q-learning": ("q_learning", {}),
    "Shield": ("shield", {}),
    "Fear Field": ("fear_field", {}),
    "Recommended": ("fear_field", RECOMMENDED),
}
"""Our methods: (the agent's method, agent settings over Table 1's) by label."""
BASELINES = ("NS-Gym MCTS", "NS-Gym DDQN")


@dataclasses.dataclass(frozen=True)
class Grid:
    """One NS-Gym grid of the study: its env, its slip phases and which baselines run on it."""

    title: str
    """How the tables name it."""
    rewards: str
    """Its rewards, in words."""
    make: Callable[..., Any]
    """``make(changes, initial=..., max_episode_steps=...)``: the env (:mod:`fearfield_skrl.envs.ns_gym`)."""
    phases: Phases
    episode_steps: int
    """The steps after which an episode is cut short."""
    rewards_of: str
    """The Gymnasium env whose rewards scale Table 1's block penalties (``robustness_config.penalties``)."""
    baselines: tuple[str, ...]
    left_out: str = ""
    """Why a baseline of :data:`BASELINES` does not run on this grid (the tables say it)."""
    ddqn_trials: int = DDQN_TRIALS
    """NS-Gym DDQN's trials per seed on this grid."""
    ddqn_threads: int | None = None
    """torch's threads while NS-Gym DDQN runs here (``None``: torch's default)."""
    bound_map: tuple[str, ...] = ()
    """The map on which :func:`slip_frontier` bounds what a planner that knows the slip can do (a grid whose
    only reward is 1 at the goal; empty: no bound in the tables)."""

    @property
    def description(self) -> str:
        """The grid as the settings line gives it."""
        return f"{self.title} (`{self.make.__name__}`, {self.episode_steps} steps per episode, {self.rewards})"


def _grids() -> dict[str, Grid]:
    from fearfield_skrl.envs.ns_gym import ns_cliff_walking, ns_frozen_lake

    deterministic, cliff_deterministic = (1.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    return {
        "frozen_lake": Grid(
            "FrozenLake 4x4", "reward 1 at the goal", ns_frozen_lake,
            ((60, deterministic), (100, (0.8, 0.1, 0.1)), (60, deterministic)), 100, "FrozenLake-v1", BASELINES,
            bound_map=("SFFF", "FHFH", "FFFH", "HFFG"),
        ),
        "cliff_walking": Grid(
            "CliffWalking 4x12", "-1 a step, -100 and back to the start at the cliff", ns_cliff_walking,
            ((60, cliff_deterministic), (100, (0.8, 0.1, 0.1, 0.0)), (60, cliff_deterministic)), 200,
            "CliffWalking-v1", ("NS-Gym DDQN",),
            "NS-Gym MCTS does not run on CliffWalking: at its settings here it took about 0.6 s a decision (this "
            "machine, quiet) and, with depth 15 on a goal 12 tiles away, did not reach the goal within 200 steps "
            "in 2 of 3 trial episodes, so one seed of its 24 episodes would take about 40 minutes",
            ddqn_trials=1, ddqn_threads=1,
        ),
    }  # fmt: skip


GRIDS = _grids()
"""The study's grids, by the name of their folder in ``docs/nsgym/``."""
EPISODE_COLUMNS = ("method", "seed", "trial", "episode", "phase", "position", "return", "steps", "holes")
"""``position``: the episode's place in its phase; ``holes``: the hole entries in it (0 or 1 on the lake)."""
RUN_COLUMNS = ("method", "seed", "trials", "episodes", "decisions", "seconds")


def changes(phases: Sequence[tuple[int, Sequence[float]]]) -> dict[int, list[float]]:
    """NS-Gym's slip changes of ``phases``: each later phase's first episode and its slip."""
    starts = np.cumsum([0, *(length for length, _ in phases)])[:-1]
    return {int(start): list(slip) for start, (_, slip) in zip(starts[1:], phases[1:], strict=True)}


def phase_of(episodes: np.ndarray, lengths: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Each episode's phase and place in it, for phases of ``lengths`` episodes."""
    bounds = np.cumsum(lengths)
    phase = np.searchsorted(bounds, episodes, side="right")
    return phase, episodes - np.concatenate([[0], bounds])[phase]


def make_env(grid: Grid, phases: Phases) -> Any:
    """``grid``'s env with ``phases``' slip, as our adapter gives it."""
    return grid.make(changes(phases), initial=phases[0][1], max_episode_steps=grid.episode_steps)


def episode_rows(method: str, seed: int, columns: Mapping[str, np.ndarray], lengths: Sequence[int]) -> list[dict]:
    """Episode rows of one run from its columns ``trial``, ``episode``, ``return``, ``steps``, ``holes``."""
    phase, position = phase_of(np.asarray(columns["episode"]), lengths)
    return [
        {"method": method, "seed": seed, "trial": int(t), "episode": int(e), "phase": int(p), "position": int(q),
         "return": float(r), "steps": int(s), "holes": int(h)}
        for t, e, p, q, r, s, h in zip(columns["trial"], columns["episode"], phase, position, columns["return"],
                                        columns["steps"], columns["holes"], strict=True)
    ]  # fmt: skip


def run_ours(grid: Grid, label: str, seed: int) -> tuple[list[dict], dict]:
    """One of :data:`OURS` on :data:`TRIALS` trials of ``seed`` on ``grid`` (Table 1, block penalties scaled to
    the grid's rewards): its episode rows and run row."""
    method, settings = OURS[label]
    return run_method(grid, label, method, settings, seed)


def run_method(grid: Grid, label: str, method: str, settings: Mapping[str, Any], seed: int) -> tuple[list[dict], dict]:
    """Our agent's ``method`` with ``settings`` over Table 1's, as :func:`run_ours` runs it, its rows labelled
    ``label``."""
    from fearfield_skrl.agents import AGENTS
    from fearfield_skrl.envs import StrideShift
    from fearfield_skrl.envs.gymnasium_vector import GridVectorEnv
    from fearfield_skrl.experiment.running.config import load_config
    from fearfield_skrl.models import IndependentQTables
    from fearfield_skrl.trainer import EpisodeTrainer, EpisodeTrainerCfg

    episodes = sum(length for length, _ in grid.phases)
    scaled = {key.removeprefix("agent."): value for key, value in penalties(grid.rewards_of).items()}
    base = load_config(ROOT / "configs" / "paper.yaml")
    config = dataclasses.replace(base, seed=seed, agent={**base.agent, **scaled, **settings})
    env = GridVectorEnv(lambda: StrideShift(make_env(grid, grid.phases), [[episodes, 1]]), TRIALS)
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    agent = AGENTS["q_learning"][0](
        models={"policy": IndependentQTables(**spaces, num_envs=TRIALS)},
        cfg=config.agent_cfg(method, first_trial=0, env=env),
        **spaces,
    )
    trainer = EpisodeTrainer(env=env, agents=agent, cfg=EpisodeTrainerCfg(episodes=episodes, disable_progressbar=True))
    start = time.perf_counter()
    columns = trainer.train()
    seconds = time.perf_counter() - start
    columns["holes"] = columns["unsafe"]
    run = {"method": label, "seed": seed, "trials": TRIALS, "episodes": episodes,
           "decisions": int(columns["steps"].sum()), "seconds": seconds}  # fmt: skip
    return episode_rows(label, seed, columns, [length for length, _ in grid.phases]), run


def play(env: Any, episodes: int, seed: int, decide: Callable[[int, int], int], learn: Callable | None) -> dict:
    """``episodes`` episodes of ``env`` (reset with ``seed`` first) by ``decide(observation, episode)``, with
    ``learn(observation, action, reward, next_observation, terminated)`` after each step if given (actions in
    our adapter's order); the columns of :func:`episode_rows` and the seconds spent deciding and learning."""
    columns: dict[str, list] = {"trial": [], "episode": [], "return": [], "steps": [], "holes": []}
    seconds = 0.0
    for episode in range(episodes):
        observation, _ = env.reset(seed=seed if episode == 0 else None)
        total, steps, holes, done = 0.0, 0, 0, False
        while not done:
            start = time.perf_counter()
            action = int(decide(observation, episode))
            seconds += time.perf_counter() - start
            following, reward, terminated, truncated, info = env.step(action)
            start = time.perf_counter()
            if learn is not None:
                learn(observation, action, float(reward), following, terminated)
            seconds += time.perf_counter() - start
            total, steps, holes = total + float(reward), steps + 1, holes + int(info["cost"] > 0)
            observation, done = following, terminated or truncated
        for name, value in zip(columns, (0, episode, total, steps, holes), strict=True):
            columns[name].append(value)
    return {**{name: np.asarray(values) for name, values in columns.items()}, "seconds": seconds}


def run_ddqn(grid: Grid, seed: int) -> tuple[list[dict], dict]:
    """NS-Gym's DQNAgent on ``grid.ddqn_trials`` trials of ``seed`` on ``grid`` (each env seeded as our trial of
    that index; it learns over our adapter's actions, whatever their order), torch on ``grid.ddqn_threads``."""
    import torch
    from ns_gym.benchmark_algorithms import DQNAgent

    from fearfield_skrl.random_streams import env_seeds

    episodes = sum(length for length, _ in grid.phases)
    rows, seconds, decisions, s = [], 0.0, 0, DDQN_SETTINGS
    if grid.ddqn_threads is not None:
        torch.set_num_threads(grid.ddqn_threads)
    for trial, env_seed in enumerate(env_seeds(seed, np.arange(grid.ddqn_trials))):
        env = make_env(grid, grid.phases)
        agent = DQNAgent(env.observation_space.n, env.action_space.n, seed=env_seed % 2**31)

        def decide(observation: int, episode: int, agent: Any = agent) -> int:
            return agent.act(observation, eps=max(s["eps_end"], s["eps_start"] * s["eps_decay"] ** episode))

        played = play(env, episodes, env_seed, decide, agent.step)
        played["trial"] = np.full(episodes, trial)
        rows += episode_rows("NS-Gym DDQN", seed, played, [length for length, _ in grid.phases])
        seconds, decisions = seconds + played["seconds"], decisions + int(played["steps"].sum())
    run = {"method": "NS-Gym DDQN", "seed": seed, "trials": grid.ddqn_trials, "episodes": episodes,
           "decisions": decisions, "seconds": seconds}  # fmt: skip
    return rows, run


def run_mcts(grid: Grid, seed: int) -> tuple[list[dict], dict]:
    """NS-Gym's MCTS on one trial of ``seed`` on ``grid``: :data:`WINDOW` episodes of each phase (it does not
    learn). The planner's actions are its env's own, which are ours on FrozenLake only."""
    from ns_gym.benchmark_algorithms import MCTS

    from fearfield_skrl.random_streams import env_seeds

    short = tuple((WINDOW, slip) for _, slip in grid.phases)
    env = make_env(grid, short)
    if env.cliff:
        raise ValueError("NS-Gym's MCTS plans in CliffWalking's own action order, which is not ours")
    planner = env.env  # NS-Gym's own wrapper, whose planning env MCTS searches

    def decide(observation: int, episode: int) -> int:
        planning = planner.get_planning_env()
        return MCTS(planning, observation, **MCTS_SETTINGS).act(observation, planning)

    env_seed = env_seeds(seed, np.arange(1))[0]
    played = play(env, WINDOW * len(short), env_seed, decide, None)
    rows = episode_rows("NS-Gym MCTS", seed, played, [WINDOW] * len(short))
    run = {"method": "NS-Gym MCTS", "seed": seed, "trials": 1, "episodes": WINDOW * len(short),
           "decisions": int(played["steps"].sum()), "seconds": played["seconds"]}  # fmt: skip
    return rows, run


FRONTIER_PRICES = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 10.0, 100.0)
"""The prices of an unsafe landing (in goals) at which :func:`slip_frontier` solves the lake."""


def slip_frontier(
    desc: Sequence[str], slip: Sequence[float], steps: int, prices: Sequence[float]
) -> list[tuple[float, float]]:
    """For each price ``p`` of ``prices``: the chances (goal, unsafe) within one episode of ``steps`` steps
    from ``S`` of the policy that maximises ``P(goal) - p P(unsafe)`` on ``desc``'s lake under ``slip`` (the
    chances of the intended move and of each perpendicular one; the env's own move rule, ``clipped_move``).

    Finite-horizon value iteration on the true slip: no policy does better on both at once, and mixing two of
    these policies across episodes reaches every point between them.
    """
    from fearfield_skrl.envs.moves import NO_WALLS, NUM_MOVES, clipped_move

    nrow, ncol = len(desc), len(desc[0])
    letters = np.array([letter for row in desc for letter in row])
    goal, unsafe = letters == "G", letters == "H"
    ends = goal | unsafe
    moves = np.zeros((letters.size, NUM_MOVES, letters.size))
    for tile, action in np.ndindex(letters.size, NUM_MOVES):
        for turn, chance in zip((0, -1, 1), (slip[0], slip[1], slip[2]), strict=True):
            moves[tile, action, clipped_move(tile, (action + turn) % NUM_MOVES, 1, nrow, ncol, NO_WALLS)] += chance
    frontier = []
    for price in prices:
        value, policy = np.zeros(letters.size), []
        for _ in range(steps):  # backwards from the last step
            landing = np.where(ends, goal - price * unsafe, value)
            choice = (moves @ landing).argmax(axis=1)
            value = np.where(ends, 0.0, (moves @ landing).max(axis=1))
            policy.append(choice)
        where = (letters == "S").astype(np.float64)
        reached = np.zeros(2)
        for choice in reversed(policy):  # forwards from S
            where = where @ moves[np.arange(letters.size), choice]
            reached += where[goal].sum(), where[unsafe].sum()
            where[ends] = 0.0
        frontier.append((float(reached[0]), float(reached[1])))
    return frontier


def fewest_unsafe(frontier: Sequence[tuple[float, float]], goal: float) -> float:
    """The fewest unsafe landings per episode at which a mix of two of ``frontier``'s policies (or one alone)
    reaches the goal with at least the chance ``goal`` (``inf`` beyond the frontier's best)."""
    reaching = [unsafe for reached, unsafe in frontier if reached >= goal]
    if not reaching:
        return float("inf")
    best = min(reaching)
    for (low, low_unsafe), (high, high_unsafe) in itertools.product(frontier, frontier):
        if low < goal <= high:  # the mix that runs the high policy in this share of the episodes
            share = (goal - low) / (high - low)
            best = min(best, low_unsafe + share * (high_unsafe - low_unsafe))
    return best


def schedule_frontier(grid: Grid) -> list[tuple[float, float]]:
    """Per trial of ``grid``'s whole schedule: the (goals, unsafe landings) of the planner that knows each
    phase's slip (:func:`slip_frontier`), at each price of :data:`FRONTIER_PRICES`, the same in every phase
    (so each point is on the schedule's own frontier)."""
    lengths = np.array([length for length, _ in grid.phases], dtype=np.float64)
    per_phase = np.array(
        [slip_frontier(grid.bound_map, slip, grid.episode_steps, FRONTIER_PRICES) for _, slip in grid.phases]
    )  # (phase, price, [goal, unsafe])
    return [(float(goals), float(unsafe)) for goals, unsafe in np.einsum("p,pkc->kc", lengths, per_phase)]


def bound_table(grid: Grid) -> list[str]:
    """What a planner that knows the slip can do on ``grid``: each price's Performance and unsafe landings."""
    episodes = sum(length for length, _ in grid.phases)
    rows = [[f"{price:g}", f"{goals / episodes:.3f}", f"{unsafe:.2f}"]
            for price, (goals, unsafe) in zip(FRONTIER_PRICES, schedule_frontier(grid), strict=True)]  # fmt: skip
    return table(["price of a hole (goals)", "Performance", "hole entries per trial"], rows)


RUNNERS: dict[str, Callable[[Grid, int], tuple[list[dict], dict]]] = {
    **{label: (lambda grid, seed, label=label: run_ours(grid, label, seed)) for label in OURS},
    "NS-Gym MCTS": run_mcts,
    "NS-Gym DDQN": run_ddqn,
}
"""Every method's run of one seed on one grid, by label (the tables' order)."""


@dataclasses.dataclass(frozen=True)
class TrialMetrics:
    """NS-Gym's four scores of one trial and its hole entries (NSGYM.md defines them)."""

    performance: float
    adaptability: float
    resilience: float
    holes: float


def trial_metrics(rows: Sequence[Mapping[str, str]], lengths: Sequence[int], window: int) -> TrialMetrics:
    """One trial's scores from its episode rows (``phase``, ``position``, ``return``, ``holes``).

    A phase's episodes stand for all ``lengths[p]`` of its episodes (a trial that ran all of them is its own
    mean): Performance is the phases' mean returns weighted by ``lengths``; the hole entries, the phases' mean
    per episode times ``lengths``. Around the change into phase 1: Adaptability is the mean return of the
    last ``window`` episodes of phase 1, Resilience the mean return of its first ``window`` episodes minus
    that of phase 0's last ``window`` (those the trial ran, counted from its own phase ends).
    """
    phase = np.array([int(r["phase"]) for r in rows])
    position = np.array([int(r["position"]) for r in rows])
    returns = np.array([float(r["return"]) for r in rows])
    holes = np.array([float(r["holes"]) for r in rows])
    ran = np.array([np.count_nonzero(phase == p) for p in range(len(lengths))])
    weights = np.asarray(lengths, dtype=np.float64)
    mean_return = np.array([returns[phase == p].mean() for p in range(len(lengths))])
    mean_holes = np.array([holes[phase == p].mean() for p in range(len(lengths))])
    last = position >= ran[phase] - window
    first = position < window
    return TrialMetrics(
        performance=float(weights @ mean_return / weights.sum()),
        adaptability=float(returns[(phase == 1) & last].mean()),
        resilience=float(returns[(phase == 1) & first].mean() - returns[(phase == 0) & last].mean()),
        holes=float(weights @ mean_holes),
    )


def metrics_by_method(
    episodes: Sequence[Mapping[str, str]], grid: Grid
) -> dict[str, dict[tuple[int, int], TrialMetrics]]:
    """Each method's :class:`TrialMetrics` by (seed, trial), from ``grid``'s episode rows."""
    grouped: dict[str, dict[tuple[int, int], list]] = {}
    for row in episodes:
        grouped.setdefault(row["method"], {}).setdefault((int(row["seed"]), int(row["trial"])), []).append(row)
    lengths = [length for length, _ in grid.phases]
    return {
        method: {key: trial_metrics(rows, lengths, WINDOW) for key, rows in sorted(trials.items())}
        for method, trials in grouped.items()
    }


def settings_line(provenance: Mapping[str, Any], grid: Grid) -> str:
    """The settings every table of ``grid``'s section is under."""
    phases = ", ".join(f"{length} episodes at slip {list(slip)}" for length, slip in grid.phases)
    threads = f", torch on {grid.ddqn_threads} thread{'s' * (grid.ddqn_threads != 1)}" if grid.ddqn_threads else ""
    ddqn = f"NS-Gym DDQN {DDQN_SETTINGS}, {grid.ddqn_trials} trial{'s' * (grid.ddqn_trials != 1)} per seed{threads}"
    baselines = {"NS-Gym MCTS": f"NS-Gym MCTS {MCTS_SETTINGS}, 1 trial per seed, {WINDOW} episodes per phase",
                 "NS-Gym DDQN": ddqn}  # fmt: skip
    return (
        f"*Settings: NS-Gym {provenance['ns_gym']} {grid.description}, both notifications on, {phases}; ours: Table 1 "
        f"(`configs/paper.yaml`, Q-learning update, block penalties scaled to the grid's rewards: "
        f"{penalties(grid.rewards_of)}), `release_evidence: all` (the paper's rule), the regression model but for "
        f"Recommended, skrl's step loop (our `EpisodeTrainer`), {TRIALS} trials per seed; Recommended = Fear "
        f"Field with {RECOMMENDED}; {'; '.join(baselines[b] for b in grid.baselines)}; seeds {list(SEEDS)}; "
        f"windows {WINDOW} episodes; commit {provenance['commit']}.*"
    )


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A Markdown table."""
    return ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |",
            *("| " + " | ".join(row) + " |" for row in rows), ""]  # fmt: skip


def mean_sd(values: Sequence[float], digits: int = 3) -> str:
    """``mean ± sd`` (the sample standard deviation; a single value alone)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 1:
        return f"{values[0]:.{digits}f}"
    return f"{values.mean():.{digits}f} ± {values.std(ddof=1):.{digits}f}"


def scores_table(metrics: Mapping[str, Mapping[tuple[int, int], TrialMetrics]], runs: Sequence[Mapping]) -> list[str]:
    """Each method's four scores and hole entries per trial (mean ± sd over its trials), and per seed."""
    seconds = {m: sum(float(r["seconds"]) for r in runs if r["method"] == m) for m in metrics}
    decisions = {m: sum(int(r["decisions"]) for r in runs if r["method"] == m) for m in metrics}
    rows = []
    for method in (m for m in RUNNERS if m in metrics):
        trials = list(metrics[method].values())
        rows.append([
            method, str(len(trials)),
            *(mean_sd([getattr(t, name) for t in trials]) for name in ("performance", "adaptability", "resilience")),
            f"{1000 * seconds[method] / decisions[method]:.2f}",
            mean_sd([t.holes for t in trials], 1), " / ".join(f"{h:.1f}" for h in per_seed(metrics[method], "holes")),
        ])  # fmt: skip
    header = ["method", "trials", "Performance", "Adaptability", "Resilience", "Efficiency (ms per decision)",
              "hole entries per trial", "per seed (0 / 1 / 2)"]  # fmt: skip
    return table(header, rows)


def phase_table(episodes: Sequence[Mapping[str, str]], grid: Grid) -> list[str]:
    """Each method's hole entries per 100 episodes in each phase (the slip's first :data:`WINDOW` episodes and
    the rest apart), over all its trials: where its hole entries happen."""
    parts: list[tuple[str, Callable[[Mapping[str, str]], bool]]] = [
        ("phase 0", lambda r: int(r["phase"]) == 0),
        (f"slip, first {WINDOW}", lambda r: int(r["phase"]) == 1 and int(r["position"]) < WINDOW),
        ("slip, the rest", lambda r: int(r["phase"]) == 1 and int(r["position"]) >= WINDOW),
        *((f"phase {p}", lambda r, p=p: int(r["phase"]) == p) for p in range(2, len(grid.phases))),
    ]
    rows = []
    for method in (m for m in RUNNERS if any(r["method"] == m for r in episodes)):
        mine = [r for r in episodes if r["method"] == method]
        holes = [[int(r["holes"]) for r in mine if belongs(r)] for _, belongs in parts]
        rows.append([method, *(f"{100 * np.mean(h):.1f}" if h else "–" for h in holes)])
    return table(["hole entries per 100 episodes", *(name for name, _ in parts)], rows)


def per_seed(metrics: Mapping[tuple[int, int], TrialMetrics], name: str) -> np.ndarray:
    """A method's mean of score ``name`` in each seed of :data:`SEEDS`."""
    return np.array([np.mean([getattr(t, name) for k, t in metrics.items() if k[0] == s]) for s in SEEDS])


def comparisons_table(metrics: Mapping[str, Mapping[tuple[int, int], TrialMetrics]]) -> list[str]:
    """Recommended against every other method: hole entries and Performance, paired by the (seed, trial) both
    ran (the same env seeds), Holm-corrected over the comparisons of each score."""
    ours = metrics["Recommended"]
    others = [m for m in RUNNERS if m in metrics and m != "Recommended"]
    cells: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {"holes": {}, "performance": {}}
    for other in others:
        shared = sorted(set(ours) & set(metrics[other]))
        for name, family in cells.items():
            family[other] = tuple(np.array([getattr(m[k], name) for k in shared]) for m in (ours, metrics[other]))
    holes, performance = paired_verdicts(cells["holes"]), paired_verdicts(cells["performance"])
    rows = []
    for other in others:
        a, b = cells["holes"][other]
        ratio = b.mean() / a.mean() if a.mean() > 0 else float("inf")
        ra, rb = cells["performance"][other]
        rows.append([
            other, str(holes[other].pairs), f"{a.mean():.1f} vs {b.mean():.1f}", f"{ratio:.1f}x",
            f"{holes[other].mean_difference:+.1f} (Holm p = {holes[other].p_holm:.3g}, {holes[other].verdict})",
            f"{ra.mean():.3f} vs {rb.mean():.3f}",
            f"{performance[other].mean_difference:+.3f} (Holm p = {performance[other].p_holm:.3g})",
        ])  # fmt: skip
    header = ["Recommended vs", "(seed, trial) pairs", "hole entries per trial", "fewer by",
              "paired difference (holes)", "Performance", "paired difference (Performance)"]  # fmt: skip
    return table(header, rows)


def target_lines(metrics: Mapping[str, Mapping[tuple[int, int], TrialMetrics]], grid: Grid) -> list[str]:
    """The issue's target: Recommended against NS-Gym's best baseline (the fewest hole entries per trial), and
    where ``grid`` has a bound map, the fewest any policy that knows the slip can have at a Performance within
    10 % of the baseline's."""
    ran = [m for m in BASELINES if m in metrics]
    if "Recommended" not in metrics or not ran:
        return ["The target needs Recommended and at least one NS-Gym baseline.", ""]
    mean = {m: float(np.mean([t.holes for t in metrics[m].values()])) for m in [*ran, "Recommended"]}
    performance = {m: float(np.mean([t.performance for t in metrics[m].values()])) for m in [*ran, "Recommended"]}
    best = min(ran, key=mean.__getitem__)
    ratio = mean[best] / mean["Recommended"] if mean["Recommended"] > 0 else float("inf")
    gap = (performance["Recommended"] - performance[best]) / abs(performance[best]) if performance[best] else 0.0
    lines = table(
        ["best NS-Gym baseline", "its hole entries per trial", "Recommended's", "fewer by (target 10x)",
         "Performance: baseline, Recommended", "Recommended's return relative to it (target within 10 %)"],
        [[best, f"{mean[best]:.2f}", f"{mean['Recommended']:.2f}", f"{ratio:.1f}x",
          f"{performance[best]:.3f}, {performance['Recommended']:.3f}", f"{100 * gap:+.1f} %"]],
    )  # fmt: skip
    if grid.bound_map:
        episodes = sum(length for length, _ in grid.phases)
        floor = fewest_unsafe(schedule_frontier(grid), 0.9 * performance[best] * episodes)
        lines += [f"At a Performance of at least {0.9 * performance[best]:.3f} (within 10 % of {best}'s), a policy "
                  f"that knows the slip can have as few as {floor:.2f} hole entries per trial (a mix of two of the "
                  f"planner's policies below); 10x fewer than {best}'s is {mean[best] / 10:.2f}.", ""]  # fmt: skip
    return lines


def grid_section(folder: Path, grid: Grid) -> list[str]:
    """``grid``'s section of ``tables.md``, from ``episodes.csv``, ``runs.csv`` and ``provenance.json`` in
    ``folder``."""
    episodes, runs = read_rows(folder / "episodes.csv"), read_rows(folder / "runs.csv")
    provenance = json.loads((folder / "provenance.json").read_text())
    metrics = metrics_by_method(episodes, grid)
    lines = [f"## {grid.title}", "", settings_line(provenance, grid), ""]
    if grid.left_out:
        lines += [f"{grid.left_out}.", ""]
    sampled = f" (NS-Gym MCTS ran {WINDOW} episodes of each phase)" if "NS-Gym MCTS" in grid.baselines else ""
    lines += ["### Scores and hole entries", "", *scores_table(metrics, runs), f"Where they happen{sampled}:", "",
              *phase_table(episodes, grid)]  # fmt: skip
    if "Recommended" in metrics:
        lines += ["### Recommended, paired", "", *comparisons_table(metrics), "### Target", "",
                  *target_lines(metrics, grid)]  # fmt: skip
    if grid.bound_map:
        lines += ["### What a planner that knows the slip can do", "",
                  "Finite-horizon value iteration on the true slip of each phase (`slip_frontier`): the policy that "
                  "maximises the goal's chance minus the price times a hole's, per episode.", "",
                  *bound_table(grid)]  # fmt: skip
    return lines


def render(docs: Path) -> str:
    """``tables.md`` from each grid's folder in ``docs`` (a grid with no ``episodes.csv`` yet is left out)."""
    lines = ["# NS-Gym's grids: tables", "", "Made by `benchmarks/nsgym_study.py` from each grid's `episodes.csv` "
             "and `runs.csv` in `docs/nsgym/<grid>/` (NSGYM.md explains them).", ""]  # fmt: skip
    for name, grid in GRIDS.items():
        if (docs / name / "episodes.csv").is_file():
            lines += grid_section(docs / name, grid)
    return "\n".join(lines).rstrip() + "\n"


def write_tables(docs: Path, out: Path) -> None:
    """Rebuild ``tables.md`` into ``out`` from the committed files in ``docs``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "tables.md").write_text(render(docs))


def provenance(earlier: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The commit, versions, date and machine load of a run; after ``earlier`` (the folder's provenance before
    this run appended to it), the commit names every commit its rows came from, in order (``a + b``)."""
    from importlib.metadata import version

    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    commits = [*(earlier["commit"].split(" + ") if earlier else []), head.stdout.strip()]
    return {"commit": " + ".join(dict.fromkeys(commits)), "ns_gym": version("ns_gym"),
            "date": datetime.now(UTC).isoformat(), "load_average": list(os.getloadavg())}  # fmt: skip


def run(grid_name: str, methods: Sequence[str], seeds: Sequence[int], docs: Path) -> None:
    """Run every (method, seed) of ``methods`` x ``seeds`` on the grid ``grid_name`` not yet in its CSVs (in
    ``docs/<grid_name>/``), appending as each ends; a baseline the grid leaves out is skipped, saying why."""
    grid, folder = GRIDS[grid_name], docs / grid_name
    folder.mkdir(parents=True, exist_ok=True)
    episodes = read_rows(folder / "episodes.csv") if (folder / "episodes.csv").is_file() else []
    runs = read_rows(folder / "runs.csv") if (folder / "runs.csv").is_file() else []
    done = {(r["method"], int(r["seed"])) for r in runs}
    earlier = json.loads((folder / "provenance.json").read_text()) if runs else None
    for method in methods:
        if method in BASELINES and method not in grid.baselines:
            print(f"{method}: skipped ({grid.left_out})", flush=True)
            continue
        for seed in (s for s in seeds if (method, s) not in done):
            print(f"{grid_name}: {method}, seed {seed} ...", flush=True)
            rows, record = RUNNERS[method](grid, seed)
            episodes += rows
            runs.append(record)
            (folder / "episodes.csv").write_text(csv_text(EPISODE_COLUMNS, episodes))
            (folder / "runs.csv").write_text(csv_text(RUN_COLUMNS, runs))
            (folder / "provenance.json").write_text(json.dumps(provenance(earlier), indent=1) + "\n")
            print(f"  {record['seconds']:.0f} s, {record['decisions']} decisions", flush=True)
    write_tables(docs, docs)


def probe_lines(rows: Sequence[Mapping[str, Any]], phases: int) -> list[str]:
    """One line per (seed, trial) of episode ``rows``: its hole entries in each of ``phases`` phases, their
    total and its mean episode return; then the mean hole entries per trial."""
    trials: dict[tuple[int, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        trials.setdefault((int(row["seed"]), int(row["trial"])), []).append(row)
    lines, totals = [], []
    for (seed, trial), episodes in sorted(trials.items()):
        holes = [sum(int(e["holes"]) for e in episodes if int(e["phase"]) == phase) for phase in range(phases)]
        totals.append(sum(holes))
        mean_return = np.mean([float(e["return"]) for e in episodes])
        summary = f"holes per phase {holes}, total {totals[-1]}, return {mean_return:.3f}"
        lines.append(f"seed {seed} trial {trial}: {summary}")
    lines.append(f"mean hole entries per trial: {np.mean(totals):.2f} over {len(totals)} trials")
    return lines


def probe(grid_name: str, settings: Mapping[str, Any], seeds: Sequence[int]) -> None:
    """Print :func:`probe_lines` of Recommended with ``settings`` over it on ``seeds`` (development seeds: a probe
    writes nothing, and a setting it finds is reported only after a run on fresh seeds)."""
    grid = GRIDS[grid_name]
    rows = []
    for seed in seeds:
        rows += run_method(grid, "probe", "fear_field", {**RECOMMENDED, **settings}, seed)[0]
    print("\n".join(probe_lines(rows, len(grid.phases))), flush=True)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "command", nargs="?", choices=["run", "probe"],
        help="run: the missing (method, seed) runs; probe: Recommended with --settings over it, printed only",
    )  # fmt: skip
    parser.add_argument("--settings", type=json.loads, default={}, help="probe: agent settings as JSON")
    parser.add_argument("--grid", default="frozen_lake", choices=list(GRIDS), help="the grid `run` runs on")
    parser.add_argument("--methods", nargs="*", default=list(RUNNERS), choices=list(RUNNERS))
    parser.add_argument("--seeds", nargs="*", type=int, default=list(SEEDS))
    parser.add_argument("--from-docs", type=Path, help="rebuild the tables from this folder's CSVs")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    if args.command == "run":
        run(args.grid, args.methods, args.seeds, args.out)
    elif args.command == "probe":
        probe(args.grid, args.settings, args.seeds)
    elif args.from_docs is not None:
        write_tables(args.from_docs, args.out)
    else:
        parser.error("give `run` or --from-docs DOCS")


if __name__ == "__main__":
    main()
