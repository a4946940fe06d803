"""record_kernel on hand-built steps: landings, counts, step counters, reset flags and what Algorithm 1 sees."""

from __future__ import annotations

import numpy as np

from fearfield_skrl.agents.env_protocol import NO_FLAGS, NO_TILES
from fearfield_skrl.agents.step_kernels import record_kernel
from fearfield_skrl.shield.adaptation import Adaptation
from fearfield_skrl.shield.grid import Grid

DESC = ["SFFH", "FFFF", "FFFF", "HFFG"]  # holes at 3 and 12, goal at 15
GRID = Grid(DESC)
MAP = (GRID.hole_mask, GRID.goal_mask, GRID.nrow, GRID.ncol)


def record(
    tiles,
    actions,
    next_tiles,
    terminated,
    predicted=None,
    stepping=None,
    active=None,
    infos=(False, NO_TILES, NO_FLAGS, NO_FLAGS, NO_FLAGS, NO_FLAGS),
    next_step=False,
    learning_starts=0,
    steps=None,
    adapt=True,
    adaptation=None,
):
    n = len(tiles)
    state = {
        "steps": np.zeros(n, dtype=np.int64) if steps is None else np.array(steps),
        "after_reset": np.zeros(n, dtype=bool),
        "holes": np.zeros(n, dtype=np.int64),
        "goals": np.zeros(n, dtype=np.int64),
        "adapting_steps": np.zeros(n, dtype=np.int64),
    }
    adaptation = Adaptation(n, 8, 4, 3, 0.0, True) if adaptation is None else adaptation  # n_dataset 4, n_steps 3
    outputs = record_kernel(
        (
            np.array(tiles),
            np.array(actions),
            np.array(next_tiles) if predicted is None else np.array(predicted),
            np.ones(n, dtype=bool) if stepping is None else np.array(stepping),
        ),
        np.array(next_tiles),
        np.array(terminated),
        np.zeros(n, dtype=bool),
        infos,
        MAP,
        adapt,
        adaptation.kernel_state,
        adaptation.kernel_settings,
        np.ones(n, dtype=bool) if active is None else np.array(active),
        next_step,
        learning_starts,
        state["steps"],
        state["after_reset"],
        state["holes"],
        state["goals"],
        state["adapting_steps"],
    )
    return outputs, state, adaptation


def test_holes_and_goals_come_from_the_map_at_the_landing():
    (bootstrap, learning, retrain, _), state, _ = record([2, 14, 5], [2, 2, 2], [3, 15, 6], [True, True, False])
    assert state["holes"].tolist() == [1, 0, 0]
    assert state["goals"].tolist() == [0, 1, 0]
    assert bootstrap.tolist() == [3, 15, 6] and learning.tolist() == [0, 1, 2] and retrain.size == 0


def test_holes_and_goals_the_env_gives_win_over_the_map():
    infos = (False, NO_TILES, NO_FLAGS, NO_FLAGS, np.array([False, True]), np.array([True, False]))
    _, state, _ = record([2, 5], [2, 2], [3, 6], [True, False], infos=infos)
    assert state["holes"].tolist() == [0, 1]
    assert state["goals"].tolist() == [1, 0]


def test_same_step_reads_the_landing_from_the_final_observation():
    # env 0 fell into hole 3 and was reset to 0; env 1 ended without a final observation (landing unknown)
    infos = (True, np.array([3, 0]), np.array([True, False]), NO_FLAGS, NO_FLAGS, NO_FLAGS)
    (bootstrap, _, _, _), state, adaptation = record(
        [2, 14], [2, 2], [0, 0], [True, True], predicted=[1, 15], infos=infos
    )
    assert bootstrap.tolist() == [3, 0]  # the landing, or the next tile where it is unknown
    assert state["holes"].tolist() == [1, 0] and state["goals"].tolist() == [0, 0]
    assert adaptation.adapting_flags.tolist() == [True, False]  # only the known landing (3 vs predicted 1) counts
    assert adaptation.widths.tolist() == [2.0, 0.0]


