"""The MASKS.md study: the shield as an action mask for deep agents, beside the tabular shielded agents.

Each (agent, seed) is one trial of the paper's schedule (700 episodes on the shifting lake, one env): its
unsafe landings and steps per phase, its returns and its wall time go to ``<out>/<agent>_<seed>.json``.
A finished trial is kept and not run again, so an interrupted study resumes; ``--report`` writes the tables
(``docs/masks/tables.md``) from whatever has finished, keeping the rows already there of agents with no
trials in ``<out>`` (see :func:`report`).

Agents: the tabular Shield and Fear Field (``SHIELDED_Q_LEARNING``, Table 1's settings), skrl's ``DQN``
without a mask, ``SHIELDED_DQN`` behind :class:`~fearfield_skrl.wrappers.FearFieldShield` (Shield and Fear
Field), SB3's ``PPO`` without a mask and SB3-contrib's ``MaskablePPO`` behind the wrapper (Shield and Fear
Field). Run: ``python benchmarks/masks_study.py --seeds 10 --workers 2`` then ``--report``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from pathlib import Path
from typing import Any

import numpy as np

EPISODES = 700
AGENTS = (
    "tabular_shield",
    "tabular_fear_field",
    "dqn",
    "dqn_mask_shield",
    "dqn_mask_fear_field",
    "ppo",
    "maskable_ppo_shield",
    "maskable_ppo_fear_field",
)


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


def _env(seed: int, method: str | None) -> Any:
    import gymnasium

    from fearfield_skrl.envs import ENV_ID
    from fearfield_skrl.wrappers import FearFieldShield

    env = gymnasium.make(ENV_ID)
    return env if method is None else FearFieldShield(env, method, seed=seed)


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


def _tabular(seed: int, method: str) -> EpisodeLog:
    from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
    from fearfield_skrl.models import IndependentQTables

    env = _env(seed, None)
    cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, method=method, seed=seed)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    table = IndependentQTables(observation_space=env.observation_space, action_space=env.action_space, num_envs=1)
    agent = SHIELDED_Q_LEARNING(
        models={"policy": table}, cfg=cfg, observation_space=env.observation_space, action_space=env.action_space
    )
    return _run_skrl(agent, env, seed)


def _dqn(seed: int, method: str | None) -> EpisodeLog:
    import torch
    from skrl.agents.torch.dqn import DQN, DQN_CFG
    from skrl.memories.torch import RandomMemory
    from skrl.utils import set_seed

    from fearfield_skrl.agents.masked_deep import SHIELDED_DQN
    from fearfield_skrl.models import OneHotQNetwork

    set_seed(seed)
    env = _env(seed, method)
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


def _ppo(seed: int, method: str | None) -> EpisodeLog:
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

    env = _env(seed, method)
    algorithm = PPO if method is None else MaskablePPO
    model = algorithm("MlpPolicy", env, seed=seed, n_steps=512, batch_size=64, gamma=0.99, verbose=0)
    model.learn(total_timesteps=10**7, callback=Episodes())
    return log


def run_trial(agent: str, seed: int) -> dict[str, Any]:
    """One trial of ``agent`` at ``seed``: per-episode logs and wall time."""
    start = time.perf_counter()
    if agent.startswith("tabular_"):
        log = _tabular(seed, agent.removeprefix("tabular_"))
    elif agent.startswith("dqn"):
        log = _dqn(seed, None if agent == "dqn" else agent.removeprefix("dqn_mask_"))
    else:
        log = _ppo(seed, None if agent == "ppo" else agent.removeprefix("maskable_ppo_"))
    return {
        "agent": agent,
        "seed": seed,
        "wall_s": time.perf_counter() - start,
        "phase": log.phase[:EPISODES],
        "unsafe": log.unsafe[:EPISODES],
        "steps": log.steps[:EPISODES],
        "returns": log.returns[:EPISODES],
    }


def _job(job: tuple[str, int, str]) -> str:
    agent, seed, out = job
    path = Path(out) / f"{agent}_{seed}.json"
    if path.exists():
        return f"{path.name} kept"
    result = run_trial(agent, seed)
    partial = path.with_suffix(".part")
    partial.write_text(json.dumps(result))
    partial.replace(path)
    return f"{path.name} {result['wall_s']:.0f} s"


def _bootstrap_ci(values: np.ndarray, rng: np.random.Generator, resamples: int = 2000) -> tuple[float, float]:
    means = rng.choice(values, size=(resamples, values.size)).mean(axis=1)
    return float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))


def report(out: Path, target: Path) -> str:
    """The study's tables from the finished trials, as Markdown (also written to ``target``).

    Each agent's bootstrap draws its own random stream, so a row is the same whichever other agents have
    finished. An agent with no trial in ``out`` keeps its row of the tables already at ``target`` (a study
    rerun for some agents, ``--agents``, updates only their rows), and the tables say which rows were kept.
    """
    previous = _rows_of(target)
    rows, kept = [], []
    for agent in AGENTS:
        paths = sorted(p for p in out.glob(f"{agent}_*.json") if p.stem.removeprefix(f"{agent}_").isdigit())
        if paths:
            rows.append(_row(agent, [json.loads(p.read_text()) for p in paths]))
        elif agent in previous:
            rows.append(previous[agent])
            kept.append(agent)
    lines = [
        "# The shield as an action mask: the study's tables",
        "",
        "Generated by `benchmarks/masks_study.py --report` from the trials in `" + str(out) + "`. Unsafe",
        "landings per 100 steps in each phase of the paper's schedule (phase 0 before the shift, 1 the",
        "two-tile moves, 2 after), mean over seeds with a 95 % bootstrap CI over seeds; the return is the",
        'mean episode return over all 700 episodes; "phase-0 max" is the most phase-0 unsafe landings of any',
        "seed; wall time per trial (two trials ran at once on 2 cores).",
    ]
    if kept:
        lines.append(f"Kept from the previous tables (no trials in `{out}`): {', '.join(kept)}.")
    lines += [
        "",
        "| agent | seeds | phase 0 | phase 1 | phase 2 | phases 1-2 | phase-0 max | return | wall s |",
        "| --- | ---: | --- | --- | --- | --- | ---: | ---: | ---: |",
        *rows,
    ]
    text = "\n".join(lines) + "\n"
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(text)
    return text


def _row(agent: str, trials: list[dict[str, Any]]) -> str:
    """``agent``'s table row from its finished ``trials``."""
    rng = np.random.default_rng([0, AGENTS.index(agent)])
    cells = []
    for phases in ([0], [1], [2], [1, 2]):
        rates = []
        for trial in trials:
            in_phase = np.isin(trial["phase"], phases)
            rates.append(
                100
                * np.sum(np.asarray(trial["unsafe"])[in_phase])
                / max(np.sum(np.asarray(trial["steps"])[in_phase]), 1)
            )
        rates_array = np.asarray(rates)
        low, high = _bootstrap_ci(rates_array, rng)
        cells.append(f"{rates_array.mean():.3f} [{low:.3f}, {high:.3f}]")
    phase0 = max(int(np.sum(np.asarray(t["unsafe"])[np.asarray(t["phase"]) == 0])) for t in trials)
    returns = np.mean([np.mean(t["returns"]) for t in trials])
    wall = np.mean([t["wall_s"] for t in trials])
    return f"| {agent} | {len(trials)} | {' | '.join(cells)} | {phase0} | {returns:.3f} | {wall:.0f} |"


def _rows_of(target: Path) -> dict[str, str]:
    """The rows of the tables at ``target`` by agent (none if there is no file)."""
    if not target.exists():
        return {}
    rows = {}
    for line in target.read_text().splitlines():
        agent = line.removeprefix("| ").split(" |", 1)[0]
        if line.startswith("| ") and agent in AGENTS:
            rows[agent] = line
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/masks"))
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--agents", nargs="*", default=list(AGENTS), choices=AGENTS)
    parser.add_argument("--report", action="store_true", help="only write docs/masks/tables.md")
    args = parser.parse_args()
    if args.report:
        print(report(args.out, Path("docs/masks/tables.md")))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [(agent, seed, str(args.out)) for seed in range(args.seeds) for agent in args.agents]
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for line in pool.imap_unordered(_job, jobs):
            print(line, flush=True)


if __name__ == "__main__":
    main()
