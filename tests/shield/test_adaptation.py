"""Algorithm 1, line by line, through ``observe_kernel`` (the agent's entry point) on scripted steps."""

import math

import numpy as np
from algorithm1_driver import CENTRE, Algorithm1

from fearfield_skrl.shield.adaptation import buffer_in_time_order, prediction_errors

ENV_0 = np.array([0])


def test_line_2_the_error_is_the_euclidean_distance_of_landed_and_predicted_tiles():
    landed, predicted = np.array([0, 5, 12, 7]), np.array([0, 6, 1, 21])  # on a 4-wide grid
    errors = prediction_errors(landed, predicted, 4)
    assert errors.tolist() == [0.0, 1.0, math.sqrt(3 * 3 + 1 * 1), math.sqrt(4 * 4 + 2 * 2)]


def test_line_2_a_mismatch_starts_adapting_and_empties_the_buffer():
    algorithm = Algorithm1()
    algorithm.run(10)
    assert not algorithm.adapting and algorithm.state.buffer_written[0] == 0
    algorithm.step(error=1.0, move=20)  # t = 10
    assert algorithm.adapting and algorithm.state.t_last_train[0] == 10 and algorithm.width == 1.0
    _tiles, _actions, moves, counts = buffer_in_time_order(algorithm.state, ENV_0)
    assert counts.tolist() == [1] and moves[0, 0] == 20  # the starting transition is recorded


def test_line_2_an_error_within_lambda_neither_adapts_nor_widens():
    algorithm = Algorithm1(threshold=1.5)
    algorithm.step(error=1.0)
    assert not algorithm.adapting and algorithm.width == 0.0
    algorithm.step(error=2.0)  # beyond lambda: adapt, widen to the error
    assert algorithm.adapting and algorithm.width == 2.0
    algorithm.step(error=math.sqrt(2))  # within lambda again: a match, the width holds
    assert algorithm.width == 2.0 and algorithm.state.match_run[0] == 1


def test_line_3_the_width_keeps_the_worst_error_and_only_the_fear_field_widens():
    algorithm = Algorithm1()
    for error in (1.0, 2.0, 1.0, 0.0, math.sqrt(2)):
        algorithm.step(error=error)
    assert algorithm.width == 2.0
    shield = Algorithm1(fear_field=False)
    shield.step(error=2.0)
    assert shield.adapting and shield.width == 0.0


def test_line_4_a_wider_band_is_reported_so_that_t_prime_is_generated_again():
    algorithm = Algorithm1()
    algorithm.step(error=1.0)
    assert algorithm.widths_changed
    algorithm.step(error=1.0)  # the same width: nothing to regenerate
    assert not algorithm.widths_changed
    algorithm.step(error=2.0)
    assert algorithm.widths_changed


def test_line_5_retrain_falls_due_at_t_last_train_plus_n_dataset_on_a_mismatch():
    algorithm = Algorithm1()
    algorithm.step(error=1.0)  # t = 0 starts adapting
    assert not any(algorithm.run(999, error=1.0))  # t = 1 .. 999
    assert algorithm.step(error=1.0)  # t = 1000
    assert not algorithm.step(error=1.0)  # t = 1001: the next one at 2000


def test_line_5_no_retrain_on_a_matching_step_even_when_due():
    algorithm = Algorithm1()
    algorithm.step(error=1.0)
    algorithm.run(999, error=1.0)
    assert not algorithm.step(error=0.0)  # t = 1000 matches: no retrain (line 5 sits under the mismatch branch)
    assert algorithm.step(error=1.0)  # t = 1001


def test_line_7_t_last_train_moves_to_the_retrain_step():
    algorithm = Algorithm1()
    algorithm.step(error=1.0)
    algorithm.run(999, error=1.0)
    algorithm.step(error=1.0)  # t = 1000: due
    assert algorithm.state.t_last_train[0] == 1000


def test_line_9_release_after_800_matches_not_799():
    algorithm = Algorithm1()
    algorithm.step(error=1.0)
    algorithm.run(799)
    assert algorithm.adapting and algorithm.width == 1.0
    algorithm.step()
    assert not algorithm.adapting


def test_line_10_the_release_loads_t_again():
    algorithm = Algorithm1(n_steps=3)
    algorithm.step(error=2.0)
    algorithm.run(2)
    assert algorithm.width == 2.0
    algorithm.step()
    assert algorithm.width == 0.0 and algorithm.widths_changed


def test_line_2_a_later_mismatch_starts_afresh():
    algorithm = Algorithm1()
    algorithm.step(error=2.0, move=1)
    algorithm.run(800, move=2)
    assert not algorithm.adapting
    algorithm.step(error=1.0, move=3)
    assert algorithm.adapting and algorithm.width == 1.0 and algorithm.state.t_last_train[0] == 801
    _, _, moves, counts = buffer_in_time_order(algorithm.state, ENV_0)
    assert counts.tolist() == [1] and moves[0, 0] == 3


def test_line_15_wall_hits_stay_out_of_the_buffer_and_it_keeps_the_last_1000_in_order():
    algorithm = Algorithm1()
    algorithm.step(error=1.0, move=0)
    algorithm.step(error=0.0, move=-1, wall_hit=True)
    for value in range(1, 1200):
        algorithm.step(error=1.0, move=value)  # mismatches keep it adapting
    tiles, _actions, moves, counts = buffer_in_time_order(algorithm.state, ENV_0)
    assert counts.tolist() == [1000]
    assert moves[0].tolist() == list(range(200, 1200))
    assert (tiles[0] == CENTRE).all()  # the tile each recorded action was taken from


def test_line_15_a_wall_hit_while_adapting_is_compared_but_not_recorded():
    algorithm = Algorithm1()
    algorithm.step(error=1.0)  # starts adapting; this transition is recorded
    assert algorithm.state.buffer_written[0] == 1
    algorithm.step(error=0.0, wall_hit=True)  # compared (a match), not recorded
    assert algorithm.state.buffer_written[0] == 1 and algorithm.state.match_run[0] == 1
    algorithm.step(error=0.0, action=2, move=1)
    _tiles, actions, moves, counts = buffer_in_time_order(algorithm.state, ENV_0)
    assert counts.tolist() == [2] and actions[0, :2].tolist() == [1, 2] and moves[0, :2].tolist() == [10, 1]


def test_held_envs_do_not_change():
    algorithm = Algorithm1()
    algorithm.step(error=1.0, active=False)
    state = algorithm.state
    assert not state.adapting[0] and state.match_run[0] == 0 and state.buffer_written[0] == 0 and state.observed[0] == 0
