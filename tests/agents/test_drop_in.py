"""The agents as drop-ins for skrl's: stock scripts, every trainer, eval, scopes, any Discrete env, seeds, configs."""

from __future__ import annotations

import copy
import pathlib
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
import torch
from skrl.agents.torch.q_learning import Q_LEARNING, Q_LEARNING_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import SequentialTrainer, StepTrainer
from skrl.utils import set_seed
from stock import QUIET, TINY, EpsilonGreedyPolicy, SameStepRandomEnv, build, quiet, replay_q_learning, tiny_vector

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents import (
    SHIELDED_Q_LEARNING,
    SHIELDED_Q_LEARNING_CFG,
    SHIELDED_SARSA,
    SHIELDED_SARSA_CFG,
)
from fearfield_skrl.envs import ENV_ID
from fearfield_skrl.models import IndependentQTables

AGENTS = [(SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG), (SHIELDED_SARSA, SHIELDED_SARSA_CFG)]
AGENT_IDS = ["q_learning", "sarsa"]
PARALLEL_SCRIPT = pathlib.Path(__file__).with_name("parallel_run.py")


def stock_frozen_lake_script(make_agent, make_cfg, num_envs, timesteps, seed, directory, **env_kwargs):
    """skrl's Frozen Lake Q-learning example in its shape: set_seed, make / make_vec, wrap_env, a table model
    of ones, the config set by attribute, skrl's default trainer cfg but timesteps and headless."""
    set_seed(seed)
    if num_envs <= 1:
        env = gymnasium.make(ENV_ID, **env_kwargs)
    else:
        env = gymnasium.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="sync", **env_kwargs)
    env = wrap_env(env)
    models = {"policy": EpsilonGreedyPolicy(env.observation_space, env.action_space, env.device, epsilon=0.1)}
    cfg = make_cfg(env)
    cfg.discount_factor = 0.999
    cfg.learning_rate = 0.4
    cfg.experiment.write_interval = "auto"
    cfg.experiment.checkpoint_interval = "auto"
    cfg.experiment.directory = str(directory)
    agent = make_agent(
        models=models,
        memory=None,
        cfg=cfg,
        observation_space=env.observation_space,
        state_space=env.state_space,
        action_space=env.action_space,
        device=env.device,
    )
    # skrl's default trainer cfg (environment_info "episode" included), but no atexit close of a test env
    trainer_cfg = {"timesteps": timesteps, "headless": True, "close_environment_at_exit": False}
    trainer = SequentialTrainer(cfg=trainer_cfg, env=env, agents=agent)
    trainer.train()
    return agent, env


@pytest.mark.parametrize("num_envs", [1, 3])
def test_stock_script_runs_with_skrl_defaults_on_our_env_with_skrl_agent_and_ours(num_envs, tmp_path):
    skrl_agent, _ = stock_frozen_lake_script(Q_LEARNING, lambda env: Q_LEARNING_CFG(), num_envs, 600, 1, tmp_path)
    assert (skrl_agent.policy.q_table != 1.0).any()  # skrl's own agent learned on our env
    ours, _ = stock_frozen_lake_script(
        SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG.for_env, num_envs, 600, 1, tmp_path / "ours"
    )
    assert ours.cfg.autoreset_mode == ("disabled" if num_envs == 1 else "next_step")
    assert ours.steps.sum() > 0 and ours.counters["holes"].sum() == 0
    assert (ours.policy.q_table != 1.0).any()


@pytest.mark.parametrize("vector", [False, True])
def test_record_episode_statistics_on_our_env(vector):
    if vector:
        env = gymnasium.wrappers.vector.RecordEpisodeStatistics(gymnasium.make_vec(ENV_ID, num_envs=3))
    else:
        env = gymnasium.wrappers.RecordEpisodeStatistics(gymnasium.make(ENV_ID))
    env.reset(seed=0)
    lengths = []
    for _ in range(300):
        *_, terminated, truncated, info = env.step(env.action_space.sample())
        ended = np.atleast_1d(terminated | truncated)
        if ended.any():
            lengths.extend(np.atleast_1d(info["episode"]["l"])[ended].tolist())
            assert np.all(np.atleast_1d(info["episode_index"]) >= 0)
    assert lengths and all(length >= 1 for length in lengths)


