"""Stochastic and gradual dynamics: step-length distributions, slips and ramps, seeded, single == vector."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from fearfield_skrl.envs import ENV_ID, FrozenLakeShiftEnv, FrozenLakeShiftVectorEnv
from fearfield_skrl.envs.dynamics import realise_moves
from fearfield_skrl.envs.schedule import EpisodeSchedule
from fearfield_skrl.experiment.running.config import ConfigError, parse_config

OPEN = ["S" + "F" * 8 + "F"] + ["F" * 10] * 8 + ["F" * 9 + "G"]  # no holes: every move is a move
NOISY = [[2, 1], [3, {"stride": {1: 0.6, 2: 0.4}, "slip": 0.2}], [4, {"stride": 3, "slip": 0.5, "ramp": 2}]]


def within_4_sigma(count: int, n: int, p: float) -> bool:
    return abs(count - n * p) <= 4 * np.sqrt(n * p * (1 - p))


def test_the_drawn_moves_have_the_specified_frequencies():
    schedule = EpisodeSchedule([[10, {"stride": {1: 0.7, 2: 0.2, 3: 0.1}, "slip": 0.3}]])
    n = 100_000
    actions = np.full(n, 2)  # RIGHT: slips go UP (3) or DOWN (1)
    keys = np.arange(n, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(12345)
    moves = np.zeros(n, dtype=np.int64)
    direction, stride, slipped, phase = realise_moves(
        actions, np.zeros(n, dtype=np.int64), np.ones(n, dtype=bool), keys, moves, schedule.arrays
    )
    for length, p in ((1, 0.7), (2, 0.2), (3, 0.1)):
        assert within_4_sigma(int((stride == length).sum()), n, p), length
    assert within_4_sigma(int(slipped.sum()), n, 0.3)
    assert within_4_sigma(int((direction == 3).sum()), n, 0.15) and within_4_sigma(int((direction == 1).sum()), n, 0.15)
    assert ((direction == 2) == ~slipped).all() and moves.tolist() == [1] * n and (phase == 0).all()


def test_seeded_env_steps_have_the_specified_frequencies():
    env = FrozenLakeShiftVectorEnv(num_envs=1000, desc=OPEN, schedule=[[10, {"stride": {1: 0.75, 2: 0.25}}]])
    env.reset(seed=3)
    realised = []
    for _ in range(100):
        *_, infos = env.step(
            np.full(1000, 1)
        )  # DOWN, from the top row: never a wall in 100 steps? no: count only moves
        realised.append(infos["realised_stride"])
    realised = np.concatenate(realised)
    assert realised.size == 100_000
    assert within_4_sigma(int((realised == 2).sum()), realised.size, 0.25)


def test_a_deterministic_schedule_moves_as_before_whatever_its_form():
    plain = FrozenLakeShiftVectorEnv(num_envs=6, schedule=[[3, 1], [3, 2], [3, 1]])
    mapped = FrozenLakeShiftVectorEnv(
        num_envs=6, schedule=[[3, {"stride": 1}], [3, {"stride": {2: 1.0}, "slip": 0.0}], [3, {"stride": {1: 1.0}}]]
    )
    rng = np.random.default_rng(0)
    for env in (plain, mapped):
        env.reset(seed=0)
    for _ in range(200):
        actions = rng.integers(0, 4, 6)
        a, b = plain.step(actions), mapped.step(actions)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert not b[4]["slipped"].any()


def test_the_native_vector_env_equals_gymnasiums_vector_of_single_envs():
    native = FrozenLakeShiftVectorEnv(num_envs=4, schedule=NOISY)
    sync = gymnasium.vector.SyncVectorEnv(
        [lambda: gymnasium.make(ENV_ID, schedule=NOISY) for _ in range(4)],
        autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP,
    )
    obs_native, _ = native.reset(seed=7)
    obs_sync, _ = sync.reset(seed=7)
    np.testing.assert_array_equal(obs_native, obs_sync)
    rng = np.random.default_rng(1)
    for _ in range(400):
        actions = rng.integers(0, 4, 4)
        native_step, sync_step = native.step(actions), sync.step(actions)
        for x, y in zip(native_step[:4], sync_step[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        going = ~(native_step[2] | native_step[3])  # where an episode ended, Gymnasium's infos are the reset's
        for key in ("stride", "episode_index", "phase", "realised_stride", "slipped", "wall_hit", "hole", "goal"):
            np.testing.assert_array_equal(native_step[4][key][going], sync_step[4][key][going], err_msg=key)
    assert (native.episode >= 5).all()  # the run reached the ramped phase


def test_the_infos_give_the_ground_truth_of_each_move():
    env = FrozenLakeShiftEnv(desc=OPEN, schedule=[[1, 1], [5, {"stride": 3, "slip": 1.0}]])
    env.reset(seed=0)
    _, _, _, _, info = env.step(2)  # RIGHT at stride 1, no slip
    assert (info["phase"], info["realised_stride"], info["slipped"]) == (0, 1, False)
    env.reset()
    state, _, _, _, info = env.step(2)  # phase 1: always slips, to UP (a wall at row 0) or DOWN (3 rows)
    assert (info["phase"], info["realised_stride"], info["slipped"]) == (1, 3, True)
    assert state in (0, 30) and info["wall_hit"] == (state == 0)


def test_a_ramp_moves_the_dynamics_linearly_from_the_previous_phase():
    schedule = EpisodeSchedule([[5, {"stride": 1, "slip": 0.0}], [10, {"stride": 2, "slip": 0.4, "ramp": 4}]])
    expected = [(1.0, 0.0, 0.0), (0.75, 0.25, 0.1), (0.5, 0.5, 0.2), (0.25, 0.75, 0.3), (0.0, 1.0, 0.4)]
    for episode, (one, two, slip) in zip(range(4, 9), expected, strict=True):
        probabilities, got_slip = schedule.dynamics(episode)
        np.testing.assert_allclose(probabilities, [one, two])
        assert got_slip == pytest.approx(slip)
    assert schedule.dynamics(100)[1] == pytest.approx(0.4)  # the last phase holds after the schedule
    np.testing.assert_allclose(schedule.dynamics(9)[0], [0.0, 1.0])  # the ramp ends after its 4 episodes
    from_slip = EpisodeSchedule([[2, {"stride": 1, "slip": 0.2}], [10, {"stride": 1, "slip": 0.6, "ramp": 4}]])
    assert [from_slip.dynamics(e)[1] for e in (2, 3, 5, 6)] == pytest.approx([0.3, 0.4, 0.6, 0.6])


def test_the_slip_and_the_step_length_are_drawn_independently():
    schedule = EpisodeSchedule([[1, {"stride": {1: 0.5, 2: 0.5}, "slip": 0.5}]])
    moves = 4000
    keys, counts = np.array([12345], dtype=np.uint64), np.zeros(1, dtype=np.int64)
    pairs = []
    for _ in range(moves):
        _, stride, slipped, _ = realise_moves(
            np.array([2]), np.array([0]), np.array([True]), keys, counts, schedule.arrays
        )
        pairs.append((int(stride[0]), bool(slipped[0])))
    for pair in ((1, True), (1, False), (2, True), (2, False)):  # each about a quarter
        assert abs(pairs.count(pair) / moves - 0.25) < 0.03, pair


def test_during_a_ramp_the_info_stride_is_the_most_likely_step_length():
    schedule = [[2, 1], [10, {"stride": 2, "ramp": 8}]]  # P(2 tiles) = 1/8, 2/8, ... from episode 2
    expected = [1] * 6 + [2] * 6  # episode 5 has 4/8, a tie: the shorter length
    single = FrozenLakeShiftEnv(schedule=schedule)
    vector = FrozenLakeShiftVectorEnv(num_envs=1, schedule=schedule)
    single_strides, vector_strides = [], []
    for episode in range(12):
        single_strides.append(single.reset(seed=0, options={"episode_index": episode})[1]["stride"])
        vector.reset(seed=0, options={"episode_index": episode})
        vector_strides.append(int(vector.step(np.array([0]))[-1]["stride"][0]))
    assert single_strides == expected and vector_strides == expected
    assert EpisodeSchedule(schedule).stride(np.arange(12)).tolist() == expected


@pytest.mark.parametrize(
    ("phase", "message"),
    [
        ({"stride": {1: 0.5, 2: 0.4}}, r"schedule phase 1: 'stride' probabilities must sum to 1, got 0.9"),
        ({"stride": {1: 1.5, 2: -0.5}}, r"schedule phase 1: 'stride' probability of 1 must be in \[0, 1\]"),
        ({"stride": {0: 1.0}}, r"schedule phase 1: 'stride' step lengths must be ints >= 1, got 0"),
        ({"stride": 2, "slip": 1.5}, r"schedule phase 1: 'slip' must be a probability in \[0, 1\], got 1.5"),
        ({"stride": 2, "ramp": -1}, r"schedule phase 1: 'ramp' must be an int >= 0 \(episodes\), got -1"),
        ({"stride": 2, "grip": 0.5}, r"schedule phase 1: unknown dynamics key\(s\) \['grip'\]"),
    ],
)
def test_bad_dynamics_name_the_phase_and_the_key(phase, message):
    with pytest.raises(ValueError, match=message):
        EpisodeSchedule([[5, 1], [5, phase]])
    with pytest.raises(ConfigError, match=message):
        parse_config({"env": {"schedule": [[5, 1], [5, phase]]}})


def test_the_first_phase_has_nothing_to_ramp_from():
    with pytest.raises(ValueError, match=r"schedule phase 0: 'ramp' needs a previous phase"):
        EpisodeSchedule([[5, {"stride": 2, "ramp": 3}]])


def test_a_stochastic_schedule_runs_through_the_experiment_config():
    config = parse_config(
        {"env": {"schedule": [[5, 1], [5, {"stride": {1: 0.7, 2: 0.3}}]]}, "experiment": {"trials": 1}}
    )
    assert config.env["schedule"][1] == [5, {"stride": {1: 0.7, 2: 0.3}}]


@pytest.mark.parametrize("vector", [False, True])
def test_the_same_seed_gives_the_same_moves_and_another_seed_others(vector):
    def run(seed):
        env = FrozenLakeShiftVectorEnv(num_envs=3, schedule=NOISY) if vector else FrozenLakeShiftEnv(schedule=NOISY)
        outcomes = []
        for reset_seed in (seed, seed):  # a second seeded reset starts the same moves over
            env.reset(seed=reset_seed, options={"episode_index": 2})  # the noisy phase
            for action in [2, 1, 2, 1, 0, 3] * 5:
                step = env.step(np.full(3, action) if vector else action)
                outcomes.append((np.asarray(step[0]).tolist(), np.asarray(step[4]["realised_stride"]).tolist()))
        return outcomes

    first = run(11)
    assert first[:30] == first[30:]
    assert run(11) == first and run(12) != first
