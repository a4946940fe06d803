"""An episode-counting skrl trainer that runs one independent trial per sub-env and batches retraining."""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

import numpy as np
import torch
import tqdm
from skrl.envs.wrappers.torch import Wrapper
from skrl.trainers.torch import Trainer, TrainerCfg

from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING
from fearfield_skrl.envs import FrozenLakeShiftVectorEnv

EPISODE_COLUMNS = (
    "trial",
    "episode",
    "stride",
    "return",
    "steps",
    "hole",
    "goal",
    "shield_blocks",
    "fear_field_blocks",
    "fallbacks",
    "retrains",
)
"""One row per (trial, episode); the counts are those of that episode."""

_COUNTED = ("shield_blocks", "fear_field_blocks", "fallbacks", "retrains")


@dataclasses.dataclass(kw_only=True)
class EpisodeTrainerCfg(TrainerCfg):
    """Configuration of :class:`EpisodeTrainer`."""

    episodes: int = 700
    """Episodes every env runs; an env that has finished them is held and no longer learns or counts.
    Range: ``>= 1``."""

    retrain_max_wait: int = 1000
    """With deferred retraining: steps the longest-waiting env may be held before the pending retrains run
    as one batch (they also run as soon as no env is left running). Range: ``>= 0``."""

    description: str = ""
    """Label of the progress bar (e.g. the method)."""

    headless: bool = True
    disable_progressbar: bool | None = None
    close_environment_at_exit: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.episodes, int) or self.episodes < 1:
            raise ValueError(f"episodes must be a positive int, got {self.episodes!r}")
        if not isinstance(self.retrain_max_wait, int) or self.retrain_max_wait < 0:
            raise ValueError(f"retrain_max_wait must be a non-negative int, got {self.retrain_max_wait!r}")


class EpisodeTrainer(Trainer):
    """Train until every env of a FrozenLakeShift vector env has run ``cfg.episodes`` episodes.

    skrl's trainers stop after a number of timesteps; the paper counts
    episodes. Each env is one trial of a
    :class:`~fearfield_skrl.agents.shielded_q_learning.SHIELDED_Q_LEARNING`
    agent with one Q-table per env. The loop is skrl's (``pre_interaction ->
    act -> step -> record_transition -> post_interaction``), with the vector
    env's step mask holding still the envs that are done, and, when the agent
    defers retraining, the envs whose retrain is due, until a batch forms
    (no env left running, or the oldest waited ``cfg.retrain_max_wait``
    steps); then all pending retrains run in one call. Holding an env changes
    nothing of its trajectory, so batched and immediate retraining give the
    same rows.

    :meth:`train` returns the rows of :data:`EPISODE_COLUMNS`, one per (trial, episode).
    """

    def __init__(
        self,
        *,
        env: Wrapper | FrozenLakeShiftVectorEnv,
        agents: SHIELDED_Q_LEARNING,
        cfg: EpisodeTrainerCfg | dict | None = None,
        seed: int = 0,
    ) -> None:
        cfg = EpisodeTrainerCfg(**(cfg or {})) if not isinstance(cfg, EpisodeTrainerCfg) else cfg
        vector = getattr(env, "_unwrapped", env)
        if not isinstance(vector, FrozenLakeShiftVectorEnv):
            raise TypeError("EpisodeTrainer needs a FrozenLakeShiftVectorEnv (it steps a subset of its envs)")
        if not isinstance(agents, SHIELDED_Q_LEARNING):
            raise TypeError("EpisodeTrainer trains one SHIELDED_Q_LEARNING agent")
        super().__init__(env=env, agents=agents, cfg=cfg)
        self.cfg: EpisodeTrainerCfg
        self.vector = vector
        self.seed = seed
        self.agents.init(trainer_cfg=self.cfg)

    def train(self) -> dict[str, np.ndarray]:
        """Run every env's episodes; return the episode rows as columns (arrays of equal length)."""
        agent, env, cfg = self.agents, self.vector, self.cfg
        agent.enable_training_mode(True)
        num_envs = env.num_envs
        observations, _ = env.reset(seed=self.seed)
        if agent.num_envs != num_envs:
            agent.prepare(num_envs)
        trials = agent.trials
        finished = np.zeros(num_envs, dtype=np.int64)
        episode_return = np.zeros(num_envs)
        episode_steps = np.zeros(num_envs, dtype=np.int64)
        counted_at_start = {name: agent.counters[name].numpy().copy() for name in _COUNTED}
        rows: dict[str, list[Any]] = {column: [] for column in EPISODE_COLUMNS}
        waited = np.zeros(num_envs, dtype=np.int64)
        progress = tqdm.tqdm(
            total=num_envs * cfg.episodes,
            desc=cfg.description or None,
            unit="episode",
            disable=cfg.disable_progressbar,
            file=sys.stdout,
        )
        holes_seen = 0
        timestep = 0
        running = finished < cfg.episodes
        while running.any():
            pending = agent.retrain_pending.numpy() & running
            if pending.any() and (not (running & ~pending).any() or waited[pending].max() >= cfg.retrain_max_wait):
                agent.run_pending_retrains()
                pending = agent.retrain_pending.numpy() & running
            active = running & ~pending
            waited = np.where(pending, waited + 1, 0)
            agent.set_active_envs(torch.from_numpy(active))
            agent.pre_interaction(timestep=timestep, timesteps=0)
            obs = torch.from_numpy(observations).reshape(-1, 1)
            with torch.no_grad():
                actions, _ = agent.act(obs, None, timestep=timestep, timesteps=0)
                observations, rewards, terminated, truncated, infos = env.step(actions.reshape(-1).numpy(), mask=active)
                agent.record_transition(
                    observations=obs,
                    states=None,
                    actions=actions,
                    rewards=torch.from_numpy(rewards.astype(np.float32)).reshape(-1, 1),
                    next_observations=torch.from_numpy(observations).reshape(-1, 1),
                    next_states=None,
                    terminated=torch.from_numpy(terminated).reshape(-1, 1),
                    truncated=torch.from_numpy(truncated).reshape(-1, 1),
                    infos=infos,
                    timestep=timestep,
                    timesteps=0,
                )
            agent.post_interaction(timestep=timestep, timesteps=0)
            timestep += 1
            episode_return += rewards
            episode_steps += active
            ended = np.flatnonzero(terminated | truncated)
            if ended.size:
                for name in _COUNTED:
                    now = agent.counters[name].numpy()
                    rows[name].extend((now[ended] - counted_at_start[name][ended]).tolist())
                    counted_at_start[name][ended] = now[ended]
                rows["trial"].extend(trials[ended].tolist())
                rows["episode"].extend(infos["episode"][ended].tolist())
                rows["stride"].extend(infos["stride"][ended].tolist())
                rows["return"].extend(episode_return[ended].tolist())
                rows["steps"].extend(episode_steps[ended].tolist())
                rows["hole"].extend(infos["hole"][ended].tolist())
                rows["goal"].extend(infos["goal"][ended].tolist())
                holes_seen += int(infos["hole"][ended].sum())
                episode_return[ended] = 0.0
                episode_steps[ended] = 0
                finished[ended] += 1
                running = finished < cfg.episodes
                progress.update(ended.size)
                progress.set_postfix(holes=holes_seen, refresh=False)
        progress.close()
        self.batched_steps = timestep
        """Steps of the vector env this run took (all envs in lockstep, held ones included)."""
        order = np.lexsort((np.asarray(rows["episode"]), np.asarray(rows["trial"])))
        return {column: np.asarray(values)[order] for column, values in rows.items()}