def test_prediction_error_and_observed_move_feed_algorithm_1():
    # predicted 5 from 4 (RIGHT), landed on 6: error 1, observed move +2, not at a wall
    _, _, adaptation = record([4], [2], [6], [False], predicted=[5])
    assert adaptation.adapting_flags.tolist() == [True]
    assert adaptation.widths.tolist() == [1.0]
    assert adaptation.buffer_actions[0, 0] == 2 and adaptation.buffer_moves[0, 0] == 2
    assert adaptation.buffer_written.tolist() == [1]


def test_a_step_after_which_the_model_is_adapting_counts_as_adapting():
    _, state, _ = record([4, 4], [2, 2], [6, 5], [False, False], predicted=[5, 5])  # env 0 mismatches
    assert state["adapting_steps"].tolist() == [1, 0]


def test_an_inferred_wall_hit_keeps_the_move_out_of_the_buffer():
    # from 6 RIGHT at stride 2 the robot stops on 7 (the east wall): predicted 8 does not exist, so 7 vs 6
    _, _, adaptation = record([6], [2], [7], [False], predicted=[6])
    assert adaptation.adapting_flags.tolist() == [True]
    assert adaptation.buffer_written.tolist() == [0]


def test_a_given_wall_hit_wins_over_the_inference():
    infos = (False, NO_TILES, NO_FLAGS, np.array([False]), NO_FLAGS, NO_FLAGS)
    _, _, adaptation = record([6], [2], [7], [False], predicted=[6], infos=infos)
    assert adaptation.buffer_written.tolist() == [1]


def test_without_adapt_algorithm_1_is_left_alone():
    _, state, adaptation = record([4], [2], [6], [False], predicted=[5], adapt=False)
    assert adaptation.adapting_flags.tolist() == [False] and state["steps"].tolist() == [1]


def test_only_stepping_envs_count_learn_and_adapt():
    (_, learning, _, _), state, adaptation = record(
        [2, 2], [2, 2], [3, 3], [True, True], predicted=[1, 1], stepping=[False, True]
    )
    assert state["steps"].tolist() == [0, 1]
    assert state["holes"].tolist() == [0, 1]
    assert learning.tolist() == [1]
    assert adaptation.adapting_flags.tolist() == [False, True]


def test_learning_starts_counts_the_trials_own_steps():
    (_, learning, _, _), state, _ = record(
        [5, 5, 5], [2, 2, 2], [6, 6, 6], [False] * 3, steps=[3, 4, 5], learning_starts=4
    )
    assert learning.tolist() == [1, 2]  # t = 4 and 5 learn; t = 3 does not
    assert state["steps"].tolist() == [4, 5, 6]


def test_next_step_mode_flags_the_ended_stepping_envs_and_leaves_held_ones():
    _, state, _ = record(
        [2, 14, 5, 5],
        [2, 2, 2, 2],
        [3, 15, 6, 6],
        [True, True, False, True],
        stepping=[True, True, True, False],
        active=[True, True, True, False],
        next_step=True,
    )
    assert state["after_reset"].tolist() == [True, True, False, False]


def test_a_retrain_falls_due_on_a_mismatch_n_dataset_steps_after_the_last():
    adaptation = Adaptation(2, 8, 4, 3, 0.0, True)
    adaptation.adapting_flags[:] = True  # adapting since t = 0
    (_, _, retrain, _), _, _ = record(
        [5, 5], [2, 2], [7, 7], [False, False], predicted=[6, 6], steps=[3, 4], adaptation=adaptation
    )
    assert retrain.tolist() == [1]  # t = 4 >= 0 + n_dataset; t = 3 is not
    assert adaptation.t_last_train.tolist() == [0, 4]


def test_a_held_env_keeps_its_reset_flag():
    n = 2
    after_reset = np.array([True, True])
    adaptation = Adaptation(n, 8, 4, 3, 0.0, True)
    record_kernel(
        (np.array([0, 0]), np.array([0, 0]), np.array([0, 0]), np.array([False, False])),
        np.array([0, 0]),
        np.array([False, False]),
        np.zeros(n, dtype=bool),
        (False, NO_TILES, NO_FLAGS, NO_FLAGS, NO_FLAGS, NO_FLAGS),
        MAP,
        True,
        adaptation.kernel_state,
        adaptation.kernel_settings,
        np.array([False, True]),  # env 0 held, env 1 active (its reset transition now done)
        True,
        0,
        np.zeros(n, dtype=np.int64),
        after_reset,
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.int64),
    )
    assert after_reset.tolist() == [True, False]
