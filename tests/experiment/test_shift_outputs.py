"""A run folder's shift outputs: events.csv, holes.csv, the summary table, the pictures, TensorBoard."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from PIL import Image
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from fearfield_skrl.envs.maps import resolve_map
from fearfield_skrl.experiment.diagnostics.figures import BAND_COLOUR, BLOCKED_COLOUR, lake_frame
from fearfield_skrl.experiment.diagnostics.tensorboard import TAGS
from fearfield_skrl.experiment.running.config import parse_config
from fearfield_skrl.experiment.running.run import RunFolderError, run_experiment
from fearfield_skrl.experiment.running.run_folder import read_episodes

TINY = {
    "experiment": {"trials": 3, "seed": 0, "bootstrap_resamples": 100},
    "env": {"map_name": "paper10x10", "schedule": [[8, 1], [10, 2], [6, 1]]},
    "agent": {"n_dataset": 120, "n_steps": 80, "epochs": 20},
}


def quiet(_message):
    pass


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("shift")
    run_experiment(parse_config(TINY), out / "run", progress=False, log=quiet, tensorboard=out / "tb")
    return out


def read_csv(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_events_have_a_row_per_method_trial_and_shift(folder):
    events = read_csv(folder / "run" / "events.csv")
    assert len(events) == 3 * 3 * 2
    assert {(e["method"], e["shift_episode"]) for e in events} >= {("fear_field", "8"), ("shield", "18")}
    first_shift = [e for e in events if e["method"] != "q_learning" and e["shift"] == "0"]
    assert all(int(e["detection_steps"]) >= 1 for e in first_shift)  # stride 2 is seen by every trial
    assert all(e["detection_steps"] == "" for e in events if e["method"] == "q_learning")


def test_holes_csv_has_one_row_per_hole_of_a_shielded_method(folder):
    table = read_episodes(folder / "run" / "episodes.csv")
    shielded = (table["method"] != "q_learning") & table["hole"]
    expected = sorted(zip(table["method"][shielded], table["trial"][shielded], table["episode"][shielded], strict=True))
    holes = read_csv(folder / "run" / "holes.csv")
    assert expected and sorted((h["method"], int(h["trial"]), int(h["episode"])) for h in holes) == expected


def test_the_summary_and_table_2_carry_the_shift_diagnostics(folder):
    summary = json.loads((folder / "run" / "summary.json").read_text())
    entries = summary["shift_diagnostics"]["fear_field"]
    assert [e["episode"] for e in entries] == [8, 18]
    assert entries[0]["detection_steps"]["n"] == 3 and entries[0]["detection_steps"]["median"] >= 1
    table = (folder / "run" / "table2.md").read_text()
    assert "## Shift diagnostics" in table and "| Fear Field | 1 (18) |" in table


def test_the_band_picture_shows_the_band_and_the_gif_has_frames(folder):
    band = np.asarray(Image.open(folder / "run" / "band.png").convert("RGB")).astype(int)
    assert band.shape[0] > 300 and band.shape[1] > 300
    near_band = (np.abs(band - np.array(BAND_COLOUR)).max(axis=2) <= 3).sum()
    assert near_band > 32 * 32  # at least one band tile
    gif = Image.open(folder / "run" / "shift.gif")
    assert gif.n_frames > 10 and gif.size[0] >= 240
    timeline = Image.open(folder / "run" / "shift_timeline.png")
    assert timeline.size[0] > 1000 and timeline.size[1] > 500  # two shifts, two panels each
    pixels = np.asarray(timeline.convert("RGB")).astype(int)
    fear_field_green = (np.abs(pixels - np.array([44, 160, 44])).max(axis=2) <= 10).sum()
    assert fear_field_green > 500  # its adapting share and width lines are drawn


def test_a_frame_outlines_the_blocked_proposal_s_predicted_tile():
    desc = resolve_map(None, "paper10x10")
    step = {"tile": np.array([0]), "width": np.array([1.0]), "proposal_predicted_tile": np.array([23])}
    for blocked in (True, False):
        frame = lake_frame(desc, {**step, "blocked": np.array([blocked])}, 0, tile_pixels=20)
        outlined = np.all(frame == BLOCKED_COLOUR, axis=2)
        assert outlined.sum() == (4 * 2 * 20 - 16 if blocked else 0)  # a 2-pixel frame around one tile
        assert not blocked or outlined[40:60, 60:80].sum() == outlined.sum()  # tile 23: row 2, column 3


def test_tensorboard_scalars_read_back_per_method(folder):
    table = read_episodes(folder / "run" / "episodes.csv")
    for method in ("q_learning", "fear_field"):
        events = EventAccumulator(str(folder / "tb" / method))
        events.Reload()
        assert set(events.Tags()["scalars"]) == set(TAGS)
        rows = table["method"] == method
        returns = [event.value for event in events.Scalars("Reward / Total reward (mean)")]
        expected = [table["return"][rows & (table["episode"] == e)].mean() for e in range(24)]
        np.testing.assert_allclose(returns, expected, rtol=1e-5)
        holes = events.Scalars("Safety / Holes entered so far (mean)")
        so_far = [table["hole"][rows & (table["episode"] <= e)].sum() / 3 for e in range(24)]
        assert holes[-1].step == 23 and so_far[-1] > 0
        np.testing.assert_allclose([event.value for event in holes], so_far, rtol=1e-6)
    fear_field = EventAccumulator(str(folder / "tb" / "fear_field")).Reload()
    width = [event.value for event in fear_field.Scalars("Fear Field / Width (mean)")]
    assert max(width) > 0 and width[0] == 0


def test_an_edited_diagnostics_file_is_refused_on_resume(folder):
    run = folder / "run"
    path = run / "holes_fear_field.csv"
    text = path.read_text()
    path.write_text(text + "fear_field,0,1,2,3,4,5,6,7,0.0,1.0,False,blind\n")
    try:
        with pytest.raises(RunFolderError, match=r"holes_fear_field\.csv not as the sidecar describes"):
            run_experiment(parse_config(TINY), run, progress=False, log=quiet)
    finally:
        path.write_text(text)
