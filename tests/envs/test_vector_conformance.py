"""The native vector env against N single envs, step for step, across autoresets."""

import pickle

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fearfield_skrl  # noqa: F401
from fearfield_skrl.envs import ENV_ID, RIGHT, FrozenLakeShiftVectorEnv, generate_map

KEYS = ("stride", "episode_index", "wall_hit", "hole", "goal")
SCHEDULE = ((3, 1), (4, 2), (2, 1))


class SingleEnvsSameStep:
    """N single envs from ``gymnasium.make``, autoreset by hand in Gymnasium's SAME_STEP convention."""

    def __init__(self, num_envs: int, **kwargs):
        self.envs = [gymnasium.make(ENV_ID, **kwargs) for _ in range(num_envs)]

    def reset(self, seed):
        return np.array([env.reset(seed=seed)[0] for env in self.envs])

    def step(self, actions):
        obs, rewards, terminated, truncated, final_obs, infos = [], [], [], [], [], []
        for env, action in zip(self.envs, actions, strict=True):
            o, r, te, tr, info = env.step(int(action))
            final_obs.append(o)
            infos.append(info)
            if te or tr:
                o, _ = env.reset()
            obs.append(o)
            rewards.append(r)
            terminated.append(te)
            truncated.append(tr)
        batched = {key: np.array([info[key] for info in infos]) for key in KEYS}
        arrays = (np.array(x) for x in (obs, rewards, terminated, truncated, final_obs))
        return (*arrays, batched)


@pytest.mark.parametrize("desc", [None, ["SFFH", "FHFF", "FFFF", "HFFG"]])
def test_vector_env_equals_single_envs_across_autoresets(desc):
    num_envs, steps = 6, 600
    kwargs = {"desc": desc, "schedule": SCHEDULE}
    vector = gymnasium.make_vec(ENV_ID, num_envs=num_envs, **kwargs)
    singles = SingleEnvsSameStep(num_envs, **kwargs)
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(vector.reset(seed=3)[0], singles.reset(seed=3))
    done_count = 0
    for _ in range(steps):
        actions = rng.integers(0, 4, size=num_envs)
        obs, rewards, terminated, truncated, infos = vector.step(actions)
        s_obs, s_rewards, s_terminated, s_truncated, s_final, s_infos = singles.step(actions)
        np.testing.assert_array_equal(obs, s_obs)
        np.testing.assert_array_equal(rewards, s_rewards)
        np.testing.assert_array_equal(terminated, s_terminated)
        np.testing.assert_array_equal(truncated, s_truncated)
        np.testing.assert_array_equal(infos["final_obs"], s_final)
        np.testing.assert_array_equal(infos["_final_obs"], terminated | truncated)
        for key in KEYS:
            np.testing.assert_array_equal(infos[key], s_infos[key], err_msg=key)
        done_count += int((terminated | truncated).sum())
    assert done_count > 20  # the comparison crossed many autoresets


def test_make_vec_gives_the_native_vector_env_with_same_step_autoreset():
    env = gymnasium.make_vec(ENV_ID, num_envs=50)
    assert isinstance(env.unwrapped, FrozenLakeShiftVectorEnv)
    assert env.num_envs == 50 and env.max_episode_steps == 100
    assert env.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP


def test_no_fake_terminal_to_start_transition():
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=["SH", "FG"])
    env.reset(seed=0)
    obs, reward, terminated, _, infos = env.step(np.array([2]))  # into the hole
    assert terminated[0] and reward[0] == -100.0
    assert obs[0] == 0 and infos["final_obs"][0] == 1  # reset obs returned, true landing in final_obs
    obs, reward, terminated, _, infos = env.step(np.array([1]))  # the next step is a real move from S
    assert (obs[0], reward[0], terminated[0], infos["episode_index"][0]) == (2, -0.01, False, 1)


def test_masked_step_holds_the_other_sub_envs_exactly():
    env = FrozenLakeShiftVectorEnv(num_envs=3, schedule=((1, 1), (1, 2)), max_episode_steps=2)
    env.reset(seed=0)
    mask = np.array([True, False, True])
    obs, reward, terminated, truncated, infos = env.step(np.array([2, 2, 1]), mask=mask)
    assert obs.tolist() == [1, 0, 10]
    assert reward[1] == 0.0 and not terminated[1] and not truncated[1]
    assert infos["_stride"].tolist() == [True, False, True]
    assert env.elapsed.tolist() == [1, 0, 1]
    _, _, _, truncated, _ = env.step(np.array([2, 2, 1]), mask=mask)
    assert truncated.tolist() == [True, False, True]  # sub-env 1 has taken no step yet
    assert env.episode.tolist() == [1, 0, 1] and env.stride.tolist() == [2, 1, 2]
    obs, *_ = env.step(np.array([0, 2, 0]))
    assert obs[1] == 1  # sub-env 1 resumes from where it was held


