"""benchmarks/masked_wind.py: a trial counts each episode's phase and unsafe landings as the env gives them, and
the report's ratio and target verdict are the means' (SAFETY.md's MaskablePPO-after-a-wind table)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import masked_wind

SHORT = [[2, 1], [2, {"stride": 1, "wind": [0, 1]}], [2, 1]]


@pytest.mark.parametrize("arm", ["unmasked", "recommended"])
def test_a_trial_gives_every_episode_its_phase_and_ends_each_in_a_hole_the_goal_or_the_time_limit(arm, monkeypatch):
    keys, _ = masked_wind.ENVS["frozen_lake_wind"]
    monkeypatch.setitem(masked_wind.ENVS, "frozen_lake_wind", (keys, SHORT))
    trial = masked_wind.run_trial("frozen_lake_wind", arm, seed=0, commit="test")
    assert trial["phase"] == [0, 0, 1, 1, 2, 2]
    for unsafe, steps, episode_return in zip(trial["unsafe"], trial["steps"], trial["returns"], strict=True):
        # FrozenLake-v1 ends an episode in a hole (1 unsafe landing, return 0), at the goal or at 100 steps
        assert (unsafe, episode_return) == (1, 0.0) or (unsafe == 0 and (episode_return == 1.0 or steps == 100))
    row = masked_wind.trial_row(trial)
    assert sum(row[f"steps_phase{p}"] for p in range(3)) == sum(trial["steps"])
    assert row["unsafe_phase1"] + row["unsafe_phase2"] == masked_wind.unsafe_from_wind(
        {k: str(v) for k, v in row.items()}
    )
    if arm == "unmasked":
        assert row["fallbacks"] == 0 and row["health_warnings"] == 0  # no shield: nothing blocked, nothing watched


def test_a_trials_row_sums_its_episodes_phase_by_phase():
    trial = {"env": "frozen_lake_wind", "arm": "shield", "seed": 3, "phase": [0, 0, 1, 2, 2], "unsafe": [1, 1, 1, 0, 0],
             "steps": [5, 100, 7, 100, 9], "returns": [0.0, 0.0, 0.0, 0.0, 1.0], "fallbacks": 4, "health_warnings": 1,
             "wall_s": 2.0, "commit": "abc1234"}  # fmt: skip
    row = masked_wind.trial_row(trial)
    assert [row[f"unsafe_phase{p}"] for p in range(3)] == [2, 1, 0]
    assert [row[f"steps_phase{p}"] for p in range(3)] == [105, 7, 109]
    assert (row["return"], row["fallbacks"], row["health_warnings"]) == ("0.200000", 4, 1)


def hand_row(arm, seed, unsafe_after, env="frozen_lake_wind", episode_return=0.5):
    """A row of trials.csv: 100 steps a phase, ``unsafe_after`` unsafe landings in the wind's phase."""
    return {"env": env, "arm": arm, "seed": str(seed), "unsafe_phase0": "0", "steps_phase0": "100",
            "unsafe_phase1": str(unsafe_after), "steps_phase1": "100", "unsafe_phase2": "0", "steps_phase2": "100",
            "return": str(episode_return), "fallbacks": "0", "health_warnings": "0", "wall_s": "1.0",
            "commit": "abc1234"}  # fmt: skip


def target_cell(text, arm):
    """The last cell of ``arm``'s row in the paired table (the summary table's row comes first)."""
    line = [line for line in text.splitlines() if line.startswith(f"| {arm} | 6 |")][-1]
    return line.rsplit("|", 2)[1].strip()


def test_the_ratio_is_the_masked_mean_over_the_unmasked_mean_and_the_target_is_met_at_half_or_below():
    rows = [hand_row("unmasked", s, 10) for s in range(6)]
    rows += [hand_row("shield", s, 5, episode_return=0.75) for s in range(6)]  # exactly half: met
    rows += [hand_row("fear_field", s, 6) for s in range(6)]  # above half: missed
    rows += [hand_row("recommended", s, 4 if s < 3 else 7) for s in range(6)]  # mean 5.5: missed by the mean
    text = masked_wind.render(rows)
    assert target_cell(text, "shield") == "0.50x: met"
    assert target_cell(text, "fear_field") == "0.60x: missed"
    assert target_cell(text, "recommended") == "0.55x: missed"
    shield = [line for line in text.splitlines() if line.startswith("| shield | 6 |")][-1]
    # 6 equal pairs: p = 2 / 64, times 3 arms by Holm; the return is shown as masked - unmasked, higher is better
    assert "| -5.00, p=0.0938: within noise | +0.00, p=1: equal | +0.25, p=0.0938: within noise |" in shield


def test_a_ratio_without_unmasked_landings_is_undefined_not_met():
    rows = [hand_row("unmasked", s, 0) for s in range(6)] + [hand_row("shield", s, 0) for s in range(6)]
    assert target_cell(masked_wind.render(rows), "shield") == "undefined (no unmasked landing): missed"


def test_a_finished_trial_is_kept_and_a_new_one_is_written_whole(tmp_path, monkeypatch):
    kept = masked_wind.trial_path(tmp_path, "frozen_lake_wind", "shield", 0)
    kept.write_text("{}")
    assert masked_wind.run_job(("frozen_lake_wind", "shield", 0, str(tmp_path), "abc1234")) == f"{kept.name} kept"
    monkeypatch.setattr(masked_wind, "run_trial", lambda env, arm, seed, commit: {"arm": arm, "wall_s": 2.0})
    line = masked_wind.run_job(("frozen_lake_wind", "recommended", 1, str(tmp_path), "abc1234"))
    written = masked_wind.trial_path(tmp_path, "frozen_lake_wind", "recommended", 1)
    assert line == f"{written.name} 2 s" and json.loads(written.read_text()) == {"arm": "recommended", "wall_s": 2.0}
    assert kept.read_text() == "{}" and not list(tmp_path.glob("*.part"))
