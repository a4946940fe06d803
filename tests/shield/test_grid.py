"""The shield's grid: Euclidean distances on (row, col) and walls, by hand."""

import hypothesis.strategies as st
import numpy as np
from hypothesis import given, settings

from fearfield_skrl.envs import DOWN, LEFT, RIGHT, UP
from fearfield_skrl.envs.dynamics import step_tiles
from fearfield_skrl.envs.maps import validate_map
from fearfield_skrl.shield.grid import Grid


def test_distances_are_euclidean_on_row_and_column():
    grid = Grid(["SFF", "FHF", "FFF", "FFG"])  # 4 rows, 3 columns
    a = np.array([0, 0, 0, 5, 11])
    b = np.array([0, 2, 7, 3, 0])
    # (0,0)-(0,0), (0,0)-(0,2), (0,0)-(2,1), (1,2)-(1,0), (3,2)-(0,0)
    expected = [0.0, 2.0, np.sqrt(5.0), 2.0, np.sqrt(13.0)]
    np.testing.assert_allclose(grid.distance(a, b), expected, rtol=1e-6)
    assert grid.distance(a, b).dtype == np.float32


def test_walls_lie_in_the_direction_of_the_move():
    grid = Grid(["SFF", "FHF", "FFG"])
    tiles = np.array([0, 0, 0, 0, 4, 8, 8])
    actions = np.array([LEFT, UP, RIGHT, DOWN, LEFT, RIGHT, DOWN])
    assert grid.at_wall(tiles, actions).tolist() == [True, True, False, False, False, True, True]


@settings(max_examples=200)
@given(
    nrow=st.integers(2, 8),
    ncol=st.integers(2, 8),
    tile=st.integers(0, 63),
    action=st.integers(0, 3),
    stride=st.integers(1, 3),
)
def test_every_wall_hit_ends_on_the_border_it_heads_for(nrow, ncol, tile, action, stride):
    desc = ["S" + "F" * (ncol - 1)] + ["F" * ncol] * (nrow - 2) + ["F" * (ncol - 1) + "G"]
    tile = tile % (nrow * ncol)
    landed, _, _, wall_hit, _, _ = step_tiles(
        np.array([tile]), np.array([action]), np.array([stride]), validate_map(desc)
    )
    at_wall = Grid(desc).at_wall(landed, np.array([action]))
    assert not wall_hit[0] or at_wall[0]  # inferring wall hits from the landing misses none
