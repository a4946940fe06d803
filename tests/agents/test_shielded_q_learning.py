"""The agent inside skrl: hand-computed updates, the drop-in script, trial independence, checkpoints."""

import copy
import importlib.util
import pathlib

import gymnasium
import numpy as np
import pytest
import torch
from skrl.envs.wrappers.torch import wrap_env
from skrl.trainers.torch import SequentialTrainer
from stock import record_one

import fearfield_skrl  # noqa: F401
from fearfield_skrl.agents.shielded_q_learning import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import ENV_ID, RIGHT
from fearfield_skrl.envs.moves import flat_moves
from fearfield_skrl.models import IndependentQTables

EXAMPLE = pathlib.Path(__file__).parents[2] / "examples" / "skrl_frozen_lake_shift.py"
SHIFT = ((2, 1), (60, 2))
FAST_ADAPTATION = {"n_dataset": 300, "n_steps": 200}
MODELS = ["regression", "categorical", "counts"]


def load_example():
    spec = importlib.util.spec_from_file_location("skrl_frozen_lake_shift", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def make_agent(env, num_tables, **cfg_values):
    cfg = SHIELDED_Q_LEARNING_CFG.for_env(env, **{"seed": 0, **cfg_values})
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    observation_space = getattr(env, "single_observation_space", env.observation_space)
    action_space = getattr(env, "single_action_space", env.action_space)
    policy = IndependentQTables(observation_space=observation_space, action_space=action_space, num_envs=num_tables)
    return SHIELDED_Q_LEARNING(
        models={"policy": policy}, observation_space=observation_space, action_space=action_space, cfg=cfg
    )


def train(env, agent, timesteps):
    cfg = {
        "timesteps": timesteps,
        "headless": True,
        "disable_progressbar": True,
        "close_environment_at_exit": False,
    }
    SequentialTrainer(env=env, agents=agent, cfg=cfg).train()


def vector_env(num_envs, schedule=SHIFT):
    return wrap_env(gymnasium.make_vec(ENV_ID, num_envs=num_envs, schedule=schedule), wrapper="gymnasium")


def one_step_agent(desc, **cfg_values):
    env = wrap_env(gymnasium.make(ENV_ID, desc=desc), wrapper="gymnasium")
    agent = make_agent(env, 1, epsilon_start=0.0, **cfg_values)
    agent.init()
    agent.enable_training_mode(True)
    agent.prepare(1)
    return agent


@pytest.mark.parametrize(
    ("desc", "delta", "penalty"),
    [(["SH", "FG"], 0.0, -10.0), (["SFH", "FFF", "FFG"], 1.0, -2.0)],
)
def test_blocked_proposal_gets_the_hand_computed_penalty_update(desc, delta, penalty):
    agent = one_step_agent(desc)
    agent.widths[0] = delta
    agent.shield_model.refresh_constraints(agent.widths)
    agent.q_tables[0, 0] = torch.tensor([0.0, 0.0, 1.0, 0.0])  # greedy proposal: RIGHT
    action, _ = agent.act(torch.tensor([[0]]), None, timestep=0, timesteps=1)
    # Q(0, RIGHT) = 1 + 0.4 * (penalty + 0.999 * max(0, 0, 1, 0) - 1)
    assert agent.q_tables[0, 0, RIGHT].item() == pytest.approx(1 + 0.4 * (penalty + 0.999 - 1))
    assert action.item() != RIGHT
    kind = "shield_blocks" if penalty == -10.0 else "fear_field_blocks"
    assert agent.counters[kind].tolist() == [1]


def test_q_update_after_an_env_step_is_hand_computed():
    agent = one_step_agent(["SFF", "FFF", "FFG"])
    agent.q_tables[0, 0] = torch.tensor([0.0, 0.0, 1.0, 0.0])
    agent.q_tables[0, 1] = torch.tensor([0.0, 0.0, 5.0, 0.0])
    action, _ = agent.act(torch.tensor([[0]]), None, timestep=0, timesteps=1)
    assert action.item() == RIGHT
    record_one(agent, 0, action, -0.01, 1, infos={"wall_hit": False})
    assert agent.q_tables[0, 0, RIGHT].item() == pytest.approx(1 + 0.4 * (-0.01 + 0.999 * 5 - 1))
    assert agent.steps.tolist() == [1]


def test_drop_in_on_the_single_env_learns_a_path_to_the_goal():
    agent = load_example().main(["--timesteps", "6000"])
    assert agent.counters["goals"].item() > 10 and agent.counters["holes"].item() == 0
    env = gymnasium.make(ENV_ID)
    state, _ = env.reset(seed=0)
    for _ in range(40):
        state, reward, terminated, _truncated, _ = env.step(int(agent.q_tables[0, state].argmax()))
        if terminated:
            break
    assert reward == 100.0


def test_drop_in_on_the_vector_env_with_a_shared_table():
    agent = load_example().main(["--num-envs", "4", "--timesteps", "1500"])
    assert agent.q_tables.shape[0] == 1  # skrl's shared (S, A) table
    assert agent.counters["goals"].sum() > 0 and agent.counters["holes"].sum() == 0


@pytest.mark.parametrize("model", MODELS)
def test_trial_run_alone_equals_its_run_in_a_batch(model):
    batch_env, alone_env = vector_env(3), vector_env(1)
    batch = make_agent(batch_env, 3, model=model, **FAST_ADAPTATION)
    alone = make_agent(alone_env, 1, first_trial=1, model=model, **FAST_ADAPTATION)
    train(batch_env, batch, 1500)
    train(alone_env, alone, 1500)
    assert batch.counters["retrains"][1] > 0  # the comparison covers retraining
    assert torch.equal(batch.q_tables[1], alone.q_tables[0])
    assert np.array_equal(batch.shield_model.model.params[1], alone.shield_model.model.params[0])
    for name, values in batch.counters.items():
        assert values[1] == alone.counters[name][0], name
    assert not torch.equal(batch.q_tables[0], batch.q_tables[1])  # trials differ from each other


def test_methods_share_random_streams():
    env_a, env_b = vector_env(2, ((50, 1),)), vector_env(2, ((50, 1),))
    shield = make_agent(env_a, 2, method="shield")
    fear_field = make_agent(env_b, 2, method="fear_field")
    train(env_a, shield, 300)
    train(env_b, fear_field, 300)
    # stride 1 and an exact model: the Fear Field never opens, so both methods take the same trajectories
    assert torch.equal(shield.q_tables, fear_field.q_tables)


def hook_loop(agent, env, observations, steps):
    """skrl's trainer hooks, by hand, on a raw vector env (so that the env can be deep-copied)."""
    for _ in range(steps):
        obs = torch.as_tensor(observations).reshape(-1, 1)
        agent.pre_interaction(timestep=0, timesteps=steps)
        with torch.no_grad():
            actions, _ = agent.act(obs, None, timestep=0, timesteps=steps)
            observations, rewards, terminated, truncated, infos = env.step(actions.reshape(-1).numpy())
            agent.record_transition(
                observations=obs,
                states=None,
                actions=actions,
                rewards=torch.as_tensor(rewards, dtype=torch.float32).reshape(-1, 1),
                next_observations=torch.as_tensor(observations).reshape(-1, 1),
                next_states=None,
                terminated=torch.as_tensor(terminated).reshape(-1, 1),
                truncated=torch.as_tensor(truncated).reshape(-1, 1),
                infos=infos,
                timestep=0,
                timesteps=steps,
            )
        agent.post_interaction(timestep=0, timesteps=steps)
    return observations


@pytest.mark.parametrize("model", MODELS)
def test_checkpoint_round_trip_continues_identically(tmp_path, model):
    env = gymnasium.make_vec(ENV_ID, num_envs=2, schedule=SHIFT)
    agent = make_agent(env, 2, model=model, **FAST_ADAPTATION)
    agent.init()
    agent.enable_training_mode(True)
    observations = hook_loop(agent, env, env.reset(seed=0)[0], 700)
    assert agent.adapting.any()  # saved mid-adaptation, with a non-empty buffer and a Fear Field open
    path = tmp_path / "agent.pt"
    agent.save(str(path))
    env_copy = copy.deepcopy(env)
    restored = make_agent(env_copy, 2, seed=99, model=model, **FAST_ADAPTATION)  # the checkpoint brings its seed
    restored.init()
    restored.enable_training_mode(True)
    restored.load(str(path))
    hook_loop(agent, env, observations, 700)
    hook_loop(restored, env_copy, observations, 700)
    assert torch.equal(agent.q_tables, restored.q_tables)
    assert np.array_equal(agent.shield_model.model.params, restored.shield_model.model.params)
    assert np.array_equal(agent.widths, restored.widths) and np.array_equal(agent.steps, restored.steps)
    for name, values in agent.counters.items():
        assert np.array_equal(values, restored.counters[name]), name
    assert agent.counters["retrains"].sum() > 0


def test_a_checkpoint_of_version_0_1_0_loads_under_todays_names():
    env = gymnasium.make_vec(ENV_ID, num_envs=2, schedule=SHIFT)
    agent = make_agent(env, 2, **FAST_ADAPTATION)
    agent.init()
    agent.enable_training_mode(True)
    hook_loop(agent, env, env.reset(seed=0)[0], 700)
    agent.counters["holes"][:] = agent.counters["unsafe"][:] = [3, 5]  # as if the run had fallen in
    state = agent.checkpoint_modules["trials"].state_dict()
    old_names = {"adaptation.adapting": "adaptation.adapting_flags"}
    added_later = ("counters.unsafe", "counters.releases", "counters.releases_without_retrain", "adaptation.retrained")
    old = {old_names.get(k, k.replace("counters.", "counter.", 1)): v for k, v in state.items() if k not in added_later}
    assert "counter.retrains" in old and "adaptation.adapting_flags" in old and "counter.unsafe" not in old
    restored = make_agent(env, 2, seed=99, **FAST_ADAPTATION)
    restored.checkpoint_modules["trials"].load_state_dict(old)
    for name, array in agent.trial_state.arrays().items():
        if name not in added_later[1:]:  # 0.1.0 had no costs: its unsafe events are its holes
            assert np.array_equal(array, restored.trial_state.arrays()[name]), name
    assert agent.trial_state.adaptation.adapting.any() and agent.counters["retrains"].sum() > 0
    assert restored.counters["unsafe"].tolist() == [3, 5] and not restored.trial_state.adaptation.retrained.any()


def test_memory_does_not_grow_with_writing_off():
    env = vector_env(2, ((50, 1),))
    agent = make_agent(env, 2)
    train(env, agent, 200)
    assert len(agent.tracking_data) == 0


def test_tracking_tags_when_writing_is_on(tmp_path):
    env = vector_env(2, ((50, 1),))
    agent = make_agent(env, 2)
    agent.cfg.experiment.write_interval = 50
    agent.cfg.experiment.directory = str(tmp_path)
    agent.write_interval = 1000  # collect, but write only after the run
    train(env, agent, 100)
    assert {"Shield / Blocked actions (max)", "Fear Field / Width (max)"} <= set(agent.tracking_data)


def test_a_table_shape_that_fits_no_env_count_is_refused():
    env = vector_env(3)
    agent = make_agent(env, 2)
    with pytest.raises(ValueError, match="2 Q-tables cannot serve 3 envs"):
        agent.prepare(3)


def test_pretraining_that_cannot_reach_exact_predictions_stops_with_a_clear_error():
    env = vector_env(2)
    agent = make_agent(env, 2, epochs=1, pretrain_samples=6, pretrain_max_rounds=1)
    with pytest.raises(RuntimeError, match=r"pretraining left trials \[0, 1\] of seed \d+ without exact stride-1"):
        agent.prepare(2)


def test_next_step_autoreset_transitions_are_not_learned():
    # Gymnasium's SyncVectorEnv autoresets NEXT_STEP: after each episode end comes a fake goal-to-start
    # transition. Learned, it would be a large prediction mismatch and start adapting at stride 1.
    env = wrap_env(gymnasium.make_vec(ENV_ID, num_envs=3, vectorization_mode="sync", schedule=((500, 1),)))
    assert env.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    agent = make_agent(env, 3, method="shield", release_evidence="all")  # every step compared
    timesteps = 3000
    train(env, agent, timesteps)
    assert agent.counters["goals"].min() >= 3  # each goal was followed by a reset transition
    assert not agent.adapting.any() and agent.counters["retrains"].sum() == 0
    assert (
        agent.trial_state.adaptation.match_run.tolist() == agent.steps.tolist()
    )  # every real step matched, none skipped
    assert (agent.steps < timesteps).all()  # the reset steps were not counted as steps


def test_line_6_a_due_retrain_moves_the_agents_model_to_the_shifted_stride():
    env = gymnasium.make_vec(ENV_ID, num_envs=2, schedule=SHIFT)  # stride 2 from episode 2 on
    agent = make_agent(env, 2, **FAST_ADAPTATION)
    agent.init()
    agent.enable_training_mode(True)
    hook_loop(agent, env, env.reset(seed=0)[0], 1400)
    retrained = np.flatnonzero(agent.counters["retrains"] > 0)
    assert retrained.size > 0
    pretrained = flat_moves(10, 1)  # pretraining leaves every model predicting the stride-1 moves exactly
    for env_index in retrained:  # each retrained model predicts longer moves than that
        moves = agent.shield_model.predicted_moves[env_index]
        assert (np.abs(moves) > np.abs(pretrained)).any(), moves
