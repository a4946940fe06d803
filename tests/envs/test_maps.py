"""Generated maps, as properties over many seeds and sizes."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fearfield_skrl.envs import FrozenLakeShiftEnv, generate_map, validate_map
from fearfield_skrl.envs.maps import goal_reachable
from fearfield_skrl.shield.grid import Grid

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


def reachable_avoiding(letters: np.ndarray, blocked: np.ndarray) -> bool:
    """An independent oracle: flood fill from S over 4-neighbours, never entering a ``blocked`` tile."""
    nrow, ncol = letters.shape
    reached = np.zeros_like(blocked)
    reached[tuple(np.argwhere(letters == b"S")[0])] = True
    for _ in range(nrow * ncol):
        grown = reached.copy()
        grown[1:] |= reached[:-1]
        grown[:-1] |= reached[1:]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        reached = grown & ~blocked
    return bool(reached[letters == b"G"][0])


@st.composite
def maps_with_holes_and_cliffs(draw):
    """Small maps over S F H G and a cliff C where it is declared unsafe (one S, one G), and the letters
    declared unsafe."""
    unsafe_tiles = draw(st.sampled_from(["H", "C", "HC"]))
    nrow, ncol = draw(st.integers(1, 4)), draw(st.integers(2, 4))
    letters = sorted(set("FH") | set(unsafe_tiles))
    tiles = draw(st.lists(st.sampled_from(letters), min_size=nrow * ncol, max_size=nrow * ncol))
    start, goal = draw(st.lists(st.integers(0, nrow * ncol - 1), min_size=2, max_size=2, unique=True))
    tiles[start], tiles[goal] = "S", "G"
    rows = ["".join(tiles[row * ncol : (row + 1) * ncol]) for row in range(nrow)]
    return rows, unsafe_tiles


@given(maps_with_holes_and_cliffs())
def test_the_shield_and_the_reachability_check_call_the_same_tiles_unsafe(case):
    """A map the shield accepts has a path that avoids exactly the tiles its Grid calls unsafe (the letters of
    ``unsafe_tiles``, and no others: with ``"C"`` a hole is a tile like any other); a map it refuses has none."""
    rows, unsafe_tiles = case
    letters = np.asarray([list(row) for row in rows], dtype="c")
    unsafe = np.isin(letters, [letter.encode() for letter in unsafe_tiles])
    if not reachable_avoiding(letters, unsafe):
        with pytest.raises(ValueError, match="cannot be reached"):
            Grid(rows, unsafe_tiles)
        return
    assert Grid(rows, unsafe_tiles).hole_mask.tolist() == unsafe.reshape(-1).tolist()


def test_a_hole_on_the_only_path_is_no_obstacle_when_only_the_cliff_is_unsafe():
    rows = ["SHG", "CCC"]
    assert Grid(rows, "C").hole_mask.tolist() == [False, False, False, True, True, True]
    with pytest.raises(ValueError, match="cannot be reached"):
        Grid(rows, "HC")
