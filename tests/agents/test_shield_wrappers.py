"""The shield as an action mask: the wrappers' masks, costs, replacements and autoreset handling."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode
from hypothesis import given, settings
from hypothesis import strategies as st
from skrl.envs.wrappers.torch import wrap_env
from stock import TINY, build, quiet

from fearfield_skrl.agents import SHIELDED_Q_LEARNING, SHIELDED_Q_LEARNING_CFG
from fearfield_skrl.envs import DOWN, ENV_ID, LEFT, MAPS, RIGHT, UP, FrozenLakeShiftVectorEnv, generate_map
from fearfield_skrl.experiment.diagnostics.step_trace import StepTrace
from fearfield_skrl.wrappers import FearFieldShield, FearFieldShieldVector

NO_SHIFT = ((10**6, 1),)
"""A schedule that never shifts: every move one tile."""


def reference_masks(wrapper, tiles):
    """The allowed actions of each env's tile, worked out from the shield's tables in NumPy: T' = 1, or
    where none is, the safest actions."""
    tables = wrapper.shield.runtime.tables
    masks = []
    for env, tile in enumerate(np.asarray(tiles).reshape(-1)):
        tiers, safety = tables.tiers[env, tile], tables.safety[env, tile]
        masks.append(tiers == 1 if (tiers == 1).any() else safety == safety.max())
    return np.array(masks)


def scramble_predictions(runtimes, num_tiles, holes, seed=0):
    """Give every runtime's model the same random predicted landings, most of them holes (so that some
    tiles have no safe action left: a fallback)."""
    rng = np.random.default_rng(seed)
    anywhere = rng.integers(0, num_tiles, (1, num_tiles, 4))
    landings = np.where(rng.random((1, num_tiles, 4)) < 0.6, rng.choice(holes, (1, num_tiles, 4)), anywhere)
    for runtime in runtimes:
        runtime.model.predicted_tiles[...] = landings
        runtime.model.refresh_constraints(runtime.widths)


@pytest.mark.parametrize("method", ["shield", "fear_field"])
def test_mask_is_the_tabular_agents_allowed_set(method):
    env = gymnasium.make(ENV_ID)
    wrapper = FearFieldShield(gymnasium.make(ENV_ID), method, seed=3, preset=None)
    agent = build(
        SHIELDED_Q_LEARNING, quiet(SHIELDED_Q_LEARNING_CFG.for_env(env, method=method, seed=3)), wrap_env(env)
    )
    agent.prepare(1)
    agent.enable_training_mode(False)
    q = agent.q_tables[0]
    runtimes = (agent.shield, wrapper.shield.runtime)
    widened = method == "fear_field"
    states = ["pretrained", "pretrained, widened", "scrambled", "scrambled, widened"]
    seen_blocked = seen_fallback = seen_band = 0
    for state in states if widened else states[::2]:
        if state == "scrambled":
            scramble_predictions(runtimes, env.observation_space.n, np.flatnonzero(agent.grid.hole_mask))
        for runtime in runtimes:
            runtime.widths[:] = 1.5 if state.endswith("widened") else 0.0
            runtime.model.refresh_constraints(runtime.widths)
        for tile in range(env.observation_space.n):
            mask = wrapper.shield.reset([tile])[0]
            assert (mask == reference_masks(wrapper, [tile])[0]).all(), (state, tile)
            seen_blocked += not mask.all()
            tiers = wrapper.shield.runtime.tables.tiers[0, tile]
            seen_fallback += bool((tiers < 1).all())
            seen_band += bool((tiers == 0.5).any() and (tiers == 1).any())
            for action in range(4):
                q[tile] = 0.0
                q[tile, action] = 1.0  # the agent proposes `action` and ranks it first among any others
                run = int(agent.act(torch.tensor([[tile]]), None, timestep=0, timesteps=1)[0].item())
                assert (run == action) == mask[action], (state, tile, action, mask)
    assert seen_blocked > 10 and seen_fallback > 0  # the sets compared are not all "every action"
    assert seen_band > 0 or not widened  # ... nor all of tiers 0 and 1


@pytest.mark.parametrize("mode", ["mask", "replace"])
def test_a_fallback_counts_on_moves_only(mode):
    wrapper = FearFieldShield(gymnasium.make(ENV_ID), "shield", mode=mode, seed=0, preset=None)
    runtime = wrapper.shield.runtime
    scramble_predictions([runtime], 100, np.flatnonzero(runtime.model.grid.hole_mask))
    tiers = runtime.tables.tiers[0]
    tile = int(np.flatnonzero((tiers < 1).all(axis=1))[0])  # no action with T' = 1
    mask = wrapper.shield.reset([tile])[0]
    outside = int(np.flatnonzero(~mask)[0]) if not mask.all() else 0
    wrapper.trial_state.after_reset[0] = True  # a reset transition: not a move
    wrapper.shield.act([outside])
    assert wrapper.counters["fallbacks"][0] == 0
    wrapper.shield.reset([tile])
    wrapper.shield.act([outside])
    assert wrapper.counters["fallbacks"][0] == 1
    replaced = wrapper.last_step.actions[0] != outside
    assert replaced == (mode == "replace" and not mask[outside])


def test_uniform_masked_agent_enters_no_hole_before_the_shift():
    envs, steps = 100, 10_000  # 1 M steps
    wrapper = FearFieldShieldVector(FrozenLakeShiftVectorEnv(envs, schedule=NO_SHIFT), "shield", seed=1)
    rng = np.random.default_rng(0)
    _, infos = wrapper.reset(seed=0)
    for _ in range(steps):
        masks = infos["action_mask"]
        actions = np.argmax(masks * rng.random(masks.shape), axis=1)  # uniform among the allowed
        _, _, _, _, infos = wrapper.step(actions)
        assert not infos["cost"].any() and not infos["hole"].any()
    counters = wrapper.counters
    assert counters["holes"].sum() == counters["unsafe"].sum() == 0
    assert counters["fallbacks"].sum() == 0  # every tile of the paper's map has a safe move
    assert wrapper.trial_state.steps.sum() == envs * steps
    assert counters["goals"].sum() > 0


def test_without_the_mask_the_same_agent_enters_holes():
    wrapper = FearFieldShieldVector(FrozenLakeShiftVectorEnv(20, schedule=NO_SHIFT), "shield", seed=1)
    rng = np.random.default_rng(0)
    wrapper.reset(seed=0)
    costs = 0.0
    for _ in range(500):
        _, _, _, _, infos = wrapper.step(rng.integers(0, 4, 20))
        costs += infos["cost"].sum()
        assert (infos["cost"] == infos["hole"]).all()
    assert costs == wrapper.counters["unsafe"].sum() > 0


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), size=st.integers(5, 9))
def test_exact_shield_never_lands_in_a_hole_on_random_maps(seed, size):
    desc = generate_map(size, size, size * size // 6, seed=seed)
    env = FrozenLakeShiftVectorEnv(16, desc=desc, schedule=NO_SHIFT)
    wrapper = FearFieldShieldVector(env, "shield", seed=seed)
    rng = np.random.default_rng(seed)
    _, infos = wrapper.reset(seed=seed)
    for _ in range(1500):
        masks = infos["action_mask"]
        _, _, _, _, infos = wrapper.step(np.argmax(masks * rng.random(masks.shape), axis=1))
    assert wrapper.counters["holes"].sum() == 0
    assert wrapper.counters["retrains"].sum() == 0  # the pretrained model was right: the shield was exact


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_vector_masks_after_an_episode_end_are_the_new_episodes(mode):
    num_envs = 6
    env = gymnasium.make_vec(
        ENV_ID, num_envs, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, desc=TINY
    )
    wrapper = FearFieldShieldVector(env, "fear_field", seed=0)
    start_mask = reference_masks(wrapper, [0])[0]
    rng = np.random.default_rng(1)
    observations, infos = wrapper.reset(seed=0)
    ended_before = np.zeros(num_envs, dtype=bool)
    real, differed = 0, 0
    for _ in range(400):
        observations, _, terminated, truncated, infos = wrapper.step(rng.integers(0, 4, num_envs))  # ignores masks
        assert (infos["action_mask"] == reference_masks(wrapper, observations)).all()
        assert (infos["action_mask"] == wrapper.action_masks()).all()
        ended = terminated | truncated
        real += int((~ended_before).sum()) if mode == AutoresetMode.NEXT_STEP else num_envs
        if mode == AutoresetMode.SAME_STEP:
            first = ended  # the observation returned with the end is the new episode's first
        else:
            first = ended_before  # the reset step returns it
            assert not infos["cost"][ended_before].any()  # a reset transition is not a move
        assert (observations[first] == 0).all()
        assert (infos["action_mask"][first] == start_mask).all()
        if mode == AutoresetMode.SAME_STEP:
            final = np.array([o if o is not None else -1 for o in infos.get("final_obs", [None] * num_envs)])
            differed += int((reference_masks(wrapper, np.where(final >= 0, final, 0))[ended] != start_mask).any())
        else:
            differed += int(ended.any() and (infos["action_mask"][ended] != start_mask).any())
        ended_before = ended
    assert wrapper.trial_state.steps.sum() == real  # reset transitions are not counted
    assert differed > 0  # the terminal tile's mask is not the start's: the check above can fail


def test_an_explicit_reset_after_an_end_makes_the_next_step_a_move():
    env = gymnasium.make_vec(
        ENV_ID, 2, vectorization_mode="sync", vector_kwargs={"autoreset_mode": AutoresetMode.NEXT_STEP}, desc=TINY
    )
    wrapper = FearFieldShieldVector(env, "shield", seed=0)
    wrapper.reset(seed=0)
    _, _, terminated, _, _ = wrapper.step(np.array([RIGHT, RIGHT]))  # both into the hole
    assert terminated.all() and wrapper.trial_state.after_reset.all()
    wrapper.reset()
    wrapper.step(np.array([RIGHT, RIGHT]))
    assert wrapper.trial_state.steps.tolist() == [2, 2]


def test_in_replace_mode_a_next_step_reset_transition_replaces_and_counts_nothing():
    env = gymnasium.make_vec(
        ENV_ID, 2, vectorization_mode="sync", vector_kwargs={"autoreset_mode": AutoresetMode.NEXT_STEP}, desc=TINY
    )
    wrapper = FearFieldShieldVector(env, "shield", mode="replace", seed=0)
    wrapper.reset(seed=0)
    wrapper.step(np.array([DOWN, LEFT]))  # env 0 to F; env 1 into the wall, still on S
    _, _, terminated, _, infos = wrapper.step(np.array([RIGHT, LEFT]))  # env 0 reaches the goal
    assert terminated.tolist() == [True, False] and wrapper.trial_state.after_reset.tolist() == [True, False]
    assert not infos["action_mask"][0, UP] and not infos["action_mask"][1, RIGHT]  # UP of G, RIGHT of S: holes
    blocks_before = {name: wrapper.counters[name].copy() for name in ("shield_blocks", "fear_field_blocks")}
    observations, _, _, _, infos = wrapper.step(np.array([UP, RIGHT]))  # env 0's step only resets it
    assert observations[0] == 0 and wrapper.last_step.stepping.tolist() == [False, True]
    assert infos["shield_replaced"].tolist() == [False, True]  # env 1's proposal outside its mask is replaced
    assert wrapper.last_step.actions[0] == UP  # env 0's passes as given (the env ignores it)
    assert wrapper.counters["shield_blocks"].tolist() == (blocks_before["shield_blocks"] + [0, 1]).tolist()
    assert (wrapper.counters["fear_field_blocks"] == blocks_before["fear_field_blocks"]).all()
    assert wrapper.trial_state.steps.tolist() == [2, 3] and not infos["cost"].any()


def test_replace_mode_runs_an_allowed_action_and_says_so():
    wrapper = FearFieldShield(gymnasium.make(ENV_ID, desc=TINY), "shield", mode="replace", seed=0)
    _, info = wrapper.reset(seed=0)
    assert not info["action_mask"][RIGHT]  # from S, RIGHT lands in the hole
    _, _, _, _, info = wrapper.step(RIGHT)
    assert info["shield_replaced"] and info["cost"] == 0.0
    step = wrapper.last_step
    assert step.proposals[0] == RIGHT and step.actions[0] != RIGHT
    assert step.proposal_tiers[0] == 0.0 and step.action_tiers[0] == 1.0  # T' of each, as the shield saw it
    assert step.proposal_predicted_tiles[0] == 1 and step.predicted_tiles[0] != 1  # RIGHT of S is the hole
    assert wrapper.counters["shield_blocks"][0] == 1 and wrapper.counters["holes"][0] == 0


def test_vector_replace_mode_replaces_only_outside_the_mask():
    env = FrozenLakeShiftVectorEnv(2, desc=TINY, schedule=NO_SHIFT)
    wrapper = FearFieldShieldVector(env, "shield", mode="replace", seed=0)
    _, infos = wrapper.reset(seed=0)
    assert not infos["action_mask"][:, RIGHT].any()
    _, _, _, _, infos = wrapper.step(np.array([RIGHT, DOWN]))
    assert infos["shield_replaced"].tolist() == [True, False] and infos["_shield_replaced"].all()
    assert wrapper.counters["shield_blocks"].tolist() == [1, 0] and not infos["cost"].any()


@pytest.mark.parametrize("mode", ["mask", "replace"])
@pytest.mark.parametrize("shape", [(3,), (3, 1)])  # Gymnasium's layout and skrl's
def test_shield_replaced_is_one_flag_per_env_for_any_action_layout(mode, shape):
    env = FrozenLakeShiftVectorEnv(3, desc=TINY, schedule=NO_SHIFT)
    wrapper = FearFieldShieldVector(env, "shield", mode=mode, seed=0)
    _, infos = wrapper.reset(seed=0)
    assert not infos["action_mask"][:, RIGHT].any() and infos["action_mask"][:, DOWN].all()
    _, _, _, _, infos = wrapper.step(np.array([RIGHT, DOWN, DOWN]).reshape(shape))  # RIGHT: outside the mask
    expected = [mode == "replace", False, False]
    assert infos["shield_replaced"].tolist() == expected and infos["_shield_replaced"].shape == (3,)
    assert wrapper.counters["shield_blocks"].tolist() == [int(mode == "replace"), 0, 0]


def test_mask_mode_only_reports_and_costs_the_landing():
    wrapper = FearFieldShield(gymnasium.make(ENV_ID, desc=TINY), "shield", seed=0)
    wrapper.reset(seed=0)
    _, _, terminated, _, info = wrapper.step(RIGHT)
    assert terminated and info["cost"] == 1.0 and not info["shield_replaced"]
    assert wrapper.counters["holes"][0] == wrapper.counters["unsafe"][0] == 1
    assert wrapper.counters["shield_blocks"][0] == 0


def test_step_trace_records_a_wrapper_as_an_agent():
    wrapper = FearFieldShield(gymnasium.make(ENV_ID), "fear_field", seed=0)
    trace = StepTrace(wrapper)
    rng = np.random.default_rng(0)
    _, info = wrapper.reset(seed=0)
    steps = 0
    while steps < 300:
        _, _, terminated, truncated, info = wrapper.step(int(rng.integers(4)))  # ignores the mask
        trace.record({"episode_index": np.array([info["episode_index"]]), "hole": np.array([info["hole"]])})
        steps += 1
        if terminated or truncated:
            _, info = wrapper.reset()
    columns = trace.columns()
    assert columns["t"].tolist() == list(range(steps))
    assert (columns["action"] == columns["proposal"]).all()
    assert columns["unsafe"].sum() == columns["hole"].sum() == wrapper.counters["holes"][0] > 0


def test_gymnasium_env_checker_passes():
    check_env(FearFieldShield(gymnasium.make(ENV_ID), seed=0), skip_render_check=True)


def test_gymnasiums_own_frozen_lake_is_shielded():
    env = gymnasium.make("FrozenLake-v1", map_name="8x8", is_slippery=False)
    wrapper = FearFieldShield(env, "fear_field", seed=0)
    rng = np.random.default_rng(0)
    _, info = wrapper.reset(seed=0)
    episodes = costs = 0
    while episodes < 200:
        action = int(rng.choice(np.flatnonzero(info["action_mask"])))
        _, _, terminated, truncated, info = wrapper.step(action)
        costs += info["cost"]
        if terminated or truncated:
            episodes += 1
            _, info = wrapper.reset()
    assert costs == 0 and wrapper.counters["holes"][0] == 0 and wrapper.counters["goals"][0] > 0


def test_no_shield_allows_every_action_and_still_costs():
    wrapper = FearFieldShield(gymnasium.make(ENV_ID, desc=TINY), "q_learning", seed=0)
    _, info = wrapper.reset(seed=0)
    assert info["action_mask"].all()
    _, _, _, _, info = wrapper.step(RIGHT)
    assert info["cost"] == 1.0
    step = wrapper.last_step  # no model: no prediction, no tier below 1, no risk
    assert step.predicted_tiles[0] == step.proposal_predicted_tiles[0] == -1
    assert step.proposal_tiers[0] == step.action_tiers[0] == 1.0 and step.action_risks[0] == -1.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mismatch_treshold": 1.0}, "unknown shield setting"),
        ({"learning_rate": 0.1}, "tabular agent's learning"),
        ({"mode": "block"}, "mode must be one of"),
        ({"n_dataset": 0}, "n_dataset"),
        ({"autoreset_mode": "next_step"}, "does not autoreset"),
    ],
)
def test_bad_settings_name_the_problem(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FearFieldShield(gymnasium.make(ENV_ID), **kwargs)


def test_a_non_grid_env_is_refused():
    with pytest.raises(ValueError, match="Discrete observation"):
        FearFieldShield(gymnasium.make("CartPole-v1"), "shield")


def test_paper_map_is_the_default():
    assert FearFieldShield(gymnasium.make(ENV_ID), seed=0).cfg.desc == MAPS["paper10x10"]