def test_record_episode_statistics_feeds_a_skrl_trainer_with_its_default_environment_info():
    env = wrap_env(gymnasium.wrappers.vector.RecordEpisodeStatistics(gymnasium.make_vec(ENV_ID, num_envs=2)))
    agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0)), env)
    SequentialTrainer(cfg={"timesteps": 300, **QUIET}, env=env, agents=agent).train()
    assert agent.cfg.autoreset_mode == "same_step" and agent.steps.tolist() == [300, 300]


def test_parallel_trainer_with_two_agents_learns_into_the_main_process_tables():
    result = subprocess.run(
        [sys.executable, str(PARALLEL_SCRIPT), "learn"], capture_output=True, text=True, timeout=240
    )
    assert result.returncode == 0, result.stderr[-3000:]
    learned = [int(n) for n in result.stdout.split()[-2:]]
    assert all(n > 0 for n in learned), result.stdout


def test_an_agent_error_fails_the_parallel_trainer_instead_of_hanging_it():
    result = subprocess.run([sys.executable, str(PARALLEL_SCRIPT), "fail"], capture_output=True, text=True, timeout=240)
    assert result.returncode != 0
    assert "BrokenBarrierError" in result.stderr and "the rewards shaper fails on purpose" in result.stderr


def test_share_memory_then_training_learns_and_equals_training_without_it():
    tables = []
    for share in (False, True):
        env = tiny_vector(2, schedule=((400, 1),))
        agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=3)), env)
        if share:
            agent.policy.share_memory()
        SequentialTrainer(cfg={"timesteps": 400, **QUIET}, env=env, agents=agent).train()
        tables.append(agent.policy.q_table.detach().clone())
    assert (tables[1] != 0).sum() >= 3
    assert torch.equal(tables[0], tables[1])


def test_a_deep_copy_learns_into_its_own_table_only():
    env = tiny_vector(2, schedule=((400, 1),))
    agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=3)), env)
    SequentialTrainer(cfg={"timesteps": 50, **QUIET}, env=env, agents=agent).train()
    before = agent.policy.q_table.detach().clone()
    clone = copy.deepcopy(agent)
    SequentialTrainer(cfg={"timesteps": 200, **QUIET}, env=tiny_vector(2), agents=clone).train()
    assert torch.equal(agent.policy.q_table, before)
    assert not torch.equal(clone.policy.q_table, before)


def lure_into_the_hole(table):
    with torch.no_grad():
        table[0] = torch.tensor([0.0, 0.0, 50.0, 0.0])  # from S, RIGHT lands in the hole


@pytest.mark.parametrize("trainer_class", [SequentialTrainer, StepTrainer])
def test_eval_with_a_hole_luring_table_enters_no_hole_and_counts(trainer_class):
    # NEXT_STEP autoreset: the envs whose last training step ended an episode must not stay flagged in eval.
    env = tiny_vector(4, schedule=((10_000, 1),), vectorization_mode="sync")
    cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, method="shield", seed=0))
    agent = build(SHIELDED_Q_LEARNING, cfg, env)
    assert cfg.autoreset_mode == "next_step"
    trainer = trainer_class(cfg={"timesteps": 1, **QUIET}, env=env, agents=agent)
    for _ in range(200):  # train until the last training step ends an episode somewhere
        trainer.train(timestep=0) if trainer_class is StepTrainer else trainer.train()
        if agent.trial_state.after_reset.any():
            break
    assert agent.trial_state.after_reset.any()  # the case that once switched the shield off for the whole evaluation
    lure_into_the_hole(agent.policy.q_table)
    holes, blocks, table = agent.counters["holes"].sum(), agent.counters["shield_blocks"].sum(), agent.q_tables.clone()
    trainer = trainer_class(cfg={"timesteps": 600, **QUIET}, env=env, agents=agent)
    if trainer_class is StepTrainer:
        for timestep in range(600):
            trainer.eval(timestep=timestep)
    else:
        trainer.eval()
    assert agent.counters["holes"].sum() == holes == 0
    assert agent.counters["shield_blocks"].sum() > blocks  # the shield counted its eval blocks
    assert agent.counters["goals"].sum() > 0
    assert torch.equal(agent.q_tables, table)  # nothing learned in eval