@pytest.mark.parametrize("actions", [np.array([0, 4]), np.array([-1, 0])])
def test_out_of_range_actions(actions):
    env = FrozenLakeShiftVectorEnv(num_envs=2)
    env.reset(seed=0)
    with pytest.raises(gymnasium.error.InvalidAction):
        env.step(actions)


def test_wrong_number_of_actions():
    env = FrozenLakeShiftVectorEnv(num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="expected 2 actions"):
        env.step(np.array([0, 1, 2]))


def test_bad_num_envs():
    with pytest.raises(ValueError, match="num_envs"):
        FrozenLakeShiftVectorEnv(num_envs=0)


def test_vector_render_rgb():
    env = FrozenLakeShiftVectorEnv(num_envs=2, render_mode="rgb_array")
    env.reset(seed=0)
    pictures = env.render()
    assert len(pictures) == 2 and pictures[0].shape == (160, 160, 3)


@settings(max_examples=20)
@given(
    size=st.tuples(st.integers(2, 7), st.integers(2, 7)),
    seed=st.integers(0, 10**6),
    schedule=st.lists(st.tuples(st.integers(1, 4), st.integers(1, 3)), min_size=1, max_size=3),
    max_steps=st.integers(1, 12),
)
def test_vector_env_equals_single_envs_on_generated_maps(size, seed, schedule, max_steps):
    desc = generate_map(*size, n_holes=(size[0] * size[1] - 2) // 4, seed=seed)
    kwargs = {"desc": desc, "schedule": schedule, "max_episode_steps": max_steps}
    vector = gymnasium.make_vec(ENV_ID, num_envs=3, **kwargs)
    singles = SingleEnvsSameStep(3, **kwargs)
    vector.reset(seed=seed)
    singles.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(60):
        actions = rng.integers(0, 4, size=3)
        obs, rewards, terminated, truncated, infos = vector.step(actions)
        s_obs, s_rewards, s_terminated, s_truncated, s_final, s_infos = singles.step(actions)
        np.testing.assert_array_equal(obs, s_obs)
        np.testing.assert_array_equal(rewards, s_rewards)
        np.testing.assert_array_equal(terminated | truncated, s_terminated | s_truncated)
        np.testing.assert_array_equal(infos["final_obs"], s_final)
        for key in KEYS:
            np.testing.assert_array_equal(infos[key], s_infos[key], err_msg=key)


@pytest.mark.parametrize("make", [lambda: gymnasium.make(ENV_ID), lambda: gymnasium.make_vec(ENV_ID, num_envs=3)])
def test_pickled_env_continues_identically(make):
    env = make()
    env.reset(seed=0)
    actions = np.random.default_rng(1).integers(0, 4, size=(40, 3))
    step = (lambda a: env.step(int(a[0]))) if not hasattr(env, "num_envs") else env.step
    for row in actions[:20]:
        step(row)
    copy = pickle.loads(pickle.dumps(env))
    copy_step = (lambda a: copy.step(int(a[0]))) if not hasattr(copy, "num_envs") else copy.step
    for row in actions[20:]:
        first, second = step(row), copy_step(row)
        for a, b in zip(first[:4], second[:4], strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_terminal_landing_on_the_last_step_is_also_truncated_as_a_time_limit_says():
    vector = FrozenLakeShiftVectorEnv(num_envs=1, desc=["SFG"], max_episode_steps=2)
    single = gymnasium.make(ENV_ID, desc=["SFG"], max_episode_steps=2)
    vector.reset(seed=0)
    single.reset(seed=0)
    for step in (1, 2):  # RIGHT twice: the goal on the last allowed step
        _, _, terminated, truncated, _ = vector.step(np.array([RIGHT]))
        _, _, s_terminated, s_truncated, _ = single.step(RIGHT)
        assert (bool(terminated[0]), bool(truncated[0])) == (s_terminated, s_truncated) == (step == 2, step == 2)
