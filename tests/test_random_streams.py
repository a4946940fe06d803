"""The SplitMix64 streams give the numbers they always gave (pinned from the NumPy implementation)."""

import numpy as np

from fearfield_skrl.agents.step_kernels import step_draws
from fearfield_skrl.random_streams import stream_bits, stream_keys, uniforms


def test_keys_and_outputs_are_the_pinned_numbers():
    keys = stream_keys(0, np.array([0, 7]), "explore")
    assert keys.tolist() == [1273674177887379226, 6698009722711183579]
    assert stream_bits(keys, np.array([0, 123456]), 3).tolist() == [
        [9374108809038077291, 7596879666951414170, 13573281559483199379],
        [4879969128867847049, 9028657416881346474, 7823861459672564885],
    ]
    keys = stream_keys(2**64 - 1, np.array([49]), "shuffle")
    assert keys.tolist() == [3502588680773007886]
    assert stream_bits(keys, 5, 2).tolist() == [[2201165704476763530, 7591068783039774618]]


def test_the_per_step_draws_are_the_stream_outputs_of_that_step():
    keys = stream_keys(3, np.arange(4), "explore")
    steps = np.array([0, 1, 250, 99_999])
    expected = uniforms(keys, steps * 10, 10)
    assert np.array_equal(step_draws(keys, steps, 10), expected)
    assert ((expected >= 0) & (expected < 1)).all() and len(np.unique(expected)) == expected.size