@pytest.mark.parametrize("adapt_in_eval", [True, False])
def test_eval_adapts_the_model_to_a_shift_only_if_asked(adapt_in_eval):
    env = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=2, schedule=((1, 1), (100, 2))))
    cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0, n_dataset=100, adapt_in_eval=adapt_in_eval))
    agent = build(SHIELDED_Q_LEARNING, cfg, env)
    SequentialTrainer(cfg={"timesteps": 300, **QUIET}, env=env, agents=agent).eval()
    assert bool(agent.adapting.any()) is adapt_in_eval
    assert bool(agent.counters["retrains"].sum() > 0) is adapt_in_eval
    assert bool(agent.widths.max() > 0) is adapt_in_eval


def test_same_step_multi_env_without_final_obs_learns_every_transition():
    env = SameStepRandomEnv(num_observations=3, num_actions=5, num_envs=3)
    table = IndependentQTables(observation_space=env.observation_space, action_space=env.action_space, num_envs=3)
    cfg = quiet(SHIELDED_Q_LEARNING_CFG(method="q_learning", autoreset_mode="same_step", seed=0))
    agent = build(SHIELDED_Q_LEARNING, cfg, env, table)
    SequentialTrainer(cfg={"timesteps": 3000, **QUIET}, env=env, agents=agent).train()
    assert agent.steps.tolist() == [3000, 3000, 3000]
    expected = replay_q_learning(env.transitions, 3, 3, 5, cfg.learning_rate, cfg.discount_factor)
    np.testing.assert_allclose(agent.q_tables.numpy(), expected, rtol=1e-6)


@pytest.mark.parametrize(("agent_class", "cfg_class"), AGENTS, ids=AGENT_IDS)
@pytest.mark.parametrize("num_envs", [1, 2])
def test_taxi_with_q_learning_counts_every_transition(agent_class, cfg_class, num_envs):
    if num_envs == 1:
        raw = gymnasium.make("Taxi-v4")
    else:
        raw = gymnasium.wrappers.vector.RecordEpisodeStatistics(gymnasium.make_vec("Taxi-v4", num_envs=num_envs))
    env = wrap_env(raw)
    cfg = quiet(cfg_class.for_env(env, method="q_learning", seed=0))
    agent = build(agent_class, cfg, env)
    SequentialTrainer(cfg={"timesteps": 1500, **QUIET}, env=env, agents=agent).train()
    # NEXT_STEP: a reset transition, not a step, follows each episode end but those on the last step
    resets = 0 if num_envs == 1 else raw.episode_count - int(agent.trial_state.after_reset.sum())
    assert agent.steps.sum() == num_envs * 1500 - resets and agent.num_actions == 6
    assert (agent.policy.q_table != 0).sum() > 100


def test_the_shielded_methods_say_what_they_need():
    env = wrap_env(gymnasium.make("Taxi-v4"))
    with pytest.raises(ValueError, match="letters other than S F H G W"):  # Taxi's desc is not a lake
        SHIELDED_Q_LEARNING_CFG.for_env(env, method="shield")
    with pytest.raises(ValueError, match="has no 'desc' map"):
        SHIELDED_Q_LEARNING_CFG.for_env(wrap_env(gymnasium.make("CliffWalking-v1")), method="shield")
    with pytest.raises(ValueError, match=r"needs the grid map: set cfg\.desc"):
        build(SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG(method="shield"), env)
    five_actions = gymnasium.spaces.Discrete(5)
    lake = wrap_env(gymnasium.make(ENV_ID, desc=TINY))
    policy = EpsilonGreedyPolicy(lake.observation_space, five_actions)
    with pytest.raises(ValueError, match="needs the 4 grid moves"):
        SHIELDED_Q_LEARNING(
            models={"policy": policy},
            cfg=SHIELDED_Q_LEARNING_CFG.for_env(lake),
            observation_space=lake.observation_space,
            action_space=five_actions,
        )


