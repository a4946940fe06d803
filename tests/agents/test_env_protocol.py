"""The env-reading rules on their own: true landings, final observations, info slicing, wall hits."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fearfield_skrl.agents.env_protocol import (
    NO_FLAGS,
    NO_TILES,
    InfoReader,
    final_landings,
    landing_tiles,
    tiles_in_range,
)

NEXT = np.array([10, 11, 12, 13])
ENDED = np.array([False, True, True, True])
FINAL = np.array([90, 91, 92, 93])


@pytest.mark.parametrize("same_step", [False, True])
def test_landing_is_the_next_tile_where_no_episode_ended(same_step):
    landed = landing_tiles(NEXT, np.zeros(4, dtype=bool), same_step, FINAL, NO_FLAGS)
    assert landed.tolist() == NEXT.tolist()


def test_other_modes_land_on_the_next_tile_even_where_an_episode_ended():
    assert landing_tiles(NEXT, ENDED, False, NO_TILES, NO_FLAGS).tolist() == NEXT.tolist()


def test_same_step_lands_on_the_final_observation_where_it_is_marked():
    has_final = np.array([False, True, False, True])
    landed = landing_tiles(NEXT, ENDED, True, FINAL, has_final)
    assert landed.tolist() == [10, 91, -1, 93]  # env 2 ended without a final observation: unknown


def test_same_step_without_marks_takes_every_ended_envs_final_observation():
    assert landing_tiles(NEXT, ENDED, True, FINAL, NO_FLAGS).tolist() == [10, 91, 92, 93]


def test_same_step_without_final_observations_leaves_ended_landings_unknown():
    assert landing_tiles(NEXT, ENDED, True, NO_TILES, NO_FLAGS).tolist() == [10, -1, -1, -1]


def test_final_landings_reads_gymnasiums_object_arrays():
    infos = {"final_obs": np.array([None, 7, None], dtype=object), "_final_obs": np.array([False, True, False])}
    final, has_final = final_landings(InfoReader(infos, torch.zeros(3, 1)))
    assert final.tolist() == [-1, 7, -1] and final.dtype == np.int64
    assert has_final.tolist() == [False, True, False]


def test_final_landings_of_an_env_that_gives_none():
    final, has_final = final_landings(InfoReader({}, torch.zeros(3, 1)))
    assert final.size == 0 and has_final.size == 0


def test_info_reader_slices_the_full_batch_to_its_scope():
    batch = torch.zeros(6, 1)
    infos = {"hole": np.array([0, 0, 1, 0, 1, 1]), "wall_hit": np.array([True, False])}
    reader = InfoReader(infos, batch[2:4])
    assert reader.flags("hole").tolist() == [True, False]  # envs 2 and 3 of 6
    assert reader.flags("wall_hit").tolist() == [True, False]  # already the agent's own two
    assert reader.flags("goal") is NO_FLAGS


def test_info_reader_refuses_an_array_of_another_size():
    reader = InfoReader({"hole": np.zeros(5)}, torch.zeros(6, 1)[2:4])
    with pytest.raises(ValueError, match=r"infos\['hole'\] has 5 entries, but the agent steps 2 envs"):
        reader.array("hole")


def test_tiles_in_range_checks_both_ends():
    assert tiles_in_range(np.array([0, 99]), 0, 100)
    assert not tiles_in_range(np.array([0, 100]), 0, 100)
    assert not tiles_in_range(np.array([-1, 5]), 0, 100)
    assert tiles_in_range(np.array([-1, 5]), -1, 100)
