"""Algorithm 1 as a state machine, driven by scripted transitions."""

import numpy as np

from fearfield_skrl.shield.adaptation import Adaptation


class Script:
    """Feeds one env's Adaptation one step at a time, counting t as a trial does."""

    def __init__(self, fear_field=True, num_envs=1):
        self.adaptation = Adaptation(num_envs, 1000, 1000, 800, 0.0, fear_field)
        self.t = 0
        self.num_envs = num_envs

    def step(self, error=0.0, action=1, delta=10, wall_hit=False, active=True):
        n = self.num_envs
        due, _ = self.adaptation.observe(
            np.full(n, self.t),
            np.full(n, error),
            np.full(n, action),
            np.full(n, delta),
            np.full(n, wall_hit),
            np.full(n, active),
        )
        self.t += 1
        return bool(due[0])

    def run(self, steps, **kwargs):
        return [self.step(**kwargs) for _ in range(steps)]


def test_a_mismatch_starts_adapting_and_empties_the_buffer():
    script = Script()
    script.run(10)
    assert not script.adaptation.adapting_flags[0] and script.adaptation.buffer_written[0] == 0
    script.step(error=1.0, delta=20)  # t = 10
    a = script.adaptation
    assert a.adapting_flags[0] and a.t_last_train[0] == 10 and a.widths[0] == 1.0
    _actions, deltas, counts = a.training_data(np.array([0]))
    assert counts.tolist() == [1] and deltas[0, 0] == 20.0  # the starting transition is recorded


def test_retrain_falls_due_at_t_last_train_plus_n_dataset_on_a_mismatch():
    script = Script()
    script.step(error=1.0)  # t = 0 starts adapting
    assert not any(script.run(999, error=1.0))  # t = 1 .. 999
    assert script.step(error=1.0)  # t = 1000
    assert script.adaptation.t_last_train[0] == 1000
    assert not script.step(error=1.0)  # t = 1001: next one at 2000


def test_no_retrain_on_a_matching_step_even_when_due():
    script = Script()
    script.step(error=1.0)
    script.run(999, error=1.0)
    assert not script.step(error=0.0)  # t = 1000 matches: no retrain (line 5 sits under the mismatch branch)
    assert script.step(error=1.0)  # t = 1001


def test_delta_keeps_the_worst_error_and_only_the_fear_field_widens():
    script = Script()
    for error in (1.0, 2.0, 1.0, 0.0, 1.5):
        script.step(error=error)
    assert script.adaptation.widths[0] == 2.0
    shield = Script(fear_field=False)
    shield.step(error=2.0)
    assert shield.adaptation.adapting_flags[0] and shield.adaptation.widths[0] == 0.0


def test_release_after_800_matches_not_799():
    script = Script()
    script.step(error=1.0)
    script.run(799)
    assert script.adaptation.adapting_flags[0] and script.adaptation.widths[0] == 1.0
    script.step()
    assert not script.adaptation.adapting_flags[0] and script.adaptation.widths[0] == 0.0


def test_a_later_mismatch_starts_afresh():
    script = Script()
    script.step(error=2.0, delta=1)
    script.run(800, delta=2)
    assert not script.adaptation.adapting_flags[0]
    script.step(error=1.0, delta=3)
    a = script.adaptation
    assert a.adapting_flags[0] and a.widths[0] == 1.0 and a.t_last_train[0] == 801
    _, deltas, counts = a.training_data(np.array([0]))
    assert counts.tolist() == [1] and deltas[0, 0] == 3.0


def test_wall_hits_stay_out_of_the_buffer_and_it_keeps_the_last_1000_in_order():
    script = Script()
    script.step(error=1.0, delta=0)
    script.step(error=0.0, delta=-1, wall_hit=True)
    for value in range(1, 1200):
        script.step(error=1.0, delta=value)  # mismatches keep it adapting
    _actions, deltas, counts = script.adaptation.training_data(np.array([0]))
    assert counts.tolist() == [1000]
    assert deltas[0].tolist() == [float(v) for v in range(200, 1200)]


def test_held_envs_do_not_change():
    script = Script(num_envs=1)
    script.step(error=1.0, active=False)
    a = script.adaptation
    assert not a.adapting_flags[0] and a.match_run[0] == 0 and a.buffer_written[0] == 0


def test_a_wall_hit_while_adapting_is_compared_but_not_recorded():
    script = Script()
    script.step(error=1.0)  # starts adapting; this transition is recorded
    assert script.adaptation.buffer_written[0] == 1
    script.step(error=0.0, wall_hit=True)  # compared (a match), not recorded
    assert script.adaptation.buffer_written[0] == 1 and script.adaptation.match_run[0] == 1
    script.step(error=0.0, action=2, delta=1)
    assert script.adaptation.buffer_written[0] == 2
    actions, moves, counts = script.adaptation.training_data(np.array([0]))
    assert counts.tolist() == [2] and actions[0, :2].tolist() == [1, 2] and moves[0, :2].tolist() == [10, 1]


def test_an_error_within_lambda_neither_adapts_nor_widens():
    script = Script()
    script.adaptation.threshold = 1.0  # lambda = 1
    script.step(error=0.5)
    assert not script.adaptation.adapting_flags[0] and script.adaptation.widths[0] == 0.0
    script.step(error=1.5)  # beyond lambda: adapt, widen to the error
    assert script.adaptation.adapting_flags[0] and script.adaptation.widths[0] == 1.5
    script.step(error=0.8)  # within lambda again: a match, the width holds
    assert script.adaptation.widths[0] == 1.5 and script.adaptation.match_run[0] == 1