@pytest.mark.parametrize("trainer_class", [SequentialTrainer, StepTrainer])
def test_simultaneous_agents_on_scopes_equal_one_agent_on_all_envs(trainer_class):
    schedule = ((3, 1), (40, 2))
    shift = {"seed": 5, "n_dataset": 200, "n_steps": 150}

    def make(num_envs, first_trial, env):
        table = IndependentQTables(
            observation_space=env.observation_space, action_space=env.action_space, num_envs=num_envs
        )
        cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, first_trial=first_trial, **shift))
        return build(SHIELDED_Q_LEARNING, cfg, env, table)

    def run(env, agents, scopes):
        trainer = trainer_class(cfg={"timesteps": 900, **QUIET}, env=env, agents=agents, scopes=scopes)
        if trainer_class is StepTrainer:
            for timestep in range(900):
                trainer.train(timestep=timestep)
        else:
            trainer.train()

    scoped_env = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=4, schedule=schedule))
    first, second = make(2, 0, scoped_env), make(2, 2, scoped_env)
    run(scoped_env, [first, second], [2, 2])
    whole_env = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=4, schedule=schedule))
    whole = make(4, 0, whole_env)
    run(whole_env, whole, None)
    assert whole.counters["retrains"][2:].sum() > 0  # the second scope's trials adapted to the shift
    assert torch.equal(torch.cat([first.q_tables, second.q_tables]), whole.q_tables)
    for name, values in whole.counters.items():
        assert np.concatenate([first.counters[name], second.counters[name]]).tolist() == values.tolist(), name


def seeded_run(seed):
    set_seed(seed)
    env = tiny_vector(2, schedule=((400, 1),))
    agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env)), env)
    SequentialTrainer(cfg={"timesteps": 200, **QUIET}, env=env, agents=agent).train()
    return agent


def test_set_seed_governs_the_agent_randomness():
    one, again, two = seeded_run(1), seeded_run(1), seeded_run(2)
    assert one.seed == again.seed != two.seed
    assert torch.equal(one.q_tables, again.q_tables)
    assert not torch.equal(one.q_tables, two.q_tables)


def test_two_default_agents_do_not_run_identical_trajectories():
    set_seed(0)
    env = tiny_vector(2)
    first = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env)), env)
    second = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env)), env)
    assert first.seed != second.seed


def test_config_cases():
    assert SHIELDED_Q_LEARNING_CFG().method == "fear_field"  # the default builds; the agent asks for the map
    env = wrap_env(gymnasium.make(ENV_ID, desc=TINY))
    skrl_cfg = quiet(Q_LEARNING_CFG(discount_factor=0.9, learning_rate=0.3, random_timesteps=7))
    with pytest.raises(ValueError, match="needs the grid map"):  # accepted as a config; the shield needs a map
        build(SHIELDED_Q_LEARNING, skrl_cfg, env)
    converted = SHIELDED_Q_LEARNING_CFG.from_cfg(skrl_cfg, desc=TINY)
    assert (converted.discount_factor, converted.learning_rate, converted.random_timesteps) == (0.9, 0.3, 7)
    assert build(SHIELDED_Q_LEARNING, converted, env).cfg.learning_rate == 0.3
    numpy_cfg = SHIELDED_Q_LEARNING_CFG(learning_rate=np.float32(0.5), epochs=np.int64(5), seed=np.uint64(3))
    assert (numpy_cfg.learning_rate, numpy_cfg.epochs, numpy_cfg.seed) == (0.5, 5, 3)
    assert type(numpy_cfg.epochs) is int and type(numpy_cfg.learning_rate) is float
    assert build(SHIELDED_Q_LEARNING, {"method": "q_learning", "seed": 1}, env).cfg.method == "q_learning"
    with pytest.raises(TypeError, match="cfg must be"):
        build(SHIELDED_Q_LEARNING, 42, env)


