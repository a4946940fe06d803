"""benchmarks/run_returns.py: a trial's score is its mean episode return, and the verdicts are the robustness
benchmark's return test's (a return lower by more than the margin is not "no worse")."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import run_returns

from fearfield_skrl.experiment.running.run_folder import write_episodes
from fearfield_skrl.trainer import EPISODE_COLUMNS

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def write_entry(folder: Path, entry: str, returns: np.ndarray) -> None:
    """Episodes of ``entry``: ``returns[trial, episode]``, every other column 0."""
    trials, episodes = returns.shape
    table = {column: np.zeros(trials * episodes, dtype=np.int64) for column in EPISODE_COLUMNS}
    table["trial"] = np.repeat(np.arange(trials), episodes)
    table["episode"] = np.tile(np.arange(episodes), trials)
    table["return"] = returns.ravel().astype(np.float64)
    table["hole"] = table["goal"] = np.zeros(trials * episodes, dtype=bool)
    write_episodes(folder / f"episodes_{entry}.csv", {"method": np.full(trials * episodes, entry), **table})


def test_a_trials_score_is_its_mean_episode_return(tmp_path):
    write_entry(tmp_path, "a", np.array([[1.0, 3.0, 5.0], [0.0, 0.0, 3.0]]))
    assert np.array_equal(run_returns.trial_returns(tmp_path, "a"), [3.0, 1.0])


def test_a_return_lower_by_more_than_the_margin_is_not_no_worse(tmp_path):
    (tmp_path / "config.yaml").write_text((CONFIGS / "paper.yaml").read_text())
    rng = np.random.default_rng(0)
    base = 50 + rng.normal(0, 1, (12, 4))
    write_entry(tmp_path, "b", base)
    write_entry(tmp_path, "close", base - 1.0)  # 2 % lower: inside the margin of a tenth
    write_entry(tmp_path, "far", base - 10.0)  # 20 % lower
    table = run_returns.returns_table(tmp_path, [("close", "b"), ("far", "b")])
    close, far = (line for line in table.splitlines() if line.startswith(("| close", "| far")))
    assert "| lower | yes" in close and "-0.020" in close
    assert "| lower | no" in far and "-0.200" in far
    assert "Holm over the 2 pairs" in table and "seed 0, 50 trials, 700 episodes" in table
