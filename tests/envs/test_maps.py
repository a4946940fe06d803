"""Generated maps, as properties over many seeds and sizes."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fearfield_skrl.envs import FrozenLakeShiftEnv, generate_map, validate_map
from fearfield_skrl.envs.maps import goal_reachable

sizes = st.tuples(st.integers(2, 12), st.integers(2, 12))


@given(size=sizes, fraction=st.floats(0.0, 0.3), seed=st.integers(0, 2**31))
def test_generated_maps_have_exact_holes_start_goal_and_a_path(size, fraction, seed):
    nrow, ncol = size
    n_holes = int(fraction * (nrow * ncol - 2))
    desc = generate_map(nrow, ncol, n_holes, seed=seed)
    array = validate_map(desc)  # raises if anything is off
    assert array.shape == (nrow, ncol)
    assert int((array == b"H").sum()) == n_holes
    assert array[0, 0] == b"S" and array[-1, -1] == b"G"
    assert goal_reachable(array)
    assert FrozenLakeShiftEnv(desc=desc).hole_mask.sum() == n_holes


@given(size=sizes, seed=st.integers(0, 2**31))
def test_seeded_generation_is_deterministic(size, seed):
    assert generate_map(*size, n_holes=1, seed=seed) == generate_map(*size, n_holes=1, seed=seed)


def test_different_seeds_give_different_maps():
    maps = {tuple(generate_map(10, 10, 16, seed=s)) for s in range(10)}
    assert len(maps) > 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((1, 1, 0), "at least two tiles"),
        ((3, 3, 8), "n_holes must be in"),
        ((3, 3, -1), "n_holes must be in"),
    ],
)
def test_bad_generation_arguments(args, message):
    with pytest.raises(ValueError, match=message):
        generate_map(*args)


def test_impossible_layout_is_refused():
    with pytest.raises(ValueError, match="no 2x2 map"):
        generate_map(2, 2, 2, seed=0, max_tries=50)


def test_validate_map_accepts_byte_arrays():
    desc = validate_map(["SF", "FG"])
    assert np.array_equal(validate_map(desc), desc)