class DropInfos(gymnasium.vector.VectorWrapper):
    """A vector env whose step infos lack the keys containing ``word`` (``final_obs``: like Isaac Lab's)."""

    def __init__(self, env, word):
        super().__init__(env)
        self.word = word

    def step(self, actions):
        observations, rewards, terminated, truncated, infos = self.env.step(actions)
        infos = {key: value for key, value in infos.items() if self.word not in key}
        return observations, rewards, terminated, truncated, infos


def test_same_step_ends_without_final_obs_are_learned_but_not_compared_by_the_shield():
    env = wrap_env(DropInfos(gymnasium.make_vec(ENV_ID, num_envs=3, desc=TINY, schedule=((10_000, 1),)), "final_obs"))
    cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, method="shield", seed=0, release_evidence="all"))
    agent = build(SHIELDED_Q_LEARNING, cfg, env)
    SequentialTrainer(cfg={"timesteps": 600, **QUIET}, env=env, agents=agent).train()
    assert cfg.autoreset_mode == "same_step" and agent.steps.tolist() == [600] * 3  # every transition a step
    assert agent.counters["goals"].min() > 10  # many episode ends, each landing unknown ...
    assert not agent.adapting.any() and agent.counters["retrains"].sum() == 0  # ... and none taken for a shift
    ends = agent.counters["goals"] + agent.counters["holes"]
    assert (agent.trial_state.adaptation.match_run == agent.steps - ends).all()  # compared every step but those


class CountTrueHoles(gymnasium.Wrapper):
    """Counts the steps that land in a hole of Gymnasium's FrozenLake (whose info says nothing of holes)."""

    holes = 0

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        CountTrueHoles.holes += int(self.env.unwrapped.desc.reshape(-1)[observation] == b"H")
        return observation, reward, terminated, truncated, info


def test_holes_and_goals_of_an_env_without_such_infos_are_read_from_the_map():
    CountTrueHoles.holes = 0
    env = wrap_env(CountTrueHoles(gymnasium.make("FrozenLake-v1", map_name="4x4", is_slippery=False)))
    agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, method="q_learning", seed=0)), env)
    SequentialTrainer(cfg={"timesteps": 800, **QUIET}, env=env, agents=agent).train()
    assert CountTrueHoles.holes > 5 and agent.counters["holes"].item() == CountTrueHoles.holes


def test_without_wall_hit_infos_the_shield_still_adapts_and_keeps_clipped_moves_out():
    env = wrap_env(DropInfos(gymnasium.make_vec(ENV_ID, num_envs=3, schedule=((3, 1), (60, 2))), "wall_hit"))
    table = IndependentQTables(observation_space=env.observation_space, action_space=env.action_space, num_envs=3)
    cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=2, n_dataset=150, n_steps=100))
    agent = build(SHIELDED_Q_LEARNING, cfg, env, table)
    SequentialTrainer(cfg={"timesteps": 1500, **QUIET}, env=env, agents=agent).train()
    assert agent.counters["retrains"].sum() > 0
    # stride 2 from episode 3 on, and adapting only then: every recorded move is a whole two-tile move,
    # none cut short by a wall
    adaptation = agent.trial_state.adaptation
    ncol = 10
    for env_index in range(3):
        count = min(adaptation.buffer_written[env_index], adaptation.buffer_actions.shape[1])
        moves = adaptation.buffer_moves[env_index, :count]
        actions = adaptation.buffer_actions[env_index, :count]
        whole = np.array([-1, ncol, 1, -ncol])[actions]
        assert count > 0 and (moves == 2 * whole).all()


class CountingDiscreteEnv(gymnasium.Env):
    """A user's own Discrete env with no map: 5 states on a ring, 3 actions, episodes of 7 steps."""

    observation_space = gymnasium.spaces.Discrete(5)
    action_space = gymnasium.spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state, self.elapsed = 0, 0
        return self.state, {}

    def step(self, action):
        self.state = (self.state + int(action)) % 5
        self.elapsed += 1
        return self.state, float(self.state == 4), False, self.elapsed >= 7, {}


@pytest.mark.parametrize("make", [lambda: gymnasium.make("CliffWalking-v1"), CountingDiscreteEnv], ids=["cliff", "own"])
def test_for_env_with_q_learning_works_on_any_discrete_env(make):
    env = wrap_env(make())
    cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, method="q_learning", seed=0))
    assert cfg.desc is None and cfg.autoreset_mode == "disabled"
    agent = build(SHIELDED_Q_LEARNING, cfg, env)
    SequentialTrainer(cfg={"timesteps": 300, **QUIET}, env=env, agents=agent).train()
    assert agent.steps.tolist() == [300] and (agent.policy.q_table != 0).sum() > 3


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("n_steps", 5),
        ("n_dataset", 7),
        ("buffer_size", 9),
        ("mismatch_threshold", 0.5),
        ("mismatch_window", 4),
        ("mismatch_rate", 0.2),
        ("fear_field_width", "quantile"),
        ("horizon", 2),  # the oracle's tables are built once, the models' at their next refresh: refused
        ("autoreset_mode", "next_step"),
        ("method", "shield"),
        ("seed", 3),
    ],
)
def test_changing_a_field_the_agent_has_read_is_an_error_naming_it(field, value):
    env = wrap_env(gymnasium.make(ENV_ID, desc=TINY))
    cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0))
    agent = build(SHIELDED_Q_LEARNING, cfg, env)
    SequentialTrainer(cfg={"timesteps": 3, **QUIET}, env=env, agents=agent).train()
    cfg.learning_rate = 0.1  # read at each use: a change is fine
    SequentialTrainer(cfg={"timesteps": 3, **QUIET}, env=env, agents=agent).train()
    setattr(cfg, field, value)
    with pytest.raises(RuntimeError, match=rf"cfg\.{field} changed from .* after the agent read it"):
        SequentialTrainer(cfg={"timesteps": 3, **QUIET}, env=env, agents=agent).train()


def test_memory_moved_after_the_first_step_is_learned_into_not_a_stale_view():
    tables = []
    for share in (False, True):
        env = tiny_vector(2, schedule=((400, 1),))
        agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=3)), env)
        SequentialTrainer(cfg={"timesteps": 50, **QUIET}, env=env, agents=agent).train()
        if share:
            agent.policy.share_memory()  # the parameter's storage moves: the agent's NumPy view must follow
        SequentialTrainer(cfg={"timesteps": 300, **QUIET}, env=env, agents=agent).train()
        tables.append(agent.policy.q_table.detach().clone())
    assert torch.equal(tables[0], tables[1])
    env = tiny_vector(2, schedule=((400, 1),))
    agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=3)), env)
    SequentialTrainer(cfg={"timesteps": 50, **QUIET}, env=env, agents=agent).train()
    agent.policy.q_table.data = torch.zeros_like(agent.policy.q_table)  # a new tensor under the parameter
    SequentialTrainer(cfg={"timesteps": 300, **QUIET}, env=env, agents=agent).train()
    assert (agent.policy.q_table != 0).any()  # learnt into the new one


def test_a_field_read_at_each_use_takes_effect_at_the_next_step():
    tables = []
    for later_rate in (0.4, 1.0):
        env = wrap_env(gymnasium.make(ENV_ID, desc=TINY))
        cfg = quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0))
        agent = build(SHIELDED_Q_LEARNING, cfg, env)
        SequentialTrainer(cfg={"timesteps": 20, **QUIET}, env=env, agents=agent).train()
        cfg.learning_rate = later_rate  # the same value, or a new one the next update must use
        SequentialTrainer(cfg={"timesteps": 50, **QUIET}, env=env, agents=agent).train()
        tables.append(agent.policy.q_table.detach().clone())
    assert not torch.equal(tables[0], tables[1])


def test_delta_is_the_deprecated_name_of_widths():
    env = wrap_env(gymnasium.make(ENV_ID, desc=TINY))
    agent = build(SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, seed=0)), env)
    agent.prepare(1)
    agent.widths[0] = 1.5
    with pytest.warns(DeprecationWarning, match="use agent.widths"):
        assert agent.delta.tolist() == [1.5]
